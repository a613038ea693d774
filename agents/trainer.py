"""The DDPG training loop over any dm_env.Environment: acting, chunked updates, evaluation, checkpoints, resume.

Acme-style: reset -> select_action -> step -> observe -> update. Acting uses a NumPy forward pass of the actor
(one observation at a time: cheaper on a CPU than dispatching a jitted call, docs/agents.md "Acting on the CPU
in NumPy"). Updates run in chunks: every `update_every` (K) steps after heat-up, K updates in one jitted
`lax.scan` call, so after t steps exactly t - heatup_steps updates were done, as with the paper's one update per
step (the last partial chunk runs at the end). Heat-up draws uniform random actions, does no update and does
not advance the noise.

Checkpoints (`latest/`) are written at episode ends and hold everything the run depends on (`Trainer._parts`,
one list that saving and restoring both read): networks, targets, optimiser states, replay, noise state, every
RNG (agent and environments), the counters (`TrainerState`) and the byte offset of metrics.jsonl. A resumed run
truncates metrics.jsonl to that offset and replays the same steps, so it ends with the same parameters, bit for
bit, as a run that was never killed. The run directory's files are read and written by `agents.run_dir`, the
checkpoints by `agents.checkpoint`.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import jax
import numpy as np
from tqdm import tqdm

from agents import checkpoint, ddpg, envs, networks, resumable
from agents import run_dir as rundir
from agents.config import Config
from agents.eval_recording import evaluation_recorder
from agents.faults import NO_FAULTS, Faults
from agents.noise import make_noise
from agents.policy import Policy, episode_success, evaluate, load_policy
from agents.replay import Replay
from agents.resumable import Part, TrainerState
from agents.run_dir import WriteError

# The only fields of metrics rows that vary between identical runs.
TIMING_FIELDS = ("steps_per_s", "cpu_steps_per_s", "time_s")
SEED_STREAMS = ("init", "act", "noise", "replay", "train_env", "eval_env", "final_env")


def seeds(seed: int) -> dict[str, int]:
    """Independent streams from one seed: agent init, actions, noise, replay, train/eval/final environments."""
    children = np.random.SeedSequence(seed).spawn(len(SEED_STREAMS))
    return {n: int(c.generate_state(1)[0]) for n, c in zip(SEED_STREAMS, children, strict=True)}


def run_name(cfg: Config) -> str:
    """The default run directory name: <domain>-<task>[-flex<L>-<sensors>[-inputs-<x>]]-<preset>-s<seed>; a run
    trained on levels drawn from `flex_range` (a, b) has flex<a>to<b> for flex<L> (`Config.flex_label`)."""
    parts = [cfg.domain, cfg.task]
    if cfg.suite == "flexsuite":
        parts += [f"flex{cfg.flex_label()}", cfg.sensors]
        if cfg.task_inputs not in (None, "tip"):
            parts.append(f"inputs-{cfg.task_inputs}")
    return "-".join([*parts, cfg.preset, f"s{cfg.seed}"])


class DivergedError(ValueError):
    """Learning produced a non-finite loss, Q value, parameter or action: the run stops, saving nothing."""


class Trainer:
    def __init__(self, cfg: Config, run_dir: Path | str, resume: bool = False, progress: bool | None = None,
                 log=None, env_factory=None, faults: Faults = NO_FAULTS):
        """`env_factory(seed) -> dm_env.Environment` replaces the suite lookup (any dm_env works); `progress`
        None shows a bar on a terminal only; `faults` (agents.faults) is for tests."""
        self.cfg = cfg
        self.run_dir = Path(run_dir)
        self.progress = progress
        self.log = log or (lambda msg: print(msg, file=sys.stderr))
        self.faults = faults
        self.seeds = seeds(cfg.seed)
        # Environments first: a bad domain/task/flex fails before anything is written.
        self.make_env = env_factory or (lambda seed: envs.make_env(cfg, seed))
        self.eval_env = self.make_env(self.seeds["eval_env"])
        self.env = self._make_train_env()
        self.obs_spec, self.action_spec = self.eval_env.observation_spec(), self.eval_env.action_spec()
        self.flatten = envs.ObsFlattener(self.obs_spec)
        self.obs_dim, self.act_dim = self.flatten.dim, int(np.prod(self.action_spec.shape))
        self.scale, self.offset = networks.action_scaling(self.action_spec)
        self._run = rundir.open_run(self.run_dir, cfg, resume, self.log)  # held until train() ends
        try:
            self._init_state(cfg)
        except BaseException:
            self.close()
            raise

    def _init_state(self, cfg: Config) -> None:
        """Networks, replay, RNGs and counters: fresh, or restored from the verified latest checkpoint."""
        hp = ddpg.DDPGHyperparams.from_config(cfg)
        self.state = ddpg.init(jax.random.PRNGKey(self.seeds["init"]), self.obs_dim, self.act_dim, hp)
        self.update_fn = ddpg.make_update_fn(hp)
        self.replay = Replay(min(cfg.replay_size, max(cfg.steps, 1)), self.obs_dim, self.act_dim)
        self.act_rng = np.random.default_rng(self.seeds["act"])
        self.replay_rng = np.random.default_rng(self.seeds["replay"])
        self.noise = make_noise(cfg, self.act_dim, np.random.default_rng(self.seeds["noise"]))
        self.counters = TrainerState()
        self._loss_sums = np.zeros(3)
        self._loss_count = 0
        self._pending = None  # (metrics, actor, env step, updates) of the update call in flight
        self.metrics_path = self.run_dir / rundir.METRICS
        self.checkpoint_step = None  # env step of the last latest/ checkpoint
        if self._run.latest is not None:
            self._restore(*self._run.latest)
            self._run.latest = None
        else:
            rundir.write_text(self.metrics_path, "")
        self._refresh_actor()

    def _make_train_env(self):
        """The environment training steps (`agents.multiseed`'s members step a row of a batch instead)."""
        return self.make_env(self.seeds["train_env"])

    @property
    def step(self) -> int:
        return self.counters.step

    def close(self) -> None:
        """Let the run directory go (train() does at its end; the process's death does too)."""
        self._run.release()

    # ---- acting ---------------------------------------------------------------------------------------------
    def _refresh_actor(self, actor=None):
        actor = self.state.actor if actor is None else actor
        self._act = networks.numpy_actor(networks.to_numpy(actor.params), networks.to_numpy(actor.stats))

    def policy(self) -> Policy:
        return Policy(self.state.actor.params, self.state.actor.stats, self.action_spec, self.obs_spec)

    def _select(self, flat_obs):
        if self.counters.step < self.cfg.heatup_steps:
            return self.act_rng.uniform(-1.0, 1.0, self.act_dim).astype(np.float32)
        out = self._act(flat_obs)
        if not np.all(np.isfinite(out)):
            self._diverged(f"the actor's output is {out.tolist()} for env step {self.counters.step + 1}")
        return np.clip(out + self.noise(), -1.0, 1.0).astype(np.float32)

    # ---- learning -------------------------------------------------------------------------------------------
    def _updates(self, n: int):
        """Dispatch n updates in one call. With overlap_updates the call runs (asynchronously, on XLA's threads)
        while the next chunk of environment steps is taken with the actor of the previous chunk."""
        self._sync()
        b = self.replay.sample(self.replay_rng, self.cfg.batch_size, n)
        batch = ddpg.Batch(b["obs"], b["action"], b["reward"], b["discount"], b["next_obs"])
        self.state, m = self.update_fn(self.state, batch)
        self._pending = (m, self.state.actor, self.counters.step, n)
        if not self.cfg.overlap_updates:
            self._sync()

    def _sync(self):
        """Wait for the dispatched updates, take their losses and act with their actor from now on."""
        if self._pending is None:
            return
        m, actor, step, n = jax.device_get(self._pending)
        self._pending = None
        self._check_finite(m, actor, step, n)
        self._loss_sums += [m["critic_loss"].sum(), m["actor_loss"].sum(), m["q_mean"].sum()]
        self._loss_count += len(m["critic_loss"])
        self._refresh_actor(actor)

    def _check_finite(self, m, actor, step: int, n: int) -> None:
        """DivergedError naming the first non-finite quantity of the n updates dispatched at env step `step`."""
        for key, what in (("critic_loss", "the critic loss"), ("actor_loss", "the actor loss"),
                          ("q_mean", "the mean Q value")):
            values = np.asarray(m[key])
            bad = ~np.isfinite(values)
            if bad.any():
                i = int(np.argmax(bad))
                self._diverged(f"{what} is {values[i]} in update {i + 1} of the {n} run at env step {step}")
        for path, leaf in jax.tree_util.tree_flatten_with_path((actor.params, actor.stats))[0]:
            if not np.all(np.isfinite(leaf)):
                self._diverged(f"the actor's {('parameters', 'batch-norm statistics')[path[0].idx]} "
                               f"{jax.tree_util.keystr(path[1:])} are not finite after the {n} updates run at env "
                               f"step {step}")

    def _diverged(self, what: str):
        saved = (f"latest/ still holds env step {self.checkpoint_step}, which --resume continues from"
                 if self.checkpoint_step is not None else "no checkpoint was written yet")
        raise DivergedError(f"learning diverged: {what}; stopped, saving nothing ({saved}); try lower learning "
                            f"rates (--actor-lr {self.cfg.actor_lr:g}, --critic-lr {self.cfg.critic_lr:g}) or "
                            "another --seed")

    def _owed_updates(self) -> int:
        """Updates the schedule owes but has not run (the partial chunk since the last multiple of K)."""
        return max(self.counters.step - self.cfg.heatup_steps, 0) % self.cfg.update_every

    # ---- metrics and evaluation -----------------------------------------------------------------------------
    def _update_count(self) -> int:
        return int(self.state.updates)

    def _train_row(self, ep_return, length, succ, wall, cpu):
        c = self.counters
        losses = self._loss_sums / self._loss_count if self._loss_count else [None] * 3
        row = {"kind": "train", "step": c.step, "episode": c.episode, "return": ep_return,
               "length": length, "success": succ, "critic_loss": _f(losses[0]), "actor_loss": _f(losses[1]),
               "q_mean": _f(losses[2]), "updates": self._update_count(),
               "steps_per_s": length / wall if wall > 0 else None,
               "cpu_steps_per_s": length / cpu if cpu > 0 else None, "time_s": round(c.elapsed, 3)}
        self._loss_sums[:] = 0
        self._loss_count = 0
        rundir.append_row(self.metrics_path, row)
        return row

    def _evaluate(self):
        t = time.perf_counter()
        c = self.counters
        recorder = evaluation_recorder(self.cfg, self.run_dir, c.evals, c.step)
        if recorder is None:
            env = self.eval_env
        else:
            from flexsuite.recording import RecordingEnvironment

            env = RecordingEnvironment(self.eval_env, recorder)
        try:
            res = evaluate(env, self.policy(), self.cfg.eval_episodes)
        finally:
            if recorder is not None:
                recorder.close()
        c.evals += 1
        c.last_eval, c.last_eval_step = res["return"], c.step
        improved = res["return"] > (-math.inf if c.best_return is None else c.best_return)
        if improved:
            c.best_return, c.best_step = res["return"], c.step
            self._save_best()
        row = {"kind": "eval", "step": c.step, "episode": c.episode, "return": res["return"],
               "return_std": res["return_std"], "success": res["success"], "episodes": res["episodes"],
               "outcomes": res["outcomes"],
               "best": improved, "steps_per_s": None, "time_s": round(c.elapsed, 3)}
        rundir.append_row(self.metrics_path, row)
        c.elapsed += time.perf_counter() - t
        return row

    # ---- checkpoints ----------------------------------------------------------------------------------------
    def _header(self, kind: str) -> dict:
        """What a checkpoint's meta.json says it belongs to (checked on reading, never restored)."""
        return {"kind": kind, "config": self.cfg.to_dict(), "obs_dim": self.obs_dim, "act_dim": self.act_dim}

    def _parts(self) -> list[Part]:
        """Everything a resume restores, in restoring order: the one list `_save_latest` and `_restore` read."""
        def generator(g: np.random.Generator):
            return (lambda: g.bit_generator.state), (lambda v: setattr(g.bit_generator, "state", v))

        def env_rngs(env):
            return (lambda: envs.get_random_states(env)), (lambda v: envs.set_random_states(env, v))

        return [
            Part(("agent",), lambda: checkpoint.tree_to_arrays(self.state, "state"), self._set_agent, array=True),
            Part(("replay",), self.replay.state_dict, self.replay.load_state_dict, array=True),
            *resumable.counter_parts(self.counters),
            Part(("rng", "act"), *generator(self.act_rng)),
            Part(("rng", "replay"), *generator(self.replay_rng)),
            Part(("rng", "noise"), self.noise.state_dict, self.noise.load_state_dict),
            *self._train_env_parts(),
            Part(("env_rng", "eval"), *env_rngs(self.eval_env)),
            # last: the only part that changes a file
            Part(("metrics_offset",), lambda: self.metrics_path.stat().st_size,
                 lambda size: rundir.truncate(self.metrics_path, size)),
        ]

    def _train_env_parts(self) -> list[Part]:
        """The training environment's part of a checkpoint: its random states (checkpoints fall between its
        episodes, so nothing else of it is needed)."""
        env = self.env
        return [Part(("env_rng", "train"), lambda: envs.get_random_states(env),
                     lambda v: envs.set_random_states(env, v))]

    def _set_agent(self, arrays) -> None:
        restored = checkpoint.arrays_to_tree(arrays, self.state, "state")
        self.state = jax.tree_util.tree_map(jax.numpy.asarray, restored)

    def _save_best(self):
        c = self.counters
        arrays = {"actor": checkpoint.tree_to_arrays(self.state.actor, "actor")}
        meta = {**self._header("best"), "step": c.step, "episode": c.episode, "eval_return": c.best_return}
        checkpoint.write(self.run_dir, "best", arrays, meta, self.faults)

    def _save_latest(self, keep_previous: bool = False):
        arrays, meta = resumable.save(self._parts())
        checkpoint.write(self.run_dir, "latest", arrays, {**self._header("latest"), **meta}, self.faults,
                         keep_previous=keep_previous)
        self.checkpoint_step = self.counters.step

    def _restore(self, arrays: dict, meta: dict):
        """Load the latest checkpoint (read and verified by `run_dir.open_run`), then cut metrics.jsonl to it."""
        if (meta.get("obs_dim"), meta.get("act_dim")) != (self.obs_dim, self.act_dim):
            raise checkpoint.CheckpointError(
                f"checkpoint in {self.run_dir} has obs/act dims {meta.get('obs_dim')}/{meta.get('act_dim')}, "
                f"the environment {self.obs_dim}/{self.act_dim}: a run of another task")
        resumable.restore(self._parts(), arrays, meta)
        self.checkpoint_step = self.counters.step
        self.log(f"resumed {self.run_dir} at step {self.counters.step}, episode {self.counters.episode}")

    # ---- the loop -------------------------------------------------------------------------------------------
    def train(self) -> dict:
        """Train to cfg.steps (from the restored checkpoint, if any), then `finish`; summary.json's contents.

        Raises DivergedError (non-finite learning), WriteError or checkpoint.CheckpointWriteError (a file could
        not be written, a full disk, say), each saying which checkpoint is intact; the run dir is let go."""
        try:
            return self._train()
        except (WriteError, checkpoint.CheckpointWriteError) as e:
            saved = (f"latest/ (env step {self.checkpoint_step}) is intact" if self.checkpoint_step is not None
                     else "no checkpoint was written yet")
            raise type(e)(f"{e}; the run stopped at env step {self.counters.step}: {saved}, --resume continues "
                          "from it once the file can be written") from e
        except physics_errors() as e:
            raise DivergedError(f"the simulation became invalid at env step {self.counters.step} ({e}); the "
                                "actions were finite, so the physics is unstable at these settings") from e
        finally:
            self.close()

    def _train(self) -> dict:
        cfg, c = self.cfg, self.counters
        every = cfg.checkpoint_every_steps
        bar = tqdm(total=cfg.steps, initial=c.step, unit="step", dynamic_ncols=True, smoothing=0.1,
                   disable=None if self.progress is None else not self.progress)
        next_ckpt = (c.step // every + 1) * every
        heat, k = cfg.heatup_steps, cfg.update_every
        try:
            while not c.done and c.step < cfg.steps:
                t0, c0 = time.perf_counter(), time.process_time()
                ts = self.env.reset()
                self.noise.reset()
                obs = self.flatten(ts.observation)
                ep_return, length = 0.0, 0
                while not ts.last() and c.step < cfg.steps:
                    a = self._select(obs)
                    ts = self.env.step(networks.scale_action(a, self.scale, self.offset))
                    next_obs = self.flatten(ts.observation)
                    self.replay.add(obs, a, ts.reward, ts.discount, next_obs)
                    obs = next_obs
                    ep_return += float(ts.reward)
                    length += 1
                    c.step += 1
                    self.faults.point("after_env_step", step=c.step)
                    if c.step > heat and (c.step - heat) % k == 0:
                        self._updates(k)
                wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                c.elapsed += wall
                bar.update(length)
                if not ts.last():  # the step budget ended mid-episode: not a finished episode
                    break
                self._sync()  # episode ends are deterministic sync points (evaluation, checkpoints)
                c.episode += 1
                row = self._train_row(ep_return, length, episode_success(self.env), wall, cpu)
                if cfg.eval_episodes and c.episode % cfg.eval_every_episodes == 0:
                    self._evaluate()
                bar.set_postfix(ret=f"{row['return']:.1f}", eval=_fmt(c.last_eval), sps=_fmt(row["steps_per_s"], 0))
                if c.step >= next_ckpt:
                    self._save_latest()
                    next_ckpt = (c.step // every + 1) * every
            if not c.done:
                owed = self._owed_updates()
                if owed and c.step > heat:
                    self._updates(owed)
                self._sync()
                if cfg.eval_episodes and (owed or c.last_eval_step != c.step):
                    self._evaluate()  # the final policy competes for best too
                c.done = True
                self._save_latest()
        finally:
            bar.close()
        return self.finish()

    def finish(self) -> dict:
        """Re-evaluate the best policy (the final one where none was kept) on final_eval_episodes episodes."""
        cfg, c = self.cfg, self.counters
        if checkpoint.exists(self.run_dir, "best"):
            policy = load_policy(self.run_dir, "best", action_spec=self.action_spec, obs_spec=self.obs_spec)
        else:
            policy = self.policy()
        res = evaluate(self.make_env(self.seeds["final_env"]), policy, cfg.final_eval_episodes)
        self.faults.point("before_summary")
        summary = {"run_dir": str(self.run_dir), "env": cfg.env_key(), "preset": cfg.preset, "seed": cfg.seed,
                   "steps": c.step, "episodes": c.episode, "updates": int(self.state.updates),
                   "best_eval_return": c.best_return, "best_step": c.best_step, "final_eval_return": res["return"],
                   "final_eval_return_std": res["return_std"], "final_success_rate": res["success"],
                   "final_eval_episodes": res["episodes"], "final_outcomes": res["outcomes"],
                   "train_time_s": round(c.elapsed, 1)}
        rundir.write_json(self.run_dir / rundir.SUMMARY, summary)
        return summary


def physics_errors() -> tuple[type[Exception], ...]:
    """dm_control's PhysicsError (an invalid MuJoCo state), as a tuple for `except`."""
    try:
        from dm_control.rl.control import PhysicsError
    except ImportError:  # any dm_env works; only dm_control raises this
        return ()
    return (PhysicsError,)


def _f(x):
    return None if x is None else float(x)


def _fmt(x, digits=1):
    return "-" if x is None else f"{x:.{digits}f}"
