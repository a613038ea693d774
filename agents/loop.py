"""The DDPG training loop over any dm_env.Environment, with evaluation, checkpoints and exact resume.

Acme-style: reset -> select_action -> step -> observe -> update. Acting uses a NumPy forward pass of the actor
(one observation at a time, DESIGN.md section 8: about 18 us against 85 us for a jitted call). Updates run in
chunks: every `update_every` (K) steps after heat-up, K updates in one jitted `lax.scan` call, so after t steps
exactly t - heatup_steps updates were done, as with the paper's one update per step (the last partial chunk
runs at the end). Heat-up draws uniform random actions, does no update and does not advance the noise.

Checkpoints (`latest/`) are written at episode ends, so everything the run depends on is in them: networks,
targets, optimiser states, replay, noise state, every RNG (agent and environments), counters and the byte offset
of metrics.jsonl. A resumed run truncates metrics.jsonl to that offset and replays the same steps, so it ends
with the same parameters, bit for bit, as a run that was never killed.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import time
from pathlib import Path

import jax
import numpy as np

from agents import checkpoint, ddpg, envs, networks
from agents import run_dir as rundir
from agents.config import Config
from agents.noise import make_noise
from agents.replay import Replay
from agents.run_dir import RunDirError, WriteError  # noqa: F401 - RunDirError is re-exported
from flexsuite import recording

# The only fields of metrics rows that vary between identical runs.
TIMING_FIELDS = ("steps_per_s", "cpu_steps_per_s", "time_s")
# Tests set this to "step:<n>" to SIGKILL the run right after environment step n (before the updates due then),
# or to "final" to SIGKILL it after the final re-evaluation, before summary.json is written.
KILL_ENV = "FLEXSUITE_KILL_AT"


def _kill_point() -> tuple[int | None, bool]:
    """(step to die after, die before the summary) from $FLEXSUITE_KILL_AT."""
    value = os.environ.get(KILL_ENV, "")
    if value.startswith("step:"):
        return int(value[5:]), False
    return None, value == "final"


def _die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def seeds(seed: int) -> dict[str, int]:
    """Independent streams from one seed: agent init, actions, noise, replay, train/eval/final environments."""
    names = ("init", "act", "noise", "replay", "train_env", "eval_env", "final_env")
    children = np.random.SeedSequence(seed).spawn(len(names))
    return {n: int(c.generate_state(1)[0]) for n, c in zip(names, children, strict=True)}


def run_name(cfg: Config) -> str:
    parts = [cfg.domain, cfg.task]
    if cfg.suite == "flexsuite":
        parts += [f"flex{cfg.flex}", cfg.sensors]
        if cfg.task_inputs not in (None, "tip"):
            parts.append(f"inputs-{cfg.task_inputs}")
    return "-".join([*parts, cfg.preset, f"s{cfg.seed}"])


class Policy:
    """A deterministic policy obs -> action (scaled to the action spec), evaluated with NumPy."""

    def __init__(self, params, stats, action_spec, obs_spec):
        self.params = networks.to_numpy(params)
        self.stats = networks.to_numpy(stats)
        self.scale, self.offset = networks.action_scaling(action_spec)
        self.flatten = envs.ObsFlattener(obs_spec)
        self._act = networks.numpy_actor(self.params, self.stats)

    def normalised(self, flat_obs: np.ndarray) -> np.ndarray:
        return self._act(flat_obs)

    def __call__(self, obs) -> np.ndarray:
        """obs: a dm_env observation (dict or array, flattened in spec order) or an already flat 1-D array."""
        if isinstance(obs, np.ndarray) and obs.ndim == 1 and obs.size == self.flatten.dim:
            flat = obs.astype(np.float32, copy=False)
        else:
            flat = self.flatten(obs)
        return networks.scale_action(self._act(flat), self.scale, self.offset)


def evaluate(env, policy, episodes: int) -> dict:
    """Noise-free episodes: mean/std return, success rate (None where the task has no `success`)."""
    returns, successes = [], []
    for _ in range(episodes):
        ts = env.reset()
        total = 0.0
        while not ts.last():
            ts = env.step(policy(ts.observation))
            total += float(ts.reward)
        returns.append(total)
        successes.append(envs.success(env, ts))
    rate = None if not successes or successes[0] is None else float(np.mean(successes))
    return {"return": float(np.mean(returns)) if returns else float("nan"),
            "return_std": float(np.std(returns)) if returns else float("nan"),
            "success": rate, "episodes": episodes}


class DivergedError(ValueError):
    """Learning produced a non-finite loss, Q value, parameter or action: the run stops, saving nothing."""


def prepare_run_dir(run_dir: Path, cfg: Config, resume: bool) -> bool:
    """Check (and for a fresh run create) the run dir for cfg, as a trainer would, then let it go; True if
    there is a checkpoint to resume. See `agents.run_dir.open_run`."""
    opened = rundir.open_run(run_dir, cfg, resume)
    opened.release()
    return opened.latest is not None


class Trainer:
    def __init__(self, cfg: Config, run_dir: Path | str, resume: bool = False, progress: bool | None = None,
                 log=None, env_factory=None):
        """`env_factory(seed) -> dm_env.Environment` replaces the suite lookup (any dm_env works)."""
        self.cfg = cfg.validate()
        self.run_dir = Path(run_dir)
        self.progress = progress
        self.log = log or (lambda msg: print(msg, file=sys.stderr))
        self.seeds = seeds(cfg.seed)
        # Environments first: a bad domain/task/flex fails before anything is written.
        self.make_env = env_factory or (lambda seed: envs.make_env(cfg, seed))
        self.env = self.make_env(self.seeds["train_env"])
        self.eval_env = self.make_env(self.seeds["eval_env"])
        self.obs_spec, self.action_spec = self.env.observation_spec(), self.env.action_spec()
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
        self.state = ddpg.init(jax.random.PRNGKey(self.seeds["init"]), self.obs_dim, self.act_dim, cfg)
        self.update_fn = ddpg.make_update_fn(cfg)
        self.replay = Replay(min(cfg.replay_size, max(cfg.steps, 1)), self.obs_dim, self.act_dim)
        self.act_rng = np.random.default_rng(self.seeds["act"])
        self.replay_rng = np.random.default_rng(self.seeds["replay"])
        self.noise = make_noise(cfg, self.act_dim, np.random.default_rng(self.seeds["noise"]))
        self.step = self.episode = self.evals = 0
        self.best_return, self.best_step = -math.inf, None
        self.last_eval, self.last_eval_step = None, None
        self.done = False  # training finished (only the final re-evaluation may be left)
        self.elapsed = 0.0  # wall seconds of training across resumes (informational)
        self._loss_sums = np.zeros(3)
        self._loss_count = 0
        self._pending = None  # (metrics, actor, env step, updates) of the update call in flight
        self._kill_at_step, self._kill_before_summary = _kill_point()
        self.metrics_path = self.run_dir / rundir.METRICS
        self.checkpoint_step = None  # env step of the last latest/ checkpoint
        if self._run.latest is not None:
            self._restore(*self._run.latest)
            self._run.latest = None
        else:
            rundir.write_text(self.metrics_path, "")
        self._refresh_actor()

    def close(self) -> None:
        """Let the run directory go (train() does at its end; the process's death does too)."""
        self._run.release()

    # ---- acting ---------------------------------------------------------------------------------------------
    def _refresh_actor(self, actor=None):
        actor = self.state.actor if actor is None else actor
        self.actor_np = networks.to_numpy(actor.params)
        self.actor_stats_np = networks.to_numpy(actor.stats)
        self._act = networks.numpy_actor(self.actor_np, self.actor_stats_np)

    def policy(self) -> Policy:
        return Policy(self.state.actor.params, self.state.actor.stats, self.action_spec, self.obs_spec)

    def _select(self, flat_obs):
        if self.step < self.cfg.heatup_steps:
            return self.act_rng.uniform(-1.0, 1.0, self.act_dim).astype(np.float32)
        out = self._act(flat_obs)
        if not np.all(np.isfinite(out)):
            self._diverged(f"the actor's output is {out.tolist()} for env step {self.step + 1}")
        return np.clip(out + self.noise(), -1.0, 1.0).astype(np.float32)

    # ---- learning -------------------------------------------------------------------------------------------
    def _updates(self, n: int):
        """Dispatch n updates in one call. With overlap_updates the call runs (asynchronously, on XLA's threads)
        while the next chunk of environment steps is taken with the actor of the previous chunk."""
        self._sync()
        b = self.replay.sample(self.replay_rng, self.cfg.batch_size, n)
        batch = ddpg.Batch(b["obs"], b["action"], b["reward"], b["discount"], b["next_obs"])
        self.state, m = self.update_fn(self.state, batch)
        self._pending = (m, self.state.actor, self.step, n)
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
        return max(self.step - self.cfg.heatup_steps, 0) % self.cfg.update_every

    # ---- metrics --------------------------------------------------------------------------------------------
    def _write(self, row: dict):
        rundir.append_row(self.metrics_path, row)

    def _train_row(self, ep_return, length, succ, wall, cpu):
        losses = self._loss_sums / self._loss_count if self._loss_count else [None] * 3
        row = {"kind": "train", "step": self.step, "episode": self.episode, "return": ep_return,
               "length": length, "success": succ, "critic_loss": _f(losses[0]), "actor_loss": _f(losses[1]),
               "q_mean": _f(losses[2]), "updates": int(self.state.updates),
               "steps_per_s": length / wall if wall > 0 else None,
               "cpu_steps_per_s": length / cpu if cpu > 0 else None, "time_s": round(self.elapsed, 3)}
        self._loss_sums[:] = 0
        self._loss_count = 0
        self._write(row)
        return row

    def _evaluation_recorder(self):
        """An EpisodeRecorder for this evaluation when `--record eval` asks for one, else None."""
        if self.cfg.record != "eval" or not recording.should_record_evaluation(self.evals, self.cfg.record_every):
            return None
        path = recording.evaluation_recording_path(self.run_dir, self.evals, self.step)
        metadata = {**self.cfg.env_key(), "seed": self.cfg.seed, "env_step": self.step, "evaluation": self.evals,
                    "checkpoint": "current policy", "preset": self.cfg.preset}
        return recording.EpisodeRecorder(path, metadata=metadata)

    def _evaluate(self):
        t = time.perf_counter()
        recorder = self._evaluation_recorder()
        env = self.eval_env if recorder is None else recording.RecordingEnvironment(self.eval_env, recorder)
        try:
            res = evaluate(env, self.policy(), self.cfg.eval_episodes)
        finally:
            if recorder is not None:
                recorder.close()
        self.evals += 1
        self.last_eval, self.last_eval_step = res["return"], self.step
        improved = res["return"] > self.best_return
        if improved:
            self.best_return, self.best_step = res["return"], self.step
            self._save_best()
        row = {"kind": "eval", "step": self.step, "episode": self.episode, "return": res["return"],
               "return_std": res["return_std"], "success": res["success"], "episodes": res["episodes"],
               "best": improved, "steps_per_s": None, "time_s": round(self.elapsed, 3)}
        self._write(row)
        self.elapsed += time.perf_counter() - t
        return row

    # ---- checkpoints ----------------------------------------------------------------------------------------
    def _save_best(self):
        arrays = {"actor": {**checkpoint.tree_to_arrays(self.state.actor, "actor")}}
        meta = {"kind": "best", "step": self.step, "episode": self.episode, "eval_return": self.best_return,
                "config": self.cfg.to_dict(), "obs_dim": self.obs_dim, "act_dim": self.act_dim}
        checkpoint.write(self.run_dir, "best", arrays, meta)

    def _save_latest(self, done=False):
        meta = {"kind": "latest", "config": self.cfg.to_dict(), "obs_dim": self.obs_dim,
                "act_dim": self.act_dim, "step": self.step, "episode": self.episode, "evals": self.evals,
                "best_return": None if self.best_return == -math.inf else self.best_return,
                "best_step": self.best_step, "last_eval": self.last_eval,
                "last_eval_step": self.last_eval_step, "elapsed": self.elapsed,
                "done": done, "metrics_offset": self.metrics_path.stat().st_size,
                "rng": {"act": self.act_rng.bit_generator.state, "replay": self.replay_rng.bit_generator.state,
                        "noise": self.noise.state_dict()},
                "env_rng": {"train": envs.get_random_states(self.env),
                            "eval": envs.get_random_states(self.eval_env)}}
        arrays = {"agent": checkpoint.tree_to_arrays(self.state, "state"), "replay": self.replay.state_dict()}
        checkpoint.write(self.run_dir, "latest", arrays, meta)
        self.checkpoint_step = self.step

    def _restore(self, arrays: dict, meta: dict):
        """Load the latest checkpoint (read and verified by `run_dir.open_run`), then cut metrics.jsonl to it."""
        if (meta.get("obs_dim"), meta.get("act_dim")) != (self.obs_dim, self.act_dim):
            raise checkpoint.CheckpointError(
                f"checkpoint in {self.run_dir} has obs/act dims {meta.get('obs_dim')}/{meta.get('act_dim')}, "
                f"the environment {self.obs_dim}/{self.act_dim}: a run of another task")
        self.state = checkpoint.arrays_to_tree(arrays["agent"], self.state, "state")
        self.state = jax.tree_util.tree_map(jax.numpy.asarray, self.state)
        self.replay.load_state_dict(arrays["replay"])
        self.step, self.episode, self.evals = meta["step"], meta["episode"], meta["evals"]
        self.best_return = -math.inf if meta["best_return"] is None else meta["best_return"]
        self.best_step, self.last_eval, self.elapsed = meta["best_step"], meta["last_eval"], meta["elapsed"]
        self.last_eval_step = meta["last_eval_step"]
        self.act_rng.bit_generator.state = meta["rng"]["act"]
        self.replay_rng.bit_generator.state = meta["rng"]["replay"]
        self.noise.load_state_dict(meta["rng"]["noise"])
        envs.set_random_states(self.env, meta["env_rng"]["train"])
        envs.set_random_states(self.eval_env, meta["env_rng"]["eval"])
        rundir.truncate(self.metrics_path, meta["metrics_offset"])
        self.checkpoint_step = self.step
        self.done = meta["done"]
        self.log(f"resumed {self.run_dir} at step {self.step}, episode {self.episode}")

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
            raise type(e)(f"{e}; the run stopped at env step {self.step}: {saved}, --resume continues from it "
                          "once the file can be written") from e
        except _physics_error() as e:
            raise DivergedError(f"the simulation became invalid at env step {self.step} ({e}); the actions were "
                                "finite, so the physics is unstable at these settings") from e
        finally:
            self.close()

    def _train(self) -> dict:
        cfg = self.cfg
        done = self.done
        bar = _progress(cfg.steps, self.step, self.progress)
        next_ckpt = (self.step // cfg.checkpoint_every_steps + 1) * cfg.checkpoint_every_steps
        heat, k = cfg.heatup_steps, cfg.update_every
        try:
            while not done and self.step < cfg.steps:
                t0, c0 = time.perf_counter(), time.process_time()
                ts = self.env.reset()
                self.noise.reset()
                obs = self.flatten(ts.observation)
                ep_return, length = 0.0, 0
                while not ts.last() and self.step < cfg.steps:
                    a = self._select(obs)
                    ts = self.env.step(networks.scale_action(a, self.scale, self.offset))
                    next_obs = self.flatten(ts.observation)
                    self.replay.add(obs, a, ts.reward, ts.discount, next_obs)
                    obs = next_obs
                    ep_return += float(ts.reward)
                    length += 1
                    self.step += 1
                    if self.step == self._kill_at_step:
                        _die()
                    if self.step > heat and (self.step - heat) % k == 0:
                        self._updates(k)
                wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                self.elapsed += wall
                bar.update(length)
                if not ts.last():  # the step budget ended mid-episode: not a finished episode
                    break
                self._sync()  # episode ends are deterministic sync points (evaluation, checkpoints)
                self.episode += 1
                row = self._train_row(ep_return, length, envs.success(self.env, ts), wall, cpu)
                if cfg.eval_episodes and self.episode % cfg.eval_every_episodes == 0:
                    self._evaluate()
                bar.set_postfix(ret=f"{row['return']:.1f}", eval=_fmt(self.last_eval),
                                sps=_fmt(row["steps_per_s"], 0))
                if self.step >= next_ckpt:
                    self._save_latest()
                    next_ckpt = (self.step // cfg.checkpoint_every_steps + 1) * cfg.checkpoint_every_steps
            if not done:
                owed = self._owed_updates()
                if owed and self.step > heat:
                    self._updates(owed)
                self._sync()
                if cfg.eval_episodes and (owed or self.last_eval_step != self.step):
                    self._evaluate()  # the final policy competes for best too
                self._save_latest(done=True)
        finally:
            bar.close()
        return self.finish()

    def finish(self) -> dict:
        """Re-evaluate the best policy (the final one where none was kept) on final_eval_episodes episodes."""
        cfg = self.cfg
        if checkpoint.exists(self.run_dir, "best"):
            policy = load_policy(self.run_dir, "best", action_spec=self.action_spec, obs_spec=self.obs_spec)
        else:
            policy = self.policy()
        final_env = self.make_env(self.seeds["final_env"])
        res = evaluate(final_env, policy, cfg.final_eval_episodes)
        if self._kill_before_summary:
            _die()
        summary = {"run_dir": str(self.run_dir), "env": cfg.env_key(), "preset": cfg.preset, "seed": cfg.seed,
                   "steps": self.step, "episodes": self.episode, "updates": int(self.state.updates),
                   "best_eval_return": None if self.best_return == -math.inf else self.best_return,
                   "best_step": self.best_step, "final_eval_return": res["return"],
                   "final_eval_return_std": res["return_std"], "final_success_rate": res["success"],
                   "final_eval_episodes": res["episodes"], "train_time_s": round(self.elapsed, 1)}
        rundir.write_json(self.run_dir / rundir.SUMMARY, summary)
        return summary


def _physics_error() -> tuple[type[Exception], ...]:
    """dm_control's PhysicsError (an invalid MuJoCo state), as a tuple for `except`."""
    try:
        from dm_control.rl.control import PhysicsError
    except ImportError:  # any dm_env works; only dm_control raises this
        return ()
    return (PhysicsError,)


def load_policy(run_dir, which: str = "best", action_spec=None, obs_spec=None) -> Policy:
    """A saved policy as a callable obs -> action. `which`: "best" or "latest"; specs default to the run's env."""
    run_dir = Path(run_dir)
    cfg = rundir.read_config(run_dir)
    if which not in ("best", "latest"):
        raise ValueError(f"unknown checkpoint {which!r}; valid: best, latest")
    arrays, meta = checkpoint.read(run_dir, which)
    if action_spec is None or obs_spec is None:
        env = envs.make_env(cfg, 0)
        action_spec, obs_spec = env.action_spec(), env.observation_spec()
    obs_dim, act_dim = meta["obs_dim"], meta["act_dim"]
    template = ddpg.Nets(*networks.init_actor(jax.random.PRNGKey(0), obs_dim, act_dim, cfg.actor_hidden,
                                              cfg.final_init, cfg.batch_norm))
    if which == "best":
        actor = checkpoint.arrays_to_tree(arrays["actor"], template, "actor")
    else:
        full = ddpg.init(jax.random.PRNGKey(0), obs_dim, act_dim, cfg)
        actor = checkpoint.arrays_to_tree(arrays["agent"], full, "state").actor
    if envs.ObsFlattener(obs_spec).dim != obs_dim:
        raise ValueError(f"the policy in {run_dir} takes {obs_dim} observation values, the environment gives "
                         f"{envs.ObsFlattener(obs_spec).dim} (other sensors?)")
    return Policy(actor.params, actor.stats, action_spec, obs_spec)


def _f(x):
    return None if x is None else float(x)


def _fmt(x, digits=1):
    return "-" if x is None else f"{x:.{digits}f}"


class _NoBar:
    def update(self, n):
        pass

    def set_postfix(self, **kw):
        pass

    def close(self):
        pass


def _progress(total, initial, enabled):
    if enabled is False:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="step", dynamic_ncols=True, disable=None if enabled is None
                else not enabled, smoothing=0.1)
