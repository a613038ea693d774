"""Fast: DDPG learns a toy dm_env task on a tiny budget. Slow (`-m slow`): the learning claims of docs/agents.md."""

import json
import os
import subprocess
import sys
from pathlib import Path

import dm_env
import numpy as np
import pytest
from dm_env import specs

from agents import trainer
from agents.config import make_config

ROOT = Path(__file__).resolve().parents[1]


class PointEnv(dm_env.Environment):
    """x' = clip(x + 0.1 (a - 1)), a in [0, 2] (non-symmetric bounds); reward -x^2; 40 steps; x0 ~ U(-1, 1)."""

    def __init__(self, seed):
        self.random = np.random.RandomState(seed)
        self.task = self  # so the trainer's RNG capture finds `task.random`
        self.x, self.t = 0.0, 0

    def reset(self):
        self.x, self.t = self.random.uniform(-1, 1), 0
        return dm_env.restart({"x": np.array([self.x]), "bias": np.ones(1)})

    def step(self, action):
        self.x = float(np.clip(self.x + 0.1 * (float(action[0]) - 1.0), -2, 2))
        self.t += 1
        obs = {"x": np.array([self.x]), "bias": np.ones(1)}
        if self.t >= 40:
            return dm_env.truncation(-self.x ** 2, obs)
        return dm_env.transition(-self.x ** 2, obs)

    def observation_spec(self):
        return {"x": specs.Array((1,), np.float64, "x"), "bias": specs.Array((1,), np.float64, "bias")}

    def action_spec(self):
        return specs.BoundedArray((1,), np.float64, 0.0, 2.0)


def _random_return(episodes=50):
    env, rng, total = PointEnv(123), np.random.default_rng(0), 0.0
    for _ in range(episodes):
        ts = env.reset()
        while not ts.last():
            ts = env.step(rng.uniform(0, 2, 1))
            total += ts.reward
    return total / episodes


def test_ddpg_learns_toy_task_and_critic_loss_falls(tmp_path):
    cfg = make_config("modern", suite="dm_control", domain="point", task="toy", steps=4000, heatup_steps=400,
                      actor_hidden=(64, 64), critic_hidden=(64, 64), actor_lr=1e-3, update_every=20,
                      eval_every_episodes=20, eval_episodes=5, final_eval_episodes=20)
    summary = trainer.Trainer(cfg, tmp_path / "run", progress=False, env_factory=PointEnv).train()
    rows = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    losses = [r["critic_loss"] for r in rows if r["kind"] == "train" and r["critic_loss"] is not None]
    random_return = _random_return()
    assert summary["final_eval_return"] > 0.4 * random_return, (summary, random_return)  # returns are < 0
    assert np.mean(losses[-10:]) < np.mean(losses[:10])


# ---- docs/agents.md's learning claims: minutes to hours each (run with `pytest -m slow`) ------------------------
# Runs go to $FLEXSUITE_LEARNING_LOGDIR (default: a temporary directory) under the names
# benchmarks/learning_runs.sh uses, so finished runs of that script are reused, and killed ones resumed.


def _train(tmp_path, name, *args):
    logdir = Path(os.environ.get("FLEXSUITE_LEARNING_LOGDIR", tmp_path))
    run_dir = logdir / name
    if not (run_dir / "summary.json").exists():
        resume = ["--resume"] if (run_dir / "config.json").exists() else []
        env = {**os.environ, "MUJOCO_GL": "disable"}
        subprocess.run([sys.executable, "-m", "agents.train", "--no-progress", "--run-dir", str(run_dir), *resume,
                        *args, "--steps", "100000"], check=True, cwd=ROOT, env=env, stdout=subprocess.DEVNULL)
    return json.loads((run_dir / "summary.json").read_text())


@pytest.mark.slow
@pytest.mark.parametrize("preset,threshold,needed", [("paper", 600, 3), ("modern", 850, 2)])
def test_cartpole_balance_best_eval(tmp_path, preset, threshold, needed):
    """docs/agents.md's claim: best mean eval return within 100k steps >= 600 for 3 of 3 seeds (paper), >= 850
    for 2 of 3 (modern)."""
    best = [_train(tmp_path, f"cartpole-balance-{preset}-s{seed}", "--suite", "dm_control", "--domain",
                   "cartpole", "--task", "balance", "--preset", preset, "--seed", str(seed))["best_eval_return"]
            for seed in range(3)]
    assert sum(b >= threshold for b in best) >= needed, best


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["paper", "modern"])
@pytest.mark.parametrize("flex", [0, 4, 8])
def test_flex_reacher_reach_success(tmp_path, preset, flex):
    """docs/agents.md's claim: final 100-episode success rate >= 90% within 100k steps for at least 4 of 5 seeds."""
    rates = [_train(tmp_path, f"flex_reacher-reach-flex{flex}-angles-{preset}-s{seed}", "--suite", "flexsuite",
                    "--domain", "flex_reacher", "--task", "reach", "--flex", str(flex), "--sensors", "angles",
                    "--preset", preset, "--seed", str(seed))["final_success_rate"] for seed in range(5)]
    assert sum(r >= 0.9 for r in rates) >= 4, rates


def test_overlap_mode_is_deterministic_and_counts_updates(tmp_path):
    cfg = make_config("modern", suite="dm_control", domain="point", task="toy", steps=900, heatup_steps=100,
                      actor_hidden=(16, 16), critic_hidden=(16, 16), update_every=30, overlap_updates=True,
                      eval_every_episodes=5, eval_episodes=1, final_eval_episodes=2)
    runs = []
    for name in ("a", "b"):
        s = trainer.Trainer(cfg, tmp_path / name, progress=False, env_factory=PointEnv).train()
        rows = [json.loads(x) for x in (tmp_path / name / "metrics.jsonl").read_text().splitlines()]
        runs.append(([{k: v for k, v in r.items() if k not in trainer.TIMING_FIELDS} for r in rows], s))
        assert s["updates"] == 800
    assert runs[0][0] == runs[1][0]
    assert runs[0][1]["final_eval_return"] == runs[1][1]["final_eval_return"]
