"""The documentation's generated tables match the code."""

from __future__ import annotations

from pathlib import Path

from flexsuite import report

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_tasks_doc_tables_match_the_compiled_models():
    document = (DOCS / "tasks.md").read_text(encoding="utf-8")
    generated = report.generated_markdown()
    assert generated in document, "docs/tasks.md is stale: run `python -m flexsuite.report --write docs/tasks.md`"


def test_splice_replaces_only_the_generated_block():
    old = f"intro\n\n{report.GENERATED_START}\nold table\n{report.GENERATED_END}\n\noutro\n"
    new = report.splice(old, f"{report.GENERATED_START}\nnew\n{report.GENERATED_END}")
    assert new == f"intro\n\n{report.GENERATED_START}\nnew\n{report.GENERATED_END}\n\noutro\n"
