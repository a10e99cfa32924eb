"""``motiontrans ingest-inbox``: one ingestion run (the flow that ``serve-ingest`` schedules).

Validates every recording in the inbox, moves good ones into ``data/raw/sessions/``, quarantines
bad ones with a reason file, updates ``sessions.yaml``, rebuilds the dataset (``dvc repro``) and
commits the versioned state. See docs/orchestration.md.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import typer

# Shared with ``serve-ingest`` (the same flow parameters).
INBOX = typer.Option(..., "--inbox", help="Inbox folder or fsspec URL (s3://bucket/inbox, ...).")
REPO = typer.Option(Path("."), "--repo", help="Repository root (holds dvc.yaml and sessions.yaml).")
STORE = typer.Option(None, "--store", help="Raw store for ingested sessions (default data/raw/sessions).")
QUARANTINE = typer.Option(None, "--quarantine", help="Where bad recordings go (default data/quarantine).")
REBUILD = typer.Option(
    "dvc repro", "--rebuild-cmd", help="Dataset rebuild command run in the repo ('' skips)."
)
MIN_AGE = typer.Option(10.0, "--min-age", help="Ignore inbox files modified less than this many seconds ago.")
AUTHOR = typer.Option(
    "motiontrans ingest <ingest@motiontrans.invalid>", "--author", help="Author of the version commits."
)
COMMIT = typer.Option(True, "--commit/--no-commit", help="git-commit sessions.yaml + dvc.lock when changed.")
PUSH = typer.Option(True, "--push/--no-push", help="dvc push when a default DVC remote is configured.")
TRACK_RAW = typer.Option(True, "--track-raw/--no-track-raw", help="dvc add the ingested raw store.")
LOCK_TIMEOUT = typer.Option(30.0, "--lock-timeout", help="Seconds to wait for a running ingestion.")
RETRY_DELAY = typer.Option(10.0, "--retry-delay", help="Seconds between retries of copies, rebuild, push.")


def flow_parameters(
    inbox: str,
    repo: Path,
    store: Path | None,
    quarantine: Path | None,
    rebuild_cmd: str,
    min_age: float,
    author: str,
    commit: bool,
    push: bool,
    track_raw: bool,
    lock_timeout: float,
    retry_delay: float,
) -> dict[str, Any]:
    """The flow's parameters, with local paths made absolute (a served run may start elsewhere)."""

    def absolute(path: Path | None) -> str | None:
        return None if path is None else str(path.resolve())

    inbox_value = inbox if "://" in inbox else str(Path(inbox).resolve())
    return {
        "inbox": inbox_value,
        "repo": str(repo.resolve()),
        "store": absolute(store),
        "quarantine": absolute(quarantine),
        "rebuild_command": rebuild_cmd,
        "min_age_s": min_age,
        "author": author,
        "commit": commit,
        "push": push,
        "track_raw": track_raw,
        "lock_timeout_s": lock_timeout,
        "retry_delay_s": retry_delay,
    }


def summary_line(summary: dict[str, Any]) -> str:
    if "skipped" in summary:
        return f"skipped: {summary['skipped']}"
    counts = ", ".join(
        f"{len(summary[k])} {k}" for k in ("added", "present", "quarantined", "deferred", "failed")
    )
    commit = summary.get("commit") or "no commit"
    return f"ingest: {counts}; rebuilt: {summary['rebuilt']}; {commit}"


def register(app: typer.Typer) -> None:
    @app.command("ingest-inbox")
    def ingest_inbox_command(
        inbox: str = INBOX,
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
        as_json: bool = typer.Option(False, "--json", help="Print the run's summary as JSON."),
    ) -> None:
        """Ingest the inbox once: validate, store or quarantine, index, rebuild, version."""
        from flows.ingest import ingest_inbox
        from motiontrans.errors import MotionTransError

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
        try:
            summary = ingest_inbox(**parameters)
        except MotionTransError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(code=1) from None
        typer.echo(json.dumps(summary, indent=2, sort_keys=True) if as_json else summary_line(summary))
