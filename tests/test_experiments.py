"""flexsuite-experiment: the experiments as data, their versions, the sweep end to end on an embedded local Ray
(and a worker killed there; a killed driver), the runner's logic in this process (a failing job, exp3's and
exp4's sweeps: `InProcessExecutor`), the tables, and bad input."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from analysis.experiments import cli, definitions, layout, registry, tables
from analysis.experiments.definitions import ALL_LEVELS, REACH, SCALES, TASKS
from analysis.experiments.sweep import build_sweep
from tests.helpers.experiments import ROOT
from tests.helpers.experiments import check_runs_once as _check_runs_once
from tests.helpers.experiments import check_table as _check_table
from tests.helpers.experiments import env as _env
from tests.helpers.experiments import experiment_cli as _cli
from tests.helpers.experiments import experiment_main as _main
from tests.helpers.experiments import free_port as _free_port
from tests.helpers.experiments import gcs_server_running as _gcs_server_running


def _failing(kind: str, keys: set[str], attempts_log: Path | None = None) -> registry.JobKind:
    """The registered kind `kind` whose jobs with keys in `keys` raise on every attempt, each attempt first
    appending its key to `attempts_log` (so a test counts the retries); its other jobs run as before. Its run
    is a closure, so Ray's workers get it by value (cloudpickle), never by importing this module."""
    real = registry.get_kind(kind)

    def run(job, sweep):
        class InjectedFailure(RuntimeError):
            pass

        if job.key in keys:
            if attempts_log is not None:
                with open(attempts_log, "a") as f:
                    f.write(job.key + "\n")
            raise InjectedFailure(f"injected failure of {job.key}")
        return real.run(job, sweep)

    return dataclasses.replace(real, run=run)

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
    # laptop on tasks version 2: docs/experiments.md's compute plan, run for run
    assert all(laptop.levels[t] == (0, 4, 8) for t in TASKS) and laptop.seeds == tuple(range(8))
    assert [laptop.budgets[t].steps for t in definitions.ARM_TASKS] == [50_000, 200_000, 50_000]
    assert laptop.seeds_for(definitions.WALK) == (0, 1, 2) and laptop.seeds_for(REACH) == tuple(range(8))
    assert [laptop.budget_for(definitions.WALK, lv).steps for lv in (0, 4, 8)] == [300_000, 500_000, 500_000]
    exp1 = build_sweep("exp1", "laptop")
    assert len(exp1.runs) == 72 + 9 and {r.cfg.steps for r in exp1.runs if r.task == definitions.STAY} == {200_000}
    assert laptop.levels_for("exp3") == {t: (0, 8) for t in definitions.ARM_TASKS}
    assert laptop.levels_for("exp1") == laptop.levels and laptop.levels_for("exp4") == {}
    laptop3 = [r for r in build_sweep("exp3", "laptop").runs if r.experiment == "exp3"]
    assert len(laptop3) == 144 + 96 and {r.task for r in laptop3} == set(definitions.ARM_TASKS)
    goal = {(r.task, r.cfg.sensors) for r in laptop3 if r.cfg.task_inputs == "goal"}
    assert goal == {(t, s) for t in (REACH, definitions.THROW) for s in ("angles", "imu", "imu_orientation")}
    assert {r.cfg.seed for r in laptop3} == set(laptop.seeds)  # exp1's seeds: the comparisons pair
    assert build_sweep("exp2", "laptop").evaluations == exp1.runs and not build_sweep("exp4", "laptop").evaluations
    # version 1's grid stays what its committed results were measured with
    version_1 = dataclasses.replace(laptop, tasks_version=1).sized()
    assert all(version_1.levels[t] == ALL_LEVELS for t in definitions.ARM_TASKS) and len(version_1.seeds) == 3
    assert all(version_1.budget_for(t, 8).steps == 50_000 for t in definitions.ARM_TASKS)
    assert version_1.budget_for(definitions.WALK, 0).steps == 300_000 and version_1.levels[definitions.WALK] == (0,)
    version_1_exp3 = [r for r in build_sweep("exp3", version_1).runs if r.experiment == "exp3"]
    assert len(version_1_exp3) == 2 * 2 * 7 * 3 and {r.task for r in version_1_exp3} == {REACH, definitions.STAY}
    sensors = {s for name in ("exp1", "exp3") for s, _ in definitions.EXPERIMENTS[name].variants_for(REACH)}
    assert sensors == {"angles", "imu", "both", "imu_orientation"}
    exp3 = build_sweep("exp3", "paper")
    assert len([r for r in exp3.runs if r.experiment == "exp3"]) == 4320  # 3 x 720 tip + 4 x 540 goal
    assert {r.cfg.task_inputs for r in exp3.runs if r.cfg.domain == "flex_ant"} == {"tip"}


def test_a_scale_narrows_an_experiments_variants_only_to_variants_it_has():
    laptop = SCALES["laptop"]
    exp3 = definitions.EXPERIMENTS["exp3"]
    assert laptop.variants_for(exp3, definitions.STAY) == (("imu", "tip"), ("imu_orientation", "tip"), ("both", "tip"))
    assert laptop.variants_for(exp3, definitions.WALK) == exp3.variants_for(definitions.WALK)  # not narrowed
    wrong = dataclasses.replace(laptop, experiment_variants={"exp3": {REACH: (("angles", "tip"),)}})
    with pytest.raises(ValueError, match=r"exp3 variants it does not have for flex_reacher/reach.*its variants"):
        wrong.variants_for(exp3, REACH)


def test_a_runs_config_carries_its_scales_budget():
    sweep = build_sweep("exp1", "laptop")
    walk = next(r for r in sweep.runs if r.task == definitions.WALK)
    assert (walk.cfg.steps, walk.cfg.preset, walk.cfg.tau) == (300_000, "modern", 0.005)
    reach = next(r for r in sweep.runs if r.task == REACH)
    assert (reach.cfg.steps, reach.cfg.preset, reach.cfg.final_eval_episodes) == (50_000, "paper", 100)


def test_the_arm_variants_go_to_every_task_whose_factory_takes_task_inputs(monkeypatch):
    """A built-in task's arm variants are read from its factory's signature, as a registered task's: a task
    missing from the list of arm tasks still gets them (exp3 trains throw with the goal inputs)."""
    from flexsuite import suite

    takes = tuple(t for t in TASKS if "task_inputs" in suite.valid_task_kwargs(*t))
    assert definitions.ARM_TASKS == takes and definitions.WALK not in takes
    monkeypatch.setattr(definitions, "ARM_TASKS", (definitions.REACH, definitions.STAY))  # throw forgotten
    assert ("angles", "goal") in definitions.EXPERIMENTS["exp3"].variants_for(definitions.THROW)
    walk = definitions.EXPERIMENTS["exp3"].variants_for(definitions.WALK)
    assert walk == (("imu", "tip"), ("imu_orientation", "tip"), ("both", "tip"))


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


def test_a_sweep_scores_the_reference_cells_of_the_experiments_it_requires_in_their_folders(tmp_path):
    exp1, exp2, exp4 = (build_sweep(e, "ci") for e in ("exp1", "exp2", "exp4"))
    assert exp1.inherited_references == ()
    assert exp2.inherited_references == tuple(("exp1", c) for c in exp1.references)
    assert set(exp4.inherited_references) == {("exp2", c) for c in exp2.references} | set(exp2.inherited_references)
    jobs = {j.key: j for j in layout.jobs(exp2, tmp_path) if j.kind == "reference"}
    assert len(jobs) == len(exp2.references) + len(exp1.references)
    inherited = jobs["reference-exp1-flex_reacher-reach-flex8"]
    assert inherited.result == exp1.folder(tmp_path) / "references" / "flex_reacher-reach-flex8.json"
    assert inherited.failure.parent == exp1.folder(tmp_path) / "failures" and inherited.cell == (*REACH, 8)
    assert jobs["reference-flex_reacher-reach-flex8"].result.parent == exp2.folder(tmp_path) / "references"


def test_an_optional_config_field_left_at_none_changes_no_version(monkeypatch):
    from agents.config import Config
    from analysis.experiments import sweep as sweep_module

    before = build_sweep("exp1", "ci").version
    # a field in OPTIONAL_FIELDS is left out of the version at None, and hashed at any other value
    monkeypatch.setattr(sweep_module, "OPTIONAL_FIELDS", (*sweep_module.OPTIONAL_FIELDS, "flex", "task_inputs"))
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
    proc = _main("status", "exp1", "--scale", "ci", "--root", str(tmp_path))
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


def test_ctrl_c_during_a_sweep_is_one_line_saying_how_to_resume_and_exit_status_130(monkeypatch, tmp_path, capsys):
    from analysis.experiments import runner

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "run_sweep", interrupted)
    assert cli.main(["run", "exp1", "--scale", "ci", "--root", str(tmp_path)]) == 130
    err = capsys.readouterr().err
    assert err.startswith("flexsuite-experiment: interrupted;") and "run the same command again" in err
    assert err.count("\n") == 1


def test_cpus_per_run_sets_the_workers_threads_and_more_than_the_local_cpus_is_one_line(tmp_path, capsys):
    from analysis.experiments.runner import worker_env

    one, two = worker_env(1), worker_env(2)
    assert one["XLA_FLAGS"] == "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    assert two["XLA_FLAGS"] == "--xla_cpu_multi_thread_eigen=true intra_op_parallelism_threads=2"
    assert {one[k] for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")} == {"1"}
    assert {two[k] for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")} == {"2"}
    root = tmp_path / "r"
    assert cli.main(["run", "exp1", "--scale", "ci", "--root", str(root), "--num-cpus", "1",
                     "--cpus-per-run", "2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("flexsuite-experiment: error: --cpus-per-run 2 is more than --num-cpus 1")
    assert err.count("\n") == 1 and not root.exists()


@pytest.mark.parametrize("how", ["flag", "environment"])
def test_an_address_with_no_cluster_behind_it_fails_at_once_with_one_line(how, tmp_path, monkeypatch):
    address = f"127.0.0.1:{_free_port()}"
    args = ["run", "exp1", "--scale", "ci", "--root", str(tmp_path / "r")]
    if how == "environment":
        monkeypatch.setenv("RAY_ADDRESS", address)
    else:
        args += ["--address", address]
    proc = _main(*args)
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"flexsuite-experiment: error: no Ray cluster at {address}")
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert not (tmp_path / "r").exists()


@pytest.mark.usefixtures("no_local_ray")  # "auto" would find this process's own Ray
def test_address_auto_with_no_cluster_on_this_machine_fails_at_once_with_one_line(tmp_path):
    pytest.importorskip("ray")  # "auto" is resolved by Ray itself
    if Path("/tmp/ray/ray_current_cluster").exists() or _gcs_server_running():
        pytest.skip("a Ray cluster runs on this machine (`ray start`, or another sweep's embedded Ray): "
                    "auto would find it")
    proc = _cli("run", "exp1", "--scale", "ci", "--root", str(tmp_path / "r"), "--address", "auto",
                timeout=60)  # a hang would time out
    assert proc.returncode == 2
    assert proc.stderr.startswith("flexsuite-experiment: error: cannot connect to a Ray cluster at auto")
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert not (tmp_path / "r").exists()


# ---- on an embedded local Ray -----------------------------------------------------------------------------------

@pytest.fixture
def exp1_root(exp1_ci, tmp_path):
    """A copy of the session's finished exp1 sweep at scale ci (`exp1_ci`, swept on the session's Ray:
    tests/conftest.py)."""
    shutil.copytree(exp1_ci[0], tmp_path / "root", symlinks=True)
    return tmp_path / "root"


def test_exp1_end_to_end_on_local_ray_writes_every_run_once_and_the_tables(exp1_ci, exp1_root):
    sweep = build_sweep("exp1", "ci")
    result = exp1_ci[1]  # run_sweep's result on the session's Ray; exp1_root a copy of what it wrote
    assert result == {"done": 10, "failed": 0, "total": 10, "failures": {}}  # 2 cells, 4 runs, their 4 scores
    tables.write_tables(sweep, exp1_root)
    per_run = _check_table(sweep, exp1_root)
    _check_runs_once(sweep, exp1_root)
    for row in per_run:  # the table holds what the run directories hold
        run = next(r for r in sweep.runs if (r.cfg.flex, r.cfg.seed) == (row["level"], row["seed"]))
        summary = json.loads((sweep.run_dir(exp1_root, run) / "summary.json").read_text())
        assert row["best_eval_return"] == summary["best_eval_return"]
        assert row["final_eval_return"] == summary["final_eval_return"]
    counts = layout.status(sweep, exp1_root)["counts"]
    assert counts["train"] == {"done": 4, "failed": 0, "started": 0, "pending": 0}
    # each job's record: ok, its seconds, the Ray node and worker process that ran it (one embedded node)
    records = layout.read_records(sweep.folder(exp1_root))
    assert sorted(r["key"] for r in records) == sorted(j.key for j in layout.jobs(sweep, exp1_root))
    assert all(r["ok"] and r["seconds"] > 0 and r["node_id"] and r["pid"] != os.getpid() for r in records)
    assert len({r["node_id"] for r in records}) == 1
    # again: nothing is run (Ray is not even started), nothing changes
    before = {p: p.stat().st_mtime_ns for p in sweep.folder(exp1_root).rglob("*") if p.is_file()}
    proc = _main("run", "exp1", "--scale", "ci", "--root", str(exp1_root))
    assert proc.returncode == 0 and "10/10 done" in proc.stderr and "nothing to do" in proc.stderr
    after = {p: p.stat().st_mtime_ns for p in sweep.folder(exp1_root).rglob("*") if p.is_file()}
    assert {p for p in after if p.suffix != ".csv"} == {p for p in before if p.suffix != ".csv"}
    assert all(after[p] == before[p] for p in before if p.suffix != ".csv")


def _logged(kind: str, log: Path, errors: dict[str, BaseException]) -> registry.JobKind:
    """The registered kind `kind` whose jobs do nothing but append their key to `log`, those with a key in
    `errors` then raising its error (a closure: Ray's workers get it by value)."""
    def run(job, sweep):
        with open(log, "a") as f:
            f.write(job.key + "\n")
        if job.key in errors:
            raise errors[job.key]

    return dataclasses.replace(registry.get_kind(kind), run=run)


@pytest.mark.parametrize("where", ["in process", "on Ray"])
def test_both_executors_retry_hand_a_failed_run_on_and_never_retry_a_locked_run(where, request, tmp_path):
    """`InProcessExecutor`, which the other tests of the runner's logic use, does what `RayExecutor` does: a
    job's error retried `retries` times, a robustness evaluation whose training run failed failing with it
    unrun, a locked run directory failing once, unretried, and its evaluation still run."""
    from analysis.experiments import runner, work

    if where == "on Ray":
        request.getfixturevalue("local_ray")  # the session's Ray (tests/conftest.py)
    sweep = build_sweep("exp2", "ci")  # exp1's 4 runs, their robustness evaluations, 11 reference cells
    runs = [job for job in layout.jobs(sweep, tmp_path) if job.kind == "train"]
    failing, locked = runs[0].key, runs[1].key
    errors = {failing: RuntimeError("boom"), locked: work.RunLocked("in use by another trainer")}
    log, stream = tmp_path / "attempts", io.StringIO()
    with (registry.registered(_logged("reference", log, errors)), registry.registered(_logged("train", log, errors)),
          registry.registered(_logged("score", log, errors)),
          registry.registered(_logged("robustness", log, errors))):
        result = runner.run_sweep(sweep, tmp_path, retries=2, stream=stream,
                                  executor=runner.InProcessExecutor() if where == "in process" else None)
    evaluation, score = f"robustness-{runs[0].run.name}", f"score-{runs[0].run.name}"
    assert result["failures"] == {failing: "RuntimeError: boom", locked: "RunLocked: in use by another trainer",
                                  evaluation: "its training run failed: RuntimeError: boom",
                                  score: "its training run failed: RuntimeError: boom"}
    assert result["done"] == result["total"] - 4 == 9 + 2 + 4 + 4 + 4 - 4  # cells, runs, scores, evaluations
    attempts = log.read_text().splitlines()
    unrun = (evaluation, score)
    assert attempts.count(failing) == 3 and attempts.count(locked) == 1 and not set(unrun) & set(attempts)
    assert sorted(set(attempts)) == sorted(j.key for j in layout.jobs(sweep, tmp_path) if j.key not in unrun)
    records = {r["key"]: r for name in ("exp1", "exp2") for r in layout.read_records(sweep.folder(tmp_path, name))}
    assert [records[k]["attempts"] for k in (failing, locked)] == [3, 1]
    assert all(records[k]["ok"] == (k not in result["failures"]) for k in records)
    assert "(train-" in stream.getvalue() and stream.getvalue().count("FAILED") == 4


def test_a_job_that_raises_is_retried_then_reported_failed_and_the_others_finish(monkeypatch, tmp_path):
    from analysis.experiments.runner import InProcessExecutor, run_sweep

    ci = SCALES["ci"]
    monkeypatch.setitem(SCALES, "ci", dataclasses.replace(ci, levels={REACH: (0,)}))
    sweep = build_sweep("exp1", "ci")
    bad = f"train-{sweep.runs[1].name}"
    log = tmp_path / "attempts"
    stream = io.StringIO()
    with registry.registered(_failing("train", {bad}, log)):  # a test's kind replaces the training jobs'
        result = run_sweep(sweep, tmp_path / "r", retries=1, stream=stream, executor=InProcessExecutor())
    score = f"score-{sweep.runs[1].name}"  # its primary score fails with it, unrun
    assert result["failed"] == 2 and result["done"] == result["total"] - 2
    assert result["failures"] == {bad: f"InjectedFailure: injected failure of {bad}",
                                  score: f"its training run failed: InjectedFailure: injected failure of {bad}"}
    assert log.read_text().splitlines() == [bad, bad]  # the first attempt and one retry
    assert (sweep.run_dir(tmp_path / "r", sweep.runs[0]) / "summary.json").exists()
    state = layout.status(sweep, tmp_path / "r")
    assert sorted(state["failed"]) == sorted(result["failures"].items()) and state["counts"]["train"]["done"] == 1
    failed_lines = [line for line in stream.getvalue().splitlines() if "FAILED" in line]
    assert failed_lines[0].endswith(f"({bad} FAILED after 0s)") and "1 failed" in failed_lines[0]
    (record,) = [r for r in layout.read_records(sweep.folder(tmp_path / "r")) if r["key"] == bad]
    assert record["attempts"] == 2 and not record["ok"] and record["seconds"] >= 0
    # run again without the fault: the failed run is trained, its failure report goes
    result = run_sweep(sweep, tmp_path / "r", executor=InProcessExecutor())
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


def _train_workers(root_pid: int) -> list[int]:
    """The Ray workers below `root_pid` running a training task now (Ray titles them ray::_train_task)."""
    found = []
    for pid in _descendants(root_pid):
        try:
            if b"_train_task" in Path(f"/proc/{pid}/cmdline").read_bytes():
                found.append(pid)
        except OSError:
            continue
    return found


@pytest.mark.usefixtures("local_ray")  # on the session's Ray (tests/conftest.py)
def test_a_ray_worker_killed_mid_run_is_retried_and_the_sweep_completes_with_each_run_once(monkeypatch, tmp_path):
    import threading

    from analysis.experiments.runner import run_sweep

    ci = SCALES["ci"]  # longer runs with frequent checkpoints, so a worker can be caught mid-run
    longer = dataclasses.replace(ci.budgets[REACH], steps=1500,
                                 overrides=tuple((k, 250 if k == "checkpoint_every_steps" else v)
                                                 for k, v in ci.budgets[REACH].overrides))
    monkeypatch.setitem(SCALES, "ci", dataclasses.replace(ci, budgets={REACH: longer}))
    sweep = build_sweep("exp1", "ci")
    runs_dir = sweep.folder(tmp_path, "exp1") / "runs"
    killed: list[tuple[int, str]] = []

    def kill_one_worker_mid_run():
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and not killed:
            mid_run = [d for d in runs_dir.glob("*") if (d / "latest").exists() and not (d / "summary.json").exists()]
            workers = _train_workers(os.getpid())
            if mid_run and workers:
                os.kill(workers[0], signal.SIGKILL)
                killed.append((workers[0], mid_run[0].name))
            time.sleep(0.1)

    watcher = threading.Thread(target=kill_one_worker_mid_run, daemon=True)
    watcher.start()
    result = run_sweep(sweep, tmp_path, num_cpus=2, retries=2)
    watcher.join()
    assert killed, "no training worker was caught mid-run"
    assert result == {"done": 10, "failed": 0, "total": 10, "failures": {}}  # 2 cells, 4 runs, their 4 scores
    _check_runs_once(sweep, tmp_path)  # each run once, every episode in its metrics once
    tables.write_tables(sweep, tmp_path)
    _check_table(sweep, tmp_path)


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
@pytest.mark.usefixtures("local_ray")  # on the session's Ray (tests/conftest.py)
def test_exp2_evaluates_each_exp1_policy_best_and_final_at_all_nine_levels(exp1_root):
    from analysis.experiments.runner import run_sweep

    sweep = build_sweep("exp2", "ci")
    result = run_sweep(sweep, exp1_root, num_cpus=2)
    # exp2's 9 reference cells and exp1's 2 (scored in exp1's folder), 4 runs, their 4 scores, 4 evaluations
    assert result["failed"] == 0 and result["done"] == result["total"] == 9 + 2 + 4 + 4 + 4
    assert all((build_sweep("exp1", "ci").folder(exp1_root) / "references" / f"flex_reacher-reach-flex{lv}.json")
               .exists() for lv in (0, 8))
    tables.write_tables(sweep, exp1_root)
    per_run = _check_table(sweep, exp1_root)
    assert len(per_run) == 4 * 9
    for run in sweep.evaluations:
        saved = json.loads(layout.robustness_path(sweep.folder(exp1_root), run).read_text())
        assert [row["flex"] for row in saved["best"]] == list(ALL_LEVELS) == [r["flex"] for r in saved["final"]]
        assert all(row["episodes"] == sweep.scale.robustness_episodes for row in saved["best"])
        mine = {row["eval_level"]: row for row in per_run if (row["level"], row["seed"]) == (run.cfg.flex,
                                                                                            run.cfg.seed)}
        assert [mine[lv]["best_policy_return"] for lv in ALL_LEVELS] == [row["return"] for row in saved["best"]]
        assert [mine[lv]["final_policy_return"] for lv in ALL_LEVELS] == [row["return"] for row in saved["final"]]
    # the exp1 runs it evaluated live in exp1's folder, trained once
    _check_runs_once(sweep, exp1_root)
    from analysis.experiments import report

    assert "| flex_reacher/reach | 8 | angles | tip | 3 |" in report.write_report(sweep, exp1_root).read_text()
    assert plt_image(sweep.folder(exp1_root) / report.ROBUSTNESS_PNG).ndim == 3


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


def test_the_report_has_a_row_per_aggregate_row_and_its_figure(exp1_root):
    from analysis.experiments import report

    sweep = build_sweep("exp1", "ci")
    path = report.write_report(sweep, exp1_root)
    text = path.read_text()
    aggregate = tables.read_csv(sweep.folder(exp1_root) / "exp1_aggregate.csv")
    table_rows = [line for line in text.splitlines() if line.startswith("| flex_reacher/reach |")
                  and " | angles | tip | " in line]  # the aggregate table's (the claims' tables follow it)
    assert len(table_rows) == len(aggregate) == 2
    for line, row in zip(table_rows, aggregate, strict=True):
        assert f"{row['best_eval_return_mean']:.1f} +- {row['best_eval_return_ci95']:.1f}" in line
    assert "- train: 4 of 4 done, 0 failed" in text
    assert plt_image(sweep.folder(exp1_root) / report.PERFORMANCE_PNG).ndim == 3


# ---- exp4 (training across flexibility) end to end, reusing exp1's runs and exp2's evaluations -------------

def test_exp4_at_scale_ci_writes_its_rows_beside_exp2s(exp1_root):
    from analysis.experiments import randomised
    from analysis.experiments.runner import InProcessExecutor, run_sweep

    sweep = build_sweep("exp4", "ci")
    # exp1's runs and exp2's evaluations: reused where done
    result = run_sweep(sweep, exp1_root, executor=InProcessExecutor())
    # its 9 reference cells, exp2's 9 and exp1's 2, 6 runs (exp1's 4, its 2), the primary scores of exp1's 4
    # (its own runs, trained across levels, have no level of their own), 6 evaluations (exp2's 4, its 2)
    assert result["failed"] == 0 and result["done"] == result["total"] == 9 + 11 + 6 + 4 + 6
    exp2 = build_sweep("exp2", "ci")
    for run in exp2.evaluations:  # exp2's evaluations were written in exp2's folder
        assert (exp2.folder(exp1_root) / "robustness" / f"{run.name}.json").exists()
    assert sorted(p.name for p in (sweep.folder(exp1_root) / "robustness").iterdir()) == sorted(
        f"{r.name}.json" for r in sweep.evaluations)
    per_run, aggregate = tables.write_tables(sweep, exp1_root)
    table = tables.read_csv(per_run)
    fixed = tables.rows(exp2, exp1_root)
    assert len(table) == 2 * 9
    for row in table:
        assert row["experiment"] == "exp4" and row["flex_range"] == "1to8" and row["level"] is None
        same = [f for f in fixed if f["seed"] == row["seed"] and f["eval_level"] == row["eval_level"]]
        on = [f["best_policy_return"] for f in same if f["level"] == row["eval_level"]]
        assert row["on_level_best_policy_return"] == (on[0] if on else None)
        assert row["fixed_mean_best_policy_return"] == pytest.approx(np.mean([f["best_policy_return"] for f in same]))
        assert math.isfinite(row["best_policy_return"]) and math.isfinite(row["final_policy_return"])
    assert {r["eval_level"] for r in table if r["on_level_best_policy_return"] is not None} == {0, 8}
    assert len(tables.read_csv(aggregate)) == 9
    png, lines = randomised.write_outputs(table, sweep.folder(exp1_root))
    assert png.stat().st_size > 0 and lines[:2] == [randomised.SIGN_NOTE, ""] and len(lines) == 4
    assert "n = 2 seeds" in lines[2] and "best policy" in lines[2] and "final policy" in lines[3]
    # again: nothing is run and nothing retrained
    before = {p: p.stat().st_mtime_ns for p in Path(exp1_root).rglob("*.json")}
    assert run_sweep(sweep, exp1_root, executor=InProcessExecutor())["done"] == 36
    assert {p: p.stat().st_mtime_ns for p in Path(exp1_root).rglob("*.json")} == before


# ---- exp3's information jobs (the paper's Fig. 4) ----------------------------------------------------------------

def test_exp3_has_one_information_job_per_robot_and_level_and_exp1_exp2_keep_their_versions(monkeypatch):
    from analysis.experiments.definitions import InformationSize

    laptop = build_sweep("exp3", "laptop")
    # the laptop's Fig. 4: all three robots at levels 0, 4, 8, each sampling its information task (reach and
    # stay share the arm), whatever levels exp3's own runs train at
    assert laptop.information == tuple((robot, task, lv) for robot, task in
                                       (("flex_reacher", "stay"), ("flex_thrower", "throw"), ("flex_ant", "walk"))
                                       for lv in (0, 4, 8))
    assert laptop.scale.information.samples == 200_000
    # the ant's KSG runs on a smaller subsample (a k-d tree in 41-71 dimensions); its job's command says so
    assert laptop.scale.information.for_robot("flex_ant").ksg_samples == 5_000
    assert laptop.scale.information.for_robot("flex_reacher").ksg_samples == 50_000
    from analysis.experiments.information import mi_arguments

    ant = mi_arguments("flex_ant", "walk", 4, laptop.scale.information, 0)
    assert ant[ant.index("--ksg-samples") + 1] == "5000" and ant[ant.index("--decoder-steps") + 1] == "3000"
    smoke = build_sweep("exp3", "smoke")
    assert {c[0] for c in smoke.information} == {"flex_reacher", "flex_thrower", "flex_ant"}
    assert len(smoke.information) == 6 and len(build_sweep("exp3", "paper").information) == 27
    assert [job.kind for job in layout.jobs(laptop, Path("r"))].count("information") == 9
    # exp1 and exp2 have none, and their laptop versions are those of the results already there
    assert build_sweep("exp1", "laptop").information == build_sweep("exp2", "laptop").information == ()
    version_1 = dataclasses.replace(SCALES["laptop"], tasks_version=1)  # the committed laptop results' tasks
    assert build_sweep("exp1", version_1).version == "3b8e2d5032"
    assert build_sweep("exp2", version_1).version == "d8b6d0dba2"
    # the size is part of exp3's version, not of exp1's
    before = {name: build_sweep(name, "ci").version for name in ("exp1", "exp3")}
    ci = SCALES["ci"]
    monkeypatch.setitem(SCALES, "ci", dataclasses.replace(
        ci, information=dataclasses.replace(ci.information, samples=ci.information.samples + 200)))
    assert build_sweep("exp1", "ci").version == before["exp1"]
    assert build_sweep("exp3", "ci").version != before["exp3"]
    with pytest.raises(ValueError, match="more than one 200-step episode"):
        InformationSize(200, 2, 2, 100, 1, 2, "one episode")


def test_a_sweep_runs_one_kind_of_job_alone_only_where_it_needs_no_other(tmp_path, monkeypatch):
    """`flexsuite-experiment run exp3 --scale laptop --only information`: the information jobs alone (the
    other kinds untouched); a robustness job needs its training run, so it cannot run alone."""
    from analysis.experiments import runner

    sweep = build_sweep("exp3", "ci")
    with pytest.raises(runner.SweepError,
                       match="need no other job's result can run alone: reference, train, information; got robustness"):
        runner.run_sweep(sweep, tmp_path, kinds=("robustness",))
    assert not any(tmp_path.iterdir())
    submitted = []
    monkeypatch.setattr(runner, "_run", lambda executor, sweep, todo, *a, **k: submitted.extend(todo))
    runner.run_sweep(sweep, tmp_path, kinds=("information",), executor=runner.InProcessExecutor())
    assert [job.key for job in submitted] == ["information-flex_reacher-flex0", "information-flex_reacher-flex8"]
    args = cli.build_parser().parse_args(["run", "exp3", "--scale", "laptop", "--only", "information"])
    assert args.only == ["information"]


def test_a_sweep_runs_the_jobs_of_the_tasks_asked_for_and_names_its_tasks_for_any_other(tmp_path, monkeypatch):
    """`flexsuite-experiment run exp3 --tasks flex_reacher/stay`: that task's references, runs and their scores
    only, each run's score right after it; a task the sweep lacks is refused before anything is written."""
    from analysis.experiments import runner

    sweep = build_sweep("exp1", "ci")
    with pytest.raises(runner.SweepError, match="no task flex_thrower/throw; its tasks: flex_reacher/reach"):
        runner.run_sweep(sweep, tmp_path, tasks=("flex_thrower/throw",))
    assert not any(tmp_path.iterdir())
    ci = SCALES["ci"]
    scale = dataclasses.replace(ci, levels={**ci.levels, definitions.STAY: (0, 8)},
                                budgets={**ci.budgets, definitions.STAY: ci.budgets[REACH]})
    sweep = build_sweep("exp1", scale)
    submitted = []
    monkeypatch.setattr(runner, "_run", lambda executor, sweep, todo, *a, **k: submitted.extend(todo))
    runner.run_sweep(sweep, tmp_path, tasks=("flex_reacher/stay",), executor=runner.InProcessExecutor())
    stay = [job for job in layout.jobs(sweep, tmp_path) if runner.job_task(job) == "flex_reacher/stay"]
    assert stay and len(stay) < len(layout.jobs(sweep, tmp_path))
    assert sorted(job.key for job in submitted) == sorted(job.key for job in stay)
    kinds = [job.kind for job in submitted if job.kind != "reference"]
    assert kinds == ["train", "score"] * (len(kinds) // 2) and all("stay" in job.key for job in submitted)
    args = cli.build_parser().parse_args(["run", "exp3", "--tasks", "flex_reacher/reach", "flex_thrower/throw"])
    assert args.tasks == ["flex_reacher/reach", "flex_thrower/throw"]


def test_the_information_section_says_what_is_missing_before_any_result(tmp_path):
    from analysis.experiments import information

    lines = information.report_section(build_sweep("exp3", "ci"), tmp_path)
    assert lines[0] == "## Information (Fig. 4)"
    assert "- information: 0 of 2 done" in lines
    assert "- missing: information-flex_reacher-flex0, information-flex_reacher-flex8" in lines
    assert lines[-1] == "No information results yet." and not any(tmp_path.rglob("*.png"))
    assert "has none" in information.report_section(build_sweep("exp1", "ci"), tmp_path)[-1]


def test_exp3_information_jobs_fail_like_the_others_then_run_once_and_make_the_section(monkeypatch, tmp_path):
    from matplotlib.container import BarContainer

    from analysis.experiments import information
    from analysis.experiments.runner import InProcessExecutor, run_sweep

    # exp3 at ci narrowed to level 0, one seed, the three sensor sets with the default task inputs
    monkeypatch.setitem(SCALES, "ci", dataclasses.replace(SCALES["ci"], levels={REACH: (0,)}, seeds=(0,)))
    monkeypatch.setitem(definitions.EXPERIMENTS, "exp3", dataclasses.replace(
        definitions.EXPERIMENTS["exp3"], variants=(("imu", "tip"), ("both", "tip")), arm_variants=()))
    sweep = build_sweep("exp3", "ci")
    assert sweep.information == (("flex_reacher", "stay", 0),)
    key, root = "information-flex_reacher-flex0", tmp_path / "r"
    with registry.registered(_failing("information", {key})):
        result = run_sweep(sweep, root, retries=0, executor=InProcessExecutor())
    assert result["failures"] == {key: f"InjectedFailure: injected failure of {key}"}
    # 3 runs, their reference cell and exp1's, the runs' 3 scores
    assert result["done"] == result["total"] - 1 == 3 + 1 + 1 + 3
    state = layout.status(sweep, root)
    assert state["counts"]["information"] == {"done": 0, "failed": 1, "started": 0, "pending": 0}
    assert state["failed"] == [(key, result["failures"][key])]
    assert f"- missing: {key} (failed: InjectedFailure: injected failure of {key})" in \
        information.report_section(sweep, root)
    # again without the fault: the information job runs, its failure report goes
    assert run_sweep(sweep, root, executor=InProcessExecutor())["failed"] == 0
    assert layout.status(sweep, root)["counts"]["information"]["done"] == 1
    saved = sweep.folder(root) / "information" / "flex_reacher-flex0.json"
    data = json.loads(saved.read_text())
    assert (data["robot"], data["task"], data["level"]) == ("flex_reacher", "stay", 0)
    assert data["size"]["samples"] == sweep.scale.information.samples
    rows = data["rows"]  # 3 sensor sets x 2 targets x (ash50x7, ash50x3, ksg3, bound_mlp)
    assert len(rows) == 24 and {r["sensors"] for r in rows} == {"angles", "imu", "both"}
    assert all(r["nesting"] in ("holds", "within intervals", "violated") for r in rows)
    size = sweep.scale.information
    assert all((r["n"], r["n_null"], r["n_boot"]) == (size.samples, size.null, size.boot) for r in rows
               if r["label"].startswith("ash"))
    assert all(r["n"] <= size.ksg_samples and (r["n_null"], r["n_boot"]) == (size.ksg_null, size.ksg_boot)
               for r in rows if r["label"] == "ksg3")
    with open(saved.with_suffix(".csv")) as f:
        from_csv = list(csv.DictReader(f))
    assert [(r["sensors"], r["target"], r["label"]) for r in from_csv] == \
        [(r["sensors"], r["target"], r["label"]) for r in rows]
    assert all(math.isclose(float(c["estimate"]), r["estimate"], rel_tol=1e-5)
               for c, r in zip(from_csv, rows, strict=True))
    # a third time: nothing to do, the result untouched
    mtime, stream = saved.stat().st_mtime_ns, io.StringIO()
    assert run_sweep(sweep, root, stream=stream, executor=InProcessExecutor())["done"] == 9
    assert "nothing to do" in stream.getvalue()
    assert saved.stat().st_mtime_ns == mtime
    # the section: a table row per sensor set and target, the rankings, claim (iii), the figure
    text = "\n".join(information.report_section(sweep, root))
    assert "- information: 1 of 1 done" in text and "missing" not in text
    ksg = {(r["sensors"], r["target"]): r for r in rows if r["label"] == "ksg3"}
    angles = ksg["angles", "end_effector"]
    assert ("| flex_reacher | 0 | end_effector | angles | 5x2 | " in text
            and f"{angles['corrected']:.2f} [{angles['ci_low']:.2f}, {angles['ci_high']:.2f}] |" in text)
    raw = {(r["sensors"], r["target"]): r for r in rows if r["label"] == "ash50x7"}
    by_raw, by_ksg = (" > ".join(sorted(("angles", "imu", "both"), key=lambda s, d=d, f=f: -d[s, "reward"][f]))
                      for d, f in ((raw, "estimate"), (ksg, "corrected")))
    ksg_reward = information.nesting(rows, "flex_reacher", 0, "reward", information.HONEST)
    if ksg_reward[0] == "violated":  # the k-NN estimate ranks nothing where it puts both below a part
        by_ksg = f"not ranked: {ksg_reward[1]}"
    assert f"| flex_reacher | 0 | reward | {by_raw} | {by_ksg}" in text
    # the nesting check of each number, per cell
    checks = [information.nesting(rows, "flex_reacher", 0, "end_effector", w) for w in information.WHICH]
    assert "| flex_reacher | 0 | end_effector | " + " | ".join(
        status + (f": {note}" if note else "") for status, note in checks) + " |" in text
    # how often `both` comes first, over the two targets, by the raw number
    both_first = sum(max(("angles", "imu", "both"), key=lambda s, t=t: raw[s, t]["estimate"]) == "both"
                     for t in ("end_effector", "reward"))
    assert f"`both` first), in 2 (robot, level, target) cells: by the raw ASH (paper) in {both_first}," in text
    assert "| flex_reacher/reach | 0 | " in text and "Of 1 (task, level) cells" in text
    assert plt_image(sweep.folder(root) / information.INFORMATION_PNG).ndim == 3
    fig = information.plot_information(rows)
    assert len(fig.axes) == 2 and [ax.get_ylabel() for ax in fig.axes] == ["bits", "bits"]
    symbols = {"holds": "ok", "within intervals": "~", "violated": "X"}
    for ax, target in zip(fig.axes, ("end_effector", "reward"), strict=True):
        bars = [c for c in ax.containers if isinstance(c, BarContainer)]  # per set a raw, corrected, bound bar
        assert len(bars) == 9 and all(len(b) == 1 for b in bars)
        # under the level, the nesting check of each number, named
        marks = [f"{name} {symbols[information.nesting(rows, 'flex_reacher', 0, target, w)[0]]}"
                 for name, w in zip(("raw", "k-NN", "bound"), information.WHICH, strict=True)]
        assert ax.get_xticklabels()[0].get_text() == "level 0\n" + " ".join(marks)
    heights = [b[0].get_height() for b in fig.axes[0].containers if isinstance(b, BarContainer)]
    assert math.isclose(heights[1], angles["corrected"])  # angles' corrected bar follows its raw one
    raw_angles = next(r for r in rows if (r["sensors"], r["target"], r["label"]) == ("angles", "end_effector",
                                                                                     "ash50x7"))
    assert math.isclose(heights[0], raw_angles["estimate"])


def test_version_1_definitions_hash_as_the_committed_laptop_results_and_version_2_elsewhere():
    """The committed laptop results (docs/experiments/<exp>/laptop-<hash>) were measured on tasks version 1:
    with `--tasks-version 1` their definitions hash as before versions existed; version 2's differ. Of version
    2, the sweep so far is committed (exp1's and exp2's exported results, exp3's information jobs and the
    runs of exp3 exported so far): its folder holds their results and tables, and only scored runs."""
    committed = Path(__file__).resolve().parents[1] / "docs" / "experiments"
    version_1 = dataclasses.replace(SCALES["laptop"], tasks_version=1)
    for experiment in ("exp1", "exp2", "exp3", "exp4"):
        folders = {p.name for p in (committed / experiment).iterdir() if p.is_dir()}
        # exp3's information jobs changed since (three robots, the decoder bound, 50,000 KSG samples), so its
        # committed folder is the old definition's and is read by no current one
        kept = experiment != "exp3"
        assert (f"laptop-{build_sweep(experiment, version_1).versions[experiment]}" in folders) == kept
        version_2 = build_sweep(experiment, "laptop")  # the sweep so far: exp1, exp2 and exp3's information
        assert (f"laptop-{version_2.versions[experiment]}" in folders) == (experiment != "exp4")
    assert all(run.cfg.tasks_version == 2 for run in build_sweep("exp1", "laptop").runs)
    sweep = build_sweep("exp3", "laptop")
    folder = committed / "exp3" / sweep.folder(Path(".")).name
    expected = {layout.information_path(folder, cell).with_suffix(suffix).name for cell in sweep.information
                for suffix in (".json", ".csv")}
    tables_there = {p.name for p in (folder / "information").iterdir()}
    assert tables_there == expected  # every information job's result and its table, of its cells, and only those
    own = [job for job in layout.jobs(sweep, committed) if job.owner == "exp3"]
    assert all(job.done for job in own if job.kind == "information")
    # its training runs so far, each exported only once scored: every run folder there is one of the sweep's
    # runs, finished, with its primary score beside it
    trained = {job.run.name for job in own if job.kind == "train" and job.done}
    assert {p.name for p in (folder / "runs").iterdir()} == trained
    assert trained <= {job.run.name for job in own if job.kind == "score" and job.done}


def test_a_config_without_a_tasks_version_reads_as_version_1():
    from agents.config import Config

    old = Config().to_dict()
    del old["tasks_version"]  # a config.json written before versions existed
    cfg = Config.from_dict(old)
    assert cfg.tasks_version == 1 and "tasks_version" not in cfg.env_key()
    assert Config().env_key()["tasks_version"] == 2
    with pytest.raises(ValueError, match="tasks-version"):
        Config(tasks_version=3)


def test_the_information_reading_ranks_only_the_sets_it_measured_and_uses_the_primary_score(monkeypatch):
    """imu_orientation is trained but not measured: a cell with angles, imu and both trained is complete, and
    the set that learns best among those is what the information's first set is compared with."""
    from analysis.experiments import information

    sweep = build_sweep("exp3", "laptop")
    rows = information.information_rows(sweep, ROOT / "docs" / "experiments")
    assert information._sensor_sets(rows) == ["angles", "imu", "both"]
    learned = {("flex_reacher", "stay", 8): [("imu_orientation", -10.0, 1.0), ("both", -20.0, 2.0),
                                             ("angles", -30.0, None), ("imu", -40.0, 3.0)],
               ("flex_reacher", "stay", 4): [("angles", -35.0, 1.5)]}
    monkeypatch.setattr(information, "_learning", lambda *_: ("primary score (return per episode)", learned))
    lines = information._claim_lines(sweep, ROOT, rows)
    assert "learns best (primary score, mean +- CI)" in lines[0]
    eight = next(line for line in lines if line.startswith("| flex_reacher/stay | 8 | "))
    four = next(line for line in lines if line.startswith("| flex_reacher/stay | 4 | "))
    assert "imu_orientation -10.0 +- 1.0 > both -20.0 +- 2.0 > angles -30.0 > imu -40.0 +- 3.0 |" in eight
    assert "angles -35.0 +- 1.5 (not every sensor set trained here) |" in four
    tops = [(information.ranking(rows, "flex_reacher", 8, "end_effector", w) or ["-"])[0] for w in information.WHICH]
    summary = lines[-1]
    assert summary.startswith("Of 1 (task, level) cells with every sensor set trained (angles, imu, both)")
    assert ", ".join(f"{(top == 'both'):d} by the {information.WHICH_TEXT[w]}"
                     for top, w in zip(tops, information.WHICH, strict=True)) in summary
