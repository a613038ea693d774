"""Composer tasks, one module per domain, each with a `SUITE` registry of task factories."""
