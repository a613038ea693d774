"""A script run where MuJoCo can render: a fresh Python process with ``MUJOCO_GL=egl`` (the test process runs with
rendering off, tests/conftest.py), the test skipped with the script's reason where EGL cannot render."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CANNOT_RENDER = 77  # the exit status a script gives, with the reason on stdout, where it cannot render


def run_with_egl(script: str) -> subprocess.CompletedProcess:
    """Runs `script` (``python -c``) from the repository root with ``MUJOCO_GL=egl``; skips the calling test with
    the script's stdout where it exits `CANNOT_RENDER`; asserts it succeeded otherwise, and returns it."""
    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(ROOT)}
    result = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300,
                            cwd=ROOT)
    if result.returncode == CANNOT_RENDER:
        pytest.skip(f"MUJOCO_GL=egl cannot render here: {result.stdout.strip()}")
    assert result.returncode == 0, result.stderr
    return result
