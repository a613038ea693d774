"""The paper's three experiments as resumable sweeps on Ray (docs/experiments.md).

`definitions` (the experiments and scales, as data), `sweep` (an experiment at a scale expanded into runs and
its version), `layout` (the results folder, what is done), `registry` (the kinds of job as registered plug-ins:
which jobs a sweep has, what one does, what it adds to the report), `kinds` (the built-in ones, registered
here), `work` (what one job does), `runner` (the
sweep on Ray), `progress` (the display), `tables` (the CSVs), `information` (exp3's Fig. 4 section and figure),
`figures` (the paper's Figs 1-3), `claims` (the statistics that test its three claims), `randomised` (exp4's
figure and summary) and `report` (report.md), `cli` (`flexsuite-experiment`).
"""

from analysis.experiments import kinds  # noqa: F401  (registers the built-in kinds of job)
