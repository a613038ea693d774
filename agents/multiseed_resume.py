"""Resuming a multi-seed run as one transaction: every check first, then the changes, each one recoverable.

A multi-seed run (`agents.multiseed`) resumes only with all members at one step. `plan` reads every member
(its directory, `config.json` against the settings given, its `latest/` link and checkpoint generations, the
files of the checkpoint it would resume from, `best/`, `metrics.jsonl`) and decides the step; it changes
nothing, and a member that is missing or damaged is refused there, naming the member and the file. Only then
does `apply` change anything, after logging what it does:

- a member ahead (killed while the members wrote a checkpoint one after another) goes back to the checkpoint it
  kept at the common step (`checkpoint.rollback`); the newer one is moved into the member's `.before-resume-*`
  folder;
- where the run was killed while its members wrote their *first* checkpoint, some members have none: every
  member restarts from step 0 (the documented rule; the steps replay identically), and each member's outputs
  but `config.json` are moved into its `.before-resume-*` folder.

What was moved aside stays until the run's next checkpoint, which every member has written (`discard`
removes it then): until then, a user who stops the resume can put it back by hand.

A member without `latest/` is a member killed before its first write only where that is possible: the others
are all at the run's first checkpoint step and kept nothing older, it has no checkpoint generation of its own
(`.latest-<n>`), no metrics row past that step, and only members after it in the writing order lack one too.
Otherwise its checkpoint was removed, and restarting would throw away every member's work: refused.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from agents import checkpoint
from agents import run_dir as rundir
from agents.config import Config

ASIDE_PREFIX = ".before-resume-"
NOTHING = "(nothing was changed)"


@dataclass
class Plan:
    """What a resume does: the step every member continues from (None: step 0) and the changes to get there.
    `rollbacks`: members going back to their kept checkpoint; `restarts`: members whose outputs are moved aside;
    `fresh`: members whose directory the run had not made yet (it creates them)."""

    target: int | None
    rollbacks: list[Path] = field(default_factory=list)
    restarts: list[Path] = field(default_factory=list)
    fresh: list[Path] = field(default_factory=list)
    reason: str = ""

    def describe(self) -> list[str]:
        """One line per change, said before it is made."""
        lines = [f"{d}: back to step {self.target}, the checkpoint every member has; the newer one is moved to "
                 f"{d}/{ASIDE_PREFIX}* and removed at the run's next checkpoint" for d in self.rollbacks]
        if self.restarts:
            lines.append(f"restarting every member from step 0 ({self.reason}); each member's outputs but "
                         f"{rundir.CONFIG} are moved to its {ASIDE_PREFIX}* folder, removed at the run's next "
                         "checkpoint: " + ", ".join(map(str, self.restarts)))
        return lines


# ---- reading the members -----------------------------------------------------------------------------------

def _generations(directory: Path) -> list[Path]:
    """The member's `latest` checkpoint directories (`.latest-<n>`), oldest first."""
    return checkpoint._generations(directory, "latest")


def _step(directory: Path, target: Path | None = None) -> int | None:
    """The step of the member's latest/ (or of the checkpoint directory `target`); None without a link."""
    if target is None and not os.path.lexists(directory / "latest"):
        return None
    with _naming(directory):
        meta = checkpoint.read_meta(directory, "latest", target)
    try:
        return int(meta["step"])
    except (KeyError, TypeError, ValueError) as e:
        where = target or directory / "latest"
        raise checkpoint.CheckpointError(f"member {directory}: {where / checkpoint.META} holds no step; the "
                                         f"checkpoint is damaged {NOTHING}") from e


@contextlib.contextmanager
def _naming(directory: Path) -> Iterator[None]:
    """Re-raise a refusal of the member's files naming the member and saying nothing was changed."""
    try:
        yield
    except (checkpoint.CheckpointError, rundir.RunDirError) as e:
        message = str(e)
        if not message.startswith("member "):
            message = f"member {directory}: {message}"
        if "nothing was changed" not in message:
            message = f"{message} {NOTHING}"
        raise type(e)(message) from e


def _last_row_step(directory: Path) -> int:
    """The largest step of a metrics row in the member's metrics.jsonl (0 without one)."""
    path = directory / rundir.METRICS
    if not path.is_file():
        return 0
    steps = [row.get("step") for row in rundir.read_rows(path) if isinstance(row, dict)]
    return max((s for s in steps if isinstance(s, int)), default=0)


def _check_member_config(directory: Path, cfg: Config) -> None:
    """RunDirError unless the member's config.json exists and learns as `cfg` (the settings given)."""
    if not directory.is_dir():
        raise rundir.RunDirError(f"member {directory} (level {cfg.flex}, seed {cfg.seed}) is missing: the run's "
                                 f"{rundir.MULTISEED_MANIFEST} lists it and the other members have checkpoints; "
                                 f"restore the directory or start a new --run-dir {NOTHING}")
    with _naming(directory):
        saved = rundir.read_config(directory)
    if saved.env_key() != cfg.env_key():
        raise rundir.RunDirError(f"member {directory} holds a run of {saved.env_key()}, not {cfg.env_key()} "
                                 f"{NOTHING}")
    diff = rundir.config_diff(saved, cfg)
    if diff:
        fields = ", ".join(f"{k}: {a!r} saved, {b!r} given" for k, (a, b) in diff.items())
        raise rundir.RunDirError(f"{directory / rundir.CONFIG} was started with other settings ({fields}); resume "
                                 f"with the same settings {NOTHING}")


def plan(configs: Sequence[Config], directories: Sequence[Path]) -> Plan:
    """Check every member of a multi-seed run for a resume and decide how it resumes; changes nothing.

    `configs` and `directories` are the members' in the order they write their checkpoints. Raises
    RunDirError or CheckpointError naming the member and the file: a member in use by another trainer, a member
    directory or config.json missing where the run has checkpoints, settings other than the saved ones, a
    removed or damaged checkpoint, checkpoints the members cannot be brought to one step from, a damaged
    metrics.jsonl or best/."""
    directories = [Path(d) for d in directories]
    for d in directories:  # a single trainer on a member's directory
        if d.is_dir():
            rundir.RunLock(d).release()
    made = [d for d in directories if (d / rundir.CONFIG).exists()]
    steps = {d: _step(d) for d in made}
    if len(made) < len(directories) and all(s is None for s in steps.values()):
        # Killed before the run had made every member (so before any training): the missing ones start afresh.
        for cfg, d in zip(configs, directories, strict=True):
            if d in made:
                _check_member_config(d, cfg)
        return Plan(None, fresh=[d for d in directories if d not in made])
    for cfg, d in zip(configs, directories, strict=True):
        _check_member_config(d, cfg)  # names a missing member first
    result = _align(configs[0], directories, steps)
    if result.target is not None:
        for cfg, d in zip(configs, directories, strict=True):
            kept = checkpoint.previous(d, "latest") if d in result.rollbacks else None
            with _naming(d):
                rundir.verified_latest(d, cfg, target=kept, load=False)
    return result


def _align(cfg: Config, directories: list[Path], steps: dict[Path, int | None]) -> Plan:
    """The step the members resume from, from their latest steps; raises where they cannot agree."""
    known = sorted({s for s in steps.values() if s is not None})
    if len(known) < len(set(steps.values())) or not known:  # some member has no latest/
        _check_without_latest(cfg, directories, steps)
        restarts = [d for d in directories if [n for n in rundir.outputs(d) if n != rundir.CONFIG]]
        reason = (f"the run was killed while its members wrote their first checkpoint, at step {known[0]}" if known
                  else "no member had written a checkpoint yet")
        return Plan(None, restarts=restarts, reason=reason)
    target = known[0]
    rollbacks = []
    for d, s in steps.items():
        if s == target:
            continue
        kept = checkpoint.previous(d, "latest")
        kept_step = None if kept is None else _step(d, kept)
        if kept_step != target:
            have = "none" if kept is None else f"{kept.name} at step {kept_step}"
            raise checkpoint.CheckpointError(
                f"the members' checkpoints are at steps {known}, and member {d} (at step {s}) kept no checkpoint "
                f"at step {target} to go back to (it kept {have}): they were not written by one multi-seed run, "
                f"or a checkpoint was removed {NOTHING}")
        rollbacks.append(d)
    return Plan(target, rollbacks=rollbacks)


def _check_without_latest(cfg: Config, directories: list[Path], steps: dict[Path, int | None]) -> None:
    """CheckpointError unless every member without latest/ can be a member killed before its first write."""
    known = sorted({s for s in steps.values() if s is not None})
    first = min(cfg.checkpoint_every_steps, cfg.steps)
    ahead = [d for d, s in steps.items() if s is not None and checkpoint.previous(d, "latest") is not None]
    for k, d in enumerate(directories):
        if steps[d] is not None:
            continue
        removed = f"member {d} has no latest/ checkpoint"
        generations = _generations(d)
        if generations:
            found = generations[-1]
            raise checkpoint.CheckpointError(
                f"{removed} link, but its checkpoint {found} (step {_step(d, found)}) is there: the link was "
                f"removed; restore it (ln -s {found.name} {d / 'latest'}) and resume again {NOTHING}")
        later = [e for e in directories[k + 1:] if steps[e] is not None]
        past = _last_row_step(d)
        why = (f"the others are at step {known}, past the run's first checkpoint (step {first})"
               if known and known != [first] else
               f"the others kept an older checkpoint ({', '.join(map(str, ahead))})" if ahead else
               f"it has a {rundir.SUMMARY}" if (d / rundir.SUMMARY).exists() else
               f"its {rundir.METRICS} has rows up to step {past}, past the run's first checkpoint (step {first})"
               if past > first else
               f"members written after it ({', '.join(map(str, later))}) have one" if later else None)
        if why is not None:
            raise checkpoint.CheckpointError(
                f"{removed}, but it must have written one: {why}; its checkpoint was removed, and restarting "
                f"would discard every member's training; restore {d / 'latest'} or start a new --run-dir "
                f"{NOTHING}")


# ---- changing them -------------------------------------------------------------------------------------------

def _aside(directory: Path) -> Path:
    """A new `.before-resume-*` folder in the member's directory."""
    return Path(tempfile.mkdtemp(prefix=ASIDE_PREFIX, dir=directory))


def apply(resume: Plan, log) -> None:
    """Make `resume`'s changes, each logged first; what is removed is moved aside (`discard` removes it)."""
    for line in resume.describe():
        log(line)
    for d in resume.rollbacks:
        checkpoint.rollback(d, "latest", keep_in=_aside(d))
    for d in resume.restarts:
        names = [n for n in rundir.outputs(d) if n != rundir.CONFIG]
        if not names:
            continue
        aside = _aside(d)
        for name in names:
            os.replace(d / name, aside / name)  # a link and its checkpoint directory move together


def discard(directories: Sequence[Path]) -> None:
    """Remove what resumes moved aside in the members' directories (called once every member wrote a newer
    checkpoint)."""
    for d in directories:
        for aside in Path(d).glob(ASIDE_PREFIX + "*"):
            shutil.rmtree(aside, ignore_errors=True)


def align_checkpoints(configs: Sequence[Config], directories: Sequence[Path], log=None) -> int | None:
    """`plan` then `apply`: bring every member to the step all of them can resume from, and return it (None:
    from the start)."""
    resume = plan(configs, directories)
    apply(resume, log or (lambda msg: None))
    return resume.target
