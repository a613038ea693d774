"""The arena every flexsuite task is built in: a floor, a light and the global physics options."""

from __future__ import annotations

from dm_control import composer, mjcf

PHYSICS_TIMESTEP = 0.002  # seconds; well under 1/20 of the stiffest natural period (0.05 s)


class FlexArena(composer.Arena):
    """A flat floor with the global settings of the suite.

    The integrator is ``implicitfast`` (joint damping integrated implicitly); springs are explicit, so the
    physics timestep (0.002 s) is kept at 1/25 of the stiffest natural period in `flexsuite.levels`.
    The floor collides with free objects (collision bit 1) but not with the arm (bit 2).
    """

    def _build(self, name: str = "arena", floor_size: float = 2.0) -> None:
        self._mjcf_root = mjcf.RootElement(model=name)
        self._mjcf_root.compiler.angle = "radian"
        self._mjcf_root.option.timestep = PHYSICS_TIMESTEP
        self._mjcf_root.option.integrator = "implicitfast"
        self._mjcf_root.visual.headlight.ambient = (0.4, 0.4, 0.4)
        self._mjcf_root.asset.add(
            "texture", name="grid", type="2d", builtin="checker", rgb1=(0.2, 0.3, 0.4), rgb2=(0.1, 0.2, 0.3),
            width=300, height=300, mark="edge", markrgb=(0.2, 0.2, 0.2),
        )
        self._mjcf_root.asset.add("material", name="grid", texture="grid", texrepeat=(8, 8), reflectance=0.1)
        self._floor = self._mjcf_root.worldbody.add(
            "geom", name="floor", type="plane", size=(floor_size, floor_size, 0.1), material="grid",
            contype=1, conaffinity=1,
        )
        self._mjcf_root.worldbody.add("light", name="top", pos=(0, 0, 3), dir=(0, 0, -1))
        self._mjcf_root.worldbody.add(
            "camera", name="overhead", pos=(0, 0, 0.8), quat=(1, 0, 0, 0), mode="fixed"
        )

    @property
    def floor(self) -> mjcf.Element:
        return self._floor
