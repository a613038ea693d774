"""Resuming a multi-seed run is one transaction (agents.multiseed_resume): a missing or damaged member, or other
settings, is refused naming the member and the file with every byte of the run unchanged; where the documented
rule restarts or rolls back members it says so first and keeps what it removes until the next checkpoint."""

import hashlib
import json
import os
import shutil
from pathlib import Path

import pytest

from agents import checkpoint, train
from agents import run_dir as rundir
from agents.multiseed_resume import ASIDE_PREFIX
from tests.helpers.multiseed import MEMBERS
from tests.helpers.multiseed import assert_same_members as _assert_same_members
from tests.helpers.multiseed import multiseed_cli as _cli
from tests.helpers.train_cli import TINY

# Members in the order they write their checkpoints (levels outermost); a checkpoint every 300 steps.
ORDER = ["flex0/seed_0", "flex0/seed_1", "flex8/seed_0", "flex8/seed_1"]


def tree(root: Path) -> dict[str, str]:
    """{path relative to root: sha256 of a file's bytes, "-> target" of a link, "dir" of a directory}."""
    out = {}
    for base, dirs, files in os.walk(root):
        for name in dirs + files:
            path = Path(base) / name
            rel = str(path.relative_to(root))
            if path.is_symlink():
                out[rel] = "-> " + os.readlink(path)
            elif path.is_dir():
                out[rel] = "dir"
            else:
                out[rel] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


def _killed(tmp_path_factory, name: str, when: str) -> Path:
    run = tmp_path_factory.mktemp(name) / "run"
    assert _cli(run, kill=when).returncode == -9
    return run


@pytest.fixture(scope="module")
def at_300(tmp_path_factory):
    """Killed at step 450: every member at its checkpoint of step 300, rows up to step 400."""
    return _killed(tmp_path_factory, "at300", "step:450")


@pytest.fixture(scope="module")
def split(tmp_path_factory):
    """Killed inside the 6th latest/ write: flex0/seed_0 at step 600 (step 300 kept), the others at 300."""
    run = _killed(tmp_path_factory, "split", "checkpoint:latest:6")
    assert [checkpoint.read_meta(run / m, "latest")["step"] for m in ORDER] == [600, 300, 300, 300]
    return run


@pytest.fixture(scope="module")
def first_write(tmp_path_factory):
    """Killed inside the 2nd latest/ write: flex0/seed_0 at step 300, the others without a checkpoint."""
    run = _killed(tmp_path_factory, "first", "checkpoint:latest:2")
    assert [os.path.lexists(run / m / "latest") for m in ORDER] == [True, False, False, False]
    return run


def _copy(run: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "run"
    shutil.copytree(run, copy, symlinks=True)
    return copy


def _resume(run: Path, capsys, *extra: str) -> str:
    """An in-process `--resume` that is refused: its one error line."""
    assert train.main([*TINY, *MEMBERS, "--run-dir", str(run), "--resume", *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("flexsuite-train: error:"), err
    return err[-1]


def _refused_unchanged(run: Path, capsys, *extra: str, times: int = 1) -> str:
    before = tree(run)
    for _ in range(times):
        err = _resume(run, capsys, *extra)
        assert tree(run) == before, "a refused resume changed the run"
    assert "nothing was changed" in err
    return err


def test_a_removed_latest_link_is_refused_naming_it(at_300, tmp_path, capsys):
    run = _copy(at_300, tmp_path)
    (run / "flex0/seed_1/latest").unlink()
    err = _refused_unchanged(run, capsys)
    assert f"member {run / 'flex0/seed_1'} has no latest/ checkpoint link" in err, err
    assert f"ln -s .latest-000000 {run / 'flex0/seed_1/latest'}" in err, err


@pytest.mark.parametrize("member", ["flex0/seed_0", "flex8/seed_1"])
def test_a_removed_checkpoint_is_refused_naming_the_member(at_300, tmp_path, capsys, member):
    """The link and its checkpoint directory removed: its metrics rows show it wrote one."""
    run = _copy(at_300, tmp_path)
    (run / member / "latest").unlink()
    for generation in (run / member).glob(".latest-*"):
        shutil.rmtree(generation)
    err = _refused_unchanged(run, capsys)
    assert f"member {run / member} has no latest/ checkpoint, but it must have written one" in err, err
    assert "rows up to step 400, past the run's first checkpoint (step 300)" in err, err


@pytest.mark.parametrize("fixture", ["at_300", "split"])
def test_a_removed_member_directory_is_refused_every_time(request, tmp_path, capsys, fixture):
    run = _copy(request.getfixturevalue(fixture), tmp_path)
    shutil.rmtree(run / "flex8/seed_1")
    err = _refused_unchanged(run, capsys, times=2)
    assert f"member {run / 'flex8/seed_1'} (level 8, seed 1) is missing" in err, err


@pytest.mark.parametrize("flag, value, field", [("--actor-lr", "3e-4", "actor_lr"), ("--steps", "2000", "steps")])
def test_other_settings_are_refused_before_any_member_goes_back(split, tmp_path, capsys, flag, value, field):
    run = _copy(split, tmp_path)
    assert (run / "flex0/seed_0/.latest-000001").is_dir()  # the step 600 a resume would roll back
    err = _refused_unchanged(run, capsys, flag, value)
    assert f"{run / 'flex0/seed_0/config.json'} was started with other settings ({field}:" in err, err


def test_a_removed_manifest_is_refused_naming_it(at_300, tmp_path, capsys):
    run = _copy(at_300, tmp_path)
    (run / "multiseed.json").unlink()
    assert f"{run} has no multiseed.json" in _refused_unchanged(run, capsys)
    before = tree(run)
    assert train.main(["--run-dir", str(run), "--resume"]) == 2  # without --seeds: read as a single run
    err = capsys.readouterr().err
    assert f"holds runs in {run / 'flex0/seed_0'}" in err and "multiseed.json was removed?" in err, err
    assert tree(run) == before


@pytest.mark.parametrize("where", [".", "flex8/seed_1"])
def test_a_run_or_member_in_use_by_another_trainer_is_refused(at_300, tmp_path, capsys, where):
    run = _copy(at_300, tmp_path)
    lock = rundir.RunLock(run / where)  # another trainer, as the kernel sees it
    try:
        assert "is in use by another trainer" in _refused_unchanged(run, capsys)
    finally:
        lock.release()


def _truncate_metrics(member: Path) -> str:
    path = member / "metrics.jsonl"
    path.write_bytes(path.read_bytes()[:50])
    return str(path)


def _corrupt_kept(member: Path) -> str:
    """The step-300 checkpoint flex0/seed_0 would go back to."""
    path = member / ".latest-000000" / "agent.npz"
    path.write_bytes(path.read_bytes()[:-10] + b"0123456789")
    return f"checkpoint {member / '.latest-000000'} is corrupt: agent.npz"


def _corrupt_best(member: Path) -> str:
    path = member / "best" / "actor.npz"
    path.write_bytes(b"")
    return f"checkpoint {member / 'best'} is corrupt: actor.npz"


def _edit_config(member: Path) -> str:
    path = member / "config.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), "critic_lr": 0.5}))
    return f"{path} was started with other settings (critic_lr: 0.5 saved"


def _garble_meta(member: Path) -> str:
    path = member / "latest" / "meta.json"
    path.write_text("{")
    return f"member {member}: checkpoint {member / 'latest'} is corrupt"


@pytest.mark.parametrize("damage, member", [(_truncate_metrics, "flex8/seed_1"), (_corrupt_kept, "flex0/seed_0"),
                                            (_corrupt_best, "flex8/seed_0"), (_edit_config, "flex0/seed_1"),
                                            (_garble_meta, "flex8/seed_1")])
def test_a_damaged_member_is_refused_naming_the_file_before_any_member_changes(split, tmp_path, capsys, damage,
                                                                               member):
    run = _copy(split, tmp_path)
    expected = damage(run / member)
    err = _refused_unchanged(run, capsys)
    assert expected in err, err


def _aside(member: Path) -> list[Path]:
    return sorted(member.glob(ASIDE_PREFIX + "*"))


def test_a_run_killed_in_its_first_checkpoint_restarts_saying_so_and_keeps_the_outputs(first_write, cli_reference,
                                                                                        tmp_path):
    run = _copy(first_write, tmp_path)
    before = {m: tree(run / m) for m in ORDER}
    killed = _cli(run, "--resume", kill="step:250")  # restarted, killed before its first checkpoint
    assert killed.returncode == -9
    assert "restarting every member from step 0 (the run was killed while its members wrote their first " \
           "checkpoint, at step 300)" in killed.stderr, killed.stderr
    for m in ORDER:
        (aside,) = _aside(run / m)
        kept = {k: v for k, v in before[m].items() if k not in ("config.json", ".lock")}
        assert {k: v for k, v in tree(aside).items() if k in kept} == kept, m  # every output, byte for byte
    resumed = _cli(run, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    _assert_same_members(cli_reference, run)
    assert not any(_aside(run / m) for m in ORDER)  # removed at the next checkpoint


def test_a_rolled_back_checkpoint_is_kept_until_the_next_one(split, tmp_path):
    run = _copy(split, tmp_path)
    newer = tree(run / "flex0/seed_0/.latest-000001")
    killed = _cli(run, "--resume", kill="step:450")  # back at step 300, killed before the checkpoint at 600
    assert killed.returncode == -9
    assert f"{run / 'flex0/seed_0'}: back to step 300" in killed.stderr, killed.stderr
    (aside,) = _aside(run / "flex0/seed_0")
    assert tree(aside / ".latest-000001") == newer
    assert checkpoint.read_meta(run / "flex0/seed_0", "latest")["step"] == 300
    killed = _cli(run, "--resume", kill="step:650")
    assert killed.returncode == -9
    assert not _aside(run / "flex0/seed_0")
