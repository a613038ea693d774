"""A run directory is never corrupted or silently overwritten, and every bad input is one clear line.

One trainer at a time (a lock released by the process's death), no fresh start over run output, a resume that
verifies config.json, latest/, best/ and metrics.jsonl before training a step, diverging learning and full
disks stopped with the last checkpoint intact, and the eval/record commands' arguments checked first.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from agents import checkpoint, evaluate, record, train
from agents.config import Config, make_config
from flexsuite.levels import DEFAULT_LEVEL
from tests.test_train_cli import ROOT, TINY, _assert_same_params, _cli, _final_arrays, _rows, _snapshot


@pytest.fixture(scope="module")
def killed(tmp_path_factory):
    """A tiny run SIGKILLed after step 610: latest/ at step 600 (3 episodes), best/ from the step-400
    evaluation, metrics.jsonl a little longer than latest's offset."""
    path = tmp_path_factory.mktemp("killed") / "run"
    r = _cli(path, kill="step:610")
    assert r.returncode == -signal.SIGKILL, r.stderr
    meta = checkpoint.read(path, "latest")[1]
    assert (meta["step"], meta["best_step"]) == (600, 400)
    return path


LOCK = ".lock"  # where a trainer writes its pid


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, symlinks=True)
    return dst


def _one_line_error(err: str, prog: str = "flexsuite-train") -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{prog}: error: "), err
    return lines[0]


def _resume(path: Path, *extra: str) -> int:
    """In-process `flexsuite-train --run-dir PATH --resume`: the settings come from the run's config.json."""
    return train.main(["--run-dir", str(path), "--resume", "--no-progress", *extra])


# ---- 1. one trainer at a time ---------------------------------------------------------------------------------

def test_a_second_trainer_on_a_run_in_use_is_refused_naming_its_pid(tmp_path, capsys):
    path = tmp_path / "busy"
    owner = _cli(path, "--steps", "3000", wait=False)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not (path / LOCK).exists():
            time.sleep(0.02)
        assert (path / LOCK).read_text().strip() == str(owner.pid)
        assert _resume(path) == 2
        line = _one_line_error(capsys.readouterr().err)
        assert f"is in use by another trainer (pid {owner.pid}" in line, line
        assert train.main([*TINY, "--steps", "3000", "--run-dir", str(path)]) == 2  # nor a fresh start beside it
        assert "flexsuite-train: error:" in capsys.readouterr().err
        assert owner.poll() is None, "the owner reference before the test could compete with it"
    finally:
        rc = owner.wait(timeout=300)
    assert rc == 0, owner.stderr.read().decode()
    train_rows = [r for r in _rows(path) if r["kind"] == "train"]
    assert [r["episode"] for r in train_rows] == list(range(1, 16))  # no duplicated or out-of-order rows
    assert [r["step"] for r in train_rows] == [200 * e for e in range(1, 16)]


def test_the_lock_is_released_when_its_owner_is_sigkilled(tmp_path):
    from agents import run_dir

    path = tmp_path / "locked"
    path.mkdir()
    code = ("import sys, time; from agents.run_dir import RunLock; lock = RunLock(sys.argv[1]); lock.claim(); "
            "print('locked', flush=True); time.sleep(600)")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    holder = subprocess.Popen([sys.executable, "-c", code, str(path)], cwd=ROOT, env=env, stdout=subprocess.PIPE)
    try:
        assert holder.stdout.readline().strip() == b"locked"
        with pytest.raises(run_dir.RunDirError, match=f"in use by another trainer \\(pid {holder.pid},"):
            run_dir.RunLock(path)
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    run_dir.RunLock(path).release()  # free again: the kernel dropped the dead owner's lock


def test_a_sigkilled_run_resumes_and_the_lock_is_let_go_in_process(killed, tmp_path):
    path = _copy(killed, tmp_path / "run")
    assert _resume(path) == 0  # the killed owner's lock is gone
    assert _resume(path) == 0  # and this process let go of it when train() ended


# ---- 2. never a fresh start over run output -------------------------------------------------------------------

def test_a_run_without_config_json_is_not_overwritten(reference, tmp_path, capsys):
    path = _copy(reference, tmp_path / "run")
    (path / "config.json").unlink()
    before = _snapshot(path)
    assert train.main([*TINY, "--seed", "1", "--run-dir", str(path)]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert "already holds run output (metrics.jsonl, summary.json, latest, best" in line and "--resume" in line
    assert _snapshot(path) == before
    assert _resume(path) == 2  # --resume without config.json: refused too, naming what is there
    line = _one_line_error(capsys.readouterr().err)
    assert "has no config.json" in line and "metrics.jsonl" in line
    assert _snapshot(path) == before


@pytest.mark.parametrize("keep", ["metrics.jsonl", "summary.json", "latest", "best", "recordings"])
def test_any_one_run_output_alone_refuses_a_fresh_start(reference, tmp_path, keep, capsys):
    path = tmp_path / "run"
    path.mkdir()
    if keep == "recordings":
        (path / "recordings").mkdir()
        (path / "recordings" / "eval-0000-step00000400.rrd").write_bytes(b"data")
    elif keep in ("latest", "best"):
        target = os.readlink(reference / keep)
        shutil.copytree(reference / target, path / target)
        os.symlink(target, path / keep)
    else:
        shutil.copy(reference / keep, path / keep)
    before = _snapshot(path)
    assert train.main([*TINY, "--run-dir", str(path)]) == 2
    assert f"already holds run output ({keep}" in _one_line_error(capsys.readouterr().err)
    assert _snapshot(path) == before


# ---- 3. config.json against the checkpoint -----------------------------------------------------------------------

@pytest.mark.parametrize("field,value", [("task", "reach"), ("actor_lr", 0.5)])
def test_an_edited_config_json_is_refused_against_the_checkpoint(killed, tmp_path, field, value, capsys):
    path = _copy(killed, tmp_path / "run")
    cfg = json.loads((path / "config.json").read_text())
    original = cfg[field]
    (path / "config.json").write_text(json.dumps({**cfg, field: value}))
    before = _snapshot(path)
    assert _resume(path) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert f"{path / 'config.json'} does not match the settings saved in {path / 'latest' / 'meta.json'}" in line
    assert f"{field}: {value!r} in config.json, {original!r} in the checkpoint" in line, line
    assert _snapshot(path) == before


# ---- 4. a corrupt best/ is found before training --------------------------------------------------------------

def test_a_corrupt_best_is_refused_before_a_step_is_trained(killed, tmp_path, capsys):
    path = _copy(killed, tmp_path / "run")
    actor = path / "best" / "actor.npz"
    actor.write_bytes(actor.read_bytes()[: actor.stat().st_size // 2])
    before = _snapshot(path)
    assert _resume(path) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert "actor.npz does not match its SHA-256 digest" in line and "best policy saved at step 400" in line
    assert _snapshot(path) == before  # latest/ still at step 600, not done; no summary
    assert checkpoint.read(path, "latest")[1]["done"] is False


def test_a_missing_best_that_latest_records_is_refused(killed, tmp_path, capsys):
    path = _copy(killed, tmp_path / "run")
    shutil.rmtree(path / os.readlink(path / "best"))
    (path / "best").unlink()
    before = _snapshot(path)
    assert _resume(path) == 2
    assert "no checkpoint 'best'" in _one_line_error(capsys.readouterr().err)
    assert _snapshot(path) == before


# ---- 5. metrics.jsonl and latest/meta.json ----------------------------------------------------------------------

def _empty(path: Path) -> None:
    (path / "metrics.jsonl").write_text("")


def _delete(path: Path) -> None:
    (path / "metrics.jsonl").unlink()


def _garble_first_row(path: Path) -> None:
    data = bytearray((path / "metrics.jsonl").read_bytes())
    data[:10] = b"x" * 10  # same length, so only the content check can tell
    (path / "metrics.jsonl").write_bytes(bytes(data))


def _eval_row_made_a_train_row(path: Path) -> None:
    text = (path / "metrics.jsonl").read_text()
    line = next(x for x in text.splitlines() if json.loads(x)["kind"] == "eval")
    edited = line.replace('"kind": "eval"', '"kind": "train"', 1).replace(', "', ',"', 1)  # the same length
    assert len(edited) == len(line)
    (path / "metrics.jsonl").write_text(text.replace(line, edited))


def _offset_zero(path: Path) -> None:
    meta_path = path / "latest" / "meta.json"
    meta = json.loads(meta_path.read_text())
    meta_path.write_text(json.dumps({**meta, "metrics_offset": 0}, indent=1, sort_keys=True))


@pytest.mark.parametrize("damage,message", [
    (_empty, "metrics.jsonl is 0 bytes, but latest/ (step 600) was saved after its first"),
    (_delete, "metrics.jsonl is missing, but latest/ (step 600)"),
    (_garble_first_row, "metrics.jsonl line 1 is not a metrics row"),
    (_eval_row_made_a_train_row, "holds 4 training episodes and 0 evaluations before byte"),
    (_offset_zero, "meta.json does not match its SHA-256 digest (meta.json.sha256)"),
])
def test_damaged_metrics_or_meta_is_refused_and_never_padded(killed, tmp_path, damage, message, capsys):
    path = _copy(killed, tmp_path / "run")
    damage(path)
    before = _snapshot(path)
    assert _resume(path) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert message in line, line
    assert _snapshot(path) == before  # no NUL padding, no rows dropped


def test_a_run_written_before_the_meta_digest_still_resumes(killed, reference, tmp_path):
    """Checkpoints from before meta.json.sha256 have no "format" in meta.json: accepted as they are."""
    path = _copy(killed, tmp_path / "run")
    for name in ("latest", "best"):
        meta_path = path / name / "meta.json"
        meta = json.loads(meta_path.read_text())
        assert meta.pop("format") == 2
        meta_path.write_text(json.dumps(meta, indent=1, sort_keys=True))
        (path / name / "meta.json.sha256").unlink()
    assert _resume(path) == 0
    assert _rows(path) == _rows(reference)
    _assert_same_params(_final_arrays(path), _final_arrays(reference))


# ---- 6. settings in range; divergence stops the run ---------------------------------------------------------------

@pytest.mark.parametrize("args,message", [
    (["--actor-lr", "nan"], "--actor-lr must be a finite number in (0.0, inf), got nan"),
    (["--actor-lr", "-1"], "--actor-lr must be a finite number in (0.0, inf), got -1.0"),
    (["--critic-lr", "inf"], "--critic-lr must be a finite number in (0.0, inf), got inf"),
    (["--actor-hidden", ","], "--actor-hidden must be a non-empty comma-separated list"),
    (["--critic-hidden", "16,0"], "--critic-hidden must be a non-empty comma-separated list"),
    (["--tau", "0"], "--tau must be a finite number in (0.0, 1.0]"),
    (["--discount", "1.5"], "--discount must be a finite number in [0.0, 1.0]"),
    (["--batch-size", "0"], "--batch-size must be an integer in [1, inf)"),
    (["--replay-size", "8"], "--replay-size must be >= --batch-size (16), got 8"),
    (["--ou-sigma", "-0.1"], "--ou-sigma must be a finite number in [0.0, inf)"),
    (["--gaussian-sigma", "nan"], "--gaussian-sigma must be a finite number in [0.0, inf)"),
    (["--steps", "0"], "--steps must be an integer in [1, inf)"),
    (["--eval-episodes", "-1"], "--eval-episodes must be an integer in [0, inf)"),
    (["--checkpoint-every-steps", "0"], "--checkpoint-every-steps must be an integer in [1, inf)"),
    (["--seed", "-1"], "--seed must be an integer in [0, inf)"),
])
def test_out_of_range_settings_are_one_line_and_write_nothing(tmp_path, args, message, capsys):
    assert train.main([*TINY, "--run-dir", str(tmp_path / "x"), *args]) == 2
    assert message in _one_line_error(capsys.readouterr().err)
    assert not (tmp_path / "x").exists()


def test_a_config_json_with_a_nan_setting_is_refused_naming_the_file(tmp_path):
    from agents import run_dir

    with pytest.raises(ValueError, match="--actor-lr must be a finite number"):
        make_config(actor_lr=float("nan"))
    (tmp_path / "config.json").write_text(json.dumps({"actor_lr": float("nan")}))  # json writes NaN
    with pytest.raises(run_dir.RunDirError, match=r"config\.json is not a valid config .*--actor-lr"):
        run_dir.read_config(tmp_path)


def test_diverging_learning_stops_naming_the_step_and_keeps_the_last_checkpoint(tmp_path, capsys):
    path = tmp_path / "run"
    lrs = ["--actor-lr", "1e8", "--critic-lr", "1e8"]
    assert train.main([*TINY, "--run-dir", str(path), *lrs]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert "learning diverged: the critic loss is inf in update 2 of the 10 run at env step 210" in line, line
    assert "latest/ still holds env step 200, which --resume continues from" in line
    arrays, meta = checkpoint.read(path, "latest")
    assert meta["step"] == 200 and not meta["done"] and not (path / "summary.json").exists()
    assert all(np.all(np.isfinite(a)) for a in arrays["agent"].values())
    before = checkpoint.read(path, "latest")[1]
    assert _resume(path) == 2  # the checkpoint loads, and the same updates diverge the same way
    resumed, error = capsys.readouterr().err.strip().splitlines()
    assert resumed.startswith("resumed ") and "at env step 210" in _one_line_error(error)
    assert checkpoint.read(path, "latest")[1] == before


# ---- 7. bad paths and full disks ------------------------------------------------------------------------------------

def test_run_dirs_that_cannot_be_directories_are_one_line(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("mine")
    for target, message in [(blocker, "exists and is not a directory"),
                            (blocker / "run", f"lies under {blocker}, which is not a directory"),
                            (Path("/proc/flexsuite-no-such/run"), "/proc")]:
        assert train.main([*TINY, "--run-dir", str(target)]) == 2
        assert message in _one_line_error(capsys.readouterr().err)
        assert _resume(target) == 2
        _one_line_error(capsys.readouterr().err)
    assert blocker.read_text() == "mine" and sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_a_run_dir_through_a_missing_folder_and_dot_dot_is_one_clear_line(tmp_path, capsys):
    target = tmp_path / "missing" / ".." / "run"
    assert train.main([*TINY, "--run-dir", str(target)]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert f"{tmp_path / 'missing'} does not exist, so the '..' after it leads nowhere" in line, line
    assert "File exists" not in line and list(tmp_path.iterdir()) == []


def _enospc(*_args, **_kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_a_full_disk_while_writing_a_checkpoint_keeps_the_previous_one(reference, tmp_path, monkeypatch, capsys):
    path = tmp_path / "run"
    real_savez, calls = np.savez, []

    def savez(f, **arrays):
        if ".latest.tmp-" in getattr(f, "name", ""):
            calls.append(f.name)
            if len(calls) == 5:  # the third latest checkpoint (two npz files each), at step 600
                _enospc()
        real_savez(f, **arrays)

    monkeypatch.setattr(checkpoint.np, "savez", savez)
    assert train.main([*TINY, "--run-dir", str(path)]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert "cannot write checkpoint" in line and "No space left on device (the disk is full)" in line, line
    assert "latest/ (env step 400) is intact, --resume continues from it" in line
    monkeypatch.undo()
    assert checkpoint.read(path, "latest")[1]["step"] == 400
    assert not list(path.glob(".latest.tmp*")) and [p.name for p in path.glob(".latest-*")] == [".latest-000001"]
    assert _resume(path) == 0
    assert _rows(path) == _rows(reference)
    _assert_same_params(_final_arrays(path), _final_arrays(reference))


def test_a_full_disk_while_writing_metrics_keeps_the_checkpoint(reference, tmp_path, monkeypatch, capsys):
    from agents import run_dir

    path = tmp_path / "run"
    real, rows = run_dir._write_bytes, []

    def write(f, data):
        if f.name.endswith("metrics.jsonl"):
            rows.append(data)
            if len(rows) == 4:  # the training row of episode 3
                f.write(data[:7])  # part of the line reached the disk
                _enospc()
        real(f, data)

    monkeypatch.setattr(run_dir, "_write_bytes", write)
    assert train.main([*TINY, "--run-dir", str(path)]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert f"cannot write {path / 'metrics.jsonl'}: No space left on device (the disk is full)" in line, line
    assert "latest/ (env step 400) is intact" in line
    monkeypatch.undo()
    assert _resume(path) == 0
    assert _rows(path) == _rows(reference)


def test_eval_out_and_seed_are_checked_before_the_evaluation(reference, tmp_path, capsys):
    assert evaluate.main([str(reference), "--episodes", "1", "--out", str(tmp_path)]) == 2
    assert "it is a directory" in _one_line_error(capsys.readouterr().err, "flexsuite-eval")
    assert evaluate.main([str(reference), "--episodes", "1", "--seed", "-1"]) == 2
    assert "--seed must be an integer in [0, 4294967295], got -1" in _one_line_error(
        capsys.readouterr().err, "flexsuite-eval")
    mine = tmp_path / "result.json"
    mine.write_text("mine")
    assert evaluate.main([str(reference), "--episodes", "1", "--out", str(mine)]) == 2
    assert "the file exists (pass --force" in _one_line_error(capsys.readouterr().err, "flexsuite-eval")
    assert mine.read_text() == "mine"
    assert evaluate.main([str(reference), "--flex", "12", "--out", str(tmp_path / "new" / "r.json")]) == 2
    _one_line_error(capsys.readouterr().err, "flexsuite-eval")
    assert not (tmp_path / "new").exists()  # nothing left behind
    assert evaluate.main([str(reference), "--episodes", "1", "--out", str(mine), "--force"]) == 0
    assert json.loads(mine.read_text())["episodes"] == 1


def test_eval_episodes_are_bounded_on_one_level_as_on_several_and_show_progress(reference, capsys):
    for levels in ([], ["--flex", "0-8"]):
        assert evaluate.main([str(reference), "--episodes", "100000000000", *levels]) == 2
        line = _one_line_error(capsys.readouterr().err, "flexsuite-eval")
        assert "--episodes at most 4294967296 from --seed 0, got 100000000000" in line, line
    assert evaluate.main([str(reference), "--episodes", "4294967295", "--seed", "2"]) == 2
    assert "--episodes at most 4294967294 from --seed 2" in capsys.readouterr().err
    result = evaluate.evaluate_run(reference, episodes=3, progress=True)
    assert result["episodes"] == 3
    assert "3/3" in capsys.readouterr().err  # the bar over the episodes


def test_record_refuses_existing_files_and_bad_seeds(reference, tmp_path, capsys):
    def fails(*args: str) -> str:
        assert record.main([str(reference), "--random", "--episodes", "1", *args]) == 2
        return _one_line_error(capsys.readouterr().err, "flexsuite-record")

    assert "--seed must be an integer in [0, 4294967295], got -1" in fails("--seed", "-1")
    mine = tmp_path / "existing.txt"
    mine.write_text("mine")
    assert "cannot write a recording to" in fails("--out", str(mine)) and mine.read_text() == "mine"
    assert record.main([str(reference), "--random", "--episodes", "1", "--out", str(mine), "--force"]) == 0
    assert mine.stat().st_size > 4


# ---- 8. one default flexibility level -------------------------------------------------------------------------

def test_the_default_flexibility_level_is_the_suites():
    assert Config().flex == DEFAULT_LEVEL == make_config().flex
    assert train.config_from_args(train.build_parser().parse_args([])).flex == DEFAULT_LEVEL
