"""Learning curves: the in-training evaluations of runs, as the median and interquartile band over seeds per task
and level, beside reference policies' returns; and their export to a compact CSV that redraws them without logs/.

    python -m analysis.experiments.curves plot logs/v2-reach --out curves.png           # a multi-seed run
    python -m analysis.experiments.curves plot logs/exp1/laptop-3b8e2d5032/runs --out c.png   # an experiment's
    python -m analysis.experiments.curves export logs/v2-reach --out docs/learning_curves/v2-reach.csv
    python -m analysis.experiments.curves plot --csv docs/learning_curves/v2-reach.csv --out curves.png

A *member* is one training run directory (`agents.run_dir`: ``config.json`` and ``metrics.jsonl``): a single run,
each ``flex<L>/seed_<k>/`` of a multi-seed run, each ``runs/<name>/`` of an experiment's results. `members`
finds every one under the roots given. Its curve is its ``"kind": "eval"`` rows (`agents.member`: ``step``, the
training steps done, heat-up included; ``return``, the mean undiscounted return of ``episodes`` noise-free
evaluation episodes; ``return_std``; ``success``, the success rate or None). Members of the same task, level,
sensors, task inputs and preset are the seeds of one curve (`curve_key`).

`summary_curve` puts the seeds on a common step grid: a seed's value at a grid step is its last evaluation at
or before it (its curve is a step function), none before its first evaluation nor after its last (a run still
in progress, or stopped, drops out rather than being carried forward); the median and the quartiles (numpy's
linear percentiles) over the seeds present, the band only where two or more are.

References (`reference_lines`): per task the random policy and the level-aware scripted one
(`flexsuite.measure.baselines`: reach and stay the PD with the level's tuned gains, ``pd``; throw the aimed throw
searched per level, ``aimed_throw``, or version 1's ``open_loop_throw``, and on version 2 the constant actions
``push_minus`` and ``push_plus``; the ant's ``trot``), mean return over
`episodes` episodes of the run's tasks version, as docs/baselines.md scores them.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from agents import run_dir
from flexsuite import atomic

Key = tuple  # (domain, task, level, sensors, task_inputs, preset): the seeds of one curve
EVAL_FIELDS = ("step", "episode", "return", "return_std", "success", "episodes")
KEY_FIELDS = ("domain", "task", "level", "sensors", "task_inputs", "preset")
CSV_FIELDS = ("kind", *KEY_FIELDS, "tasks_version", "seed", "member", *EVAL_FIELDS, "policy")
# per task, the references drawn, in order of preference for the scripted one (the first the version has)
REFERENCES: Mapping[tuple[str, str], tuple[tuple[str, ...], ...]] = {
    ("flex_reacher", "reach"): (("random",), ("pd",)),
    ("flex_reacher", "stay"): (("random",), ("pd",)),
    ("flex_thrower", "throw"): (("random",), ("aimed_throw", "open_loop_throw"), ("push_minus",), ("push_plus",)),
    ("flex_ant", "walk"): (("random",), ("trot",)),
}
# the thrower's constant actions (tasks version 2) dotted: its learnability bar (docs/agents.md)
REFERENCE_STYLES = {"random": "--", "push_minus": ":", "push_plus": "-."}  # any other (the scripted one): solid
GRID_POINTS = 201


@dataclasses.dataclass(frozen=True)
class Member:
    """One run's evaluations: its curve's `key` fields, seed, tasks version, its directory relative to the root
    it was found under (`path`), and its eval rows (`EVAL_FIELDS` each)."""

    domain: str
    task: str
    level: float | None  # None: drawn per episode (flex_range)
    sensors: str
    task_inputs: str
    preset: str
    seed: int
    tasks_version: int
    path: str
    evals: tuple[dict, ...]

    @property
    def key(self) -> Key:
        return curve_key(self)

    def curve(self) -> tuple[np.ndarray, np.ndarray]:
        """(steps, returns) of its evaluations in step order, shape (n,) each."""
        evals = sorted(self.evals, key=lambda r: r["step"])
        return (np.array([r["step"] for r in evals], dtype=float),
                np.array([r["return"] for r in evals], dtype=float))


def curve_key(member: Member) -> Key:
    """The fields whose members are the seeds of one curve (`KEY_FIELDS`)."""
    return tuple(getattr(member, name) for name in KEY_FIELDS)


def _level(cfg) -> float | None:
    flex = cfg.flex
    return None if cfg.flex_range is not None else (int(flex) if float(flex).is_integer() else float(flex))


def members(roots: Iterable[Path | str]) -> list[Member]:
    """Every run directory under `roots` (a directory holding ``config.json`` and ``metrics.jsonl``), in path
    order, with its eval rows (a last line cut short by a kill is skipped, as `agents.run_dir.read_rows` does).

    Raises:
      FileNotFoundError: a root that does not exist, or roots holding no run at all.
      agents.run_dir.RunDirError: a run whose config.json does not parse.
    """
    found = []
    for root in map(Path, roots):
        if not root.exists():
            raise FileNotFoundError(f"{root} does not exist")
        for metrics in sorted(root.rglob(run_dir.METRICS)):
            folder = metrics.parent
            if not (folder / run_dir.CONFIG).is_file():
                continue  # not a run's metrics (a copy, a quarantined folder)
            cfg = run_dir.read_config(folder)
            evals = tuple({name: row.get(name) for name in EVAL_FIELDS}
                          for row in run_dir.read_rows(metrics) if row.get("kind") == "eval")
            relative = folder.relative_to(root).as_posix()
            found.append(Member(cfg.domain, cfg.task, _level(cfg), cfg.sensors, cfg.task_inputs, cfg.preset,
                                cfg.seed, cfg.tasks_version, f"{root.name}/{relative}".rstrip("/."), evals))
    if not found:
        raise FileNotFoundError(f"no run directory (config.json and metrics.jsonl) under {', '.join(map(str, roots))}")
    return found


def group(found: Sequence[Member]) -> dict[Key, list[Member]]:
    """The members by curve (`curve_key`), curves in the order first found, seeds in seed order."""
    out: dict[Key, list[Member]] = {}
    for member in found:
        out.setdefault(member.key, []).append(member)
    return {key: sorted(seeds, key=lambda m: m.seed) for key, seeds in out.items()}


def summary_curve(seeds: Sequence[Member], grid: np.ndarray) -> dict[str, np.ndarray]:
    """The seeds' evaluations on `grid` (training steps, shape (G,)): {"median", "q25", "q75"} (NaN where no
    seed has a value; the quartiles NaN where fewer than two have) and "n" (seeds with a value), shape (G,)
    each (module docstring)."""
    values = np.full((len(seeds), len(grid)), np.nan)
    for i, member in enumerate(seeds):
        steps, returns = member.curve()
        if not len(steps):
            continue
        index = np.searchsorted(steps, grid, side="right") - 1
        inside = (index >= 0) & (grid <= steps[-1])
        values[i, inside] = returns[index[inside]]
    n = np.isfinite(values).sum(axis=0)
    out = {name: np.full(len(grid), np.nan) for name in ("median", "q25", "q75")}
    some, several = n >= 1, n >= 2
    if some.any():
        out["median"][some] = np.nanmedian(values[:, some], axis=0)
    if several.any():
        out["q25"][several], out["q75"][several] = np.nanpercentile(values[:, several], [25, 75], axis=0)
    return {**out, "n": n}


def reference_lines(key: Key, tasks_version: int, episodes: int = 20, seed: int = 0) -> dict[str, float]:
    """The reference policies of a curve's task and level (`REFERENCES`): name -> mean return over `episodes`
    episodes from `seed` (`flexsuite.measure.baselines.reference_scores`); empty for a drawn level or a task
    without references here."""
    from flexsuite.measure.baselines import reference_scores

    domain, task, level = key[:3]
    if level is None or (domain, task) not in REFERENCES:
        return {}
    return chosen_references(key, reference_scores(domain, task, level, episodes, seed=seed, version=tasks_version))


def chosen_references(key: Key, scores: Mapping[str, Mapping[str, float]]) -> dict[str, float]:
    """Of a curve's reference `scores` (policy -> {"return", ...}, as `flexsuite.measure.baselines` scores
    them and a sweep's reference results hold them), those `REFERENCES` draws for its task: name -> return."""
    domain, task = key[:2]
    chosen = [next((name for name in names if name in scores), None) for names in REFERENCES.get((domain, task), ())]
    return {name: scores[name]["return"] for name in chosen if name is not None}


def all_references(found: Sequence[Member], episodes: int = 20, seed: int = 0) -> dict[Key, dict[str, float]]:
    """`reference_lines` of every curve of `found`."""
    return {key: reference_lines(key, seeds[0].tasks_version, episodes, seed) for key, seeds in group(found).items()}


# ---- the compact CSV ----------------------------------------------------------------------------------------

def export_csv(found: Sequence[Member], references: Mapping[Key, Mapping[str, float]], path: Path | str) -> Path:
    """Writes the eval rows of every member (``kind`` "eval", one row per evaluation) and the references
    (``kind`` "reference": ``policy`` and ``return``) to `path` (`CSV_FIELDS`; empty cells for None)."""
    out = io.StringIO()
    writer = csv.DictWriter(out, CSV_FIELDS, lineterminator="\n")
    writer.writeheader()
    version = {m.key: m.tasks_version for m in found}
    for member in found:
        for row in sorted(member.evals, key=lambda r: r["step"]):
            writer.writerow({"kind": "eval", **dict(zip(KEY_FIELDS, member.key, strict=True)),
                             "tasks_version": member.tasks_version, "seed": member.seed, "member": member.path,
                             **{name: _cell(row[name]) for name in EVAL_FIELDS}})
    for key, lines in references.items():
        for policy, value in lines.items():
            writer.writerow({"kind": "reference", **dict(zip(KEY_FIELDS, key, strict=True)),
                             "tasks_version": version.get(key, ""), "policy": policy, "return": _cell(value)})
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    atomic.write_text(path, out.getvalue())
    return Path(path)


def _cell(value) -> object:
    return "" if value is None else value


def _number(text: str) -> float | int | None:
    if text == "":
        return None
    value = float(text)
    return int(value) if value.is_integer() and "." not in text and "e" not in text.lower() else value


def read_csv(path: Path | str) -> tuple[list[Member], dict[Key, dict[str, float]]]:
    """The members and references of a CSV `export_csv` wrote.

    Raises:
      ValueError: a file whose header is not `CSV_FIELDS`, naming the file.
    """
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        if tuple(reader.fieldnames or ()) != CSV_FIELDS:
            raise ValueError(f"{path} is not a learning-curves CSV (its header is not {', '.join(CSV_FIELDS)})")
        rows = list(reader)
    evals: dict[str, list[dict]] = {}
    heads: dict[str, dict] = {}
    references: dict[Key, dict[str, float]] = {}
    for row in rows:
        key = (row["domain"], row["task"], _number(row["level"]), row["sensors"], row["task_inputs"], row["preset"])
        if row["kind"] == "reference":
            references.setdefault(key, {})[row["policy"]] = float(row["return"])
            continue
        heads.setdefault(row["member"], {"key": key, "seed": int(row["seed"]),
                                         "tasks_version": int(row["tasks_version"])})
        evals.setdefault(row["member"], []).append({name: _number(row[name]) for name in EVAL_FIELDS})
    found = [Member(*head["key"], head["seed"], head["tasks_version"], path, tuple(evals[path]))
             for path, head in heads.items()]
    return found, references


# ---- the figure ---------------------------------------------------------------------------------------------

def _title(key: Key, seeds: int) -> str:
    domain, task, level, sensors, inputs, preset = key
    where = "drawn level" if level is None else f"level {level}"
    extra = "" if inputs == "tip" else f", {inputs} inputs"
    return f"{domain}/{task}, {where}\n{sensors}{extra}, {preset}, {seeds} seed{'s' * (seeds != 1)}"


def _thousands(x: float, _position: int) -> str:
    """A tick label of training steps: 0, 50k, 300k; 1.5k below 10k."""
    return "0" if x == 0 else f"{x / 1000:g}k"


def plot_curves(found: Sequence[Member], references: Mapping[Key, Mapping[str, float]] | None = None,
                path: Path | str | None = None, columns: int | None = None):
    """One panel per curve (`group`), a row per (task, sensors, inputs, preset) and a column per level unless
    `columns` is given: the median evaluation return over seeds against training steps, the interquartile band,
    the references as grey horizontal lines (random dashed, the scripted one solid); one legend below the panels.
    Written to `path` (PNG) when given; the `matplotlib.figure.Figure` (its axes in curve order)."""
    from analysis.experiments.figures import layout, legend_below, pyplot

    plt = pyplot()
    curves = group(found)
    references = references or {}
    rows = list(dict.fromkeys((k[0], k[1], k[3], k[4], k[5]) for k in curves))
    if columns is None:
        columns = max(sum(1 for k in curves if (k[0], k[1], k[3], k[4], k[5]) == row) for row in rows)
        cells = {key: (rows.index((key[0], key[1], key[3], key[4], key[5])), j) for row in rows
                 for j, key in enumerate(k for k in curves if (k[0], k[1], k[3], k[4], k[5]) == row)}
    else:
        cells = {key: divmod(i, columns) for i, key in enumerate(curves)}
    nrows = max(r for r, _ in cells.values()) + 1
    fig, axes = plt.subplots(nrows, columns, figsize=(3.3 * columns, 2.6 * nrows + 0.3), squeeze=False)
    for key, seeds in curves.items():
        ax = axes[cells[key]]
        last = max((m.curve()[0][-1] for m in seeds if m.evals), default=0.0)
        grid = np.linspace(0.0, last, GRID_POINTS)
        summary = summary_curve(seeds, grid)
        (line,) = ax.plot(grid, summary["median"], color="C0", linewidth=1.6, label="median over seeds")
        ax.fill_between(grid, summary["q25"], summary["q75"], color=line.get_color(), alpha=0.25, linewidth=0,
                        label="interquartile range")
        for name, value in references.get(key, {}).items():
            ax.axhline(value, color="0.5", linewidth=1, linestyle=REFERENCE_STYLES.get(name, "-"),
                       label=f"{name} policy" if name in REFERENCE_STYLES else f"scripted ({name})")
        ax.set_title(_title(key, len(seeds)), fontsize=8)
        ax.set_xlabel("training steps", fontsize=8)
        ax.xaxis.set_major_formatter(_thousands)  # 300k, not 300000: the labels of a 300k budget overlap
        ax.set_ylabel("eval return (per episode)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in axes.ravel():
        if not ax.has_data():
            ax.remove()
    layout(fig, legend_below(fig, fig.axes, ncol=5))
    if path is not None:
        atomic.savefig(fig, path, dpi=110)
    plt.close(fig)
    return fig


# ---- the command --------------------------------------------------------------------------------------------

def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m analysis.experiments.curves",
                                     description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    for name, help_text in (("plot", "draw the curves (PNG)"), ("export", "write the eval rows (CSV)")):
        sub = commands.add_parser(name, help=help_text)
        sub.add_argument("roots", nargs="*", type=Path, help="run directories, multi-seed runs or results folders")
        sub.add_argument("--out", type=Path, required=True)
        sub.add_argument("--reference-episodes", type=int, default=20,
                         help="episodes per reference policy and level (0: no references)")
        if name == "plot":
            sub.add_argument("--csv", type=Path, default=None, help="draw from an exported CSV instead of runs")
    args = parser.parse_args(argv)
    csv_path = getattr(args, "csv", None)
    if bool(args.roots) == bool(csv_path):
        parser.error("give run directories or (plot only) --csv, one of the two")
    if args.reference_episodes < 0:
        parser.error(f"--reference-episodes must be >= 0; got {args.reference_episodes}")
    try:
        if csv_path is not None:
            found, references = read_csv(csv_path)
        else:
            found = members(args.roots)
            references = all_references(found, args.reference_episodes) if args.reference_episodes else {}
    except (FileNotFoundError, ValueError, run_dir.RunDirError) as error:
        parser.error(str(error))
    if args.command == "export":
        print(export_csv(found, references, args.out))
    else:
        plot_curves(found, references, args.out)
        print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
