"""flexsuite-train / flexsuite-eval: bad input, determinism, resume after SIGKILL, load_policy."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from agents import checkpoint, evaluate, load_policy, train
from agents.trainer import TIMING_FIELDS

ROOT = Path(__file__).resolve().parents[1]
# A tiny run of flex_reacher/stay (200-step episodes): a checkpoint at every episode end.
TINY = ["--suite", "flexsuite", "--domain", "flex_reacher", "--task", "stay", "--flex", "4", "--sensors", "angles",
        "--steps", "1000", "--heatup-steps", "200", "--actor-hidden", "32,32", "--critic-hidden", "32,32",
        "--batch-size", "16", "--update-every", "10", "--eval-every-episodes", "2", "--eval-episodes", "1",
        "--final-eval-episodes", "2", "--checkpoint-every-steps", "200", "--no-progress"]


def _cli(run_dir, *extra, kill=None, wait=True):
    """flexsuite-train TINY in a subprocess; `kill`: SIGKILL it at that point (tests/kill_launcher.py)."""
    env = {**os.environ, "MUJOCO_GL": "disable", "JAX_PLATFORMS": "cpu"}
    launcher = ["agents.train"] if kill is None else ["tests.kill_launcher", kill]
    cmd = [sys.executable, "-m", *launcher, *TINY, "--run-dir", str(run_dir), *extra]
    if not wait:
        return subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)


def _rows(run_dir):
    rows = [json.loads(x) for x in (Path(run_dir) / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if k not in TIMING_FIELDS} for r in rows]


def _final_arrays(run_dir):
    arrays, meta = checkpoint.read(run_dir, "latest")
    assert meta["done"]
    return arrays["agent"]


def _assert_same_params(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]), k


# `reference` (tests/conftest.py): a finished run of TINY, shared by the test modules and never changed.


def test_reference_run_writes_everything(reference):
    for name in ("config.json", "metrics.jsonl", "summary.json", "best", "latest"):
        assert (reference / name).exists(), name
    s = json.loads((reference / "summary.json").read_text())
    assert s["steps"] == 1000 and s["updates"] == 800 and s["final_eval_episodes"] == 2
    assert s["final_success_rate"] is not None
    kinds = {r["kind"] for r in _rows(reference)}
    assert kinds == {"train", "eval"}


def test_same_seed_same_metrics_and_params(reference, tmp_path):
    r = _cli(tmp_path / "again")
    assert r.returncode == 0, r.stderr
    assert _rows(tmp_path / "again") == _rows(reference)
    _assert_same_params(_final_arrays(tmp_path / "again"), _final_arrays(reference))


def test_sigkill_mid_run_then_resume_is_bit_identical(reference, tmp_path):
    run_dir = tmp_path / "killed"
    p = _cli(run_dir, wait=False)
    deadline = time.time() + 120
    while time.time() < deadline:  # kill it once it has checkpointed past step 400, mid-episode
        try:
            if checkpoint.read(run_dir, "latest")[1]["step"] >= 400:
                break
        except checkpoint.CheckpointError:
            pass
        time.sleep(0.05)
    time.sleep(0.1)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert not (run_dir / "summary.json").exists()
    r = _cli(run_dir, "--resume")
    assert r.returncode == 0, r.stderr
    assert _rows(run_dir) == _rows(reference)
    _assert_same_params(_final_arrays(run_dir), _final_arrays(reference))


@pytest.mark.parametrize("when", [
    "step:150",  # in the heat-up, before the first checkpoint: the resume starts again from step 0
    "step:610",  # after the step that makes an update chunk due, before those updates run
    "final",  # after the final re-evaluation, before summary.json
])
def test_sigkill_at_chosen_moments_then_resume_is_bit_identical(reference, tmp_path, when):
    run_dir = tmp_path / "killed"
    r = _cli(run_dir, kill=when)
    assert r.returncode == -signal.SIGKILL, r.stderr
    assert not (run_dir / "summary.json").exists()
    r = _cli(run_dir, "--resume")
    assert r.returncode == 0, r.stderr
    assert _rows(run_dir) == _rows(reference)
    _assert_same_params(_final_arrays(run_dir), _final_arrays(reference))
    assert json.loads((run_dir / "summary.json").read_text())["final_eval_return"] == \
        json.loads((reference / "summary.json").read_text())["final_eval_return"]


def test_sigkill_mid_checkpoint_write_then_resume_is_bit_identical(reference, tmp_path):
    run_dir = tmp_path / "torn"
    r = _cli(run_dir, kill="checkpoint:latest:3")
    assert r.returncode == -signal.SIGKILL
    assert list(run_dir.glob(".latest.tmp-*")), "the crash should leave a half-written checkpoint behind"
    assert checkpoint.read(run_dir, "latest")[1]["step"] == 400  # the previous checkpoint is intact
    r = _cli(run_dir, "--resume")
    assert r.returncode == 0, r.stderr
    assert not list(run_dir.glob(".latest.tmp-*"))
    _assert_same_params(_final_arrays(run_dir), _final_arrays(reference))
    assert _rows(run_dir) == _rows(reference)


def _snapshot(run_dir):
    return {p: p.read_bytes() for p in sorted(Path(run_dir).rglob("*")) if p.is_file()}


@pytest.mark.parametrize("args,message", [
    (["--domain", "no_such_domain"], "flex_reacher"),
    (["--task", "no_such_task"], "reach"),
    (["--flex", "9"], "valid levels are the integers 0..8"),
    (["--sensors", "sonar"], "angles"),
    (["--steps", "-5"], "--steps must be an integer in [1, inf), got -5"),
    (["--preset", "modern"], "preset paper, not modern"),
    (["--actor-lr", "0.5"], "other settings"),
    (["--suite", "dm_control", "--domain", "cartpole", "--task", "balance", "--flex", "none",
      "--sensors", "none"], "holds a run of"),
])
def test_bad_input_clear_error_nothing_overwritten(reference, args, message, capsys):
    before = _snapshot(reference)
    rc = train.main([*TINY, "--run-dir", str(reference), "--resume", *args])
    err = capsys.readouterr().err
    assert rc == 2 and message in err, err
    assert _snapshot(reference) == before


def test_existing_run_without_resume_is_refused(reference, capsys):
    before = _snapshot(reference)
    assert train.main([*TINY, "--run-dir", str(reference)]) == 2
    assert "--resume" in capsys.readouterr().err
    assert _snapshot(reference) == before


def test_dm_control_unknown_domain_and_task(tmp_path, capsys):
    assert train.main(["--suite", "dm_control", "--domain", "cartpol", "--task", "balance", "--run-dir",
                       str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "unknown dm_control domain 'cartpol'" in err and "cartpole" in err
    assert train.main(["--suite", "dm_control", "--domain", "cartpole", "--task", "balanse", "--run-dir",
                       str(tmp_path / "x")]) == 2
    assert "valid: balance, balance_sparse" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_corrupt_or_missing_checkpoint(reference, tmp_path, capsys):
    import shutil

    run_dir = tmp_path / "corrupt"
    shutil.copytree(reference, run_dir, symlinks=True)
    target = run_dir / "latest" / "agent.npz"
    data = bytearray(target.read_bytes())
    data[len(data) // 2] ^= 0xFF
    target.write_bytes(bytes(data))
    before = _snapshot(run_dir)
    assert train.main([*TINY, "--run-dir", str(run_dir), "--resume"]) == 2
    assert "corrupt" in capsys.readouterr().err
    assert _snapshot(run_dir) == before
    with pytest.raises(checkpoint.CheckpointError, match="no checkpoint 'best'"):
        shutil.rmtree(run_dir / os.readlink(run_dir / "best"))
        load_policy(run_dir)
    shutil.rmtree(run_dir / os.readlink(run_dir / "latest"))
    before = _snapshot(run_dir)
    assert train.main([*TINY, "--run-dir", str(run_dir), "--resume"]) == 2
    assert "points to a missing directory" in capsys.readouterr().err
    assert _snapshot(run_dir) == before
    assert train.main(["--run-dir", str(tmp_path / "nothing"), "--resume"]) == 2
    assert "no config.json" in capsys.readouterr().err


def test_missing_latest_of_a_run_that_had_one_is_refused(reference, tmp_path, capsys):
    """latest/ removed entirely (link and directory): resuming would restart and overwrite the finished run."""
    import shutil

    run_dir = tmp_path / "nolatest"
    shutil.copytree(reference, run_dir, symlinks=True)
    shutil.rmtree(run_dir / os.readlink(run_dir / "latest"))
    (run_dir / "latest").unlink()
    before = _snapshot(run_dir)
    assert train.main([*TINY, "--run-dir", str(run_dir), "--resume"]) == 2
    assert "has no latest/ checkpoint" in capsys.readouterr().err
    assert _snapshot(run_dir) == before
    (run_dir / "summary.json").unlink()  # metrics.jsonl alone still shows checkpoints were written
    before = _snapshot(run_dir)
    assert train.main([*TINY, "--run-dir", str(run_dir), "--resume"]) == 2
    assert "has no latest/ checkpoint" in capsys.readouterr().err
    assert _snapshot(run_dir) == before


def test_had_checkpoint_reads_the_episode_after_the_first_due_checkpoint(tmp_path):
    from agents.run_dir import had_checkpoint as _had_checkpoint

    rows = [{"kind": "train", "step": 150, "episode": 1}, {"kind": "eval", "step": 150, "episode": 1},
            {"kind": "train", "step": 300, "episode": 2}]  # the checkpoint due at step >= 200 comes after this row
    (tmp_path / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows) + '{"kind": "tr')
    assert not _had_checkpoint(tmp_path, 200)  # killed before (or while) writing it: restarting loses nothing
    with open(tmp_path / "metrics.jsonl", "a") as f:
        f.write("\n" + json.dumps({"kind": "train", "step": 450, "episode": 3}) + "\n")
    assert _had_checkpoint(tmp_path, 200)
    assert not _had_checkpoint(tmp_path, 1000)


def test_corrupt_config_on_resume_names_the_file(reference, tmp_path, capsys):
    import shutil

    run_dir = tmp_path / "badcfg"
    shutil.copytree(reference, run_dir, symlinks=True)
    for text in ("{not json", json.dumps({"steps": "many"})):
        (run_dir / "config.json").write_text(text)
        before = _snapshot(run_dir)
        assert train.main(["--run-dir", str(run_dir), "--resume"]) == 2
        err = capsys.readouterr().err
        assert f"{run_dir / 'config.json'} is not a valid config" in err, err
        assert _snapshot(run_dir) == before


def test_flex_and_sensors_on_a_dm_control_task_are_refused(tmp_path, capsys):
    assert train.main(["--suite", "dm_control", "--domain", "cartpole", "--task", "balance", "--flex", "4",
                       "--run-dir", str(tmp_path / "x")]) == 2
    assert "--flex, --flex-range and --sensors apply to flexsuite tasks only" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_load_policy_and_eval_cli(reference, capsys):
    policy = load_policy(reference)
    from agents.config import Config
    from agents.envs import make_env

    cfg = Config.from_dict(json.loads((reference / "config.json").read_text()))
    env = make_env(cfg, 7)
    ts = env.reset()
    a = policy(ts.observation)
    assert a.shape == env.action_spec().shape and np.all(np.abs(a) <= 1.0)
    # the saved best actor, by hand: flatten in spec order, run the network, scale to the spec
    from agents import networks

    saved = checkpoint.read(reference, "best")[0]["actor"]
    w = [saved[f"actor.params['layers'][{i}]['w']"] for i in range(3)]
    b = [saved[f"actor.params['layers'][{i}]['b']"] for i in range(3)]
    flat = np.concatenate([np.asarray(ts.observation[k], np.float64).ravel() for k in env.observation_spec()])
    h = np.maximum(np.maximum(flat @ w[0] + b[0], 0) @ w[1] + b[1], 0)
    scale, offset = networks.action_scaling(env.action_spec())
    np.testing.assert_allclose(a, offset + scale * np.tanh(h @ w[2] + b[2]), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(policy(flat), a, rtol=1e-6)  # a flat float64 array is accepted as well
    assert evaluate.main([str(reference), "--flex", "8", "--episodes", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["flex"] == 8 and out["episodes"] == 2 and 0.0 <= out["success_rate"] <= 1.0
    assert evaluate.main([str(reference), "--flex", "12", "--episodes", "2"]) == 2
    assert "argument --flex: unknown flex level 12 (in '12'); valid levels are the integers 0..8" in \
        capsys.readouterr().err  # flexsuite-train's words: the commands share the parser of --flex
