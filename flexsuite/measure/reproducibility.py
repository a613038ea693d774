"""Running the simulations as another CPU would: every episode's start nudged by one unit in the last place.

Another CPU (other SIMD paths in numpy, OpenBLAS and libm) changes the last bits of a few numbers; a chaotic
rollout (the ant's contacts) amplifies them, so a number recorded on one machine is only reproducible on
another within a tolerance. Nudging the start by 1 ulp is the same kind of change, made on purpose, here:

    from flexsuite.measure.reproducibility import nudged_starts
    with nudged_starts(seed=3):
        scores = reference_scores("flex_ant", "walk", 4, episodes=3)   # as another machine might score it

    python -m flexsuite.measure.reproducibility --nudges 10    # how far docs/tasks.md's generated numbers move

`docs/reliability.md` ("Numbers recorded on another machine") measures how far the documented numbers move
so, and `flexsuite.measure.doc_tables` compares the generated tables within those tolerances.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import numpy as np

from flexsuite.environment import FlexEnvironment


def nudge(values: np.ndarray, signs: np.ndarray) -> np.ndarray:
    """`values` moved by one unit in the last place, up where `signs` > 0, down elsewhere (same shape)."""
    return np.nextafter(values, np.where(signs > 0, np.inf, -np.inf))


@contextlib.contextmanager
def nudged_starts(seed: int) -> Iterator[None]:
    """Within the block, every flexsuite environment's episode starts with each generalised position (qpos)
    moved by 1 ulp, up or down at random (`np.random.default_rng(seed)`, one draw per episode), after the
    task's own start and before the first observation. Environments built with `suite.load` inside or outside
    the block are affected while it runs; nothing else changes (the draws of the task's own random state are
    untouched)."""
    rng = np.random.default_rng(seed)
    original = FlexEnvironment.reset
    active = [True]  # an environment kept after the block starts its episodes as before

    def nudge_start(physics, random_state) -> None:
        if not active[0]:
            return
        qpos = physics.data.qpos
        qpos[:] = nudge(qpos, rng.integers(0, 2, qpos.shape))

    def reset(self):
        if getattr(self, "_nudge_hook", None) is not nudge_start:
            self._hooks.add_extra_hook("initialize_episode", nudge_start)  # inside composer's reset_context
            self._nudge_hook = nudge_start
        return original(self)

    FlexEnvironment.reset = reset
    try:
        yield
    finally:
        FlexEnvironment.reset = original
        active[0] = False


def main(argv: list[str] | None = None) -> int:
    import argparse
    import json

    from flexsuite.measure import doc_tables, report

    parser = argparse.ArgumentParser(description="Regenerate docs/tasks.md's tables from nudged starts and print"
                                     " how far each column's numbers move (JSON: column -> largest change).")
    parser.add_argument("--nudges", type=int, default=10, help="nudged regenerations, seeds 0..N-1 (default 10)")
    args = parser.parse_args(argv)
    if args.nudges < 1:
        parser.error(f"--nudges must be at least 1, got {args.nudges}")
    reference = report.generated_markdown()
    others = []
    for seed in range(args.nudges):
        with nudged_starts(seed):
            others.append(report.generated_markdown())
        print(f"nudge {seed + 1}/{args.nudges}: {json.dumps(doc_tables.column_spread(reference, others))}",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
