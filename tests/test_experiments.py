"""flexsuite-experiment: the experiments as data, their versions, the sweep on an embedded local Ray (end to end,
a failing job, a killed driver), the tables, and bad input."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from analysis.experiments import cli, definitions, layout, tables
from analysis.experiments.definitions import ALL_LEVELS, REACH, SCALES, TASKS
from analysis.experiments.sweep import build_sweep

ROOT = Path(__file__).resolve().parents[1]


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "disable"}


def _cli(*args, timeout: float = 120, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "analysis.experiments.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout, env=env or _env())


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _expected_keys(sweep) -> set[tuple]:
    levels = sweep.eval_levels
    return {(r.experiment, r.cfg.domain, r.cfg.task, r.cfg.flex, r.cfg.sensors, r.cfg.task_inputs, r.cfg.seed, lv)
            for r in sweep.runs for lv in (levels or (r.cfg.flex,))}


def _check_table(sweep, root: Path) -> list[dict]:
    """The per-run CSV read back: one row per expected key, its numbers finite; the aggregate CSV too."""
    per_run = tables.read_csv(sweep.folder(root) / f"{sweep.experiment.name}.csv")
    keys = [tuple(row[k] for k in tables.KEY) for row in per_run]
    assert len(keys) == len(set(keys))
    assert set(keys) == _expected_keys(sweep)
    numbers = ["best_eval_return", "final_eval_return", "final_success_rate", "ref_zero_return",
               "ref_random_return", "ref_scripted_return"]
    if sweep.experiment.robustness:
        numbers += ["best_policy_return", "best_policy_success_rate", "final_policy_return",
                    "final_policy_success_rate"]
    for row in per_run:
        for name in numbers:
            assert isinstance(row[name], float) and math.isfinite(row[name]), (name, row)
        assert 0.0 <= row["final_success_rate"] <= 1.0
        assert row["ref_scripted_policy"] == "pd"
    aggregate = tables.read_csv(sweep.folder(root) / f"{sweep.experiment.name}_aggregate.csv")
    assert len(aggregate) == len({k[:6] + k[7:] for k in keys})
    for row in aggregate:
        assert row["best_eval_return_n"] == len(sweep.scale.seeds)
        assert math.isfinite(row["best_eval_return_mean"]) and math.isfinite(row["best_eval_return_ci95"])
    return per_run


def _check_runs_once(sweep, root: Path) -> None:
    """Every run of the sweep is one finished run directory whose metrics hold each episode exactly once; no
    other run directory, no failure left."""
    runs_dir = sweep.folder(root, "exp1") / "runs"
    assert sorted(p.name for p in runs_dir.iterdir()) == sorted(r.name for r in sweep.runs)
    for run in sweep.runs:
        run_dir = sweep.run_dir(root, run)
        summary = json.loads((run_dir / "summary.json").read_text())
        rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
        episodes = [row["episode"] for row in rows if row["kind"] == "train"]
        assert episodes == list(range(1, summary["episodes"] + 1))
        assert summary["steps"] == run.cfg.steps
    assert not (sweep.folder(root) / "failures").exists() or not any((sweep.folder(root) / "failures").iterdir())


# ---- definitions, versions, tables: no Ray ---------------------------------------------------------------------

def test_every_scale_defines_a_budget_for_each_task_it_runs_and_the_paper_grid_is_complete():
    for scale in SCALES.values():
        assert set(scale.budgets) >= set(scale.levels)
        assert all(set(levels) <= set(ALL_LEVELS) for levels in scale.levels.values())
        for narrowed in scale.experiment_levels.values():
            assert set(narrowed) <= set(scale.budgets) and all(set(v) <= set(ALL_LEVELS) for v in narrowed.values())
    paper, laptop, smoke = SCALES["paper"], SCALES["laptop"], SCALES["smoke"]
    assert paper.tasks == TASKS and all(paper.levels[t] == ALL_LEVELS for t in TASKS)
    assert len(paper.seeds) == 20 and paper.eval_episodes == paper.final_eval_episodes == 100
    assert smoke.tasks == TASKS and len(smoke.seeds) == 1 and all(len(v) == 2 for v in smoke.levels.values())
    assert all(laptop.levels[t] == ALL_LEVELS for t in definitions.ARM_TASKS) and len(laptop.seeds) == 3
    assert all(laptop.budgets[t].steps == 50_000 for t in definitions.ARM_TASKS)
    assert laptop.budgets[definitions.WALK].steps == 300_000 and laptop.levels[definitions.WALK] == (0,)
    # exp3 at laptop: reach and stay only, at levels 0, 4, 8, each with the 5 variants exp1 does not train
    assert laptop.levels_for("exp3") == {REACH: (0, 4, 8), definitions.STAY: (0, 4, 8)}
    assert laptop.levels_for("exp1") == laptop.levels
    laptop3 = [r for r in build_sweep("exp3", "laptop").runs if r.experiment == "exp3"]
    assert len(laptop3) == 2 * 3 * 5 * 3 and {r.task for r in laptop3} == {REACH, definitions.STAY}
    sensors = {s for name in ("exp1", "exp3") for s, _ in definitions.EXPERIMENTS[name].variants_for(REACH)}
    assert sensors == {"angles", "imu", "both"}
    exp3 = build_sweep("exp3", "paper")
    assert len([r for r in exp3.runs if r.experiment == "exp3"]) == 3060  # 2 x 720 tip + 3 x 540 goal
    assert {r.cfg.task_inputs for r in exp3.runs if r.cfg.domain == "flex_ant"} == {"tip"}


def test_a_runs_config_carries_its_scales_budget():
    sweep = build_sweep("exp1", "laptop")
    walk = next(r for r in sweep.runs if r.task == definitions.WALK)
    assert (walk.cfg.steps, walk.cfg.preset, walk.cfg.tau) == (300_000, "modern", 0.005)
    reach = next(r for r in sweep.runs if r.task == REACH)
    assert (reach.cfg.steps, reach.cfg.preset, reach.cfg.final_eval_episodes) == (50_000, "paper", 100)


def test_the_version_is_a_hash_of_the_content_and_names_the_folder(monkeypatch, tmp_path):
    sweep = build_sweep("exp1", "ci")
    assert sweep.version == build_sweep("exp1", "ci").version
    assert sweep.folder(tmp_path) == tmp_path / "exp1" / f"ci-{sweep.version}"
    ci = SCALES["ci"]
    longer = dataclasses.replace(ci.budgets[REACH], steps=ci.budgets[REACH].steps + 1)
    monkeypatch.setitem(SCALES, "ci", dataclasses.replace(ci, budgets={REACH: longer}))
    changed = build_sweep("exp1", "ci")
    assert changed.version != sweep.version
    # exp2 reads exp1's runs: its version follows theirs
    assert build_sweep("exp2", "ci").versions["exp1"] == changed.version


def test_an_optional_config_field_left_at_none_changes_no_version(monkeypatch):
    from agents.config import Config
    from analysis.experiments import sweep as sweep_module

    before = build_sweep("exp1", "ci").version
    # a field in OPTIONAL_FIELDS is left out of the version at None, and hashed at any other value
    monkeypatch.setattr(sweep_module, "OPTIONAL_FIELDS", ("flex", "task_inputs"))
    assert "task_inputs" not in sweep_module.versioned_config(Config(task_inputs=None))
    assert sweep_module.versioned_config(Config(task_inputs="goal"))["task_inputs"] == "goal"
    assert build_sweep("exp1", "ci").version == before  # flex and task_inputs are set in every ci run


def test_a_results_folder_of_another_version_is_kept_apart(tmp_path):
    sweep = build_sweep("exp1", "ci")
    other = tmp_path / "exp1" / "ci-0123456789"
    fake = other / "runs" / sweep.runs[0].name
    fake.mkdir(parents=True)
    (fake / "summary.json").write_text(json.dumps({"best_eval_return": 1.0, "final_eval_return": 1.0,
                                                   "final_success_rate": 1.0}))
    layout.prepare_folders(sweep, tmp_path)
    assert layout.status(sweep, tmp_path)["other_versions"] == [other]
    assert layout.status(sweep, tmp_path)["counts"]["train"]["done"] == 0
    tables.write_tables(sweep, tmp_path)
    assert tables.read_csv(sweep.folder(tmp_path) / "exp1.csv") == []
    assert (fake / "summary.json").exists()
    proc = _cli("status", "exp1", "--scale", "ci", "--root", str(tmp_path))
    assert proc.returncode == 0 and f"another version's results (not read): {other}" in proc.stdout
    # a folder named for this version whose definition says otherwise is refused, not mixed in
    (sweep.folder(tmp_path) / layout.DEFINITION).write_text(json.dumps({"scale": "ci"}))
    with pytest.raises(ValueError, match="another definition"):
        layout.prepare_folders(sweep, tmp_path)


def test_aggregate_gives_mean_std_and_the_t_based_interval_over_seeds():
    base = {k: 0 for k in tables.KEY}
    rows = [{**base, "seed": s, "best_eval_return": v, "final_success_rate": None} for s, v in enumerate((1., 2., 3.))]
    (row,) = tables.aggregate(rows)
    assert row["best_eval_return_mean"] == pytest.approx(2.0)
    assert row["best_eval_return_std"] == pytest.approx(1.0)
    assert row["best_eval_return_ci95"] == pytest.approx(4.302652729911275 / math.sqrt(3))  # t(0.975, 2)
    assert row["best_eval_return_n"] == 3
    assert row["final_success_rate_mean"] is None and row["final_success_rate_n"] == 0
    (single,) = tables.aggregate(rows[:1])
    assert single["best_eval_return_std"] is None and single["best_eval_return_ci95"] is None


@pytest.mark.parametrize("args, valid", [
    (["run", "exp9"], "valid: exp1, exp2, exp3"),
    (["status", "exp1", "--scale", "huge"], "valid: ci, smoke, laptop, paper"),
])
def test_an_unknown_experiment_or_scale_is_one_line_naming_the_valid_ones(args, valid, tmp_path, capsys):
    assert cli.main([*args, "--root", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("flexsuite-experiment: error: ") and valid in err and err.count("\n") == 1
    assert not (tmp_path / "r").exists()
    with pytest.raises(ValueError, match=valid):
        build_sweep(*(["exp9", "ci"] if "exp9" in args else ["exp1", "huge"]))


@pytest.mark.parametrize("how", ["flag", "environment", "auto"])
def test_an_address_with_no_cluster_behind_it_fails_at_once_with_one_line(how, tmp_path):
    address = "auto" if how == "auto" else f"127.0.0.1:{_free_port()}"
    if how == "auto":
        pytest.importorskip("ray")  # "auto" is resolved by Ray itself
        if Path("/tmp/ray/ray_current_cluster").exists():
            pytest.skip("a Ray cluster started with `ray start` runs on this machine: auto would find it")
    env = _env()
    args = ["run", "exp1", "--scale", "ci", "--root", str(tmp_path / "r")]
    if how == "environment":
        env["RAY_ADDRESS"] = address
    else:
        args += ["--address", address]
    proc = _cli(*args, timeout=60, env=env)  # a hang would time out
    assert proc.returncode == 2
    expected = "cannot connect to a Ray cluster at auto" if how == "auto" else f"no Ray cluster at {address}"
    assert proc.stderr.startswith(f"flexsuite-experiment: error: {expected}")
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert not (tmp_path / "r").exists()


# ---- on an embedded local Ray -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def ray_root(tmp_path_factory):
    pytest.importorskip("ray")
    return tmp_path_factory.mktemp("experiments")


def test_exp1_end_to_end_on_local_ray_writes_every_run_once_and_the_tables(ray_root):
    from analysis.experiments.runner import run_sweep

    sweep = build_sweep("exp1", "ci")
    result = run_sweep(sweep, ray_root, num_cpus=2)
    assert result == {"done": 6, "failed": 0, "total": 6, "failures": {}}
    tables.write_tables(sweep, ray_root)
    per_run = _check_table(sweep, ray_root)
    _check_runs_once(sweep, ray_root)
    for row in per_run:  # the table holds what the run directories hold
        run = next(r for r in sweep.runs if (r.cfg.flex, r.cfg.seed) == (row["level"], row["seed"]))
        summary = json.loads((sweep.run_dir(ray_root, run) / "summary.json").read_text())
        assert row["best_eval_return"] == summary["best_eval_return"]
        assert row["final_eval_return"] == summary["final_eval_return"]
    counts = layout.status(sweep, ray_root)["counts"]
    assert counts["train"] == {"done": 4, "failed": 0, "started": 0, "pending": 0}
    # again: nothing is run (Ray is not even started), nothing changes
    before = {p: p.stat().st_mtime_ns for p in sweep.folder(ray_root).rglob("*") if p.is_file()}
    proc = _cli("run", "exp1", "--scale", "ci", "--root", str(ray_root))
    assert proc.returncode == 0 and "6/6 done" in proc.stderr and "nothing to do" in proc.stderr
    after = {p: p.stat().st_mtime_ns for p in sweep.folder(ray_root).rglob("*") if p.is_file()}
    assert {p for p in after if p.suffix != ".csv"} == {p for p in before if p.suffix != ".csv"}
    assert all(after[p] == before[p] for p in before if p.suffix != ".csv")


def test_a_job_that_raises_is_retried_then_reported_failed_and_the_others_finish(ray_root, monkeypatch, tmp_path):
    from analysis.experiments.runner import run_sweep

    ci = SCALES["ci"]
    monkeypatch.setitem(SCALES, "ci", dataclasses.replace(ci, levels={REACH: (0,)}))
    sweep = build_sweep("exp1", "ci")
    bad = f"train-{sweep.runs[1].name}"
    log = tmp_path / "attempts"
    result = run_sweep(sweep, tmp_path / "r", num_cpus=2, retries=1, fail=(bad,), attempts_log=str(log))
    assert result["failed"] == 1 and result["done"] == result["total"] - 1
    assert result["failures"] == {bad: f"InjectedFailure: injected failure of {bad}"}
    assert log.read_text().splitlines() == [bad, bad]  # the first attempt and one retry
    assert (sweep.run_dir(tmp_path / "r", sweep.runs[0]) / "summary.json").exists()
    state = layout.status(sweep, tmp_path / "r")
    assert state["failed"] == [(bad, result["failures"][bad])] and state["counts"]["train"]["done"] == 1
    # run again without the fault: the failed run is trained, its failure report goes
    result = run_sweep(sweep, tmp_path / "r", num_cpus=2)
    assert result["failed"] == 0 and result["done"] == result["total"]
    assert layout.status(sweep, tmp_path / "r")["failed"] == []


def _descendants(pid: int) -> list[int]:
    """Every process below `pid` (from /proc), children first."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                parents[int(entry.name)] = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
    out, frontier = [], [pid]
    while frontier:
        children = [p for p, parent in parents.items() if parent in frontier]
        out += children
        frontier = children
    return out


@pytest.mark.slow
def test_a_sweep_whose_driver_is_killed_mid_sweep_completes_on_the_rerun_with_each_run_once(tmp_path):
    pytest.importorskip("ray")
    sweep = build_sweep("exp1", "ci")
    runs_dir = sweep.folder(tmp_path, "exp1") / "runs"
    args = [sys.executable, "-m", "analysis.experiments.cli", "run", "exp1", "--scale", "ci", "--root",
            str(tmp_path), "--num-cpus", "2"]
    driver = subprocess.Popen(args, cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    started = []
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and driver.poll() is None:
            done = len(list(runs_dir.glob("*/summary.json")))
            begun = len(list(runs_dir.glob("*/config.json")))
            started = _descendants(driver.pid)
            if 1 <= done < begun:  # one run finished, another mid-way
                break
            time.sleep(0.2)
        assert driver.poll() is None, "the sweep ended before it could be killed mid-way"
        os.kill(driver.pid, signal.SIGKILL)
        driver.wait()
    finally:
        if driver.poll() is None:
            driver.kill()
            driver.wait()
        time.sleep(2)
        for pid in started:  # Ray's agents that outlive their raylet (the workers die with it)
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    assert len(list(runs_dir.glob("*/summary.json"))) < len(sweep.runs)
    proc = _cli("run", "exp1", "--scale", "ci", "--root", str(tmp_path), timeout=400)
    assert proc.returncode == 0, proc.stderr
    _check_runs_once(sweep, tmp_path)
    _check_table(sweep, tmp_path)


@pytest.mark.slow
def test_exp2_evaluates_each_exp1_policy_best_and_final_at_all_nine_levels(ray_root):
    from analysis.experiments.runner import run_sweep

    sweep = build_sweep("exp2", "ci")
    result = run_sweep(sweep, ray_root, num_cpus=2)
    assert result["failed"] == 0 and result["done"] == result["total"] == 9 + 4 + 4
    tables.write_tables(sweep, ray_root)
    per_run = _check_table(sweep, ray_root)
    assert len(per_run) == 4 * 9
    for run in sweep.evaluations:
        saved = json.loads(layout.robustness_path(sweep.folder(ray_root), run).read_text())
        assert [row["flex"] for row in saved["best"]] == list(ALL_LEVELS) == [r["flex"] for r in saved["final"]]
        assert all(row["episodes"] == sweep.scale.robustness_episodes for row in saved["best"])
        mine = {row["eval_level"]: row for row in per_run if (row["level"], row["seed"]) == (run.cfg.flex,
                                                                                            run.cfg.seed)}
        assert [mine[lv]["best_policy_return"] for lv in ALL_LEVELS] == [row["return"] for row in saved["best"]]
        assert [mine[lv]["final_policy_return"] for lv in ALL_LEVELS] == [row["return"] for row in saved["final"]]
    # the exp1 runs it evaluated live in exp1's folder, trained once
    _check_runs_once(sweep, ray_root)
    from analysis.experiments import report

    assert "| flex_reacher/reach | 8 | angles | tip | 3 |" in report.write_report(sweep, ray_root).read_text()
    assert plt_image(sweep.folder(ray_root) / report.ROBUSTNESS_PNG).ndim == 3


def test_the_robustness_matrix_puts_each_mean_at_its_trained_and_evaluated_level(tmp_path):
    from analysis.experiments import figures

    rows = [{"domain": "flex_reacher", "task": "reach", "level": trained, "eval_level": evaluated,
             "best_policy_return_mean": 10.0 * trained + evaluated, "final_policy_return_mean": None}
            for trained in (0, 8) for evaluated in ALL_LEVELS if (trained, evaluated) != (8, 3)]
    trained, matrix = figures.robustness_matrix(rows, "flex_reacher", "reach", "best")
    assert trained == [0, 8] and matrix.shape == (2, 9)
    assert matrix[1, 4] == 84.0 and matrix[0, 8] == 8.0 and math.isnan(matrix[1, 3])
    assert np.isnan(figures.robustness_matrix(rows, "flex_reacher", "reach", "final")[1]).all()
    figures.plot_robustness(rows, tmp_path / "r.png")
    assert plt_image(tmp_path / "r.png").ndim == 3


def plt_image(path: Path):
    import matplotlib.image

    return matplotlib.image.imread(path)


def test_the_report_has_a_row_per_aggregate_row_and_its_figure(ray_root):
    from analysis.experiments import report

    sweep = build_sweep("exp1", "ci")
    if not all(job.done for job in layout.jobs(sweep, ray_root)):
        from analysis.experiments.runner import run_sweep

        run_sweep(sweep, ray_root, num_cpus=2)
    path = report.write_report(sweep, ray_root)
    text = path.read_text()
    aggregate = tables.read_csv(sweep.folder(ray_root) / "exp1_aggregate.csv")
    table_rows = [line for line in text.splitlines() if line.startswith("| flex_reacher/reach |")
                  and " | angles | tip | " in line]  # the aggregate table's (the claims' tables follow it)
    assert len(table_rows) == len(aggregate) == 2
    for line, row in zip(table_rows, aggregate, strict=True):
        assert f"{row['best_eval_return_mean']:.1f} +- {row['best_eval_return_ci95']:.1f}" in line
    assert "- train: 4 of 4 done, 0 failed" in text
    assert plt_image(sweep.folder(ray_root) / report.PERFORMANCE_PNG).ndim == 3
