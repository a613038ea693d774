"""Shared pytest set-up: no display on CI machines, so MuJoCo rendering is disabled before dm_control loads."""

import os

os.environ.setdefault("MUJOCO_GL", "disable")
