"""flexsuite: flexible-robot tasks for dm_control.

    from flexsuite import suite
    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=4, sensors="angles"))

Importing flexsuite applies `flexsuite._gl.configure_mujoco_gl` before dm_control loads: with ``MUJOCO_GL``
unset and no display (``DISPLAY``, ``WAYLAND_DISPLAY``), rendering is switched off (``MUJOCO_GL=disable``),
which keeps dm_control from printing GLFW errors; a value you set (``MUJOCO_GL=egl`` to render headlessly on a
GPU, ``osmesa`` in software) is never overwritten.
"""

from flexsuite._gl import configure_mujoco_gl

configure_mujoco_gl()

__version__ = "0.1.0"
