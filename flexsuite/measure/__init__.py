"""Measurement and documentation tooling of the tasks, apart from the environments themselves.

What flexibility does to the compiled tasks, measured: the arm's bending (`dynamics`), the ant's ball joints
(`ant_dynamics`), what flexibility does to control (`control_effects`), how much of the bend the task inputs
give away (`leak`), whether the thrower's puck tips and rolls (`puck_tipping`), the reference scores of every
task (`baselines`, the ``flexsuite-baselines`` command), the generated tables of docs/tasks.md (`report`),
comparing generated tables with their regeneration (`doc_tables`) and 1-ulp nudged starts
(`reproducibility`). The environment package (`flexsuite` outside this folder) never imports it; this package
imports the environments.
"""
