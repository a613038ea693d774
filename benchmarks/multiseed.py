"""Multi-seed training speed (agents.multiseed): K members' DDPG updates in one call, vmapped or mapped over the
members, against one member's update (K = 1, the single run's); then end to end, a K-member `MultiSeedTrainer`
against K single runs one after another, on flex_reacher/stay.

    .venv/bin/python -m benchmarks.multiseed                     # K = 1, 4, 16; prints a JSON report
    .venv/bin/python -m benchmarks.multiseed --members 1 20 180 --skip-e2e   # the GPU sizes, updates only

Per-seed rates are what one member gets: updates/s per seed = K x updates per call x calls / seconds / K.
A speed-up above 1 means the K members train faster together than one after another.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import jax
import numpy as np

from agents import ddpg
from agents.config import make_config
from agents.multiseed import MultiSeedTrainer, member_configs
from agents.trainer import Trainer, make_update_fn, stack_states

OBS_DIM, ACT_DIM = 5, 1  # flex_reacher with "angles"


def _batches(rng: np.random.Generator, k: int, n: int, batch_size: int) -> ddpg.Batch:
    def normal(*shape):
        return rng.standard_normal((k, n, batch_size, *shape)).astype(np.float32)

    return ddpg.Batch(normal(OBS_DIM), np.tanh(normal(ACT_DIM)), normal(), np.ones((k, n, batch_size), np.float32),
                      normal(OBS_DIM))


def _calls_per_s(update_fn, state, batches, calls: int) -> float:
    """Calls per second of a jitted (state, batches) -> (state, metrics), after one compiling call."""
    state, _ = update_fn(state, batches)
    jax.block_until_ready(state)
    start = time.perf_counter()
    for _ in range(calls):
        state, _ = update_fn(state, batches)
    jax.block_until_ready(state)
    return calls / (time.perf_counter() - start)


def update_rates(members: list[int], calls: int, preset: str) -> list[dict]:
    """Updates/s per seed for each K, vmap and loop, against the single update function (K = 1)."""
    cfg = make_config(preset)
    hp = ddpg.DDPGHyperparams.from_config(cfg)
    n, rng = cfg.update_every, np.random.default_rng(0)
    state = ddpg.init(jax.random.PRNGKey(0), OBS_DIM, ACT_DIM, hp)
    batch = jax.tree_util.tree_map(lambda x: x[0], _batches(rng, 1, n, cfg.batch_size))
    base = _calls_per_s(ddpg.make_update_fn(hp), state, batch, calls) * n
    out = []
    for k in members:
        row = {"members": k, "single_updates_per_s": base}
        for mode in ("vmap", "loop"):
            stacked = stack_states([ddpg.init(jax.random.PRNGKey(s), OBS_DIM, ACT_DIM, hp) for s in range(k)])
            per_seed = _calls_per_s(make_update_fn(hp, mode), stacked, _batches(rng, k, n, cfg.batch_size),
                                    calls) * n
            row[f"{mode}_updates_per_s_per_seed"] = per_seed
            row[f"{mode}_speedup_over_one_after_another"] = per_seed * k / base
        out.append(row)
    return out


def end_to_end(members: list[int], steps: int, preset: str, threads: int) -> list[dict]:
    """Member env steps/s (with their updates) of a K-member run against K single runs one after another."""
    cfg = make_config(preset, domain="flex_reacher", task="stay", steps=steps, heatup_steps=min(1000, steps // 3),
                      eval_episodes=0, final_eval_episodes=1, checkpoint_every_steps=10 * steps)
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        Trainer(cfg, Path(tmp) / "single", progress=False).train()
        single = steps / (time.perf_counter() - start)
        for k in members:
            configs = member_configs(cfg, list(range(k)), [4])
            trainer = MultiSeedTrainer(configs, Path(tmp) / f"k{k}", progress=False, threads=threads)
            start = time.perf_counter()
            trainer.train()
            total = k * steps / (time.perf_counter() - start)
            out.append({"members": k, "single_run_steps_per_s": single, "member_steps_per_s_total": total,
                        "member_steps_per_s_per_seed": total / k, "speedup_over_one_after_another": total / single})
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--members", type=int, nargs="+", default=[1, 4, 16])
    p.add_argument("--calls", type=int, default=6, help="update calls per measurement (update_every updates each)")
    p.add_argument("--steps", type=int, default=3000, help="env steps per member, end to end")
    p.add_argument("--threads", type=int, default=1, help="MuJoCo threads of the multi-seed batch")
    p.add_argument("--preset", default="paper")
    p.add_argument("--skip-e2e", action="store_true")
    args = p.parse_args(argv)
    report = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
              "jax": jax.__version__, "device": str(jax.devices()[0]), "preset": args.preset,
              "updates": update_rates(args.members, args.calls, args.preset)}
    if not args.skip_e2e:
        report["end_to_end"] = end_to_end(args.members, args.steps, args.preset, args.threads)
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
