"""Multi-seed training: K independent DDPG runs (seeds, and flexibility levels) in one process.

    flexsuite-train --domain flex_reacher --task stay --seeds 0-19 --steps 100000 --run-dir logs/stay-20
    flexsuite-train --domain flex_reacher --task stay --seeds 0-2 --flex 0-8 --run-dir logs/stay-row
    flexsuite-train --run-dir logs/stay-20 --resume

The members are trained by the one loop of `agents.trainer.Trainer` (a single run is its one member); this
module adds the run directory of several. Each member (one level and seed) is the run `Trainer` would make with
that level and seed: the same seeded streams (`agents.member.seeds`), the same update schedule, evaluations,
metrics rows, best policy and summary, written to its own run directory in the single-run layout
(`<run>/seed_<k>/`, or `<run>/flex<L>/seed_<k>/` with several levels). With `flex_range` every member draws its
levels every episode as its single run does (its members differ in the seed only). What is shared:

* the training environments: the K simulations are rows of one `flexsuite.batched.BatchedEnv`, stepped
  together (MuJoCo's threads); a row whose episode ends is reset in the same call, so every member takes one
  environment step per loop iteration and all members' step counters stay equal;
* the updates: every `update_every` steps, one jitted call runs each member's `update_every` updates on its
  own replay samples, the DDPG update `jax.vmap`-ed over the members (``seed_parallel="vmap"``, what pays on a
  GPU) or mapped over them one after another with `jax.lax.map` (``"loop"``), which computes each member
  exactly as a single run does.

Equivalence (tests/test_multiseed.py): with ``"loop"`` member k ends with the parameters, metrics and summary of
the single run of its seed and level, bit for bit; with ``"vmap"`` XLA's batched matrix products round
differently in the last bit (measured 3e-8 to 6e-8 after 50 updates), so the parameters agree to a tolerance
that grows with training (the test's: 1e-4 after a few hundred updates) and long runs drift apart as two
different seeds' runs would not.

Checkpoints: every `checkpoint_every_steps` env steps all members write their `latest/` at the same step,
mid-episode included (the batch row's whole simulation state and the episode so far are in it). Each member
keeps its previous `latest/` until all have written the new one, so a run killed at any moment, even between
two members' writes, resumes: members ahead are rolled back to the step all share. A resume checks every
member before it changes any, and keeps what it moves until the next checkpoint (`agents.multiseed_resume`).
Evaluation and the final re-evaluation run each member's policy on its own composer environments, exactly as
a single run's.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
from collections.abc import Sequence
from pathlib import Path

from agents import checkpoint, envs, multiseed_resume
from agents import run_dir as rundir
from agents.cli import MAX_MEMBERS
from agents.config import MEMBER_FIELDS, Config
from agents.faults import NO_FAULTS, Faults
from agents.trainer import SEED_PARALLEL, Trainer, seeds
from agents.trainer import run_name as trainer_run_name

MANIFEST = rundir.MULTISEED_MANIFEST
# A member's memory besides its replay: its evaluation environments, networks and optimiser states, measured at
# 2.8 MiB (flex_reacher) and 4.5 MiB (flex_ant) with 400-300 networks (RSS of 28 members less that of 4).
MEMBER_BYTES = 5 * 2**20


# ---- who the members are ---------------------------------------------------------------------------------------

def member_configs(cfg: Config, seed_list: Sequence[int], levels: Sequence[int]) -> list[Config]:
    """The members' Configs: `cfg` at every (level, seed), levels outermost.

    Raises:
      ValueError: for no seeds or levels, a seed or level given twice, a dm_control task (members are rows of a
        flexsuite batch), or several levels with `flex_range` (which draws every episode's level).
    """
    for name, values in (("--seeds", seed_list), ("--flex", levels)):
        if not values:
            raise ValueError(f"{name} names no members; give at least one (e.g. {name} 0-2)")
        repeated = sorted({v for v in values if list(values).count(v) > 1})
        if repeated:
            raise ValueError(f"{name} lists {', '.join(map(str, repeated))} more than once; each member is one "
                             f"(level, seed) pair, so give each value once")
    if len(seed_list) * len(levels) > MAX_MEMBERS:
        raise ValueError(f"{len(levels)} levels x {len(seed_list)} seeds make {len(seed_list) * len(levels)} members; "
                         f"a multi-seed run trains at most {MAX_MEMBERS} in one process: split them over several "
                         "runs")
    if cfg.suite != "flexsuite":
        raise ValueError("several seeds in one run step flexsuite tasks (rows of a flexsuite.batched.BatchedEnv); "
                         f"train {cfg.suite} tasks one --seed at a time")
    if cfg.flex_range is not None:
        if list(levels) != [None]:
            raise ValueError("--flex-range draws every episode's level, so it replaces --flex: give several "
                             f"--seeds and no --flex with it (got --flex {','.join(map(str, levels))})")
        return [dataclasses.replace(cfg, seed=int(seed)) for seed in seed_list]
    return [dataclasses.replace(cfg, flex=int(level), seed=int(seed)) for level in levels for seed in seed_list]


def memory_estimate(cfg: Config, members: int, obs_dim: int, act_dim: int) -> int:
    """Bytes `members` members take once their replays are full: `MEMBER_BYTES` each (environments, networks,
    optimiser states; measured) plus the float32 replay of min(replay_size, steps) transitions (observation and
    next observation, action, reward, discount)."""
    capacity = min(cfg.replay_size, max(cfg.steps, 1))
    return members * (MEMBER_BYTES + capacity * (2 * obs_dim + act_dim + 2) * 4)


def available_memory() -> int | None:
    """The memory this machine can give a new process (Linux's MemAvailable), in bytes; None where unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError):
        return None


def check_memory(cfg: Config, members: int, obs_dim: int, act_dim: int, available: int | None = None) -> None:
    """ValueError where the run's members (`memory_estimate`) would not fit in the memory available."""
    need = memory_estimate(cfg, members, obs_dim, act_dim)
    available = available_memory() if available is None else available
    if available is not None and need > available:
        raise ValueError(f"{members} members need about {need / 2**30:.1f} GiB once their replays are full "
                         f"({MEMBER_BYTES / 2**20:.0f} MiB each plus min(--replay-size, --steps) = "
                         f"{min(cfg.replay_size, max(cfg.steps, 1))} transitions of {obs_dim} + {obs_dim} + "
                         f"{act_dim} + 2 float32 values), but {available / 2**30:.1f} GiB are available: train "
                         "fewer members per run or lower --replay-size (nothing was written)")


def member_dir(run_dir: Path | str, cfg: Config, several_levels: bool) -> Path:
    """A member's run directory: `<run>/seed_<k>`, or `<run>/flex<L>/seed_<k>` in a run of several levels."""
    base = Path(run_dir) / f"flex{cfg.flex}" if several_levels else Path(run_dir)
    return base / f"seed_{cfg.seed}"


def run_name(cfg: Config, seed_list: Sequence[int], levels: Sequence[int]) -> str:
    """The default directory of a multi-seed run: the single run's name with the levels and seeds spanned,
    e.g. flex_reacher-stay-flex0-8-angles-paper-s0-19."""
    single = trainer_run_name(dataclasses.replace(cfg, flex=levels[0], seed=seed_list[0]))
    return single.replace(f"flex{levels[0]}-", f"flex{_span(levels)}-", 1).rsplit("-s", 1)[0] + f"-s{_span(seed_list)}"


def _span(values: Sequence[int]) -> str:
    """"0-19" for consecutive integers, else "0_3_7"."""
    values = list(values)
    if len(values) > 1 and values == list(range(values[0], values[0] + len(values))):
        return f"{values[0]}-{values[-1]}"
    return "_".join(map(str, values))


def read_manifest(run_dir: Path | str) -> dict:
    """`<run>/multiseed.json`: {"config": the first member's Config dict, "levels", "seeds", "seed_parallel"};
    RunDirError where it is missing or unreadable."""
    path = Path(run_dir) / MANIFEST
    if not path.is_file():
        raise rundir.RunDirError(f"{run_dir} has no {MANIFEST} (the list of a multi-seed run's members and their "
                                 "settings): not a multi-seed run, or its manifest was removed; restore it "
                                 "(nothing was changed)")
    try:
        manifest = json.loads(path.read_text())
        Config.from_dict(manifest["config"])
        if manifest["seed_parallel"] not in SEED_PARALLEL or not manifest["levels"] or not manifest["seeds"]:
            raise ValueError("bad seed_parallel, levels or seeds")
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise rundir.RunDirError(f"{path} is not a multi-seed run's manifest ({e})") from e
    return manifest


def is_multiseed(run_dir: Path | str) -> bool:
    return (Path(run_dir) / MANIFEST).exists()


# ---- the trainer -------------------------------------------------------------------------------------------------

class MultiSeedTrainer(Trainer):
    """K members trained together by `agents.trainer.Trainer`'s loop (module docstring), over one run directory
    holding theirs. `configs` are `member_configs`'s; `threads` the batch's MuJoCo threads (results do not depend
    on it); `seed_parallel` "vmap" or "loop"."""

    def __init__(self, configs: Sequence[Config], run_dir: Path | str, resume: bool = False,
                 progress: bool | None = None, log=None, threads: int = 1, seed_parallel: str = "vmap",
                 faults: Faults = NO_FAULTS):
        if seed_parallel not in SEED_PARALLEL:
            raise ValueError(f"unknown --seed-parallel {seed_parallel!r}; valid: {', '.join(SEED_PARALLEL)}")
        configs = list(configs)
        first = configs[0]
        differing = {f.name for f in dataclasses.fields(Config) if f.name not in MEMBER_FIELDS
                     and len({json.dumps(getattr(c, f.name), default=str) for c in configs}) > 1}
        if differing:
            raise ValueError(f"members may differ only in {', '.join(MEMBER_FIELDS)}; they differ in "
                             f"{', '.join(sorted(differing))}")
        self.run_dir = Path(run_dir)
        self.seed_parallel = seed_parallel
        self.configs = configs
        levels = list(dict.fromkeys(c.flex for c in configs))
        self.dirs = [member_dir(self.run_dir, c, len(levels) > 1) for c in configs]
        rundir.check_location(self.run_dir)
        self._manifest = self._check_manifest(first, levels, resume)
        self._lock, self._resume_plan = None, None
        if resume:  # one multi-seed trainer per run: the run directory's lock, then every check
            self._lock = rundir.RunLock(self.run_dir)
            try:
                self._resume_plan = multiseed_resume.plan(configs, self.dirs)
            except BaseException:
                self._lock.release()
                raise
        resumes = [resume and (d / rundir.CONFIG).exists() for d in self.dirs]
        self._setup(configs, self.dirs, resumes, progress, log, faults, lambda: _batch(configs, threads),
                    lambda cfg: functools.partial(envs.make_env, cfg), seed_parallel)

    def _before_members(self, obs_dim: int, act_dim: int) -> None:
        """The memory estimate, then the run directory's own files (a resume's changes), before any member's."""
        check_memory(self.cfg, len(self.configs), obs_dim, act_dim)
        if self._resume_plan is None:
            self.run_dir.mkdir(parents=True, exist_ok=True)
            self._lock = rundir.RunLock(self.run_dir)
            self._lock.claim()
            rundir.write_text(self.run_dir / MANIFEST, json.dumps(self._manifest, indent=1) + "\n")
        else:
            self._lock.claim()  # its pid in .lock, once it owns the run
            multiseed_resume.apply(self._resume_plan, self.log)

    def _check_manifest(self, first: Config, levels: list, resume: bool) -> dict:
        """The manifest a fresh run writes (refused where the directory holds a run), or, resuming, the one
        it has (refused for another --seed-parallel)."""
        seed_list = list(dict.fromkeys(c.seed for c in self.configs))
        manifest = {"config": first.to_dict(), "levels": levels, "seeds": seed_list,
                    "seed_parallel": self.seed_parallel}
        if not resume:
            if (self.run_dir / MANIFEST).exists() or any(rundir.outputs(d) for d in self.dirs):
                raise rundir.RunDirError(f"{self.run_dir} already holds a multi-seed run; pass --resume to continue "
                                         "it or choose another --run-dir (nothing was changed)")
            return manifest
        saved = read_manifest(self.run_dir)
        if saved["seed_parallel"] != self.seed_parallel:
            raise rundir.RunDirError(f"{self.run_dir} was started with --seed-parallel {saved['seed_parallel']}; "
                                     "resume it with the same (the two round differently)")
        return saved

    def close(self) -> None:
        super().close()
        if self._lock is not None:
            self._lock.release()

    def _checkpoint(self) -> None:
        """Every member's latest/ at this step; each keeps its previous one until all have written."""
        for k, m in enumerate(self.members):
            m.save_latest(self._parts(k), keep_previous=True)
        for m in self.members:
            checkpoint.drop_previous(m.run_dir, "latest")
        multiseed_resume.discard(self.dirs)  # what a resume moved aside: every member has a newer checkpoint

    def train(self) -> list[dict]:
        """Train every member to cfg.steps (from their common checkpoint, if any), then re-evaluate each member's
        best policy; the members' summaries. Raises as `Trainer.train` does, naming the member."""
        return self._train_members()


def _batch(configs: Sequence[Config], threads: int):
    """The members' training simulations: one `BatchedEnv` row per member, seeded as its single run's."""
    from flexsuite.batched import BatchedEnv

    first = configs[0]
    flex = [c.flex for c in configs] if first.flex_range is None else None
    return BatchedEnv(first.domain, first.task, flex=flex, n=len(configs), sensors=first.sensors,
                      seeds=[seeds(c.seed)["train_env"] for c in configs], threads=threads,
                      **envs.flexsuite_task_options(first),
                      **({} if first.flex_range is None else {"flex_range": tuple(first.flex_range)}))
