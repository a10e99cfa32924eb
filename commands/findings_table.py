"""``motiontrans findings-table``: assemble ``results.md`` (+ ``results.png``) of the ``paper-sim``
set from the experiments' own metrics files: per row mean +- SE over seeds of SR and Score, the
rollouts behind each figure, the paper's figure beside ours, and per claim whether its orderings
hold beyond the error bars. A run of the set that is missing is an error naming it (exit 2).

Metrics come from ``dvc exp show --json`` (the experiments of ``--rev``, default HEAD), or with
``--from-dir DIR`` from ``DIR/<run>/<metrics path>`` (metrics copied from another machine).
``--page docs/findings/paper-sim.md`` also rewrites the table block of the site's findings page.
"""

from __future__ import annotations

from pathlib import Path

import typer

from motiontrans.errors import MotionTransError
from stages.common import fail


def register(app: typer.Typer) -> None:
    @app.command("findings-table")
    def findings_table_command(
        out: Path = typer.Option(Path("results.md"), "--out", help="Markdown table to write."),
        plot: Path = typer.Option(Path("results.png"), "--plot", help="Plot to write."),
        no_plot: bool = typer.Option(False, "--no-plot", help="Write no plot."),
        from_dir: Path | None = typer.Option(None, "--from-dir", help="Metrics at DIR/<run>/<metrics path>."),
        rev: str | None = typer.Option(
            None, "--rev", help="Baseline whose experiments to read (dvc exp show)."
        ),
        repo: Path = typer.Option(Path("."), "--repo", help="The DVC repository."),
        rows: str | None = typer.Option(None, "--rows", help="Comma-separated row keys (default: all)."),
        seeds: str | None = typer.Option(
            None, "--seeds", help="Comma-separated training seeds (default 0,1,2)."
        ),
        title: str = typer.Option("Findings in simulation", "--title", help="Heading (e.g. the card used)."),
        page: Path | None = typer.Option(
            None,
            "--page",
            help="Also put the table into this page's findings-table block (docs/findings/paper-sim.md).",
        ),
        save_dir: Path | None = typer.Option(
            None, "--save-dir", help="Also copy the metrics read to DIR/<run>/<path> (for --from-dir)."
        ),
    ) -> None:
        """Build the findings table from the experiments' metrics (fails on a missing experiment)."""
        from motiontrans.findings.experiments import ROWS, parse_list, parse_seeds, row
        from motiontrans.findings.results import (
            build_findings,
            directory_source,
            dvc_source,
            embed_in_page,
            save_metrics,
            write_findings,
        )

        try:
            source = directory_source(from_dir) if from_dir is not None else dvc_source(repo, rev)
            chosen = tuple(row(key) for key in parse_list(rows)) or ROWS
            findings = build_findings(source, rows=chosen, seeds=parse_seeds(seeds), title=title)
            write_findings(findings, out, None if no_plot else plot)
            if page is not None:
                embed_in_page(page, findings.markdown)
            if save_dir is not None:
                save_metrics(source, save_dir, chosen, parse_seeds(seeds))
        except MotionTransError as exc:
            raise fail(exc) from exc
        typer.echo(findings.markdown, nl=False)
