"""Multi-seed training: K independent DDPG runs (seeds, and flexibility levels) in one process.

    flexsuite-train --domain flex_reacher --task stay --seeds 0-19 --steps 100000 --run-dir logs/stay-20
    flexsuite-train --domain flex_reacher --task stay --seeds 0-2 --flex 0-8 --run-dir logs/stay-row
    flexsuite-train --run-dir logs/stay-20 --resume

Each member (one level and seed) is the run `Trainer` would make with that level and seed: the same seeded
streams (`agents.trainer.seeds`), the same update schedule, evaluations, metrics rows, best policy and summary,
written to its own run directory in the single-run layout (`<run>/seed_<k>/`, or `<run>/flex<L>/seed_<k>/` with
several levels). What is shared:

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
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

from agents import checkpoint, ddpg, envs, multiseed_resume, networks
from agents import run_dir as rundir
from agents.cli import MAX_MEMBERS
from agents.config import Config
from agents.faults import NO_FAULTS, Faults
from agents.replay import FIELDS as REPLAY_FIELDS
from agents.resumable import Part
from agents.trainer import DivergedError, Trainer, physics_errors, seeds
from agents.trainer import run_name as trainer_run_name

MANIFEST = rundir.MULTISEED_MANIFEST
# A member's memory besides its replay: its evaluation environments, networks and optimiser states, measured at
# 2.8 MiB (flex_reacher) and 4.5 MiB (flex_ant) with 400-300 networks (RSS of 28 members less that of 4).
MEMBER_BYTES = 5 * 2**20
SEED_PARALLEL = ("vmap", "loop")
# Members may differ only in these Config fields.
MEMBER_FIELDS = ("flex", "seed")


# ---- who the members are ---------------------------------------------------------------------------------------

def member_configs(cfg: Config, seed_list: Sequence[int], levels: Sequence[int]) -> list[Config]:
    """The members' Configs: `cfg` at every (level, seed), levels outermost.

    Raises:
      ValueError: for no seeds or levels, a seed or level given twice, a dm_control task (members are rows of a
        flexsuite batch), `flex_range` or `overlap_updates` (a single run's ways).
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
        raise ValueError("--flex-range trains single runs only: give one --seed and no --seeds (a multi-seed "
                         "run's members are fixed levels, --flex 0-8)")
    if cfg.overlap_updates:
        raise ValueError("--overlap-updates applies to single runs; a multi-seed run updates all members in one "
                         "call already (leave it false)")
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


# ---- one member -------------------------------------------------------------------------------------------------

class _Member(Trainer):
    """A single run's bookkeeping (replay, RNGs, noise, counters, metrics, evaluation, checkpoints, summary)
    whose training environment is row `index` of a shared `BatchedEnv` and whose networks are slice `index`
    of the multi-seed trainer's stacked state (`state` is set from it before anything reads it)."""

    def __init__(self, cfg: Config, run_dir: Path, resume: bool, batch_env, index: int, log, faults: Faults):
        self._batch_env, self._index = batch_env, index
        self.obs: np.ndarray | None = None  # the observation the next action answers
        self.ep_return, self.length, self._wall, self._cpu = 0.0, 0, 0.0, 0.0
        self._t0, self._c0 = time.perf_counter(), time.process_time()
        super().__init__(cfg, run_dir, resume=resume, progress=False, log=log, faults=faults)
        self.restored = self.checkpoint_step is not None
        self.updates_done = int(self.state.updates)

    def _update_count(self) -> int:
        return self.updates_done  # `state` is current only after the trainer's `_pull`

    def _make_train_env(self):
        return None  # the row `index` of the shared batch

    def _train_env_parts(self) -> list[Part]:
        """The batch row's whole simulation state and the episode so far (checkpoints fall mid-episode)."""
        row = self._index
        return [Part(("env_row",), lambda: self._batch_env.simulation_state(row),
                     lambda state: self._batch_env.set_simulation_state(row, state), array=True),
                Part(("current_episode",), self._episode_state, self._set_episode_state)]

    def _episode_state(self) -> dict:
        self._clock()
        return {"obs": self.obs.tolist(), "return": self.ep_return, "length": self.length, "wall_s": self._wall,
                "cpu_s": self._cpu, "loss_sums": self._loss_sums.tolist(), "loss_count": self._loss_count}

    def _set_episode_state(self, value: dict) -> None:
        self.obs = np.asarray(value["obs"], np.float32)
        self.ep_return, self.length = float(value["return"]), int(value["length"])
        self._wall, self._cpu = float(value["wall_s"]), float(value["cpu_s"])
        self._loss_sums, self._loss_count = np.asarray(value["loss_sums"], float), int(value["loss_count"])
        self._t0, self._c0 = time.perf_counter(), time.process_time()

    def _clock(self) -> None:
        now, cpu = time.perf_counter(), time.process_time()
        self._wall += now - self._t0
        self._cpu += cpu - self._c0
        self._t0, self._c0 = now, cpu

    def begin_episode(self, obs: np.ndarray) -> None:
        self.noise.reset()
        self.obs = obs
        self.ep_return, self.length, self._wall, self._cpu = 0.0, 0, 0.0, 0.0
        self._t0, self._c0 = time.perf_counter(), time.process_time()

    def record_step(self, action, reward: float, step_discount: float, next_obs: np.ndarray) -> None:
        self.replay.add(self.obs, action, reward, step_discount, next_obs)
        self.obs = next_obs
        self.ep_return += float(reward)
        self.length += 1
        self.counters.step += 1

    def end_episode(self, success) -> bool:
        """The episode ended: its metrics row; True where an evaluation is due now (as in a single run)."""
        self._clock()
        c = self.counters
        c.elapsed += self._wall
        c.episode += 1
        self._train_row(self.ep_return, self.length, None if success is None else bool(success), self._wall,
                        self._cpu)
        return bool(self.cfg.eval_episodes) and c.episode % self.cfg.eval_every_episodes == 0

    def take_updates(self, metrics, actor, n: int) -> None:
        """The metrics and new actor of this member's `n` updates (NumPy slices of the stacked results)."""
        self._check_finite(metrics, actor, self.counters.step, n)
        self._loss_sums += [metrics["critic_loss"].sum(), metrics["actor_loss"].sum(), metrics["q_mean"].sum()]
        self._loss_count += len(metrics["critic_loss"])
        self.updates_done += n
        self._refresh_actor(actor)


# ---- the trainer -------------------------------------------------------------------------------------------------

def _row(tree, k: int):
    """Member k's slice of a stacked tree."""
    return jax.tree_util.tree_map(lambda leaf: leaf[k], tree)


def stack_states(trees):
    return jax.tree_util.tree_map(lambda *leaves: jnp.stack(leaves), *trees)


def make_multi_update_fn(hp: ddpg.DDPGHyperparams, seed_parallel: str):
    """The jitted (stacked state, stacked batches) -> (state, metrics) of K members' K-update chunks: `vmap`
    over the leading member axis, or `lax.map` (one member after another, each exactly the single update)."""
    one = functools.partial(ddpg.update_many, hp=hp)
    if seed_parallel == "vmap":
        return jax.jit(jax.vmap(one), donate_argnums=0)
    if seed_parallel == "loop":
        return jax.jit(lambda state, batches: jax.lax.map(lambda sb: one(*sb), (state, batches)), donate_argnums=0)
    raise ValueError(f"unknown seed_parallel {seed_parallel!r}; valid: {', '.join(SEED_PARALLEL)}")


class MultiSeedTrainer:
    """K members trained together (module docstring). `configs` are `member_configs`'s; `threads` the batch's
    MuJoCo threads (results do not depend on it); `seed_parallel` "vmap" or "loop"."""

    def __init__(self, configs: Sequence[Config], run_dir: Path | str, resume: bool = False,
                 progress: bool | None = None, log=None, threads: int = 1, seed_parallel: str = "vmap",
                 faults: Faults = NO_FAULTS):
        from flexsuite.batched import BatchedEnv

        if seed_parallel not in SEED_PARALLEL:
            raise ValueError(f"unknown --seed-parallel {seed_parallel!r}; valid: {', '.join(SEED_PARALLEL)}")
        self.configs = list(configs)
        first = self.configs[0]
        differing = {f.name for f in dataclasses.fields(Config) if f.name not in MEMBER_FIELDS
                     and len({json.dumps(getattr(c, f.name), default=str) for c in self.configs}) > 1}
        if differing:
            raise ValueError(f"members may differ only in {', '.join(MEMBER_FIELDS)}; they differ in "
                             f"{', '.join(sorted(differing))}")
        self.run_dir = Path(run_dir)
        self.progress, self.faults = progress, faults
        self.log = log or (lambda msg: print(msg, file=sys.stderr))
        self.seed_parallel = seed_parallel
        levels = list(dict.fromkeys(c.flex for c in self.configs))
        self.dirs = [member_dir(self.run_dir, c, len(levels) > 1) for c in self.configs]
        rundir.check_location(self.run_dir)
        manifest = self._check_manifest(first, levels, resume)
        self.env, self.members, self._lock = None, [], None
        try:
            resume_plan = None
            if resume:  # one multi-seed trainer per run: the run directory's lock, then every check
                self._lock = rundir.RunLock(self.run_dir)
                resume_plan = multiseed_resume.plan(self.configs, self.dirs)
            # Environments and the memory estimate next: a bad task or level, or a run too large for this
            # machine, fails before any directory is written.
            self.env = BatchedEnv(first.domain, first.task, flex=[c.flex for c in self.configs],
                                  sensors=first.sensors, seeds=[seeds(c.seed)["train_env"] for c in self.configs],
                                  threads=threads, **envs.flexsuite_task_options(first))
            obs_dim = envs.ObsFlattener(self.env.observation_spec()).dim
            check_memory(first, len(self.configs), obs_dim, int(np.prod(self.env.action_spec().shape)))
            if resume_plan is None:
                self.run_dir.mkdir(parents=True, exist_ok=True)
                self._lock = rundir.RunLock(self.run_dir)
                self._lock.claim()
                rundir.write_text(self.run_dir / MANIFEST, json.dumps(manifest, indent=1) + "\n")
            else:
                self._lock.claim()  # its pid in .lock, once it owns the run
                multiseed_resume.apply(resume_plan, self.log)
            for k, (cfg, directory) in enumerate(zip(self.configs, self.dirs, strict=True)):
                member_resume = resume and (directory / rundir.CONFIG).exists()
                self.members.append(_Member(cfg, directory, member_resume, self.env, k, self.log, faults))
        except BaseException:
            self.close()
            raise
        restored = {m.restored for m in self.members}
        if len(restored) > 1 or len({m.counters.step for m in self.members}) > 1:
            self.close()
            raise checkpoint.CheckpointError("the members did not resume at one step: "
                                             f"{[m.counters.step for m in self.members]}")
        self.flatten = self.members[0].flatten
        self.scale, self.offset = self.members[0].scale, self.members[0].offset
        self.update_fn = make_multi_update_fn(ddpg.DDPGHyperparams.from_config(first), seed_parallel)
        self.state = stack_states([m.state for m in self.members])

    def _check_manifest(self, first: Config, levels: list[int], resume: bool) -> dict:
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

    @property
    def step(self) -> int:
        return self.members[0].counters.step

    def close(self) -> None:
        for m in self.members:
            m.close()
        if self.env is not None:
            self.env.close()
        if self._lock is not None:
            self._lock.release()

    # ---- the members' slices of the stacked state ---------------------------------------------------------------
    def _pull(self, k: int) -> _Member:
        member = self.members[k]
        member.state = _row(self.state, k)
        return member

    def _updates(self, n: int) -> None:
        cfg = self.configs[0]
        samples = [m.replay.sample(m.replay_rng, cfg.batch_size, n) for m in self.members]
        batch = ddpg.Batch(*(np.stack([s[f] for s in samples]) for f in REPLAY_FIELDS))
        self.state, metrics = self.update_fn(self.state, batch)
        metrics, actor = jax.device_get((metrics, self.state.actor))
        for k, m in enumerate(self.members):
            self._as_member(m, m.take_updates, _row(metrics, k), _row(actor, k), n)

    def _as_member(self, member: _Member, call, *args):
        """call(*args), a DivergedError naming the member."""
        try:
            return call(*args)
        except DivergedError as e:
            raise DivergedError(f"{member.run_dir}: {e}") from e

    def _checkpoint(self) -> None:
        """Every member's latest/ at this step; each keeps its previous one until all have written."""
        for k in range(len(self.members)):
            self._pull(k)._save_latest(keep_previous=True)
        for m in self.members:
            checkpoint.drop_previous(m.run_dir, "latest")
        multiseed_resume.discard(self.dirs)  # what a resume moved aside: every member has a newer checkpoint

    # ---- the loop ------------------------------------------------------------------------------------------------
    def train(self) -> list[dict]:
        """Train every member to cfg.steps (from their common checkpoint, if any), then re-evaluate each member's
        best policy; the members' summaries. Raises as `Trainer.train` does, naming the member."""
        try:
            return self._train()
        except physics_errors() as e:
            names = {str(k): str(m.run_dir) for k, m in enumerate(self.members)}
            raise DivergedError(f"the simulation became invalid at env step {self.step} ({e}; simulation i is "
                                f"the member {names}); the actions were finite, so the physics is unstable at "
                                "these settings") from e
        finally:
            self.close()

    def _train(self) -> list[dict]:
        cfg, members = self.configs[0], self.members
        c = members[0].counters
        if not members[0].restored:
            obs = self.flatten.batch(self.env.reset().observation)
            for k, m in enumerate(members):
                m.begin_episode(obs[k])
        every, heat, k_up = cfg.checkpoint_every_steps, cfg.heatup_steps, cfg.update_every
        next_ckpt = (c.step // every + 1) * every
        bar = tqdm(total=cfg.steps, initial=c.step, unit="step", dynamic_ncols=True, smoothing=0.1,
                   disable=None if self.progress is None else not self.progress)
        try:
            while not c.done and c.step < cfg.steps:
                actions = np.stack([self._as_member(m, m._select, m.obs) for m in members])
                ts = self.env.step(networks.scale_action(actions, self.scale, self.offset))
                next_obs = self.flatten.batch(ts.observation)
                for k, m in enumerate(members):
                    m.record_step(actions[k], ts.reward[k], ts.discount[k], next_obs[k])
                self.faults.point("after_env_step", step=c.step)
                if c.step > heat and (c.step - heat) % k_up == 0:
                    self._updates(k_up)
                bar.update(1)
                ended = np.flatnonzero(ts.last())
                if ended.size:
                    self._end_episodes(ended)
                    bar.set_postfix(eval=_mean_last_eval(members))
                if c.step >= next_ckpt:
                    self._checkpoint()
                    next_ckpt = (c.step // every + 1) * every
            if not c.done:
                owed = members[0]._owed_updates()
                if owed and c.step > heat:
                    self._updates(owed)
                for k, m in enumerate(members):
                    if cfg.eval_episodes and (owed or m.counters.last_eval_step != c.step):
                        self._pull(k)._evaluate()  # the final policy competes for best too
                    m.counters.done = True
                self._checkpoint()
        finally:
            bar.close()
        return [self._pull(k).finish() for k in range(len(members))]

    def _end_episodes(self, ended: np.ndarray) -> None:
        """The members whose episode ended: rows, evaluations, and their next episode's first observation."""
        success = self.env.success()
        for k in ended:
            if self.members[k].end_episode(None if success is None else success[k]):
                self._pull(k)._evaluate()
        first = self.flatten.batch(self.env.reset(ended).observation)
        for j, k in enumerate(ended):
            self.members[k].begin_episode(first[j])


def _mean_last_eval(members) -> str:
    evals = [m.counters.last_eval for m in members if m.counters.last_eval is not None]
    return f"{np.mean(evals):.1f}" if evals else "-"
