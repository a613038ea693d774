"""The one MUJOCO_GL rule (`flexsuite._gl`): importing flexsuite or agents switches rendering off only when
MUJOCO_GL is unset (or empty) and there is no display, and never overwrites a user's value; whether a process
can render is read from dm_control's actual backend, so it does not depend on what was imported first."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from flexsuite._gl import configure_mujoco_gl, diagnose, headless_advice

ROOT = Path(__file__).resolve().parents[1]

CASES = [  # (the environment's variables, MUJOCO_GL after the import; None: unset)
    ({}, "disable"),
    ({"DISPLAY": ""}, "disable"),
    ({"DISPLAY": ":0"}, None),
    ({"WAYLAND_DISPLAY": "wayland-0"}, None),
    ({"MUJOCO_GL": "egl"}, "egl"),
    ({"MUJOCO_GL": "osmesa"}, "osmesa"),
    ({"MUJOCO_GL": "glfw", "DISPLAY": ":0"}, "glfw"),
    ({"MUJOCO_GL": ""}, "disable"),  # empty counts as unset (dm_control would read it as glfw)
    ({"MUJOCO_GL": " "}, "disable"),
    ({"MUJOCO_GL": "", "DISPLAY": ":0"}, None),  # unset: dm_control picks its default backend
]


@pytest.mark.parametrize(("variables", "expected"), CASES)
def test_configure_mujoco_gl(variables, expected):
    environ = dict(variables)
    assert configure_mujoco_gl(environ) == expected
    assert environ.get("MUJOCO_GL") == expected
    assert {k: v for k, v in environ.items() if k != "MUJOCO_GL"} == {
        k: v for k, v in variables.items() if k != "MUJOCO_GL"}


@pytest.mark.parametrize("module", ["flexsuite", "agents.envs", "agents.record"])
@pytest.mark.parametrize(("variables", "expected"), [CASES[0], CASES[2], CASES[3], CASES[4], CASES[7]])
def test_importing_sets_mujoco_gl_by_the_one_rule(module, variables, expected):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    env.update(variables, PYTHONPATH=str(ROOT))
    code = f"import os, {module}; print(os.environ.get('MUJOCO_GL'))"
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == str(expected)


def test_headless_advice_names_each_backend_and_whether_its_library_is_installed():
    advice = headless_advice(lambda name: {"EGL": "libEGL.so.1"}.get(name))
    assert "MUJOCO_GL=egl (libEGL found: libEGL.so.1)" in advice
    assert "MUJOCO_GL=osmesa (libOSMesa not found; Debian: libosmesa6)" in advice


def _advice():
    return "ADVICE"


def test_diagnose():
    off = diagnose(None, "disable", False, _advice)
    assert not off.available and off.backend is None
    assert "rendering is off in this process: MUJOCO_GL=disable" in off.problem and off.problem.endswith("ADVICE")
    with pytest.raises(RuntimeError, match="MUJOCO_GL=disable"):
        off.require()
    assert "MUJOCO_GL='off'" in diagnose(None, "off", True, _advice).problem
    glfw = diagnose("glfw", "disable", False, _advice)  # dm_control imported first, then the rule applied
    assert not glfw.available and glfw.backend == "glfw"
    assert "backend is glfw" in glfw.problem and "there is none" in glfw.problem and "ADVICE" in glfw.problem
    for backend, display in [("glfw", True), ("egl", False), ("osmesa", False)]:
        status = diagnose(backend, None, display, _advice)
        assert status.available and status.backend == backend and status.problem == ""
        status.require()


ORDER_SCRIPT = textwrap.dedent("""
    import json, os, sys
    if sys.argv[1] == "others first":
        import dm_control.suite, gymnasium  # noqa: F401  (dm_control chooses its backend here)
        try:
            import shimmy  # noqa: F401
        except ImportError:
            pass
    import gymnasium
    import flexsuite.gym
    from flexsuite._gl import rendering_status
    env = gymnasium.make("flexsuite/FlexReacherStay-v0", render_mode="rgb_array")
    env.reset(seed=0)
    errors = []
    for _ in range(2):  # the second call too (a GLFW backend without a display used to abort the process)
        try:
            env.render()
        except RuntimeError as error:
            errors.append(str(error))
    print(json.dumps({"render_modes": flexsuite.gym.FlexEnv.metadata["render_modes"], "errors": errors,
                      "available": rendering_status().available, "MUJOCO_GL": os.environ.get("MUJOCO_GL")}))
""")


@pytest.mark.parametrize("variable", [None, ""], ids=["unset", "empty"])
def test_rendering_is_decided_alike_whatever_was_imported_first(variable):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    env["PYTHONPATH"] = str(ROOT)
    if variable is not None:
        env["MUJOCO_GL"] = variable
    results = {}
    for order in ("flexsuite first", "others first"):
        done = subprocess.run([sys.executable, "-c", ORDER_SCRIPT, order], env=env, capture_output=True,
                              text=True, cwd=ROOT, timeout=300)
        assert done.returncode == 0, done.stderr
        results[order] = json.loads(done.stdout.strip().splitlines()[-1])
    for order, result in results.items():
        assert result["render_modes"] == [] and result["available"] is False, (order, result)
        assert result["MUJOCO_GL"] == "disable", (order, result)  # what child processes inherit
        assert len(result["errors"]) == 2 and all("MUJOCO_GL=egl" in e and "MUJOCO_GL=osmesa" in e
                                                  for e in result["errors"]), (order, result)
    assert "backend is glfw" in results["others first"]["errors"][0]  # the message says what happened
