"""``motiontrans serve-ingest``: run the ingestion flow on a schedule (Prefect ``flow.serve``).

Needs a Prefect server (``prefect server start``) and ``PREFECT_API_URL`` pointing at it
(``http://127.0.0.1:4200/api``); the schedule lives in the server, this process executes the runs.
"""

from __future__ import annotations

from pathlib import Path

import typer

from stages.ingest_inbox import (
    AUTHOR,
    COMMIT,
    INBOX,
    LOCK_TIMEOUT,
    MIN_AGE,
    PUSH,
    QUARANTINE,
    REBUILD,
    REPO,
    RETRY_DELAY,
    STORE,
    TRACK_RAW,
    flow_parameters,
)


def register(app: typer.Typer) -> None:
    @app.command("serve-ingest")
    def serve_ingest_command(
        inbox: str = INBOX,
        interval: float = typer.Option(600.0, "--interval", help="Seconds between scheduled runs."),
        name: str = typer.Option("scheduled-ingest", "--name", help="Deployment name on the Prefect server."),
        repo: Path = REPO,
        store: Path | None = STORE,
        quarantine: Path | None = QUARANTINE,
        rebuild_cmd: str = REBUILD,
        min_age: float = MIN_AGE,
        author: str = AUTHOR,
        commit: bool = COMMIT,
        push: bool = PUSH,
        track_raw: bool = TRACK_RAW,
        lock_timeout: float = LOCK_TIMEOUT,
        retry_delay: float = RETRY_DELAY,
    ) -> None:
        """Serve the ingestion flow every --interval seconds (blocks; Ctrl-C stops it)."""
        if interval <= 0:
            raise typer.BadParameter("must be positive", param_hint="--interval")
        from prefect.settings import get_current_settings

        api_url = get_current_settings().api.url
        if not api_url:
            typer.echo(
                "error: serve-ingest needs a Prefect server: run `prefect server start` and set "
                "PREFECT_API_URL=http://127.0.0.1:4200/api",
                err=True,
            )
            raise typer.Exit(code=2)
        from flows.ingest import serve

        parameters = flow_parameters(
            inbox,
            repo,
            store,
            quarantine,
            rebuild_cmd,
            min_age,
            author,
            commit,
            push,
            track_raw,
            lock_timeout,
            retry_delay,
        )
        typer.echo(f"serving {name!r} every {interval:g} s on {api_url}: inbox {parameters['inbox']}")
        serve(parameters.pop("inbox"), interval_s=interval, name=name, **parameters)
