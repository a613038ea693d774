"""The DDPG training loop: K members (seeds, levels; K = 1 is a single run) stepping one vector environment.

Acme-style: reset -> select_action -> step -> observe -> update, for every member at once. The members
(`agents.member.Member`: one run directory each, its replay, random streams, metrics, checkpoints) step the K
simulations of one `flexsuite.vector.VectorEnv`: a `SyncVectorEnv` over the run's own dm_env for a single
run, a `flexsuite.batched.BatchedEnv` for several members (`agents.multiseed`). Acting uses a NumPy forward pass
of each member's actor (one observation at a time: cheaper on a CPU than dispatching a jitted call,
docs/agents.md "Acting on the CPU in NumPy").

The update schedule, one for every mode: every `update_every` (U) steps after heat-up, U updates per member in
one jitted call over the members' stacked state (`lax.map` over them, exactly one member's update each, or
`jax.vmap`), so after t steps exactly t - heatup_steps updates were done, as with the paper's one update per
step (the last partial chunk runs at the end). Heat-up draws uniform random actions, does no update and does
not advance the noise. With `overlap_updates` the call runs while the next chunk's steps are taken (acting with
the actor of the chunk before) and is waited for at the next call, at episode ends and before checkpoints:
all deterministic points, so a run is reproducible and resumes bit for bit. The learner's metrics
(`agents.ddpg.METRICS`) are averaged into each member's train rows; the loop names none.

Checkpoints (`latest/`) hold everything a member depends on (`Member.parts`): networks, targets, optimiser
states, replay, noise state, every RNG, the counters and the byte offset of metrics.jsonl. A vector env that
gives each simulation's whole state (`BatchedEnv`) is checkpointed every `checkpoint_every_steps` steps, mid-
episode included (the state of the episode under way is saved with it); one that does not (`SyncVectorEnv`) at
the first step past each multiple where every member's episode ended (a single run: the first episode end),
from its environments' random states. A resumed run truncates metrics.jsonl to its offset and replays the
same steps, so it ends with the same parameters, bit for bit, as a run that was never killed.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

from agents import checkpoint, ddpg, envs, networks
from agents.config import Config
from agents.faults import NO_FAULTS, Faults
from agents.member import DivergedError, Member, seeds
from agents.resumable import Part
from agents.run_dir import WriteError
from flexsuite.vector import SyncVectorEnv, VectorEnv, saves_mid_episode

__all__ = ["TIMING_FIELDS", "DivergedError", "Trainer", "physics_errors", "run_name", "seeds"]

# The only fields of metrics rows that vary between identical runs.
TIMING_FIELDS = ("steps_per_s", "cpu_steps_per_s", "time_s")
# How one call runs the members' updates: one after another (`lax.map`: each exactly a single run's update) or
# batched (`jax.vmap`: faster on a GPU, rounding differently in the last bit).
SEED_PARALLEL = ("vmap", "loop")


def run_name(cfg: Config) -> str:
    """The default run directory name: <domain>-<task>[-flex<L>-<sensors>[-inputs-<x>]]-<preset>-s<seed>; a run
    trained on levels drawn from `flex_range` (a, b) has flex<a>to<b> for flex<L> (`Config.flex_label`)."""
    parts = [cfg.domain, cfg.task]
    if cfg.suite == "flexsuite":
        parts += [f"flex{cfg.flex_label()}", cfg.sensors]
        if cfg.task_inputs not in (None, "tip"):
            parts.append(f"inputs-{cfg.task_inputs}")
    return "-".join([*parts, cfg.preset, f"s{cfg.seed}"])


def make_update_fn(hp: ddpg.DDPGHyperparams, seed_parallel: str = "loop"):
    """The jitted (stacked state, stacked batches) -> (state, metrics) of K members' U-update chunks (leading
    axis K): `lax.map` over the members ("loop", each exactly the single update) or `vmap` ("vmap")."""
    one = functools.partial(ddpg.update_many, hp=hp)
    if seed_parallel == "vmap":
        return jax.jit(jax.vmap(one), donate_argnums=0)
    if seed_parallel == "loop":
        return jax.jit(lambda state, batches: jax.lax.map(lambda sb: one(*sb), (state, batches)), donate_argnums=0)
    raise ValueError(f"unknown --seed-parallel {seed_parallel!r}; valid: {', '.join(SEED_PARALLEL)}")


def stack_states(trees):
    """K trees of one structure -> one tree of (K, ...) leaves."""
    return jax.tree_util.tree_map(lambda *leaves: jnp.stack(leaves), *trees)


def row(tree, k: int):
    """Member k's slice of a stacked tree."""
    return jax.tree_util.tree_map(lambda leaf: leaf[k], tree)


class Trainer:
    """A single run of `cfg` in `run_dir`: the loop over one member (`agents.multiseed.MultiSeedTrainer` runs
    the same loop over several).

    `env_factory(seed) -> dm_env.Environment` replaces the suite lookup (any dm_env works); `progress` None
    shows a bar on a terminal only; `faults` (agents.faults) is for tests."""

    def __init__(self, cfg: Config, run_dir: Path | str, resume: bool = False, progress: bool | None = None,
                 log=None, env_factory=None, faults: Faults = NO_FAULTS):
        self.make_env = env_factory or (lambda seed: envs.make_env(cfg, seed))
        self.run_dir = Path(run_dir)
        self._setup([cfg], [Path(run_dir)], [resume], progress, log, faults,
                    lambda: SyncVectorEnv([self.make_env(seeds(cfg.seed)["train_env"])], owns=True),
                    lambda _: self.make_env)

    def _setup(self, configs: Sequence[Config], dirs: Sequence[Path], resumes: Sequence[bool],
               progress: bool | None, log, faults: Faults, make_vector_env: Callable[[], VectorEnv],
               env_maker: Callable[[Config], Callable], seed_parallel: str = "loop") -> None:
        """The members of `configs` in `dirs` (each resumed where `resumes` says), stepping the vector env
        `make_vector_env()` makes; `env_maker(cfg)(seed)` makes a member's evaluation environments."""
        self.configs, self.cfg = list(configs), configs[0]
        self.progress, self.faults = progress, faults
        self.log = log or (lambda msg: print(msg, file=sys.stderr))
        self.members: list[Member] = []
        self.env = None
        try:
            self.env = make_vector_env()  # environments first: a bad task or level fails before anything is written
            obs_spec, action_spec = self.env.observation_spec(), self.env.action_spec()
            self.flatten = envs.ObsFlattener(obs_spec)
            self.scale, self.offset = networks.action_scaling(action_spec)
            self._before_members(self.flatten.dim, int(np.prod(action_spec.shape)))
            for cfg, directory, resume in zip(configs, dirs, resumes, strict=True):
                self.members.append(Member(cfg, directory, resume, env_maker(cfg), obs_spec, action_spec,
                                           self.flatten.dim, self.log, faults))
            hp = ddpg.DDPGHyperparams.from_config(self.cfg)
            self.update_fn = make_update_fn(hp, seed_parallel if len(configs) > 1 else "loop")
            self.state = stack_states([m.init_state(hp) for m in self.members])
            self._mid_episode = saves_mid_episode(self.env)
            for k, m in enumerate(self.members):
                if m.latest is not None:
                    m.restore(self._parts(k))
            restored = {m.checkpoint_step is not None for m in self.members}
            if len(restored) > 1 or len({m.counters.step for m in self.members}) > 1:
                raise checkpoint.CheckpointError("the members did not resume at one step: "
                                                 f"{[m.counters.step for m in self.members]}")
        except BaseException:
            self.close()
            raise
        self.restored = restored.pop()
        for k, m in enumerate(self.members):
            m.updates_done = int(self.state.updates[k])
            m.set_actor(row(self.state.actor, k))
        self._pending = None  # (metrics, actor, env step, updates) of the update call in flight

    def _before_members(self, obs_dim: int, act_dim: int) -> None:
        """Called once the environment's sizes are known, before any member's directory is opened."""

    @property
    def step(self) -> int:
        return self.members[0].counters.step

    def close(self) -> None:
        """Let the run directories and the environments go (train() does at its end; the process's death does
        too)."""
        for m in self.members:
            m.close()
        if self.env is not None:
            self.env.close()
            self.env = None

    def policy(self, k: int = 0):
        """Member k's current policy (`agents.policy.Policy`)."""
        return self.members[k].policy(row(self.state.actor, k))

    # ---- checkpoints ----------------------------------------------------------------------------------------
    def _parts(self, k: int) -> list[Part]:
        """Member k's checkpoint parts: its row of the stacked state, its simulation, the rest its own."""
        member, env = self.members[k], self.env

        def set_agent(arrays) -> None:
            restored = checkpoint.arrays_to_tree(arrays, row(self.state, k), "state")
            self.state = jax.tree_util.tree_map(lambda s, r: s.at[k].set(jnp.asarray(r)), self.state, restored)

        agent = Part(("agent",), lambda: checkpoint.tree_to_arrays(row(self.state, k), "state"), set_agent,
                     array=True)
        if self._mid_episode:
            train_env = [Part(("env_row",), lambda: env.simulation_state(k),
                              lambda state: env.set_simulation_state(k, state), array=True),
                         Part(("current_episode",), member.episode_state, member.set_episode_state)]
        else:  # checkpoints fall between episodes: the environment's random states are all it needs
            train_env = [Part(("env_rng", "train"), lambda: envs.get_random_states(env.envs[k]),
                              lambda v: envs.set_random_states(env.envs[k], v))]
        return member.parts(agent, train_env)

    def _checkpoint(self) -> None:
        """Every member's latest/ at this step (`agents.multiseed` keeps each previous one until all wrote)."""
        for k, m in enumerate(self.members):
            m.save_latest(self._parts(k))

    # ---- learning -------------------------------------------------------------------------------------------
    def _updates(self, n: int) -> None:
        """Dispatch n updates of every member in one call (module docstring: overlap_updates)."""
        self._sync()
        batches = [m.sample(n) for m in self.members]
        batch = ddpg.Batch(*(np.stack(leaves) for leaves in zip(*batches, strict=True)))
        self.state, metrics = self.update_fn(self.state, batch)
        self._pending = (metrics, self.state.actor, self.step, n)
        if not self.cfg.overlap_updates:
            self._sync()

    def _sync(self) -> None:
        """Wait for the dispatched updates; each member takes its metrics and acts with its new actor."""
        if self._pending is None:
            return
        metrics, actor, step, n = jax.device_get(self._pending)
        self._pending = None
        for k, m in enumerate(self.members):
            self._as_member(k, m.take_updates, row(metrics, k), row(actor, k), step, n)

    def _as_member(self, k: int, call, *args):
        """call(*args); a DivergedError names the member where there are several."""
        try:
            return call(*args)
        except DivergedError as e:
            if len(self.members) == 1:
                raise
            raise DivergedError(f"{self.members[k].run_dir}: {e}") from e

    # ---- the loop -------------------------------------------------------------------------------------------
    def train(self) -> dict:
        """Train to cfg.steps (from the restored checkpoint, if any), then re-evaluate the best policy;
        summary.json's contents.

        Raises DivergedError (non-finite learning), WriteError or checkpoint.CheckpointWriteError (a file could
        not be written, a full disk, say), each saying which checkpoint is intact; the run dir is let go."""
        return self._train_members()[0]

    def _train_members(self) -> list[dict]:
        """Every member's summary, after training them all (`train`, naming the member of an error)."""
        try:
            summaries = self._train()
        except (WriteError, checkpoint.CheckpointWriteError) as e:
            saved_at = self.members[0].checkpoint_step
            saved = (f"latest/ (env step {saved_at}) is intact" if saved_at is not None
                     else "no checkpoint was written yet")
            raise type(e)(f"{e}; the run stopped at env step {self.step}: {saved}, --resume continues "
                          "from it once the file can be written") from e
        except physics_errors() as e:
            names = {str(k): str(m.run_dir) for k, m in enumerate(self.members)}
            which = "" if len(self.members) == 1 else f"; simulation i is the member {names}"
            raise DivergedError(f"the simulation became invalid at env step {self.step} ({e}{which}); the "
                                "actions were finite, so the physics is unstable at these settings") from e
        finally:
            self.close()
        return summaries

    def _train(self) -> list[dict]:
        cfg, members = self.cfg, self.members
        c = members[0].counters
        every, heat, chunk = cfg.checkpoint_every_steps, cfg.heatup_steps, cfg.update_every
        if not (self.restored and self._mid_episode):  # else the episodes under way were restored
            self._begin(np.arange(len(members)))
        next_ckpt = (c.step // every + 1) * every
        bar = tqdm(total=cfg.steps, initial=c.step, unit="step", dynamic_ncols=True, smoothing=0.1,
                   disable=None if self.progress is None else not self.progress)
        try:
            while not c.done and c.step < cfg.steps:
                actions = np.stack([self._as_member(k, m.select, m.obs) for k, m in enumerate(members)])
                ts = self.env.step(networks.scale_action(actions, self.scale, self.offset))
                next_obs = self.flatten.batch(ts.observation)
                for k, m in enumerate(members):
                    m.record_step(actions[k], ts.reward[k], ts.discount[k], next_obs[k])
                self.faults.point("after_env_step", step=c.step)
                if c.step > heat and (c.step - heat) % chunk == 0:
                    self._updates(chunk)
                bar.update(1)
                ended = np.flatnonzero(ts.last())
                if ended.size:
                    self._end_episodes(ended)
                    bar.set_postfix(eval=_mean_last_eval(members))
                if self._mid_episode:
                    if ended.size:
                        self._begin(ended)
                    if c.step >= next_ckpt:
                        self._sync()
                        self._checkpoint()
                        next_ckpt = (c.step // every + 1) * every
                    continue
                if c.step >= next_ckpt and ended.size == len(members):
                    self._checkpoint()
                    next_ckpt = (c.step // every + 1) * every
                if ended.size and c.step < cfg.steps:
                    self._begin(ended)
            if not c.done:
                owed = max(c.step - heat, 0) % chunk  # the partial chunk since the last multiple of U
                if owed and c.step > heat:
                    self._updates(owed)
                self._sync()
                for k, m in enumerate(members):
                    if cfg.eval_episodes and (owed or m.counters.last_eval_step != c.step):
                        m.evaluate(row(self.state.actor, k))  # the final policy competes for best too
                    m.counters.done = True
                self._checkpoint()
        finally:
            bar.close()
        return [m.finish(row(self.state.actor, k)) for k, m in enumerate(members)]

    def _begin(self, ids: np.ndarray) -> None:
        """The next episode of the members `ids`."""
        first = self.flatten.batch(self.env.reset(ids).observation)
        for j, k in enumerate(ids):
            self.members[k].begin_episode(first[j])

    def _end_episodes(self, ended: np.ndarray) -> None:
        """The members whose episode ended: their rows and the evaluations due (after the updates in flight)."""
        self._sync()
        success = self.env.success()
        for k in ended:
            member = self.members[k]
            if member.end_episode(None if success is None else success[k]):
                member.evaluate(row(self.state.actor, k))


def physics_errors() -> tuple[type[Exception], ...]:
    """dm_control's PhysicsError (an invalid MuJoCo state), as a tuple for `except`."""
    try:
        from dm_control.rl.control import PhysicsError
    except ImportError:  # any dm_env works; only dm_control raises this
        return ()
    return (PhysicsError,)


def _mean_last_eval(members) -> str:
    evals = [m.counters.last_eval for m in members if m.counters.last_eval is not None]
    return f"{np.mean(evals):.1f}" if evals else "-"
