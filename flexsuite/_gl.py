"""The one rule for ``MUJOCO_GL``, applied before dm_control is imported.

dm_control picks its OpenGL backend from ``MUJOCO_GL`` when it is first imported (``glfw`` when unset, which
needs a display). A user's value is never overwritten. Only when ``MUJOCO_GL`` is unset and there is no display
(neither ``DISPLAY`` nor ``WAYLAND_DISPLAY`` is set and non-empty) is rendering switched off
(``MUJOCO_GL=disable``), which keeps dm_control from printing GLFW errors on a headless machine; on a desktop
the variable is left unset, so dm_control renders with its default backend. Set ``MUJOCO_GL=egl`` (GPU) or
``MUJOCO_GL=osmesa`` (software) yourself to render headlessly.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping

DISPLAY_VARIABLES = ("DISPLAY", "WAYLAND_DISPLAY")


def has_display(environ: MutableMapping[str, str] | None = None) -> bool:
    """Whether a display server is named (``DISPLAY`` or ``WAYLAND_DISPLAY`` set and non-empty)."""
    environ = os.environ if environ is None else environ
    return any(environ.get(name) for name in DISPLAY_VARIABLES)


def configure_mujoco_gl(environ: MutableMapping[str, str] | None = None) -> str | None:
    """Sets ``MUJOCO_GL=disable`` in ``environ`` (default `os.environ`) if it is unset and there is no display.

    Returns the value ``MUJOCO_GL`` has afterwards (None: unset, dm_control's default). Has an effect only if
    called before dm_control is first imported.
    """
    environ = os.environ if environ is None else environ
    if "MUJOCO_GL" not in environ and not has_display(environ):
        environ["MUJOCO_GL"] = "disable"
    return environ.get("MUJOCO_GL")


def render_backend() -> str | None:
    """The OpenGL backend dm_control renders with (``"egl"``, ``"osmesa"``, ``"glfw"``), or None where rendering is
    off (``MUJOCO_GL=disable`` and its synonyms, or no backend could be imported). Imports dm_control, so the
    backend is fixed from then on."""
    from dm_control import _render
    from dm_control._render import constants

    backend = _render.BACKEND
    return None if backend is None or backend in constants.NO_RENDERER else backend
