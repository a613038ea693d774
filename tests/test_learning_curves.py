"""Learning curves from runs' eval rows (`analysis.experiments.curves`): finding members, the median and quartiles
over seeds, the compact CSV, the figure and the command."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from agents.config import make_config
from analysis.experiments import curves
from tests.helpers.cli import in_process

KEY0 = ("flex_reacher", "stay", 0, "angles", "tip", "paper")
KEY8 = ("flex_reacher", "stay", 8, "angles", "tip", "paper")


def _member(folder: Path, level: int, seed: int, evals: list[tuple[int, float]], cut: bool = False) -> None:
    """A run directory as `agents.run_dir` writes one: config.json and metrics.jsonl of train and eval rows."""
    folder.mkdir(parents=True)
    cfg = make_config("paper", domain="flex_reacher", task="stay", flex=level, seed=seed)
    (folder / "config.json").write_text(json.dumps(cfg.to_dict()))
    lines = []
    for episode, (step, value) in enumerate(evals):
        lines.append(json.dumps({"kind": "train", "step": step, "episode": episode, "return": -500.0}))
        lines.append(json.dumps({"kind": "eval", "step": step, "episode": episode, "return": value,
                                 "return_std": 1.0, "success": None, "episodes": 5, "best": True}))
    text = "\n".join(lines) + "\n"
    if cut:  # a last line cut short by a kill
        text += '{"kind": "eval", "step": 99'
    (folder / "metrics.jsonl").write_text(text)


@pytest.fixture
def run(tmp_path) -> Path:
    """RUN/flex<L>/seed_<k>/: level 0 with three seeds (seed 2 stopped early), level 8 with one."""
    root = tmp_path / "RUN"
    _member(root / "flex0" / "seed_0", 0, 0, [(100, -10.0), (300, -6.0), (500, -2.0)])
    _member(root / "flex0" / "seed_1", 0, 1, [(100, -20.0), (300, -8.0), (500, -4.0)], cut=True)
    _member(root / "flex0" / "seed_2", 0, 2, [(200, -30.0)])
    _member(root / "flex8" / "seed_0", 8, 0, [(100, -50.0), (400, -40.0)])
    (root / "multiseed.json").write_text("{}")
    return root


def test_members_are_the_run_directories_with_their_eval_rows_only(run):
    found = curves.members([run])
    assert [m.path for m in found] == ["RUN/flex0/seed_0", "RUN/flex0/seed_1", "RUN/flex0/seed_2",
                                       "RUN/flex8/seed_0"]
    assert [m.key for m in found] == [KEY0, KEY0, KEY0, KEY8] and [m.seed for m in found] == [0, 1, 2, 0]
    assert [r["return"] for r in found[1].evals] == [-20.0, -8.0, -4.0]  # no train rows, the cut line skipped
    assert set(found[0].evals[0]) == set(curves.EVAL_FIELDS)
    assert list(curves.group(found)) == [KEY0, KEY8]


def test_the_summary_is_the_median_and_quartiles_of_the_seeds_present(run):
    seeds = curves.group(curves.members([run]))[KEY0]
    grid = np.array([50.0, 100.0, 200.0, 400.0, 500.0, 600.0])
    s = curves.summary_curve(seeds, grid)
    # at 50 no seed has evaluated; at 100 seeds 0, 1; at 200: -10, -20 and seed 2's -30; at 400 seed 2 has
    # stopped (its last evaluation was at 200): -6, -8; past every run's last evaluation: none
    assert list(s["n"]) == [0, 2, 3, 2, 2, 0]
    np.testing.assert_array_equal(s["median"], [np.nan, -15.0, -20.0, -7.0, -3.0, np.nan])
    np.testing.assert_allclose(s["q25"][1:5], [np.percentile([-10, -20], 25), np.percentile([-10, -20, -30], 25),
                                               np.percentile([-6, -8], 25), np.percentile([-2, -4], 25)])
    np.testing.assert_allclose(s["q75"][2], np.percentile([-10, -20, -30], 75))
    one = curves.summary_curve(curves.group(curves.members([run]))[KEY8], np.array([100.0, 400.0]))
    assert list(one["median"]) == [-50.0, -40.0] and np.isnan(one["q25"]).all()  # one seed: no band


def test_the_csv_holds_every_eval_row_and_the_references_and_reads_back(run, tmp_path):
    found = curves.members([run])
    references = {KEY0: {"random": -150.5, "pd": -30.25}, KEY8: {"random": -140.0}}
    path = curves.export_csv(found, references, tmp_path / "docs" / "curves.csv")
    lines = path.read_text().splitlines()
    assert lines[0] == ",".join(curves.CSV_FIELDS) and len(lines) == 1 + 9 + 3
    again, refs = curves.read_csv(path)
    assert refs == references
    assert [(m.key, m.seed, m.path, m.evals) for m in again] == [(m.key, m.seed, m.path, m.evals) for m in found]
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match=r"bad\.csv is not a learning-curves CSV"):
        curves.read_csv(tmp_path / "bad.csv")


def test_the_figure_has_a_panel_per_level_median_band_references_and_one_legend_outside(run):
    found = curves.members([run])
    fig = curves.plot_curves(found, {KEY0: {"random": -150.0, "pd": -30.0}})
    first, second = fig.axes
    assert "level 0" in first.get_title() and "3 seeds" in first.get_title() and "level 8" in second.get_title()
    median = first.lines[0]
    grid = median.get_xdata()
    assert grid[0] == 0.0 and grid[-1] == 500.0
    np.testing.assert_array_equal(median.get_ydata(), curves.summary_curve(curves.group(found)[KEY0], grid)["median"])
    assert [list(line.get_ydata()) for line in first.lines[1:]] == [[-150.0, -150.0], [-30.0, -30.0]]
    assert [line.get_linestyle() for line in first.lines[1:]] == ["--", "-"]
    assert len(first.collections) == 1 and first.get_legend() is None
    assert [curves._thousands(x, 0) for x in (0.0, 1500.0, 50_000.0, 300_000.0)] == ["0", "1.5k", "50k", "300k"]
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == ["median over seeds", "interquartile range",
                                                         "random policy", "scripted (pd)"]


def test_a_real_multiseed_run_exports_and_redraws_from_its_csv(cli_reference, tmp_path):
    """The session's tiny multi-seed run (levels 0 and 8, seeds 0 and 1): its members' eval rows as written."""
    found = curves.members([cli_reference])
    assert sorted((m.level, m.seed) for m in found) == [(0, 0), (0, 1), (8, 0), (8, 1)]
    for member in found:
        rows = [json.loads(line) for line in (cli_reference.parent / member.path / "metrics.jsonl").read_text()
                .splitlines()]
        evals = [r for r in rows if r["kind"] == "eval"]
        assert evals and [r["return"] for r in member.evals] == [r["return"] for r in evals]
    out = tmp_path / "c.csv"
    done = in_process(curves.main, ["export", str(cli_reference), "--out", str(out), "--reference-episodes", "0"],
                      "curves")
    assert done.returncode == 0, done.stderr
    png = tmp_path / "c.png"
    assert in_process(curves.main, ["plot", "--csv", str(out), "--out", str(png)], "curves").returncode == 0
    import matplotlib.image

    assert matplotlib.image.imread(png).ndim == 3
    from_csv = curves.plot_curves(curves.read_csv(out)[0])
    from_runs = curves.plot_curves(found)
    for a, b in zip(from_csv.axes, from_runs.axes, strict=True):
        np.testing.assert_array_equal(a.lines[0].get_ydata(), b.lines[0].get_ydata())


def test_the_references_are_the_random_and_level_aware_scripted_policies():
    from flexsuite.measure.baselines import reference_scores

    lines = curves.reference_lines(("flex_reacher", "reach", 8, "angles", "tip", "paper"), 2, episodes=2)
    scores = reference_scores("flex_reacher", "reach", 8, 2, seed=0, version=2)
    assert lines == {"random": scores["random"]["return"], "pd": scores["pd"]["return"]}
    assert curves.reference_lines(("flex_reacher", "reach", None, "angles", "tip", "paper"), 2) == {}
    throw = curves.reference_lines(("flex_thrower", "throw", 4, "angles", "tip", "paper"), 2, episodes=2)
    assert list(throw) == ["random", "aimed_throw", "push_minus", "push_plus"]  # its bar: the constant actions


@pytest.mark.parametrize(("argv", "message"), [
    (["plot", "--out", "x.png"], "give run directories or (plot only) --csv"),
    (["export", "/nonexistent/run", "--out", "x.csv"], "/nonexistent/run does not exist"),
    (["plot", "RUN", "--out", "x.png", "--reference-episodes", "-1"], "--reference-episodes must be >= 0"),
])
def test_the_command_refuses_bad_arguments_in_one_line(argv, message):
    done = in_process(curves.main, argv, "curves")
    assert done.returncode == 2 and message in done.stderr and not Path("x.png").exists()


def test_an_experiments_runs_are_members_too(tmp_path):
    """exp1 at scale ci (reach at levels 0 and 8, seeds 0 and 1, 400-step runs), each run trained as its job does
    (`analysis.experiments.work.train`, in this process) into the results folder: its runs/ as two curves of
    two seeds each, drawn and exported."""
    from analysis.experiments import work
    from analysis.experiments.sweep import build_sweep

    sweep = build_sweep("exp1", "ci")
    for run in sweep.runs:
        work.train(run.cfg, sweep.run_dir(tmp_path / "results", run))
    found = curves.members([tmp_path / "results"])
    assert sorted((m.key, m.seed) for m in found) == [
        (("flex_reacher", "reach", level, "angles", "tip", "paper"), seed) for level in (0, 8) for seed in (0, 1)]
    assert all(m.evals for m in found) and all("/runs/" in m.path for m in found)
    fig = curves.plot_curves(found)
    assert len(fig.axes) == 2 and all("2 seeds" in ax.get_title() for ax in fig.axes)
    again, _ = curves.read_csv(curves.export_csv(found, {}, tmp_path / "exp1.csv"))
    assert [m.evals for m in again] == [m.evals for m in found]


def test_a_narrow_figures_legend_takes_fewer_columns_and_stays_inside_the_png(run):
    """Two panels and seven labels: five columns would be wider than the figure and cut at the PNG's edges."""
    found = curves.members([run])
    references = {key: {"random": -150.0, "pd": -30.0, "aimed_throw": 20.0, "push_minus": 5.0, "push_plus": 9.0}
                  for key in (KEY0, KEY8)}
    fig = curves.plot_curves(found, references)
    (legend,) = fig.legends
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # the closed figure has no renderer of its own

    box = legend.get_window_extent(FigureCanvasAgg(fig).get_renderer())
    assert len(legend.get_texts()) == 7
    assert 0.0 <= box.x0 and box.x1 <= fig.bbox.width
