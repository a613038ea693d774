"""Sweeps that never hang or stall: damaged result files (read through one validating reader, listed, set
aside and redone), resources checked before any job is submitted, the lock wait as documented, SIGTERM, a
--root that is a file, and what an embedded Ray leaves behind."""

from __future__ import annotations

import contextlib
import inspect
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from analysis.experiments import cli, layout, results, tables
from analysis.experiments.runner import InProcessExecutor
from analysis.experiments.sweep import build_sweep
from tests.helpers.experiments import ROOT
from tests.helpers.experiments import env as _env
from tests.helpers.experiments import experiment_cli as _cli
from tests.helpers.experiments import experiment_main as _main


def _summary() -> dict:
    return {"best_eval_return": -10.0, "final_eval_return": -9.5, "final_success_rate": 0.5, "train_time_s": 3.0,
            "steps": 400, "episodes": 2, "run_dir": "x"}


SOUND = {
    "summary": _summary(),
    "robustness": {"levels": [0, 8], "best": [{"flex": 0, "return": -1.0, "success_rate": 0.5},
                                              {"flex": 8, "return": -2.0, "success_rate": None}],
                   "final": [{"flex": 0, "return": -1.5, "success_rate": 0.0},
                             {"flex": 8, "return": -2.5, "success_rate": 1.0}]},
    "reference": {"scores": {"zero": {"return": -3.0}, "random": {"return": -4.0}, "pd": {"return": -1.0}}},
    "score": {"level": 0, "return": -2.0, "return_se": 1.0, "success_rate": 0.5, "returns": [-1.0, -3.0]},
    "information": {"rows": [{"robot": "flex_reacher", "level": 0, "sensors": "angles", "target": "reward",
                              "label": "ksg3"}]},
    "failure": {"key": "train-x", "error": "RuntimeError: boom"},
    "definition": {"experiment": {}, "scale": "ci", "runs": []},
}

# (kind, how the file is damaged, what the message says)
DAMAGE = [
    ("summary", lambda text: text[: len(text) // 2], "cut short"),
    ("summary", lambda text: "{}", "no 'best_eval_return' field"),
    ("summary", lambda text: "[1, 2]", "the file is a list, not an object"),
    ("summary", lambda text: text.replace("-9.5", "\"-9.5\""),
     "'final_eval_return' is \"-9.5\" (a string), not a number"),
    ("summary", lambda text: "", "the file is empty"),
    ("robustness", lambda text: text[:-7], "cut short"),
    ("robustness", lambda text: json.dumps({**json.loads(text), "final": []}), "'final' has 0 rows for 2 levels"),
    ("reference", lambda text: text[: len(text) - 3], "cut short"),
    ("reference", lambda text: json.dumps({"scores": {"zero": {"return": "x"}, "random": {"return": 1}}}),
     "scores.zero.'return' is \"x\" (a string), not a number"),
    ("score", lambda text: json.dumps({**json.loads(text), "returns": ["a"]}),
     "'returns' must be a non-empty list of numbers"),
    ("score", lambda text: json.dumps({**json.loads(text), "return_se": "1"}),
     "'return_se' is \"1\" (a string), not a number or null"),
    ("information", lambda text: text[:20], "cut short"),
    ("information", lambda text: json.dumps({"rows": [{"robot": 1}]}),
     "rows[0].'robot' is 1 (a number), not a string"),
    ("failure", lambda text: "", "the file is empty"),
    ("failure", lambda text: "[]", "the file is a list, not an object"),
    ("definition", lambda text: "{\"experiment\": {\x00", "not JSON"),
    ("definition", lambda text: "\xff\xfe", "not UTF-8"),
]


@pytest.mark.parametrize("kind, damage, message", DAMAGE)
def test_the_reader_names_the_file_and_what_is_wrong(kind, damage, message, tmp_path):
    path = tmp_path / f"{kind}.json"
    path.write_text(json.dumps(SOUND[kind], indent=1))
    assert results.read(path, kind) == SOUND[kind]
    damaged = damage(path.read_text())
    path.write_bytes(damaged.encode("latin-1") if "\xff" in damaged else damaged.encode())
    with pytest.raises(results.DamagedResult) as error:
        results.read(path, kind)
    assert str(error.value).startswith(f"{path} is damaged: ")
    assert message in str(error.value), str(error.value)
    assert results.problem(path, kind) == error.value.problem
    assert results.read_if_sound(path, kind) is None
    assert results.problem(tmp_path / "absent.json", kind) is None  # absent is not damaged: not done yet


def test_a_damaged_file_is_set_aside_beside_itself_never_deleted(tmp_path):
    path = tmp_path / "summary.json"
    path.write_text("{")
    first = results.set_aside(path)
    path.write_text("[")
    second = results.set_aside(path)
    assert not path.exists() and first != second
    assert first.read_text() == "{" and second.read_text() == "["
    assert first.name.startswith("summary.json.damaged-") and first.parent == tmp_path
    assert results.set_aside_files(tmp_path) == sorted([first, second])


# ---- a finished exp1 ci folder, damaged in every way, read by status, tables and report (no Ray) --------------

def _fake_finished_exp1(root: Path):
    """An exp1 ci results folder as a finished sweep leaves it (every result sound), written directly."""
    sweep = build_sweep("exp1", "ci")
    layout.prepare_folders(sweep, root)
    for job in layout.jobs(sweep, root):
        if job.kind == "train":
            job.run_dir.mkdir(parents=True)
            (job.run_dir / "config.json").write_text(job.run.cfg.to_json())
            layout.write_json_atomic(job.result, _summary())
        else:
            layout.write_json_atomic(job.result, SOUND[job.result_kind])
    return sweep


def test_status_tables_and_report_name_each_damaged_file_and_leave_it_out(tmp_path, capsys):
    root = tmp_path / "r"
    sweep = _fake_finished_exp1(root)
    jobs = layout.jobs(sweep, root)
    train = [j for j in jobs if j.kind == "train"]
    ref = next(j for j in jobs if j.kind == "reference")
    train[0].result.write_text(train[0].result.read_text()[:30])  # truncated
    train[1].result.write_text("[1,2]")
    ref.result.write_text("{}")
    layout.write_json_atomic(train[2].failure, SOUND["failure"])
    train[2].result.unlink()
    train[2].failure.write_text("")
    damaged = {train[0].result, train[1].result, ref.result, train[2].failure}

    assert cli.main(["status", "exp1", "--scale", "ci", "--root", str(root)]) == 0
    out = capsys.readouterr().out
    for path in damaged:
        assert f"damaged: {path}: " in out
    assert "train: 1/4 done, 1 failed, 2 started, 0 pending" in out
    assert "(its failure report is damaged)" in out

    assert cli.main(["tables", "exp1", "--scale", "ci", "--root", str(root)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == len(damaged)
    for path in damaged:
        assert f"flexsuite-experiment: damaged: {path}: " in err
    rows = tables.read_csv(sweep.folder(root) / "exp1.csv")
    assert len(rows) == 1  # the one sound run; its reference cell is the damaged one or not
    assert cli.main(["report", "exp1", "--scale", "ci", "--root", str(root)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and all(f"damaged: {path}: " in err for path in damaged)
    assert (sweep.folder(root) / "report.md").exists()


def test_a_garbled_definition_is_named_by_status_and_tables(tmp_path, capsys):
    root = tmp_path / "r"
    sweep = _fake_finished_exp1(root)
    definition = sweep.folder(root) / "definition.json"
    definition.write_text('{"experiment": {"name": "ex')
    assert cli.main(["status", "exp1", "--scale", "ci", "--root", str(root)]) == 0
    assert f"damaged: {definition}: not JSON" in capsys.readouterr().out
    assert cli.main(["tables", "exp1", "--scale", "ci", "--root", str(root)]) == 1
    assert f"damaged: {definition}: not JSON" in capsys.readouterr().err


def test_status_on_a_root_that_is_a_file_is_one_line_and_exit_status_2(tmp_path, capsys):
    file = tmp_path / "results.txt"
    file.write_text("not a folder")
    for command in ("status", "tables", "run", "report"):
        assert cli.main([command, "exp1", "--scale", "ci", "--root", str(file)]) == 2
        err = capsys.readouterr().err
        assert err == (f"flexsuite-experiment: error: --root {file} is a file, not a folder: give the folder of "
                       "the results\n")
    assert cli.main(["status", "exp1", "--scale", "ci", "--root", str(file / "below")]) == 2
    assert "lies under" in capsys.readouterr().err
    assert file.read_text() == "not a folder"


def test_a_failed_job_line_gives_its_real_duration_or_says_its_worker_died():
    import io

    from analysis.experiments.progress import Progress

    stream = io.StringIO()
    progress = Progress("exp1 ci-x", {"train": 2}, 0, stream)
    progress.finished("train-a", "train", False, 61.2)
    progress.finished("train-b", "train", False, None)
    lines = stream.getvalue().splitlines()
    assert lines[0].endswith("(train-a FAILED after 1m01s)")
    assert lines[1].endswith("(train-b FAILED (its worker died))")


# ---- on an embedded local Ray ---------------------------------------------------------------------------------

@pytest.mark.usefixtures("no_local_ray")  # the command starts an embedded Ray of its own, in this process
def test_a_sweep_that_started_its_own_ray_leaves_no_ray_session_behind(tmp_path, monkeypatch):
    """Each job's record (the node and process that ran it) and, after a clean sweep, no session folder: the
    sweep's own jobs that need no training (the node records of a whole sweep: tests/test_experiments.py)."""
    pytest.importorskip("ray")
    import ray

    from analysis.experiments import sessions

    folders = []  # the session folder the sweep's Ray wrote, as the runner found it
    real = sessions.session_dir
    monkeypatch.setattr(sessions, "session_dir", lambda ray: folders.append(real(ray)) or folders[-1])
    root = tmp_path / "r"
    proc = _main("run", "exp1", "--scale", "ci", "--root", str(root), "--num-cpus", "2", "--only", "reference")
    assert proc.returncode == 0, proc.stderr
    sweep = build_sweep("exp1", "ci")
    records = layout.read_records(sweep.folder(root))
    assert sorted(r["key"] for r in records) == sorted(j.key for j in layout.jobs(sweep, root)
                                                       if j.kind == "reference")
    assert all(r["ok"] and r["seconds"] > 0 and r["node_id"] and r["pid"] != os.getpid() for r in records)
    assert len({r["node_id"] for r in records}) == 1  # one embedded node
    # Ray names the embedded session's folder after the driver's pid: removed after a clean sweep
    (folder,) = folders
    assert folder.name.startswith("session_") and folder.name.endswith(f"_{os.getpid()}")
    assert not folder.exists() and not ray.is_initialized()


def test_a_damaged_result_is_set_aside_and_its_job_redone_by_run(exp1_ci, tmp_path):
    root = tmp_path / "r"
    shutil.copytree(exp1_ci[0], root, symlinks=True)
    sweep = build_sweep("exp1", "ci")
    jobs = layout.jobs(sweep, root)
    train = [j for j in jobs if j.kind == "train"]
    ref = next(j for j in jobs if j.kind == "reference")
    definition = sweep.folder(root) / "definition.json"
    originals = {train[0].result: train[0].result.read_bytes()[:40], train[1].result: b"[1,2]",
                 ref.result: b"{}", definition: b'{"exper'}
    for path, data in originals.items():
        path.write_bytes(data)
    untouched = {p: p.read_bytes() for p in (train[2].result, train[3].result)}
    proc = _main("run", "exp1", "--scale", "ci", "--root", str(root), executor=InProcessExecutor())
    assert proc.returncode == 0, proc.stderr
    for path, data in originals.items():
        (aside,) = path.parent.glob(f"{path.name}.damaged-*")
        assert aside.read_bytes() == data  # kept byte for byte
        assert f"{path} is damaged (" in proc.stderr and f"moved to {aside.name} beside it" in proc.stderr
        assert results.problem(path, "definition" if path == definition else
                               "reference" if path == ref.result else "summary") is None
    assert {p: p.read_bytes() for p in untouched} == untouched  # the sound results are not redone
    assert "7/10 done" in proc.stderr  # the two damaged runs and the reference were redone (their scores kept)
    state = layout.status(sweep, root)
    assert state["damaged"] == [] and len(state["set_aside"]) == len(originals)
    assert all(c["done"] == sum(c.values()) for c in state["counts"].values())
    rows = tables.read_csv(sweep.folder(root) / "exp1.csv")
    assert len(rows) == 4 and all(r["ref_zero_return"] is not None for r in rows)
    for job in train:  # each run once: its metrics hold every episode once
        summary = results.read(job.result, "summary")
        episodes = [json.loads(line)["episode"] for line in (job.run_dir / "metrics.jsonl").read_text().splitlines()
                    if json.loads(line)["kind"] == "train"]
        assert episodes == list(range(1, summary["episodes"] + 1))
    out = _main("status", "exp1", "--scale", "ci", "--root", str(root)).stdout
    assert out.count("set aside earlier (damaged, kept for you)") == len(originals)


@pytest.mark.usefixtures("no_local_ray")  # afterwards, this process is still not connected to a Ray
def test_cpus_per_run_beyond_the_embedded_rays_cpus_is_refused_naming_both_numbers(tmp_path):
    pytest.importorskip("ray")
    import ray

    root = tmp_path / "r"
    too_many = (os.cpu_count() or 1) + 1
    proc = _cli("run", "exp1", "--scale", "ci", "--root", str(root), "--cpus-per-run", str(too_many))
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"flexsuite-experiment: error: --cpus-per-run {too_many} is more than the ")
    assert "CPUs the embedded Ray has" in proc.stderr and proc.stderr.count("\n") == 1
    cpus = proc.stderr.split("is more than the ", 1)[1].split(" CPUs", 1)[0]
    assert float(cpus) < too_many
    assert not root.exists() and not ray.is_initialized()


LOCK_WAIT_S = 3.0  # the test's lock wait: the documented minute is the default (below)


@pytest.mark.usefixtures("local_ray")  # the command in this process, the job in a Ray worker (another process)
def test_a_run_locked_by_another_process_waits_the_lock_wait_once_and_says_so(tmp_path):
    pytest.importorskip("ray")
    from agents.run_dir import RunLock

    sweep = build_sweep("exp1", "ci")
    run_dir = sweep.run_dir(tmp_path, sweep.runs[0])
    run_dir.mkdir(parents=True)
    lock = RunLock(run_dir)  # another trainer, alive for the whole sweep
    try:
        proc = _main("run", "exp1", "--scale", "ci", "--root", str(tmp_path), "--num-cpus", "2", "--retries", "2",
                     "--lock-wait", f"{LOCK_WAIT_S:g}")
    finally:
        lock.release()
    assert proc.returncode == 1
    key = f"train-{sweep.runs[0].name}"
    (line,) = [line for line in proc.stderr.splitlines() if f"({key} FAILED" in line]
    failure = results.read(sweep.folder(tmp_path) / "failures" / f"{key}.json", "failure")
    assert failure["attempts"] == 1  # not retried: each retry would wait the whole time again
    assert "in use by another trainer" in failure["error"]
    assert f"waited {LOCK_WAIT_S:.0f} s" in failure["error"] and f"lock wait, {LOCK_WAIT_S:g} s)" in failure["error"]
    (record,) = [r for r in layout.read_records(sweep.folder(tmp_path)) if r["key"] == key]
    assert record["pid"] != os.getpid()  # the job ran in a Ray worker, the lock is this process's
    assert LOCK_WAIT_S <= record["seconds"] < 2 * LOCK_WAIT_S
    assert line.endswith(f"({key} FAILED after {round(record['seconds'])}s)")
    assert "8/10 done, 2 failed" in proc.stderr, proc.stderr  # the others went on (the run's score failed with it)


def test_the_lock_wait_is_the_documented_minute_unless_given(tmp_path, capsys):
    from analysis.experiments import runner, work

    assert work.LOCK_WAIT_S == 60.0  # docs/experiments.md: "waited for up to one minute"
    assert cli.build_parser().parse_args(["run", "exp1"]).lock_wait == work.LOCK_WAIT_S
    assert inspect.signature(runner.run_sweep).parameters["lock_wait_s"].default == work.LOCK_WAIT_S
    assert inspect.signature(runner.run_job).parameters["lock_wait_s"].default == work.LOCK_WAIT_S
    for bad in ("-1", "nan", "inf", "soon"):
        assert cli.main(["run", "exp1", "--scale", "ci", "--root", str(tmp_path / "r"), "--lock-wait", bad]) == 2
        err = capsys.readouterr().err
        assert f"argument --lock-wait: expected a number of seconds >= 0, got '{bad}'" in err
        assert err.count("\n") == 1 and not (tmp_path / "r").exists()
    with pytest.raises(ValueError, match="the lock wait must be >= 0 seconds, got -1"):
        with work.lock_wait(-1):
            pass


def _start_sweep(root: Path, **pipes) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "analysis.experiments.cli", "run", "exp1", "--scale", "ci",
                             "--root", str(root), "--num-cpus", "2"], cwd=ROOT, env=_env(), **pipes)


@contextlib.contextmanager
def _reaped(driver: subprocess.Popen):
    """The sweep's process is killed and reaped on the way out, whatever the test found."""
    try:
        yield
    finally:
        if driver.poll() is None:
            driver.kill()
            driver.wait()


def _mid_run_session(driver: subprocess.Popen, root: Path) -> tuple[int, dict[int, int]]:
    """Once a run of the sweep is mid-way: its watchdog's pid and the Ray session's processes then (GCS, raylet,
    agents, workers: {pid: start time})."""
    from analysis.experiments import sessions

    runs_dir = build_sweep("exp1", "ci").folder(root) / "runs"
    while driver.poll() is None and not list(runs_dir.glob("*/latest")):
        time.sleep(0.2)
    assert driver.poll() is None, "the sweep ended before it could be stopped"
    for pid in sessions.processes_naming("analysis.experiments.sessions"):
        args = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        if len(args) > 3 and args[3].decode().endswith(f"_{driver.pid}"):  # Ray names it after the driver's pid
            processes = {p: t for p, t in sessions.session_processes(args[3].decode()).items() if p != pid}
            assert any(b"Agent" in Path(f"/proc/{p}/cmdline").read_bytes() for p in sessions.alive(processes))
            return pid, processes
    raise AssertionError("no watchdog of this sweep's Ray session")


def _wait_for_exit(pid: int) -> None:
    """Until the process `pid` (not our child) has ended; its /proc entry goes once its parent reaps it."""
    while True:
        try:
            if Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z":
                return
        except OSError:
            return
        time.sleep(0.1)


def test_sigterm_stops_the_sweep_with_one_line_and_exit_status_143(tmp_path):
    pytest.importorskip("ray")
    from analysis.experiments import sessions

    driver = _start_sweep(tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    with _reaped(driver):
        watchdog, processes = _mid_run_session(driver, tmp_path)
        driver.send_signal(signal.SIGTERM)
        _, err = driver.communicate(timeout=300)
    assert driver.returncode == 143, err
    lines = [line for line in err.splitlines() if not line.startswith("exp1 ci-") and not line.startswith("[20")]
    assert lines == ["flexsuite-experiment: terminated (SIGTERM); every finished job is kept and started runs "
                     "resume from their checkpoints: run the same command again"], err
    assert "Traceback" not in err and "SIGTERM received" not in err and "***" not in err
    _wait_for_exit(watchdog)
    assert sessions.alive(processes) == []  # nothing of the sweep's Ray is left


def test_a_sigkilled_drivers_ray_session_is_stopped_by_its_watchdog(tmp_path):
    pytest.importorskip("ray")
    from analysis.experiments import sessions

    driver = _start_sweep(tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    with _reaped(driver):
        watchdog, processes = _mid_run_session(driver, tmp_path)
        driver.send_signal(signal.SIGKILL)
        driver.wait()
    _wait_for_exit(watchdog)  # it kills the session's processes, then ends
    # a SIGKILLed process is gone once its exit has run (a worker of about 700 MB frees its memory first): the
    # full default run once saw two still exiting when the watchdog had ended
    end = time.monotonic() + 10.0
    while sessions.alive(processes) and time.monotonic() < end:
        time.sleep(0.05)
    assert sessions.alive(processes) == []
