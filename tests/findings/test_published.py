"""The published findings (the site's page docs/findings/paper-sim.md and docs/findings/paper-sim/)
are what the command builds from the experiments' metrics files kept beside them: nothing in the
table is typed by hand."""

from __future__ import annotations

from pathlib import Path

from motiontrans.findings.results import build_findings, directory_source, page_block

ROOT = Path(__file__).parents[2]
PUBLISHED = ROOT / "docs" / "findings" / "paper-sim"


def test_the_published_table_is_built_from_the_published_metrics() -> None:
    findings = build_findings(directory_source(PUBLISHED / "runs"))
    assert (PUBLISHED / "results.md").read_text() == findings.markdown
    assert page_block(findings.markdown) in (ROOT / "docs" / "findings" / "paper-sim.md").read_text()
    assert (PUBLISHED / "results.png").read_bytes()[:4] == b"\x89PNG"
