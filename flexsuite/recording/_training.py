"""Training-loop helpers for `flexsuite-train --record eval`, kept here only for old imports
(``flexsuite.recording.should_record_evaluation``); they belong to the trainer in `agents/`."""

from __future__ import annotations

import os
from pathlib import Path


def should_record_evaluation(evaluation_index: int, every: int) -> bool:
    """Whether the `evaluation_index`-th evaluation (0-based) is recorded when every `every`-th one is
    (the first one always; `every` <= 0 records none)."""
    return every > 0 and evaluation_index % every == 0


def evaluation_recording_path(run_dir: str | os.PathLike, evaluation_index: int, env_step: int) -> Path:
    """Where `flexsuite-train --record eval` writes an evaluation's recording: ``run_dir/recordings/``."""
    return Path(run_dir) / "recordings" / f"eval-{evaluation_index:04d}-step{env_step:08d}.rrd"
