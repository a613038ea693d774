"""The `flex_ant` domain (being written)."""

from dm_control.utils import containers

SUITE = containers.TaggedTasks()
