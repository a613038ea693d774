"""No writer follows a planted symlink, and none uses a fixed temporary name (flexsuite.atomic): a link at the
destination, or at any name a writer's temporary file could be guessed to have, leaves the link's target (the
"victim", any file the user can write) byte for byte as it was; concurrent writers of one table never collide;
and no module of the toolkit writes a file by any other way."""

from __future__ import annotations

import multiprocessing
import os
import re
from pathlib import Path

import numpy as np
import pytest

from agents import checkpoint
from agents import run_dir as rundir
from agents.config import make_config
from analysis import rollouts_io
from analysis.experiments import cli as experiment_cli
from analysis.experiments import figures, layout, tables
from analysis.experiments.sweep import build_sweep
from analysis.mi.csv_table import write_csv
from analysis.rollouts import Rollouts
from flexsuite import atomic

ROOT = Path(__file__).resolve().parents[1]
VICTIM = b"the victim's own bytes\n"


@pytest.fixture
def victim(tmp_path) -> Path:
    path = tmp_path / "elsewhere" / "victim.txt"
    path.parent.mkdir()
    path.write_bytes(VICTIM)
    return path


def _plant(path: Path, victim: Path) -> list[Path]:
    """Links to `victim` at `path` and at every temporary name a writer of `path` could be guessed to use."""
    path.parent.mkdir(parents=True, exist_ok=True)
    names = [path.name, f"{path.name}.tmp", f".{path.name}.tmp", f".{path.name}.tmp-{os.getpid()}",
             f"{path.name}.tmp-{os.getpid()}"]
    links = [path.with_name(n) for n in names]
    for link in links:
        link.symlink_to(victim)
    return links


def _untouched(victim: Path, path: Path) -> None:
    assert victim.read_bytes() == VICTIM, "the victim was written through a link"
    assert not path.is_symlink() and path.is_file(), f"{path} is not the new file"
    assert path.read_bytes() != VICTIM


def _empty_rollouts() -> Rollouts:
    return Rollouts(observations={"joints": np.zeros((3, 2))}, positions={"tip": np.zeros((3, 2))},
                    reward=np.zeros(3), episode=np.zeros(3, int), step=np.arange(3),
                    meta={"domain": "flex_reacher", "end_effector": "tip"})


def _figure(path: Path) -> None:
    fig = figures.pyplot().figure()
    fig.gca().plot([0, 1], [1, 0])
    figures._finish(fig, path)  # what every figure of the experiments ends with


# (name, the file written, how) for each writer; `root` is an empty folder.
WRITERS = {
    "atomic.write_text": ("a.txt", lambda root, path: atomic.write_text(path, "new\n")),
    "config.json": ("run/config.json", lambda root, path: rundir.write_text(path, "{}\n")),
    "summary.json": ("run/summary.json", lambda root, path: rundir.write_json(path, {"steps": 1})),
    "multiseed.json / definition.json / results": ("r/x.json", lambda root, path: layout.write_json_atomic(path, {})),
    "exp1.csv": ("exp1-ci/exp1.csv", lambda root, path: tables.write_tables(build_sweep("exp1", "ci"), root)),
    "exp1_aggregate.csv": ("exp1-ci/exp1_aggregate.csv",
                           lambda root, path: tables.write_tables(build_sweep("exp1", "ci"), root)),
    "report-ci.md": ("report-ci.md", lambda root, path: experiment_cli.main(
        ["report", "exp1", "exp2", "--scale", "ci", "--root", str(root)])),
    "performance.png": ("exp1-ci/performance.png", lambda root, path: _figure(path)),
    "information / mi csv": ("info.csv", lambda root, path: write_csv([], str(path))),
    "rollouts": ("rollouts.npz", lambda root, path: rollouts_io.save_rollouts(_empty_rollouts(), path,
                                                                            overwrite=True)),
}


@pytest.mark.parametrize("name", WRITERS)
def test_a_link_at_the_destination_or_a_temporary_name_is_never_written_through(tmp_path, victim, name):
    relative, write = WRITERS[name]
    root = tmp_path / "root"
    path = root / relative
    if name in ("exp1.csv", "exp1_aggregate.csv", "performance.png"):
        path = build_sweep("exp1", "ci").folder(root) / Path(relative).name
    links = _plant(path, victim)
    write(root, path)
    _untouched(victim, path)
    for link in links[1:]:  # the planted temporary names are left alone: never opened, never replaced
        assert link.is_symlink() and link.resolve() == victim.resolve()
    assert not [p for p in path.parent.iterdir() if atomic.is_temporary(p.name) and not p.is_symlink()]


def test_a_fresh_run_directory_replaces_a_planted_lock_and_config(tmp_path, victim):
    """`.lock` (the pid) and the temporary names of earlier versions planted before the trainer's first run."""
    run = tmp_path / "run"
    run.mkdir()
    for name in (".lock", ".lock.tmp", f".lock.tmp-{os.getpid()}"):
        (run / name).symlink_to(victim)
    cfg = make_config("paper", domain="flex_reacher", task="stay", steps=10)
    opened = rundir.open_run(run, cfg, resume=False)
    try:
        _untouched(victim, run / ".lock")
        assert (run / ".lock").read_text() == f"{os.getpid()}\n"
        _untouched(victim, run / "config.json")
    finally:
        opened.release()


def test_the_lock_owner_is_never_read_through_a_link(tmp_path, victim):
    run = tmp_path / "run"
    run.mkdir()
    (run / ".lock").symlink_to(victim)
    lock = rundir.RunLock(run)
    try:
        assert lock.owner() == "unknown"  # not the victim's bytes in an error message
    finally:
        lock.release()


def test_metrics_are_never_appended_or_truncated_through_a_link(tmp_path, victim):
    metrics = tmp_path / "metrics.jsonl"
    metrics.symlink_to(victim)
    with pytest.raises(rundir.WriteError, match="cannot write"):
        rundir.append_row(metrics, {"kind": "train"})
    with pytest.raises(rundir.WriteError, match="cannot write"):
        rundir.truncate(metrics, 3)
    assert victim.read_bytes() == VICTIM


def test_a_recording_is_never_written_through_a_link(tmp_path, victim):
    from flexsuite.recording.errors import RecordingError
    from flexsuite.recording.viewer import check_writable

    link = tmp_path / "episode.rrd"
    link.symlink_to(victim)
    with pytest.raises(RecordingError, match="it is a symbolic link"):
        check_writable(link)
    assert victim.read_bytes() == VICTIM


def test_a_checkpoint_never_writes_into_a_planted_directory_link(tmp_path):
    """`.latest-000000` is the name the first checkpoint's directory will take: a link there to another
    directory is replaced, and that directory keeps its files."""
    run, elsewhere = tmp_path / "run", tmp_path / "elsewhere"
    run.mkdir()
    elsewhere.mkdir()
    (elsewhere / "keep.txt").write_bytes(VICTIM)
    for name in (".latest-000000", f".latest.tmp-{os.getpid()}", f".latest.tmp-link-{os.getpid()}"):
        (run / name).symlink_to(elsewhere, target_is_directory=True)
    checkpoint.write(run, "latest", {"agent": {"w": np.arange(3.0)}}, {"step": 1})
    assert sorted(p.name for p in elsewhere.iterdir()) == ["keep.txt"]
    assert (elsewhere / "keep.txt").read_bytes() == VICTIM
    arrays, meta = checkpoint.read(run, "latest")
    assert meta["step"] == 1 and np.array_equal(arrays["agent"]["w"], np.arange(3.0))
    assert not (run / ".latest-000000").is_symlink()


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "table.csv"
    path.write_text("old\n")
    with pytest.raises(RuntimeError), atomic.replacing(path, "w") as f:
        f.write("half")
        raise RuntimeError("killed")
    assert path.read_text() == "old\n" and sorted(p.name for p in tmp_path.iterdir()) == ["table.csv"]


def test_a_written_file_has_the_permissions_open_gives(tmp_path):
    atomic.write_text(tmp_path / "a.txt", "x")
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o666 & ~atomic.umask()


def _write_tables_many(root: str, times: int, errors) -> None:
    sweep = build_sweep("exp1", "ci")
    for _ in range(times):
        try:
            tables.write_tables(sweep, Path(root))
        except Exception as e:  # counted and reported by the test
            errors.put(repr(e))


def test_concurrent_write_tables_never_collide(tmp_path):
    """Three processes writing one experiment's tables 100 times each (a fixed temporary name made 122 of 900
    calls fail with FileNotFoundError)."""
    context = multiprocessing.get_context("spawn")
    errors = context.Queue()
    workers = [context.Process(target=_write_tables_many, args=(str(tmp_path), 100, errors)) for _ in range(3)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    assert [w.exitcode for w in workers] == [0, 0, 0]
    found = []
    while not errors.empty():
        found.append(errors.get())
    assert found == []
    folder = build_sweep("exp1", "ci").folder(tmp_path)
    assert sorted(p.name for p in folder.iterdir()) == ["exp1.csv", "exp1_aggregate.csv"]
    assert tables.read_csv(folder / "exp1.csv") == []


# Ways of writing a file other than flexsuite.atomic; every writer of the toolkit goes through it.
BYPASSES = [
    (re.compile(r"\bopen\([^)]*,\s*[\"'][wax]b?\+?[\"']"), "open() for writing"),
    (re.compile(r"(?<!atomic)\.savefig\("), "savefig() to a path"),
    (re.compile(r"(?<!atomic)(?<!rundir)\.write_(text|bytes)\("), "Path.write_text/write_bytes"),
    (re.compile(r"\bnp\.save(z|z_compressed|txt)?\((?!f\b)"), "np.save*() to a path"),
    (re.compile(r"\bjson\.dump\("), "json.dump() to a file"),
]
# The module that implements the writes, and a benchmark whose files live in its own private temporary folder.
EXEMPT = {"flexsuite/atomic.py", "benchmarks/infotheory_ref.py"}


def test_no_module_writes_a_file_but_through_flexsuite_atomic():
    found = []
    for package in ("agents", "analysis", "flexsuite", "benchmarks"):
        for path in sorted((ROOT / package).rglob("*.py")):
            relative = str(path.relative_to(ROOT))
            if relative in EXEMPT:
                continue
            for number, line in enumerate(path.read_text().splitlines(), start=1):
                for pattern, what in BYPASSES:
                    if pattern.search(line.split("#")[0]):
                        found.append(f"{relative}:{number}: {what}: {line.strip()}")
    assert found == []
