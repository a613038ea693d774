"""One member of a training run: a single run's bookkeeping, whatever steps its environment.

A `Member` owns its run directory (`agents.run_dir.open_run`: lock, config.json, the verified checkpoint of a
resume), its evaluation environment, replay, random streams (`seeds`), exploration noise, counters, the
metrics of the episode under way and of the updates since its last row, and writes its metrics rows,
evaluations, checkpoints and summary. It holds no networks: `agents.trainer.Trainer` holds every member's
in one stacked state and hands each member its row (the actor it acts with, the state it checkpoints).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import jax
import numpy as np

from agents import checkpoint, ddpg, networks, resumable
from agents import run_dir as rundir
from agents.config import Config
from agents.eval_recording import evaluation_recorder
from agents.faults import Faults
from agents.noise import make_noise
from agents.policy import Policy, evaluate, load_policy
from agents.replay import Replay
from agents.resumable import Part, TrainerState

SEED_STREAMS = ("init", "act", "noise", "replay", "train_env", "eval_env", "final_env")


def seeds(seed: int) -> dict[str, int]:
    """Independent streams from one seed: agent init, actions, noise, replay, train/eval/final environments."""
    children = np.random.SeedSequence(seed).spawn(len(SEED_STREAMS))
    return {n: int(c.generate_state(1)[0]) for n, c in zip(SEED_STREAMS, children, strict=True)}


class DivergedError(ValueError):
    """Learning produced a non-finite loss, Q value, parameter or action: the run stops, saving nothing."""


class Member:
    """One run of `cfg` in `run_dir` (module docstring). `make_env(seed)` makes its evaluation environments;
    `obs_dim`/`act_dim` and the specs are the training environment's."""

    def __init__(self, cfg: Config, run_dir: Path, resume: bool, make_env: Callable, obs_spec, action_spec,
                 obs_dim: int, log, faults: Faults):
        self.cfg, self.run_dir, self.log, self.faults = cfg, Path(run_dir), log, faults
        self.make_env = make_env
        self.seeds = seeds(cfg.seed)
        self.obs_spec, self.action_spec = obs_spec, action_spec
        self.obs_dim, self.act_dim = obs_dim, int(np.prod(action_spec.shape))
        self.eval_env = make_env(self.seeds["eval_env"])  # a bad task fails before anything is written
        self._run = rundir.open_run(self.run_dir, cfg, resume, log)  # held until the run ends
        try:
            self._start()
        except BaseException:
            self.close()
            raise

    def _start(self) -> None:
        """Replay, random streams, counters and metrics, fresh (a resume restores them: `restore`)."""
        cfg = self.cfg
        self.replay = Replay(min(cfg.replay_size, max(cfg.steps, 1)), self.obs_dim, self.act_dim)
        self.act_rng = np.random.default_rng(self.seeds["act"])
        self.replay_rng = np.random.default_rng(self.seeds["replay"])
        self.noise = make_noise(cfg, self.act_dim, np.random.default_rng(self.seeds["noise"]))
        self.counters = TrainerState()
        self.metrics_path = self.run_dir / rundir.METRICS
        self.checkpoint_step: int | None = None  # env step of the last latest/ checkpoint
        self.updates_done = 0
        self._metric_sums = np.zeros(len(ddpg.METRICS))  # the updates' metrics since the last train row
        self._metric_count = 0
        self.obs: np.ndarray | None = None  # the observation the next action answers
        self.ep_return, self.length, self._wall, self._cpu = 0.0, 0, 0.0, 0.0
        self._t0, self._c0 = time.perf_counter(), time.process_time()
        self._act = None
        self.latest = self._run.latest  # the checkpoint to restore (`restore`), None for a fresh run
        self._run.latest = None
        if self.latest is None:
            rundir.write_text(self.metrics_path, "")

    def close(self) -> None:
        """Let the run directory go (the process's death does too)."""
        self._run.release()

    def init_state(self, hp: ddpg.DDPGHyperparams) -> ddpg.DDPGState:
        """Fresh networks from the member's own init seed."""
        return ddpg.init(jax.random.PRNGKey(self.seeds["init"]), self.obs_dim, self.act_dim, hp)

    # ---- acting ---------------------------------------------------------------------------------------------
    def set_actor(self, actor: ddpg.Nets) -> None:
        """Act with `actor` from now on."""
        self._act = networks.numpy_actor(networks.to_numpy(actor.params), networks.to_numpy(actor.stats))

    def policy(self, actor: ddpg.Nets) -> Policy:
        return Policy(actor.params, actor.stats, self.action_spec, self.obs_spec)

    def select(self, flat_obs: np.ndarray) -> np.ndarray:
        """The normalised action for `flat_obs`: uniform during heat-up, else the actor's plus noise."""
        if self.counters.step < self.cfg.heatup_steps:
            return self.act_rng.uniform(-1.0, 1.0, self.act_dim).astype(np.float32)
        out = self._act(flat_obs)
        if not np.all(np.isfinite(out)):
            self.diverged(f"the actor's output is {out.tolist()} for env step {self.counters.step + 1}")
        return np.clip(out + self.noise(), -1.0, 1.0).astype(np.float32)

    # ---- episodes -------------------------------------------------------------------------------------------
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
        """The episode ended: its metrics row; True where an evaluation is due now."""
        self._clock()
        c = self.counters
        c.elapsed += self._wall
        c.episode += 1
        self._train_row(None if success is None else bool(success))
        return bool(self.cfg.eval_episodes) and c.episode % self.cfg.eval_every_episodes == 0

    def _clock(self) -> None:
        now, cpu = time.perf_counter(), time.process_time()
        self._wall += now - self._t0
        self._cpu += cpu - self._c0
        self._t0, self._c0 = now, cpu

    def episode_state(self) -> dict:
        """The episode under way (a checkpoint between two of its steps holds it)."""
        self._clock()
        return {"obs": self.obs.tolist(), "return": self.ep_return, "length": self.length, "wall_s": self._wall,
                "cpu_s": self._cpu, "loss_sums": self._metric_sums.tolist(), "loss_count": self._metric_count}

    def set_episode_state(self, value: dict) -> None:
        self.obs = np.asarray(value["obs"], np.float32)
        self.ep_return, self.length = float(value["return"]), int(value["length"])
        self._wall, self._cpu = float(value["wall_s"]), float(value["cpu_s"])
        self._metric_sums, self._metric_count = np.asarray(value["loss_sums"], float), int(value["loss_count"])
        self._t0, self._c0 = time.perf_counter(), time.process_time()

    # ---- learning -------------------------------------------------------------------------------------------
    def sample(self, n: int) -> ddpg.Batch:
        """n batches of its replay, (n, batch_size, ...) each."""
        b = self.replay.sample(self.replay_rng, self.cfg.batch_size, n)
        return ddpg.Batch(b["obs"], b["action"], b["reward"], b["discount"], b["next_obs"])

    def take_updates(self, metrics: dict, actor: ddpg.Nets, step: int, n: int) -> None:
        """The metrics ({name: (n,) values}, `ddpg.METRICS`) and the new actor of its `n` updates dispatched at
        env step `step`: checked finite, summed for the next train row, acted with from now on."""
        self._check_finite(metrics, actor, step, n)
        self._metric_sums += [np.asarray(metrics[name]).sum() for name in ddpg.METRICS]
        self._metric_count += len(metrics[next(iter(ddpg.METRICS))])
        self.updates_done += n
        self.set_actor(actor)

    def _check_finite(self, metrics: dict, actor: ddpg.Nets, step: int, n: int) -> None:
        """DivergedError naming the first non-finite quantity of the n updates dispatched at env step `step`."""
        for name, what in ddpg.METRICS.items():
            values = np.asarray(metrics[name])
            bad = ~np.isfinite(values)
            if bad.any():
                i = int(np.argmax(bad))
                self.diverged(f"{what} is {values[i]} in update {i + 1} of the {n} run at env step {step}")
        for path, leaf in jax.tree_util.tree_flatten_with_path((actor.params, actor.stats))[0]:
            if not np.all(np.isfinite(leaf)):
                self.diverged(f"the actor's {('parameters', 'batch-norm statistics')[path[0].idx]} "
                              f"{jax.tree_util.keystr(path[1:])} are not finite after the {n} updates run at env "
                              f"step {step}")

    def diverged(self, what: str):
        saved = (f"latest/ still holds env step {self.checkpoint_step}, which --resume continues from"
                 if self.checkpoint_step is not None else "no checkpoint was written yet")
        raise DivergedError(f"learning diverged: {what}; stopped, saving nothing ({saved}); try lower learning "
                            f"rates (--actor-lr {self.cfg.actor_lr:g}, --critic-lr {self.cfg.critic_lr:g}) or "
                            "another --seed")

    # ---- metrics and evaluation -----------------------------------------------------------------------------
    def _train_row(self, succ) -> dict:
        c = self.counters
        means = (self._metric_sums / self._metric_count if self._metric_count
                 else [None] * len(ddpg.METRICS))
        wall, cpu = self._wall, self._cpu
        row = {"kind": "train", "step": c.step, "episode": c.episode, "return": self.ep_return,
               "length": self.length, "success": succ,
               **{name: _f(v) for name, v in zip(ddpg.METRICS, means, strict=True)}, "updates": self.updates_done,
               "steps_per_s": self.length / wall if wall > 0 else None,
               "cpu_steps_per_s": self.length / cpu if cpu > 0 else None, "time_s": round(c.elapsed, 3)}
        self._metric_sums[:] = 0
        self._metric_count = 0
        rundir.append_row(self.metrics_path, row)
        return row

    def evaluate(self, actor: ddpg.Nets) -> dict:
        """An evaluation of `actor` (its metrics row); best/ where it is the best so far."""
        t = time.perf_counter()
        c = self.counters
        recorder = evaluation_recorder(self.cfg, self.run_dir, c.evals, c.step)
        if recorder is None:
            env = self.eval_env
        else:
            from flexsuite.recording import RecordingEnvironment

            env = RecordingEnvironment(self.eval_env, recorder)
        try:
            res = evaluate(env, self.policy(actor), self.cfg.eval_episodes)
        finally:
            if recorder is not None:
                recorder.close()
        c.evals += 1
        c.last_eval, c.last_eval_step = res["return"], c.step
        improved = res["return"] > (-math.inf if c.best_return is None else c.best_return)
        if improved:
            c.best_return, c.best_step = res["return"], c.step
            self._save_best(actor)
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

    def parts(self, agent: Part, train_env: list[Part]) -> list[Part]:
        """Everything a resume restores, in restoring order: the one list `save_latest` and `restore` read.
        `agent` is its networks' part and `train_env` its training environment's (the trainer's)."""
        def generator(g: np.random.Generator):
            return (lambda: g.bit_generator.state), (lambda v: setattr(g.bit_generator, "state", v))

        from agents.envs import get_random_states, set_random_states

        env = self.eval_env
        return [
            agent,
            Part(("replay",), self.replay.state_dict, self.replay.load_state_dict, array=True),
            *resumable.counter_parts(self.counters),
            Part(("rng", "act"), *generator(self.act_rng)),
            Part(("rng", "replay"), *generator(self.replay_rng)),
            Part(("rng", "noise"), self.noise.state_dict, self.noise.load_state_dict),
            *train_env,
            Part(("env_rng", "eval"), lambda: get_random_states(env), lambda v: set_random_states(env, v)),
            # last: the only part that changes a file
            Part(("metrics_offset",), lambda: self.metrics_path.stat().st_size,
                 lambda size: rundir.truncate(self.metrics_path, size)),
        ]

    def _save_best(self, actor: ddpg.Nets) -> None:
        c = self.counters
        arrays = {"actor": checkpoint.tree_to_arrays(actor, "actor")}
        meta = {**self._header("best"), "step": c.step, "episode": c.episode, "eval_return": c.best_return}
        checkpoint.write(self.run_dir, "best", arrays, meta, self.faults)

    def save_latest(self, parts: list[Part], keep_previous: bool = False) -> None:
        arrays, meta = resumable.save(parts)
        checkpoint.write(self.run_dir, "latest", arrays, {**self._header("latest"), **meta}, self.faults,
                         keep_previous=keep_previous)
        self.checkpoint_step = self.counters.step

    def restore(self, parts: list[Part]) -> None:
        """Load the latest checkpoint (read and verified by `run_dir.open_run`), then cut metrics.jsonl to it."""
        arrays, meta = self.latest
        if (meta.get("obs_dim"), meta.get("act_dim")) != (self.obs_dim, self.act_dim):
            raise checkpoint.CheckpointError(
                f"checkpoint in {self.run_dir} has obs/act dims {meta.get('obs_dim')}/{meta.get('act_dim')}, "
                f"the environment {self.obs_dim}/{self.act_dim}: a run of another task")
        resumable.restore(parts, arrays, meta)
        self.latest = None
        self.checkpoint_step = self.counters.step
        self.log(f"resumed {self.run_dir} at step {self.counters.step}, episode {self.counters.episode}")

    # ---- the end --------------------------------------------------------------------------------------------
    def finish(self, actor: ddpg.Nets) -> dict:
        """Re-evaluate the best policy (the final `actor` where none was kept) on final_eval_episodes episodes;
        summary.json's contents."""
        cfg, c = self.cfg, self.counters
        if checkpoint.exists(self.run_dir, "best"):
            policy = load_policy(self.run_dir, "best", action_spec=self.action_spec, obs_spec=self.obs_spec)
        else:
            policy = self.policy(actor)
        res = evaluate(self.make_env(self.seeds["final_env"]), policy, cfg.final_eval_episodes)
        self.faults.point("before_summary")
        summary = {"run_dir": str(self.run_dir), "env": cfg.env_key(), "preset": cfg.preset, "seed": cfg.seed,
                   "steps": c.step, "episodes": c.episode, "updates": self.updates_done,
                   "best_eval_return": c.best_return, "best_step": c.best_step, "final_eval_return": res["return"],
                   "final_eval_return_std": res["return_std"], "final_success_rate": res["success"],
                   "final_eval_episodes": res["episodes"], "final_outcomes": res["outcomes"],
                   "train_time_s": round(c.elapsed, 1)}
        rundir.write_json(self.run_dir / rundir.SUMMARY, summary)
        return summary


def _f(x):
    return None if x is None else float(x)
