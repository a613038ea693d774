"""Composer entities: the arena, the flexible arm, the puck and the flexible ant."""

from flexsuite.entities.ant import FlexAnt
from flexsuite.entities.arena import FlexArena
from flexsuite.entities.arm import FlexArm
from flexsuite.entities.puck import Puck

__all__ = ["FlexAnt", "FlexArena", "FlexArm", "Puck"]
