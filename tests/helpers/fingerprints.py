"""Recorded models and short rollouts of the integer flexibility levels, compared across machines.

`tests/data/integer_levels.npz` holds, per (domain, task, level) of `CASES`, the compiled MuJoCo model (its
binary model file) and what is compared of a 30-control-step rollout (seed 7, the random actions of
`ACTIONS_SEED`): the start, and for the arm tasks the arm hinges' positions and velocities and the rewards.
Recorded (MuJoCo 4.0.1, on an AMD EPYC; 7 of its 9 models are bit for bit those recorded on an Intel Xeon,
the flexible ant's are not) with

    python -m tests.helpers.fingerprints --write

Compared so (docs/reliability.md, "Numbers recorded on another machine", has the measurements):
- the model: integer, boolean and text fields exactly; floating-point fields within `MODEL_RTOL` of the
  field's scale (another CPU changes the last bits of values computed while the model is built);
- the rollout: only what a 1-ulp change of the start cannot move, within `ROLLOUT_ATOL`: the arm's joints
  and the rewards of the arm tasks (the thrower's puck rests on the table in contact, and a 1-ulp nudge moves
  it by up to 1.4e-4 m and 0.22 rad/s within the 30 steps), and the ant's start (its feet start exactly on
  the floor: a 1-ulp nudge moves its state by up to 1.7e-2 after the first control step, as much as a 1%
  stronger motor).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np

from flexsuite import suite

DATA = Path(__file__).resolve().parents[1] / "data" / "integer_levels.npz"
CASES = tuple((domain, task, level) for domain, task in (("flex_reacher", "stay"), ("flex_thrower", "throw"),
                                                         ("flex_ant", "walk")) for level in (0, 1, 8))
STEPS = 30
ENV_SEED = 7
ACTIONS_SEED = 0
MODEL_RTOL = 1e-12  # measured rounding noise: about 4e-15 (16 ulps) between the ant's mirror-image legs
# Further `task_kwargs` of the recorded environments: tasks version 1's, the tasks of the time (`flexsuite.versions`;
# version 2's arm is another model, the ant is the same in every version).
RECORDED_TASK_KWARGS: dict = {"version": 1}
ROLLOUT_ATOL = 1e-9  # measured under 1-ulp nudged starts: 2.2e-16 (arm joints, rewards); a 1% change: >= 1e-5


@dataclasses.dataclass(frozen=True)
class Fingerprint:
    """model: the compiled model; start: qpos after the reset; positions (STEPS, nq), velocities (STEPS, nv)
    and rewards (STEPS,) of the rollout; arm_qpos, arm_dofs: the qpos and qvel indices of the arm's hinges
    (empty for the ant)."""

    model: mujoco.MjModel
    start: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    rewards: np.ndarray
    arm_qpos: np.ndarray
    arm_dofs: np.ndarray

    def rollout(self) -> dict[str, np.ndarray]:
        """The start and the whole rollout, by name."""
        return dict(start=self.start, positions=self.positions, velocities=self.velocities, rewards=self.rewards)

    def stable(self) -> dict[str, np.ndarray]:
        """What a 1-ulp change of the start cannot move (module docstring), by name: the start, and for the
        arm tasks the arm hinges' positions and velocities and the rewards."""
        if not self.arm_qpos.size:
            return {"start": self.start}
        return dict(start=self.start, arm_positions=self.positions[:, self.arm_qpos],
                    arm_velocities=self.velocities[:, self.arm_dofs], rewards=self.rewards)


@dataclasses.dataclass(frozen=True)
class Recorded:
    """A recorded case: its model and its `Fingerprint.stable` parts."""

    model: mujoco.MjModel
    stable: dict[str, np.ndarray]


NOT_SAVED = ("signature",)  # the compiling mjSpec's signature: not in MuJoCo's binary model file


def _struct_fields(prefix: str, struct, fields: dict[str, np.ndarray]) -> None:
    for name in dir(struct):
        value = getattr(struct, name)
        if name.startswith("_") or callable(value) or prefix + name in NOT_SAVED:
            continue
        if isinstance(value, bytes):
            fields[prefix + name] = np.frombuffer(value, np.uint8)
        elif isinstance(value, (np.ndarray, bool, int, float)):
            fields[prefix + name] = np.array(value)
        elif type(value).__module__.startswith("mujoco"):
            _struct_fields(f"{prefix}{name}.", value, fields)


def model_fields(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Every field of a compiled model that MuJoCo's binary model file holds, name -> array (`opt.`, `stat.`,
    `vis.` for the nested structs; text as uint8)."""
    fields: dict[str, np.ndarray] = {}
    _struct_fields("", model, fields)
    return fields


def record(domain: str, task: str, flex, **task_kwargs) -> Fingerprint:
    """The model and the 30-step rollout of (domain, task) at `flex`, seed `ENV_SEED`, with the further
    `task_kwargs` of `suite.load` (`RECORDED_TASK_KWARGS` for the recorded cases)."""
    env = suite.load(domain, task, task_kwargs=dict(flex=flex, random=ENV_SEED, **task_kwargs))
    env.reset()
    start = env.physics.data.qpos.copy()
    rng = np.random.default_rng(ACTIONS_SEED)
    positions, velocities, rewards = [], [], []
    for _ in range(STEPS):
        timestep = env.step(rng.uniform(-1, 1, env.action_spec().shape))
        positions.append(env.physics.data.qpos.copy())
        velocities.append(env.physics.data.qvel.copy())
        rewards.append(timestep.reward)
    model = env.physics.model
    arm = [i for i in range(model.njnt) if model.joint(i).name.startswith("arm/")]  # hinges: one qpos, one dof
    return Fingerprint(model.ptr, start, np.array(positions), np.array(velocities), np.array(rewards, float),
                       model.jnt_qposadr[arm].copy(), model.jnt_dofadr[arm].copy())


def _binary(model: mujoco.MjModel) -> np.ndarray:
    buffer = np.zeros(mujoco.mj_sizeModel(model), np.uint8)
    mujoco.mj_saveModel(model, None, buffer)
    return buffer


def _key(domain: str, task: str, level: int) -> str:
    return f"{domain}/{task}/{level}"


def load(domain: str, task: str, level: int) -> Recorded:
    """The recorded fingerprint of an integer level (`DATA`)."""
    prefix = _key(domain, task, level) + "/"
    with np.load(DATA) as data:
        arrays = {name[len(prefix):]: data[name] for name in data.files if name.startswith(prefix)}
    try:
        model = mujoco.MjModel.from_binary_path("recorded.mjb", {"recorded.mjb": arrays.pop("model").tobytes()})
    except ValueError as error:  # MuJoCo's binary models are read by the version that wrote them only
        raise RuntimeError(f"{DATA} was recorded with another MuJoCo ({error}); record it again with"
                           " `python -m tests.helpers.fingerprints --write` on the code before the change") from error
    return Recorded(model, arrays)


def model_differences(recorded: mujoco.MjModel, fresh: mujoco.MjModel) -> list[str]:
    """The fields where two models differ: names, shapes, dtypes and non-float values exactly; floats by more
    than `MODEL_RTOL` of the larger of the value and the recorded field's largest finite magnitude."""
    recorded_fields, fresh_fields = model_fields(recorded), model_fields(fresh)
    problems = [f"field {name!r} only in one model" for name in sorted(set(recorded_fields) ^ set(fresh_fields))]
    for name in sorted(set(recorded_fields) & set(fresh_fields)):
        a, b = recorded_fields[name], fresh_fields[name]
        if a.shape != b.shape or a.dtype != b.dtype:
            problems.append(f"{name}: shape/dtype {a.shape} {a.dtype} recorded, {b.shape} {b.dtype} now")
        elif not np.issubdtype(a.dtype, np.floating):
            if not np.array_equal(a, b):
                problems.append(f"{name}: differs at {np.argwhere(a != b)[:3].tolist()} (compared exactly)")
        elif a.size:
            scale = np.max(np.abs(a[np.isfinite(a)]), initial=0.0)
            with np.errstate(invalid="ignore"):
                close = np.abs(a - b) <= MODEL_RTOL * np.maximum(np.abs(a), scale)
            bad = ~((a == b) | (np.isnan(a) & np.isnan(b)) | close)
            if bad.any():
                index = tuple(np.argwhere(bad)[0])
                problems.append(f"{name}: {a[index]!r} recorded, {b[index]!r} now at {index}")
    return problems


def write(path: Path = DATA) -> None:
    """Records every case of `CASES` into `path`."""
    arrays = {}
    for domain, task, level in CASES:
        fingerprint = record(domain, task, level, **RECORDED_TASK_KWARGS)
        prefix = _key(domain, task, level) + "/"
        arrays[prefix + "model"] = _binary(fingerprint.model)
        arrays.update({prefix + name: array for name, array in fingerprint.stable().items()})
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays)


def assert_matches_the_recording(recorded: Recorded, fresh: Fingerprint) -> None:
    """The model field by field and the stable parts of the rollout within their tolerances
    (this module's docstring)."""
    assert model_differences(recorded.model, fresh.model) == []
    assert recorded.stable.keys() == fresh.stable().keys()
    for name, array in recorded.stable.items():
        np.testing.assert_allclose(fresh.stable()[name], array, rtol=0, atol=ROLLOUT_ATOL, err_msg=name)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="Record tests/data/integer_levels.npz.")
    parser.add_argument("--write", action="store_true", help=f"rewrite {DATA}")
    if parser.parse_args().write:
        write()

