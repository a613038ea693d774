"""The run directory: its one reader and writer of config.json, metrics.jsonl and summary.json, its lock, and
the checks that keep a run from being corrupted, mixed with another or overwritten.

A run directory holds `config.json`, `metrics.jsonl`, `summary.json`, the checkpoints `latest/` and `best/`
(symlinks to hidden `.latest-<n>`/`.best-<n>` directories, see `agents.checkpoint`), `recordings/` and `.lock`.
The rules (each refusal is a `RunDirError` or `CheckpointError`, a ValueError, raised before anything is
written):

- one trainer at a time: a trainer holds an exclusive `flock` on the directory itself for its whole life and
  writes its pid to `.lock`; another trainer (or a `--resume`) on the same directory is refused naming that pid.
  The kernel drops the lock when the process dies, SIGKILL included, so a killed run can be resumed at once.
- a directory holding any run output (`outputs`) is never started afresh: only `--resume` continues it;
- `--resume` needs `config.json`, the same settings (the Config fields of role output may differ), and before a
  single step is trained it verifies everything the run depends on: `latest/` (digests, and its saved config
  equal to `config.json`), `best/` where the run saved one (digests, config), and `metrics.jsonl` (at least as long as
  the offset `latest/` was saved at, and that prefix made of exactly the rows the checkpoint counted).
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from agents import checkpoint
from agents.config import OUTPUT_ONLY_FIELDS, Config
from flexsuite import atomic

CONFIG = "config.json"
METRICS = "metrics.jsonl"
SUMMARY = "summary.json"
RECORDINGS = "recordings"
LOCK = ".lock"
MULTISEED_MANIFEST = "multiseed.json"  # agents.multiseed's: a run directory whose members are run directories
CHECKPOINTS = ("latest", "best")
# Everything a trainer writes into a run directory (besides `.lock`): a directory holding any of these holds
# (part of) a run.
OUTPUTS = (CONFIG, METRICS, SUMMARY, *CHECKPOINTS, RECORDINGS)
ROW_KINDS = ("train", "eval")


class RunDirError(ValueError):
    """A run directory that cannot be used as asked (another task's, in use, damaged, or existing without
    --resume)."""


class WriteError(RunDirError):
    """A file of the run could not be written (a full disk, say); what was saved before is intact."""


def outputs(run_dir: Path | str) -> list[str]:
    """The names of the run outputs `run_dir` holds (OUTPUTS, hidden checkpoint directories, leftovers of a
    killed write), in a stable order; [] for a directory without any, or a path that is not a directory."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        return []
    found = [n for n in OUTPUTS if os.path.lexists(run_dir / n)]
    hidden = tuple(f".{c}-" for c in CHECKPOINTS) + tuple(f".{c}.tmp-" for c in CHECKPOINTS)
    written = tuple(f".{n}." for n in (CONFIG, METRICS, SUMMARY))  # `atomic.replacing`'s temporary files
    found += sorted(p.name for p in run_dir.iterdir()
                    if p.name.startswith(hidden) or (p.name.startswith(written) and atomic.is_temporary(p.name))
                    or p.name in (CONFIG + ".tmp", SUMMARY + ".tmp"))  # (the fixed names of earlier versions)
    return found


def check_location(run_dir: Path | str) -> None:
    """RunDirError unless `run_dir` is a directory or can be made one: not a file, not under a file, under a
    writable directory. Creates nothing."""
    run_dir = Path(run_dir)
    parts = run_dir.absolute().parts
    for k, part in enumerate(parts):
        before = Path(*parts[:k])
        if part == ".." and not before.is_dir():
            raise RunDirError(f"--run-dir {run_dir}: {before} does not exist, so the '..' after it leads nowhere; "
                              "give the path without '..'")
    if os.path.lexists(run_dir):
        if not run_dir.is_dir():
            raise RunDirError(f"--run-dir {run_dir} exists and is not a directory; choose a directory")
        probe = run_dir
    else:
        probe = next(p for p in run_dir.absolute().parents if os.path.lexists(p))
        if not probe.is_dir():
            raise RunDirError(f"--run-dir {run_dir} lies under {probe}, which is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise RunDirError(f"--run-dir {run_dir}: {probe} is not writable")


# ---- reading ---------------------------------------------------------------------------------------------------

def read_config(run_dir: Path | str) -> Config:
    """The Config in `run_dir/config.json`; RunDirError naming the problem (no such directory, no config.json,
    a config that does not parse or holds a bad value)."""
    run_dir = Path(run_dir)
    if not run_dir.exists():
        raise RunDirError(f"run dir {run_dir} does not exist (no {CONFIG}: not a training run)")
    if not run_dir.is_dir():
        raise RunDirError(f"run dir {run_dir} is not a directory")
    path = run_dir / CONFIG
    if not path.exists() and (run_dir / MULTISEED_MANIFEST).exists():
        members = _member_runs(run_dir)
        shown = ", ".join(members[:4]) + (f" and {len(members) - 4} more" if len(members) > 4 else "")
        raise RunDirError(f"{run_dir} is a multi-seed run ({MULTISEED_MANIFEST}) of {len(members)} members, each a "
                          f"training run of its own: {shown}; give one member's directory"
                          + (f", e.g. {members[0]}" if members else ""))
    members = [] if path.exists() else _member_runs(run_dir)
    if members:
        raise RunDirError(f"{run_dir} has no {CONFIG} but holds runs in {', '.join(members[:4])}"
                          f"{' and more' if len(members) > 4 else ''}: a multi-seed run whose {MULTISEED_MANIFEST} "
                          f"was removed? Restore it to resume the run, or give one run's directory (nothing was "
                          "changed)")
    if not path.exists():
        found = outputs(run_dir)
        what = f" (it holds {', '.join(found)}: a run whose {CONFIG} was removed?)" if found else ""
        raise RunDirError(f"{run_dir} has no {CONFIG}: not a training run{what}; flexsuite-train writes one "
                          "(nothing was changed)")
    try:
        return Config.from_dict(json.loads(path.read_text()))
    except (OSError, ValueError, TypeError) as e:
        raise RunDirError(f"{path} is not a valid config ({e})") from e


def _member_runs(run_dir: Path) -> list[str]:
    """The run directories one or two levels below `run_dir` (a multi-seed run's `seed_<k>` or
    `flex<L>/seed_<k>`)."""
    found = [*run_dir.glob(f"*/{CONFIG}"), *run_dir.glob(f"*/*/{CONFIG}")]
    return sorted(str(p.parent) for p in found)


def config_diff(a: Config, b: Config) -> dict[str, tuple]:
    """{field: (a's value, b's value)} for the fields that change learning (not OUTPUT_ONLY_FIELDS)."""
    return {k: (v, getattr(b, k)) for k, v in a.to_dict().items()
            if k not in OUTPUT_ONLY_FIELDS and v != getattr(b, k)}


def read_rows(path: Path | str) -> list[dict]:
    """The rows of a metrics.jsonl, skipping a last line cut short by a kill."""
    rows = []
    for line in Path(path).read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except ValueError:
            continue
    return rows


def had_checkpoint(run_dir: Path | str, every: int) -> bool:
    """True if the run must have written a latest checkpoint: it finished (summary.json), or metrics.jsonl has a
    training episode at step >= `every` followed by a later episode (the checkpoint is saved between them)."""
    run_dir = Path(run_dir)
    if (run_dir / SUMMARY).exists():
        return True
    metrics = run_dir / METRICS
    if not metrics.exists():
        return False
    first_due = None  # the episode at whose end the first checkpoint was due
    for row in read_rows(metrics):
        if row.get("kind") != "train":
            continue
        if first_due is not None and row["episode"] > first_due:
            return True
        if first_due is None and row["step"] >= every:
            first_due = row["episode"]
    return False


def check_metrics(run_dir: Path | str, meta: dict, name: str = "latest/") -> None:
    """RunDirError unless metrics.jsonl holds, in its first `meta["metrics_offset"]` bytes, exactly the rows
    the checkpoint `name` with `meta` counted (one train row per episode, one eval row per evaluation)."""
    path = Path(run_dir) / METRICS
    offset, step = meta["metrics_offset"], meta["step"]
    saved_at = f"{name} (step {step}) was saved after its first {offset} bytes"
    if not path.is_file():
        raise RunDirError(f"{path} is missing, but {saved_at}: resuming would lose the rows before the "
                          "checkpoint; restore the file or choose another --run-dir (nothing was changed)")
    size = path.stat().st_size
    if size < offset:
        raise RunDirError(f"{path} is {size} bytes, but {saved_at}: it was truncated or replaced; restore it or "
                          "choose another --run-dir (nothing was changed)")
    with open(path, "rb") as f:
        prefix = f.read(offset)
    lines = prefix.split(b"\n")
    if lines[-1]:
        raise RunDirError(f"{path}: {saved_at}, but byte {offset} is not at a line end: the file was edited; "
                          "restore it (nothing was changed)")
    kinds = []
    for number, line in enumerate(lines[:-1], start=1):
        try:
            row = json.loads(line)
        except ValueError:
            row = None
        if not isinstance(row, dict) or row.get("kind") not in ROW_KINDS:
            raise RunDirError(f"{path} line {number} is not a metrics row (a JSON object of kind "
                              f"{' or '.join(ROW_KINDS)}): the file was edited or damaged; restore it "
                              "(nothing was changed)")
        kinds.append(row["kind"])
    counted = (kinds.count("train"), kinds.count("eval"))
    if counted != (meta["episode"], meta["evals"]):
        raise RunDirError(f"{path} holds {counted[0]} training episodes and {counted[1]} evaluations before "
                          f"byte {offset}, but {name} (step {step}) counted {meta['episode']} and {meta['evals']}: "
                          "the file was edited or belongs to another run; restore it (nothing was changed)")


def _check_saved_config(meta_path: Path, meta: dict, cfg: Config, config_path: Path) -> None:
    """CheckpointError unless the checkpoint config saved in `meta_path` learns the same as `cfg` (read from
    `config_path`)."""
    try:
        saved = Config.from_dict(meta["config"])
    except (KeyError, ValueError, TypeError) as e:
        raise checkpoint.CheckpointError(f"{meta_path} holds no valid config ({e}); nothing was changed") from e
    diff = config_diff(cfg, saved)
    if diff:
        fields = ", ".join(f"{k}: {a!r} in {CONFIG}, {b!r} in the checkpoint" for k, (a, b) in diff.items())
        raise checkpoint.CheckpointError(
            f"{config_path} does not match the settings saved in {meta_path} ({fields}): {CONFIG} was "
            f"edited; restore it (nothing was changed)")


def verified_latest(run_dir: Path | str, cfg: Config, target: Path | None = None,
                    load: bool = True) -> tuple[dict, dict] | None:
    """(arrays, meta) of `latest/` (or of the hidden checkpoint directory `target` a resume will go back to),
    after checking everything a resume depends on against `cfg` (the run's config.json): the checkpoint's
    files and settings, best/ where the run saved one, metrics.jsonl. None where there is no latest/ and the
    run cannot have written one (it restarts from step 0). `load` False checks the digests without loading
    the arrays ({} for them). Raises, naming the file."""
    run_dir = Path(run_dir)
    if target is None and not os.path.lexists(run_dir / "latest"):
        if had_checkpoint(run_dir, cfg.checkpoint_every_steps):
            raise checkpoint.CheckpointError(
                f"{run_dir} has no latest/ checkpoint, but its {SUMMARY} or {METRICS} show it wrote one: "
                "restarting would overwrite them; choose another --run-dir (nothing was changed)")
        return None
    arrays, meta = checkpoint.read(run_dir, "latest", target, load=load)
    where = target if target is not None else run_dir / "latest"
    _check_saved_config(where / checkpoint.META, meta, cfg, run_dir / CONFIG)
    check_metrics(run_dir, meta, where.name if target is not None else "latest/")
    if meta.get("best_step") is not None or os.path.lexists(run_dir / "best"):
        try:
            best_meta = checkpoint.read(run_dir, "best", load=load)[1]
        except checkpoint.CheckpointError as e:
            raise checkpoint.CheckpointError(
                f"{e}; latest/ (step {meta['step']}) records a best policy saved at step {meta.get('best_step')}, "
                "which the run's end re-evaluates: restore best/ or choose another --run-dir (nothing was "
                "changed)") from e
        _check_saved_config(run_dir / "best" / checkpoint.META, best_meta, cfg, run_dir / CONFIG)
        if (best_meta.get("obs_dim"), best_meta.get("act_dim")) != (meta.get("obs_dim"), meta.get("act_dim")):
            raise checkpoint.CheckpointError(f"{run_dir / 'best'} holds a policy for other observation/action "
                                             "sizes than latest/: from another run (nothing was changed)")
    return arrays, meta


# ---- the lock --------------------------------------------------------------------------------------------------

class RunLock:
    """An exclusive `flock` on the run directory itself, held until `release()` or the process's death.

    Locking the directory (not a file in it) means a refused trainer creates nothing; the owner writes its pid
    to `.lock` once it owns the directory, so the refusal can name it."""

    def __init__(self, run_dir: Path | str):
        self.run_dir = Path(run_dir)
        self._fd: int | None = os.open(self.run_dir, os.O_RDONLY | os.O_DIRECTORY)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            os.close(self._fd)
            self._fd = None
            if e.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise RunDirError(f"cannot lock {self.run_dir}: {e.strerror}") from e
            raise RunDirError(f"{self.run_dir} is in use by another trainer (pid {self.owner()}, from "
                              f"{self.run_dir / LOCK}); wait for it to end or stop it (nothing was changed)") from e

    def owner(self) -> str:
        try:
            return atomic.read_text_no_follow(self.run_dir / LOCK).strip()[:20] or "unknown"
        except OSError:  # missing, or a link (never followed)
            return "unknown"

    def claim(self) -> None:
        """Write this process's pid to `.lock` (informational: the lock is the flock), replacing the file by a
        rename (a link planted there is replaced, never written through)."""
        write_text(self.run_dir / LOCK, f"{os.getpid()}\n")

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor drops the flock
            self._fd = None

    def __del__(self):
        self.release()


# ---- writing ---------------------------------------------------------------------------------------------------

def _write_bytes(f, data: bytes) -> None:
    """The one place run files are written (tests make it fail as a full disk would)."""
    f.write(data)


def _write_error(path: Path, e: OSError) -> WriteError:
    hint = " (the disk is full)" if e.errno == errno.ENOSPC else ""
    return WriteError(f"cannot write {path}: {e.strerror or e}{hint}")


def write_text(path: Path | str, text: str) -> None:
    """Atomically replace `path` with `text` (`flexsuite.atomic.replacing`: a new temporary file, fsynced, then
    renamed; a link at `path` is replaced, not followed); WriteError if it cannot be written, the old file
    intact."""
    path = Path(path)
    try:
        with atomic.replacing(path) as f:
            _write_bytes(f, text.encode())
    except OSError as e:
        raise _write_error(path, e) from e


def write_json(path: Path | str, obj) -> None:
    write_text(path, json.dumps(obj, indent=2) + "\n")


def append_row(path: Path | str, row: dict) -> None:
    """Append one metrics row (a JSON line); WriteError if it cannot be written (a resume drops a partial
    line: it truncates the file to the offset its checkpoint saved)."""
    path = Path(path)
    try:
        with atomic.open_append(path) as f:  # never through a link
            _write_bytes(f, (json.dumps(row) + "\n").encode())
    except OSError as e:
        raise _write_error(path, e) from e


def truncate(path: Path | str, size: int) -> None:
    """Cut `path` to `size` bytes; it must be at least that long (`check_metrics`): never padded."""
    path = Path(path)
    if path.stat().st_size < size:
        raise RunDirError(f"{path} is shorter than {size} bytes; it is never padded (nothing was changed)")
    try:
        fd = os.open(path, os.O_RDWR | os.O_NOFOLLOW | os.O_CLOEXEC)
        try:
            os.ftruncate(fd, size)
        finally:
            os.close(fd)
    except OSError as e:
        raise _write_error(path, e) from e


# ---- opening a run directory for training ------------------------------------------------------------------

@dataclass
class OpenRun:
    """A run directory a trainer owns: its lock and, when resuming, the verified latest checkpoint."""

    lock: RunLock
    latest: tuple[dict, dict] | None = None
    created: list[Path] = field(default_factory=list)

    def release(self) -> None:
        self.lock.release()


def _make_dirs(run_dir: Path) -> list[Path]:
    """Create `run_dir` and its missing parents; the directories it created (to remove on a refusal)."""
    missing = []
    p = run_dir.absolute()
    while not os.path.lexists(p):
        missing.append(p)
        p = p.parent
    created = []
    try:
        for d in reversed(missing):
            d.mkdir()
            created.append(d)
    except OSError as e:
        _remove_dirs(created)
        raise RunDirError(f"cannot create run dir {run_dir}: {e.strerror or e}") from e
    return created


def _remove_dirs(created: list[Path]) -> None:
    for d in reversed(created):
        try:
            d.rmdir()  # only while still empty
        except OSError:
            break


def open_run(run_dir: Path | str, cfg: Config, resume: bool, log=None) -> OpenRun:
    """Lock `run_dir` for a trainer of `cfg` and check it: a fresh directory gets config.json; with `resume`,
    the run's config.json must match `cfg` and everything it depends on must verify (`verified_latest`).
    Raises RunDirError/CheckpointError (nothing written, no directory left behind) otherwise."""
    run_dir = Path(run_dir)
    check_location(run_dir)
    created = _make_dirs(run_dir)
    try:
        lock = RunLock(run_dir)
        try:
            latest = _check(run_dir, cfg, resume, log)
            lock.claim()
        except BaseException:
            lock.release()
            raise
    except BaseException:
        _remove_dirs(created)
        raise
    return OpenRun(lock, latest, created)


def _check(run_dir: Path, cfg: Config, resume: bool, log) -> tuple[dict, dict] | None:
    found = outputs(run_dir)
    if not resume:
        if found:
            raise RunDirError(f"{run_dir} already holds run output ({', '.join(found)}); pass --resume to "
                              "continue it or choose another --run-dir (nothing was changed)")
        write_text(run_dir / CONFIG, cfg.to_json())
        return None
    saved = read_config(run_dir)
    if saved.env_key() != cfg.env_key():
        raise RunDirError(f"{run_dir} holds a run of {saved.env_key()}, not {cfg.env_key()}; "
                          "choose another --run-dir (nothing was changed)")
    diff = config_diff(saved, cfg)
    if diff:
        raise RunDirError(f"{run_dir} was started with other settings {diff} (saved, given); resume with "
                          "the same settings (nothing was changed)")
    latest = verified_latest(run_dir, saved)
    if latest is None and log is not None:
        log(f"{run_dir} has no checkpoint yet: starting from step 0")
    return latest



def prepare_run_dir(run_dir: Path | str, cfg: Config, resume: bool) -> bool:
    """Check (and for a fresh run create) the run dir for cfg, as a trainer would, then let it go; True if
    there is a checkpoint to resume (`open_run`)."""
    opened = open_run(run_dir, cfg, resume)
    opened.release()
    return opened.latest is not None
