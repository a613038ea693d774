"""N simulations of a flexsuite task stepped together through `mujoco.batch.Batch`.

    from flexsuite.batched import BatchedEnv

    env = BatchedEnv("flex_reacher", "reach", flex=[0, 4, 8, 8], sensors="angles", seeds=[0, 1, 2, 3])
    timestep = env.reset()                        # all rows FIRST
    timestep = env.step(np.zeros((4, 1)))         # (N, A) actions
    timestep.step_type, timestep.reward, timestep.discount, timestep.observation["tip_to_goal"]  # (N,), (N, 2)
    env.diagnostics(), env.outcomes(), env.success()   # (N, ...) arrays of the current states
    env.end_effector()                            # (N, k, 3) metres: the reacher's tip, the puck, the feet

API:

* ``BatchedEnv(domain, task, flex=None, sensors="angles", seeds=0, n=None, threads=1, **task_kwargs)``: ``flex``
  one level for all or one per simulation, in any form of `flexsuite.flexibility` (an integer or float level,
  ``dict(period=..., damping_ratio=...)``, ``dict(timeconst=..., dampratio=...)``; None: the suite's default, as
  ``flex_range`` needs); ``seeds`` one integer seed per simulation, or an integer s for the seeds
  s, s+1, ..., s+N-1; ``n`` the number of simulations where neither list gives it (default 1); ``threads`` the
  batch's ``nthread`` (0: all CPUs); ``task_kwargs`` as `flexsuite.suite.load`'s task-specific ones
  (``task_inputs``, ``terminate_when_unhealthy``, and the per-episode draws ``flex_range``, ``period_range``,
  ``damping_ratio_range``, ``payload``, ``payload_range``). Levels and seeds mix freely in one object.
* ``reset(ids=None) -> BatchedTimeStep`` (every simulation's next episode, all FIRST; with ``ids`` only those
  simulations', one row per id, the others untouched: a trainer resets the rows that ended and steps them all
  on the next call), ``simulation_state(i)`` / ``set_simulation_state(i, state)`` (a simulation's whole state as
  named arrays, mid-episode included: MuJoCo's integration state, the episode's step count and task values, its
  seed stream; restoring it continues bit for bit, as a checkpoint needs), ``step(actions) ->
  BatchedTimeStep`` with actions (N, *action_spec().shape), ``observation_spec()`` / ``action_spec()`` per
  simulation as the suite's environment's, ``diagnostics()``, ``outcomes()`` (dicts of (N, ...) arrays),
  ``success()`` ((N,) bool, or None where the task has no notion of success), ``end_effector()`` ((N, k, 3),
  the task's ``end_effector``, named by ``end_effector_name``), ``units()`` (the task's), ``constant_channels()``
  (`flexsuite.sensors.constant_channels`), ``close()``.
* `BatchedTimeStep`: ``step_type`` (N,) int8 (dm_env's FIRST 0, MID 1, LAST 2), ``reward`` and ``discount``
  (N,) float64, ``observation``: exactly the keys, dtypes and per-simulation shapes of the suite's
  ``observation_spec()``, each (N, ...); ``first()``, ``mid()``, ``last()`` give (N,) bool.

Auto-reset (dm_env semantics per simulation): the step after a simulation's LAST timestep returns that
simulation's FIRST timestep of its next episode and ignores its action row (its non-finite entries included);
in FIRST rows reward and discount are NaN (dm_env's None). LAST comes after 200 control steps (discount 1)
or at a terminal state: the reacher's goal in ``reach``, the ant unhealthy in ``walk`` (discount 0). A
simulation steps on while the others reset. Actions are clipped to the action spec (what the motors apply and
the rewards charge), as `flexsuite.tasks.base.FlexTask` does.

Equivalence: simulation i, with level L and seed s, runs exactly the episodes of ``suite.load(domain, task,
task_kwargs=dict(flex=L, sensors=S, random=s))`` under the same actions: the same start states, observations,
rewards, discounts, step types, diagnostics, end-effector and success, bit for bit (tests/test_batched.py checks
every task, sensor set and levels 0, 1 and 8, across resets, and threads 1 and 2 against each other, and
randomised tasks with fractional and explicit levels).

How:

* Groups: the simulations of one level share a model (each level compiles its own; level 0 has no
  pseudo-joint; equal ``flex`` values of any form share one), so each level is one `mujoco.batch.Batch`; the
  group's rows are mapped back to the caller's order in every result.
* Resets: each group keeps one composer environment of its level, only to reset: a simulation's reset runs the
  composer task's own episode initialisation (`FlexEnvironment.reset_with_random_state`) with that
  simulation's ``np.random.RandomState(seed)``, the stream its own ``suite.load(random=seed)`` environment
  would draw from, copies the integration state (``mj_getState``, ``mjSTATE_INTEGRATION``: time, qpos, qvel,
  act, warm start, ctrl, applied forces, mocap) into its row and takes the task's per-episode values (goal,
  puck start, the ant's start x) from the task
  (``task.episode_values()``). The goal is a model site that no physics depends on: the
  batch's copy of the model keeps the first episode's, so ``get_model``/``get_data`` of the batch would draw a
  stale goal.
* Draws: a task with per-episode draws (`flexsuite.flexibility`) writes the drawn spring and payload into its
  model's fields (``task.episode_model_fields()``: ``jnt_stiffness``, ``dof_damping``, the arm's
  ``body_mass``); the group copies them into the simulation's row of those fields, made per-simulation with
  ``Batch.expand``, and the drawn values into its diagnostics; a simulation's saved state
  (``simulation_state``) carries both (``model_<field>``, ``parameter_<name>``).
* Steps: the controls go into the rows and ``Batch.step(nstep=substeps, stage=mjSTAGE_ACC)`` runs the control
  step's substeps and then mj_forward at the new state, as `FlexTask.after_step`'s ``physics.forward()`` does,
  so derived fields (site and body positions, sensors, ``cfrc_ext``) describe the end of the step.
* Formulas: observations, rewards, terminal states, success, diagnostics and the end-effector come from the
  task's declaration (`flexsuite.tasks.declaration.TaskDeclaration`, ``task.declaration``): the pure functions
  of ``(data, ids, episode)`` the composer task itself interprets, applied to the batch's (n, ...) fields with
  the episode values of each row (taken from the composer task after that row's reset). Any task that declares
  one is batched; nothing here names a task.

A MuJoCo error or a new MuJoCo warning in a simulation raises `dm_control.rl.control.PhysicsError` naming it
(as the suite's environments do by default).
"""

from flexsuite.batched.env import FIRST, LAST, MID, BatchedEnv, BatchedTimeStep

__all__ = ["FIRST", "LAST", "MID", "BatchedEnv", "BatchedTimeStep"]
