"""`flexsuite-train --record eval`: which evaluations are recorded, where, and with what metadata.

Recording never changes learning: the evaluation runs on `flexsuite.recording.RecordingEnvironment`, a
wrapper that observes the episodes (tests/test_train_recording.py checks the parameters are bit-identical).
"""

from __future__ import annotations

from pathlib import Path

from agents import run_dir as rundir
from agents.config import Config


def should_record_evaluation(evaluation_index: int, every: int) -> bool:
    """Whether the `evaluation_index`-th evaluation (0-based) is recorded when every `every`-th one is
    (the first one always; `every` <= 0 records none)."""
    return every > 0 and evaluation_index % every == 0


def evaluation_recording_path(run_dir: Path | str, evaluation_index: int, env_step: int) -> Path:
    """Where an evaluation's recording goes: `run_dir/recordings/eval-<index>-step<env step>.rrd`."""
    return Path(run_dir) / rundir.RECORDINGS / f"eval-{evaluation_index:04d}-step{env_step:08d}.rrd"


def evaluation_recorder(cfg: Config, run_dir: Path | str, evaluation_index: int, env_step: int):
    """A `flexsuite.recording.EpisodeRecorder` for this evaluation where `cfg.record == "eval"` asks for one
    (every `cfg.record_every`-th), else None."""
    if cfg.record != "eval" or not should_record_evaluation(evaluation_index, cfg.record_every):
        return None
    from flexsuite.recording import EpisodeRecorder

    metadata = {**cfg.env_key(), "seed": cfg.seed, "env_step": env_step, "evaluation": evaluation_index,
                "checkpoint": "current policy", "preset": cfg.preset}
    return EpisodeRecorder(evaluation_recording_path(run_dir, evaluation_index, env_step), metadata=metadata)
