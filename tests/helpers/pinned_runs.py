"""Recorded short single runs of each preset, the results a change of the trainer must keep.

`tests/data/pinned_runs.json` holds, per preset of `agents.config.PRESETS`, what a 600-step run of `SETTINGS`
(flex_reacher/stay at level 4, 500 updates, three evaluations) wrote: its metrics rows (the timing fields left
out), its summary, and every array of its final `latest/` checkpoint (networks, targets, optimiser states,
replay) and of `best/` as a fingerprint (shape, dtype, SHA-256 of the bytes, float64 sum and sum of absolute
values, and `SAMPLES` entries at fixed positions). Recorded on an AMD EPYC (JAX on the CPU) with

    python -m tests.helpers.pinned_runs --write

Compared so, on any machine:
- counts, kinds, flags, steps, update counts, random generator states and array shapes exactly;
- floating-point values (returns, losses, Q values, outcomes, the arrays' sums and entries) within their
  group's tolerance, relative to the quantity's scale (the largest magnitude of that field over the rows, of
  that array). Another CPU or XLA build rounds the last bits differently and learning carries that along, so
  each group's tolerance (`tolerances`) is `SAFETY` times what a 1-ulp (float32) change of both learning
  rates moves it by (every Adam step then differs in its last bits), or what 1-ulp nudged episode starts move
  it by (the simulation's own rounding), whichever is larger, measured when the data is recorded and stored
  with it (`sensitivity`). Learning with Adam is chaotic in places: a weight whose gradient is about
  zero steps by +-lr with the sign of rounding noise, so under `paper` (OU noise) a 1-ulp change moves the
  networks by up to their own scale after 500 updates, and such a group (over `LOOSEST`) is compared for its
  structure only; the `modern` networks move by 6e-5, the replay's observations by 2e-6 (paper) and 2e-5
  (modern). ``python -m tests.helpers.pinned_runs --measure`` prints the tolerances beside what a 1% change of the
  learning rates moves (which each preset's tolerances must see, tests/test_pinned_runs.py).
- the SHA-256 digests only by ``python -m tests.helpers.pinned_runs --diff A.json B.json``, which compares two
  recordings made on one machine bit for bit (a rework of the trainer is checked so against the code before).
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from agents import checkpoint
from agents.config import PRESETS, make_config
from agents.trainer import TIMING_FIELDS, Trainer
from benchmarks.env_step import cpu_name

DATA = Path(__file__).resolve().parents[1] / "data" / "pinned_runs.json"
SETTINGS = dict(domain="flex_reacher", task="stay", flex=4, sensors="angles", seed=3, steps=600, heatup_steps=100,
                update_every=50, eval_every_episodes=1, eval_episodes=1, final_eval_episodes=2,
                checkpoint_every_steps=200)
SAMPLES = 8  # entries of each array recorded, evenly spaced over its flattened values
SAFETY = 10.0  # a group's tolerance: this many times its measured 1-ulp deviation ...
FLOOR = 1e-9  # ... at least this ...
LOOSEST = 1e-2  # ... and a group more sensitive than this is compared for its structure only
SUMMARY_SKIP = ("run_dir", "train_time_s")
# Of latest/'s meta.json: the wall time, the files' digests (their arrays are compared on their own), the config.
META_SKIP = ("elapsed", "files", "config", "metrics_offset")  # (the offset counts the timing fields' digits)


def train(preset: str, run_dir: Path, **overrides) -> Path:
    """A finished single run of `preset` with `SETTINGS` (and `overrides`) in `run_dir`."""
    Trainer(make_config(preset, **{**SETTINGS, **overrides}), run_dir, progress=False).train()
    return run_dir


def _fingerprint(array: np.ndarray) -> dict:
    flat = np.ravel(array)
    positions = np.unique(np.linspace(0, flat.size - 1, SAMPLES).astype(int)) if flat.size else np.array([], int)
    as_float = flat.astype(np.float64)
    return {"shape": list(array.shape), "dtype": str(array.dtype),
            "sha256": hashlib.sha256(array.tobytes()).hexdigest(), "sum": float(as_float.sum()),
            "abs_sum": float(np.abs(as_float).sum()),
            "positions": positions.tolist(), "values": as_float[positions].tolist()}


def snapshot(run_dir: Path) -> dict:
    """What is pinned of a finished run: rows, summary, checkpoint arrays' fingerprints."""
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    summary = json.loads((run_dir / "summary.json").read_text())
    arrays = {}
    for name in ("latest", "best"):
        for stem, values in sorted(checkpoint.read(run_dir, name)[0].items()):
            for key, array in sorted(values.items()):
                arrays[f"{name}/{stem}/{key}"] = _fingerprint(array)
    meta = checkpoint.read(run_dir, "latest")[1]
    return {"rows": [_flat({k: v for k, v in r.items() if k not in TIMING_FIELDS}) for r in rows],
            "summary": _flat({k: v for k, v in summary.items() if k not in SUMMARY_SKIP}),
            "meta": _flat({k: v for k, v in meta.items() if k not in META_SKIP}), "arrays": arrays}


def record(**overrides) -> dict:
    """{preset: snapshot} of a fresh run of every preset."""
    out = {}
    for preset in PRESETS:
        with tempfile.TemporaryDirectory() as tmp:
            out[preset] = snapshot(train(preset, Path(tmp) / "run", **overrides))
    return out


# ---- comparing -----------------------------------------------------------------------------------------------

def _flat(row: dict, prefix: str = "") -> dict:
    """A dict with its nested dicts (outcomes, env, rng) flattened to "outcomes.name" keys."""
    out = {}
    for k, v in row.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def _quantities(snap: dict) -> tuple[dict, dict]:
    """({name: (float value, its scale)}, {name: value compared exactly}) of a snapshot."""
    floats, exact = {}, {}
    scales: dict[str, float] = {}  # a row field's scale: its largest magnitude over the rows
    for row in snap["rows"]:
        for k, v in row.items():
            if isinstance(v, float):
                scales[k] = max(scales.get(k, 0.0), abs(v))
    for i, row in enumerate(snap["rows"]):
        for k, v in row.items():
            if isinstance(v, float):
                floats[f"row {i} {k}"] = (v, scales[k])
            else:
                exact[f"row {i} {k}"] = v
    for part in ("summary", "meta"):
        for k, v in snap[part].items():
            if isinstance(v, float):
                floats[f"{part} {k}"] = (v, abs(v))
            else:
                exact[f"{part} {k}"] = v
    for name, a in snap["arrays"].items():
        exact[f"{name} shape"] = (a["shape"], a["dtype"], a["positions"])
        scale = max([a["abs_sum"] / max(int(np.prod(a["shape"])), 1), *map(abs, a["values"])])
        for j, v in enumerate(a["values"]):
            floats[f"{name} value {j}"] = (v, scale)
        floats[f"{name} sum"] = (a["sum"], a["abs_sum"])
        floats[f"{name} abs_sum"] = (a["abs_sum"], a["abs_sum"])
    return floats, exact


def quantity_deviations(recorded: dict, fresh: dict) -> dict[str, float]:
    """{quantity: |fresh - recorded| / its scale} for every float quantity of two snapshots (module docstring),
    inf for a count, kind, flag, shape or float that one of them lacks or holds another value of."""
    (floats_a, exact_a), (floats_b, exact_b) = _quantities(recorded), _quantities(fresh)
    out = {k: (0.0 if exact_b.get(k, object()) == v else float("inf")) for k, v in exact_a.items()}
    out.update({k: float("inf") for k in (exact_b.keys() - exact_a.keys()) | (floats_b.keys() ^ floats_a.keys())})
    for k, (a, scale) in floats_a.items():
        if k in floats_b:
            out[k] = abs(floats_b[k][0] - a) / max(scale, 1e-12)
    return out


def deviation(recorded: dict, fresh: dict) -> float:
    """The largest of `quantity_deviations`."""
    return max(quantity_deviations(recorded, fresh).values())


def tolerances(sensitivity: dict[str, float]) -> dict[str, float]:
    """Each group's tolerance: `SAFETY` times its measured 1-ulp deviation (at least `FLOOR`); inf (compared
    for structure only) where that exceeds `LOOSEST`."""
    out = {}
    for g, d in sensitivity.items():
        tol = max(SAFETY * d, FLOOR)
        out[g] = tol if tol <= LOOSEST else float("inf")
    return out


def differences(recorded: dict, fresh: dict, tolerance: dict[str, float]) -> list[str]:
    """The quantities of `fresh` that are not `recorded`'s within their group's `tolerance` (relative to their
    scale; a group missing from it is compared exactly), one line each. Counts, kinds, flags and shapes are
    compared exactly whatever the tolerance."""
    (floats_a, exact_a), (floats_b, exact_b) = _quantities(recorded), _quantities(fresh)
    shown = {**exact_a, **{k: v for k, (v, _) in floats_a.items()}}
    now = {**exact_b, **{k: v for k, (v, _) in floats_b.items()}}
    return [f"{k}: {now.get(k, 'missing')!r}, recorded {shown.get(k, 'missing')!r}"
            for k, d in sorted(quantity_deviations(recorded, fresh).items())
            if d > (tolerance.get(group(k), 0.0) if k in floats_a and k in floats_b else 0.0)]


def group(quantity: str) -> str:
    """What a quantity of `quantity_deviations` belongs to: rows, summary, meta, networks, optimiser, replay."""
    head = quantity.split(" ", 1)[0]
    if head in ("row", "summary", "meta"):
        return {"row": "rows"}.get(head, head)
    if "replay" in head:
        return "replay"
    return "optimiser" if "_opt" in head else "networks"


def group_deviations(recorded: dict, fresh: dict) -> dict[str, tuple[float, str]]:
    """{group: (its largest deviation, the quantity)} (for `measure`'s report)."""
    out: dict[str, tuple[float, str]] = {}
    for k, d in quantity_deviations(recorded, fresh).items():
        g = group(k)
        if d >= out.get(g, (-1.0, ""))[0]:
            out[g] = (d, k)
    return out


def exact_differences(a: dict, b: dict) -> list[str]:
    """Everything of two snapshots that is not bit for bit the same (digests included): for two recordings
    made on one machine."""
    problems = [f"{preset}: {part} differ" for preset in a for part in ("rows", "summary", "meta")
                if a[preset][part] != b[preset][part]]
    for preset in a:
        for name, fp in a[preset]["arrays"].items():
            if b[preset]["arrays"].get(name, {}).get("sha256") != fp["sha256"]:
                problems.append(f"{preset}: {name} differs")
    return problems


def load(path: Path = DATA) -> dict:
    return json.loads(Path(path).read_text())


def one_ulp_learning_rates() -> dict[str, float]:
    """Both learning rates moved by one float32 ulp: every Adam step then differs in its last bits, as under
    another CPU's or XLA build's rounding."""
    cfg = make_config("paper")
    return {name: float(np.nextafter(np.float32(getattr(cfg, name)), np.float32(1)))
            for name in ("actor_lr", "critic_lr")}


def sensitivity(base: dict, nudged: dict) -> dict[str, dict[str, float]]:
    """{preset: {group: the largest deviation of its quantities}} between two recordings."""
    return {p: {g: d for g, (d, _) in group_deviations(base[p], nudged[p]).items()} for p in base}


def larger(a: dict[str, dict[str, float]], b: dict[str, dict[str, float]]) -> dict[str, dict[str, float]]:
    """Per preset and group, the larger of two `sensitivity` measurements (a group one lacks counts as 0)."""
    return {p: {g: max(a[p].get(g, 0.0), b[p].get(g, 0.0)) for g in sorted(a[p].keys() | b[p].keys())} for p in a}


def write(path: Path = DATA) -> None:
    """Record every preset's run and its sensitivity into `path`: per group the larger of what a 1-ulp change of
    the learning rates moves (the learner's rounding) and what 1-ulp nudged episode starts move
    (`flexsuite.measure.reproducibility.nudged_starts`: the simulation's rounding, which another CPU's SIMD
    paths change; measured: a fresh run on an AVX-512 EPYC moved the paper preset's replay observations by 3e-5
    of their scale, beyond the 2e-5 that the learning rates' nudge alone allowed)."""
    from flexsuite.measure.reproducibility import nudged_starts

    runs = record()
    learner = sensitivity(runs, record(**one_ulp_learning_rates()))
    with nudged_starts(seed=0):
        simulation = sensitivity(runs, record())
    data = {"recorded_on": cpu_name(), "settings": SETTINGS, "runs": runs,
            "sensitivity": larger(learner, simulation)}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


def measure(path: Path = DATA) -> None:
    """Print, per preset and group, the recorded 1-ulp deviations, the tolerances they give, and what a 1%
    change of both learning rates moves (which the tolerances must see)."""
    data = load(path)
    changed = record(actor_lr=1.01 * make_config("paper").actor_lr, critic_lr=1.01 * make_config("paper").critic_lr)
    for p, groups in data["sensitivity"].items():
        tol = tolerances(groups)
        for g, (d, k) in sorted(group_deviations(data["runs"][p], changed[p]).items()):
            print(f"{p} {g}: 1 ulp {groups[g]:.1e}, tolerance {tol[g]:.1e}, 1% {d:.1e} ({k})")


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="Record or compare tests/data/pinned_runs.json.")
    parser.add_argument("--write", nargs="?", const=str(DATA), default=None, metavar="PATH",
                        help=f"record every preset's run into PATH (default {DATA})")
    parser.add_argument("--diff", nargs=2, metavar=("A", "B"), help="compare two recordings bit for bit")
    parser.add_argument("--measure", action="store_true", help="print the tolerances and a 1%% change's deviations")
    args = parser.parse_args()
    if args.write:
        write(Path(args.write))
    if args.diff:
        found = exact_differences(load(args.diff[0])["runs"], load(args.diff[1])["runs"])
        print("\n".join(found) or "bit for bit the same")
        sys.exit(1 if found else 0)
    if args.measure:
        measure()
