"""The multi-seed runs the tests share: `MEMBERS` (4 members: levels 0 and 8, seeds 0 and 1, a checkpoint every
300 steps) of `tests.helpers.train_cli.TINY`, and the comparison of two such runs member by member."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from tests.helpers.train_cli import final_arrays, rows, train_cli

MEMBERS = ["--seeds", "0,1", "--flex", "0,8", "--checkpoint-every-steps", "300"]


def multiseed_cli(run_dir, *extra, kill: str | None = None):
    """flexsuite-train TINY as the 4-member run `MEMBERS`; `kill` as in `train_cli`."""
    return train_cli(run_dir, *MEMBERS, *extra, kill=kill)


def summary(run_dir) -> dict:
    """summary.json without what differs between two runs (their directory, their time)."""
    data = json.loads((Path(run_dir) / "summary.json").read_text())
    return {k: v for k, v in data.items() if k not in ("run_dir", "train_time_s")}


def assert_same_members(a_run: Path, b_run: Path) -> None:
    """Every member of two `MEMBERS` runs: the same metrics, summary and final agent, bit for bit."""
    for level in (0, 8):
        for seed in (0, 1):
            a, b = a_run / f"flex{level}" / f"seed_{seed}", b_run / f"flex{level}" / f"seed_{seed}"
            assert rows(a) == rows(b)
            assert summary(a) == summary(b)
            agent_a, agent_b = final_arrays(a), final_arrays(b)
            for key in agent_a:
                assert np.array_equal(agent_a[key], agent_b[key]), key
