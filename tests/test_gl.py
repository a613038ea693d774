"""The one MUJOCO_GL rule (`flexsuite._gl`): importing flexsuite or agents switches rendering off only when
MUJOCO_GL is unset and there is no display, and never overwrites a user's value."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from flexsuite._gl import configure_mujoco_gl

ROOT = Path(__file__).resolve().parents[1]

CASES = [  # (the environment's variables, MUJOCO_GL after the import; None: unset)
    ({}, "disable"),
    ({"DISPLAY": ""}, "disable"),
    ({"DISPLAY": ":0"}, None),
    ({"WAYLAND_DISPLAY": "wayland-0"}, None),
    ({"MUJOCO_GL": "egl"}, "egl"),
    ({"MUJOCO_GL": "osmesa"}, "osmesa"),
    ({"MUJOCO_GL": "glfw", "DISPLAY": ":0"}, "glfw"),
]


@pytest.mark.parametrize(("variables", "expected"), CASES)
def test_configure_mujoco_gl(variables, expected):
    environ = dict(variables)
    assert configure_mujoco_gl(environ) == expected
    assert environ.get("MUJOCO_GL") == expected
    assert {k: v for k, v in environ.items() if k != "MUJOCO_GL"} == {
        k: v for k, v in variables.items() if k != "MUJOCO_GL"}


@pytest.mark.parametrize("module", ["flexsuite", "agents.envs", "agents.record"])
@pytest.mark.parametrize(("variables", "expected"), [CASES[0], CASES[2], CASES[3], CASES[4]])
def test_importing_sets_mujoco_gl_by_the_one_rule(module, variables, expected):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    env.update(variables, PYTHONPATH=str(ROOT))
    code = f"import os, {module}; print(os.environ.get('MUJOCO_GL'))"
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == str(expected)
