"""Speed measurements and reproduction scripts; each runs as a module from the repository root, e.g.
``python -m benchmarks.env_step --help``. Results, with machine, date and command: ``benchmarks/RESULTS.md``."""
