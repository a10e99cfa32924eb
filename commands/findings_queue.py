"""``motiontrans findings-queue``: queue the ``paper-sim`` experiment set (issue 18) as named DVC
experiments, one ``dvc exp run --queue -n <experiment>-s<seed> -S ... <target>`` per run.

The baseline commit must hold the preset's data params (synth), built: the experiments only
override what follows from them (``--print-preset`` shows both parts). ``--dry-run`` prints the
commands and runs nothing; ``--start`` starts the queue after filling it with ``--jobs`` workers
(``dvc queue start -j N``; the preset runs each experiment in one process, so 2 on 2 cores). The
workers stay children of that command, so ``--start`` returns when the queue is done.
"""

from __future__ import annotations

from pathlib import Path

import typer

from motiontrans.errors import ConfigError, MotionTransError
from motiontrans.findings.experiments import parse_list, parse_seeds
from stages.common import fail


def register(app: typer.Typer) -> None:
    @app.command("findings-queue")
    def findings_queue_command(
        rows: str | None = typer.Option(None, "--rows", help="Comma-separated row keys (default: all)."),
        seeds: str | None = typer.Option(
            None, "--seeds", help="Comma-separated training seeds (default 0,1,2)."
        ),
        dry_run: bool = typer.Option(False, "--dry-run", help="Print the commands only."),
        start: bool = typer.Option(False, "--start", help="Start the queue afterwards (dvc queue start)."),
        jobs: int = typer.Option(2, "--jobs", min=1, help="Queue workers for --start (dvc queue start -j)."),
        params: Path = typer.Option(Path("params.yaml"), "--params", help="The baseline's params.yaml."),
        repo: Path = typer.Option(Path("."), "--repo", help="The DVC repository."),
        print_preset: bool = typer.Option(
            False, "--print-preset", help="Print the preset's params, then exit."
        ),
    ) -> None:
        """Queue every experiment of the paper-sim set (or the rows given) x seeds."""
        import yaml

        from motiontrans.findings.experiments import (
            PAPER_SIM,
            baseline_mismatches,
            experiments_for_rows,
            missing_keys,
            preset_yaml,
            queue_commands,
            shell_line,
        )
        from motiontrans.vcs import run_command

        if print_preset:
            typer.echo(preset_yaml(PAPER_SIM), nl=False)
            return
        try:
            chosen = experiments_for_rows(parse_list(rows))
            commands = queue_commands(chosen, parse_seeds(seeds), PAPER_SIM)
            try:
                baseline = yaml.safe_load(params.read_text()) or {}
            except FileNotFoundError:
                raise ConfigError(f"{params}: params file not found") from None
            mismatches = baseline_mismatches(baseline, PAPER_SIM) + missing_keys(baseline, chosen, PAPER_SIM)
            if mismatches and not dry_run:
                raise ConfigError(
                    f"{params}: not a {PAPER_SIM.name} baseline ({'; '.join(mismatches)}): set the data "
                    "params (findings-queue --print-preset), rebuild and commit, then queue"
                )
            for note in mismatches:
                typer.echo(f"note: {params}: {note} (the baseline must hold it before queueing)", err=True)
            for argv in commands:
                typer.echo(shell_line(argv))
                if not dry_run:
                    run_command(argv, repo)
            if start and not dry_run:
                run_command(["dvc", "queue", "start", "-j", str(jobs)], repo)
                typer.echo(f"dvc queue start -j {jobs}")
        except MotionTransError as exc:
            raise fail(exc) from exc
