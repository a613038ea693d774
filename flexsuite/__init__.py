"""flexsuite: flexible-robot tasks for dm_control.

    from flexsuite import suite
    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=4, sensors="angles"))

On a machine with no display and no ``MUJOCO_GL`` set, rendering is switched off before dm_control loads
(``MUJOCO_GL=disable``), which keeps dm_control from printing GLFW errors; set ``MUJOCO_GL=egl`` yourself to
render headlessly on a GPU.
"""

import os

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "disable"

__version__ = "0.1.0"
