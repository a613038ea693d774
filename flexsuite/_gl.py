"""The one rule for ``MUJOCO_GL``, and the one answer to "can this process render?".

dm_control picks its OpenGL backend from ``MUJOCO_GL`` once, when it is first imported (``glfw`` when unset,
which needs a display; an empty value also means ``glfw`` to dm_control). The rule: a user's value is never
overwritten; an empty value counts as unset; only when ``MUJOCO_GL`` is unset (or empty) and there is no
display (neither ``DISPLAY`` nor ``WAYLAND_DISPLAY`` is set and non-empty) is rendering switched off
(``MUJOCO_GL=disable``), which keeps dm_control from printing GLFW errors on a headless machine; on a desktop
the variable is left unset, so dm_control renders with its default backend. Set ``MUJOCO_GL=egl`` (GPU or
Mesa) or ``MUJOCO_GL=osmesa`` (software) yourself to render headlessly.

Importing flexsuite applies the rule to the variable (which child processes inherit). Whether this process
can render is a separate question, answered by `rendering_status` from the backend dm_control actually chose:
that is what counts when dm_control (or shimmy, or Gymnasium's MuJoCo code) was imported before flexsuite,
so the answer, the error message and every flexsuite environment's behaviour do not depend on import order.
"""

from __future__ import annotations

import ctypes.util
import os
from collections.abc import Callable, Mapping, MutableMapping
from dataclasses import dataclass

DISPLAY_VARIABLES = ("DISPLAY", "WAYLAND_DISPLAY")
# The headless backends a user can choose, with the library each loads and the Debian package providing it.
HEADLESS_BACKENDS = {"egl": ("EGL", "libegl1, with a GPU driver or Mesa"), "osmesa": ("OSMesa", "libosmesa6")}


def has_display(environ: Mapping[str, str] | None = None) -> bool:
    """Whether a display server is named (``DISPLAY`` or ``WAYLAND_DISPLAY`` set and non-empty)."""
    environ = os.environ if environ is None else environ
    return any(environ.get(name) for name in DISPLAY_VARIABLES)


def configure_mujoco_gl(environ: MutableMapping[str, str] | None = None) -> str | None:
    """Applies the rule to ``MUJOCO_GL`` in ``environ`` (default `os.environ`): an empty value is removed (it
    counts as unset); an unset one becomes ``"disable"`` where there is no display.

    Returns the value ``MUJOCO_GL`` has afterwards (None: unset, dm_control's default). dm_control reads the
    variable only when first imported; `rendering_status` says what this process can do whatever the order.
    """
    environ = os.environ if environ is None else environ
    if "MUJOCO_GL" in environ and not environ["MUJOCO_GL"].strip():
        del environ["MUJOCO_GL"]
    if "MUJOCO_GL" not in environ and not has_display(environ):
        environ["MUJOCO_GL"] = "disable"
    return environ.get("MUJOCO_GL")


@dataclass(frozen=True)
class RenderingStatus:
    """Whether this process can render MuJoCo frames through dm_control.

    Attributes:
      backend: dm_control's OpenGL backend (``"egl"``, ``"osmesa"``, ``"glfw"``), or None where rendering is off
        (``MUJOCO_GL=disable`` and its synonyms, or no backend could be imported).
      problem: why rendering cannot work here, with what to do instead (the headless backends and whether
        their libraries are installed); empty where it can.
    """

    backend: str | None
    problem: str = ""

    @property
    def available(self) -> bool:
        return not self.problem

    def require(self) -> None:
        """Raises RuntimeError with `problem` where rendering cannot work; does nothing where it can."""
        if self.problem:
            raise RuntimeError(self.problem)


def installed_library(name: str) -> str | None:
    """The file name of the shared library ``lib<name>`` the dynamic loader finds (``"libEGL.so.1"``), or None."""
    return ctypes.util.find_library(name)


def headless_advice(find_library=installed_library) -> str:
    """How to render without a display, naming each headless backend and whether its library is installed."""
    options = []
    for backend, (library, package) in HEADLESS_BACKENDS.items():
        found = find_library(library)
        state = f"lib{library} found: {found}" if found else f"lib{library} not found; Debian: {package}"
        options.append(f"MUJOCO_GL={backend} ({state})")
    return (f"To render without a display, set {' or '.join(options)} in the environment before Python starts "
            "(dm_control reads MUJOCO_GL once, when it is first imported).")


def diagnose(backend: str | None, variable: str | None, display: bool,
             advice: Callable[[], str] = headless_advice) -> RenderingStatus:
    """The `RenderingStatus` of dm_control's canonical `backend` (None: off), the current ``MUJOCO_GL`` value
    `variable` and whether a display is named; `advice` (called only where rendering cannot work) says how to
    switch it on. `rendering_status` reads the arguments from this process."""
    if backend is None:
        why = ("MUJOCO_GL=disable (yours, or flexsuite's: it sets it where MUJOCO_GL is unset or empty and there "
               "is no display, DISPLAY and WAYLAND_DISPLAY unset)" if variable == "disable" else
               f"dm_control's backend is off (MUJOCO_GL={variable!r} when dm_control was first imported, or no "
               "OpenGL backend could be imported)")
        return RenderingStatus(None, f"MuJoCo rendering is off in this process: {why}. {advice()}")
    if backend == "glfw" and not display:
        return RenderingStatus(backend, (
            "MuJoCo rendering cannot work in this process: dm_control's OpenGL backend is glfw (MUJOCO_GL was "
            "unset, empty or 'glfw' when dm_control was first imported, e.g. by dm_control, shimmy or Gymnasium "
            "imported before flexsuite), which needs a display, and there is none (DISPLAY and WAYLAND_DISPLAY "
            f"unset). {advice()}"))
    return RenderingStatus(backend)


def rendering_status() -> RenderingStatus:
    """What this process can render with: dm_control's chosen backend and the display. Imports dm_control's
    renderer module, so the backend is fixed from then on."""
    from dm_control import _render
    from dm_control._render import constants

    backend = _render.BACKEND
    backend = None if backend is None or backend in constants.NO_RENDERER else backend
    return diagnose(backend, os.environ.get("MUJOCO_GL"), has_display())


def render_backend() -> str | None:
    """The OpenGL backend dm_control renders with where this process can render, else None."""
    status = rendering_status()
    return status.backend if status.available else None
