"""Compatibility: the names `agents.loop` held before the training loop, the policy and the run-directory
rules got their own modules. New code imports them from where they live:

- `agents.trainer`: `Trainer`, `DivergedError`, `seeds`, `run_name`, `TIMING_FIELDS`;
- `agents.policy`: `Policy`, `load_policy`, `evaluate`;
- `agents.run_dir`: `RunDirError`, `WriteError`, `prepare_run_dir`.
"""

from agents.policy import Policy, evaluate, load_policy
from agents.run_dir import RunDirError, WriteError, prepare_run_dir
from agents.trainer import TIMING_FIELDS, DivergedError, Trainer, run_name, seeds

__all__ = ["TIMING_FIELDS", "DivergedError", "Policy", "RunDirError", "Trainer", "WriteError", "evaluate",
           "load_policy", "prepare_run_dir", "run_name", "seeds"]
