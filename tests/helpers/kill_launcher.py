"""Test-only: run flexsuite-train with a fault that SIGKILLs the process at a chosen point (`agents.faults`):
`KillAt`, which `tests.helpers.train_cli` gives the processes it forks, or from the command line:

    python -m tests.helpers.kill_launcher step:610 <flexsuite-train arguments>   # right after env step 610
    python -m tests.helpers.kill_launcher final ...                               # after the final re-evaluation
    python -m tests.helpers.kill_launcher checkpoint:latest:3 ...                 # inside the 3rd latest/ write
"""

from __future__ import annotations

import os
import signal
import sys

from agents import train
from agents.faults import Faults


class KillAt(Faults):
    """SIGKILL at one moment: `step:<n>` (after env step n, before the updates due then), `final` (before
    summary.json), or `checkpoint:<name>:<k>` (in the k-th write of checkpoint `name`, after its first file)."""

    def __init__(self, when: str):
        self.when = when
        self.writes: dict[str, int] = {}
        kind = when.split(":")[0]
        if kind not in ("step", "final", "checkpoint"):
            raise ValueError(f"unknown kill point {when!r}; valid: step:<n>, final, checkpoint:<name>:<k>")

    def point(self, name: str, **where) -> None:
        if name == "after_env_step" and self.when == f"step:{where['step']}":
            _die()
        elif name == "before_summary" and self.when == "final":
            _die()
        elif name == "checkpoint_file_written" and where["index"] == 0:
            self.writes[where["checkpoint"]] = k = self.writes.get(where["checkpoint"], 0) + 1
            if self.when == f"checkpoint:{where['checkpoint']}:{k}":
                _die()


def _die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


if __name__ == "__main__":
    sys.exit(train.main(sys.argv[2:], faults=KillAt(sys.argv[1])))
