"""The paper's three experiments as resumable sweeps on Ray (docs/experiments.md).

`definitions` (the experiments and scales, as data), `sweep` (an experiment at a scale expanded into runs and
its version), `layout` (the results folder, what is done), `work` (what one job does), `runner` (the sweep on
Ray), `progress` (the display), `tables` (the CSVs), `figures` (the paper's Figs 1-3), `claims` (the statistics
that test its three claims) and `report` (report.md), `cli`
(`flexsuite-experiment`).
"""
