"""Named points in the trainer and the checkpoint writer where a test can make the process fail.

Production code calls `faults.point(name, **where)` at each point; the default `Faults` does nothing there.
A test passes its own subclass (to `Trainer(faults=...)`, `agents.train.main(faults=...)` or
`checkpoint.write(faults=...)`) to SIGKILL the process at a chosen moment and check that a resume loses nothing
(tests/helpers/kill_launcher.py does it for a `flexsuite-train` subprocess). The points:

- `"after_env_step"` (step: the env steps taken so far): right after an environment step, before the updates
  that step makes due;
- `"before_summary"`: after the final re-evaluation, before summary.json is written;
- `"checkpoint_file_written"` (checkpoint: "latest" or "best", index: 0 for the first file): inside a checkpoint
  write, after a file of the new directory is written and before the link is swapped.
"""

from __future__ import annotations

POINTS = ("after_env_step", "before_summary", "checkpoint_file_written")


class Faults:
    """No faults: every point is a no-op. Subclass and override `point` to inject one."""

    def point(self, name: str, **where) -> None:
        """Called by production code at the point `name` (one of POINTS), with what identifies the moment."""


NO_FAULTS = Faults()
