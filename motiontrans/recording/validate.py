"""``validate_file``: is a recording a valid format-1 session? One code and one line if not.

Runs the reader's checks (:func:`motiontrans.recording.reader.load`) and summarises them. Never
raises for anything about the file: every problem becomes a :class:`ValidationResult`.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from motiontrans.recording import issues
from motiontrans.recording.issues import Issue
from motiontrans.recording.reader import load

CODE_OK = "ok"


@dataclass(frozen=True)
class ValidationResult:
    """Outcome for one file. ``code``/``reason`` are the first (most basic) problem, or "ok"."""

    path: str
    ok: bool
    code: str
    reason: str
    kind: str = ""
    session_id: str = ""
    issues: tuple[Issue, ...] = ()
    stats: dict[str, Any] = field(default_factory=dict)

    def one_line(self) -> str:
        who = " ".join(x for x in (self.kind, self.session_id) if x)
        who = f" [{who}]" if who else ""
        if self.ok:
            return f"OK   {self.path}{who}: {self.reason}"
        more = f" (+{len(self.issues) - 1} more)" if len(self.issues) > 1 else ""
        return f"FAIL {self.path}{who}: {self.code}: {self.reason}{more}"

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["issues"] = [{"code": i.code, "message": i.message, "topic": i.topic} for i in self.issues]
        return out


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def validate_file(path: str | os.PathLike[str]) -> ValidationResult:
    """Validate one session file (never raises)."""
    shown = str(path)
    try:
        session, found, scan = load(Path(path))
        stats: dict[str, Any] = {
            "file_bytes": scan.file_size,
            "messages_recovered": scan.messages_recovered,
            "bytes_unreadable": scan.bytes_unreadable,
            "chunks": scan.chunks,
            "corrupt_chunks": scan.corrupt_chunks,
        }
        kind = session.meta.session_kind if session is not None else ""
        session_id = session.meta.session_id if session is not None else ""
        if session is not None:
            stats["topics"] = dict(session.topic_counts)
            stats["images"] = len(session.images)
        if not found:
            n = scan.messages_recovered
            return ValidationResult(shown, True, CODE_OK, f"valid, {n} messages", kind, session_id, (), stats)
        first = found[0]
        reason = first.message
        if first.code == issues.TRUNCATED:
            reason = (
                f"{reason}; recovered {scan.messages_recovered} messages, "
                f"{scan.bytes_unreadable} of {scan.file_size} bytes unreadable"
            )
        elif first.code == issues.CORRUPT_CHUNK:
            lost = f"{scan.corrupt_chunks} of {scan.chunks} chunks lost ({scan.bytes_unreadable} bytes)"
            reason = f"{reason}; {lost}"
        issues_clean = tuple(Issue(i.code, _one_line(i.message), i.topic) for i in found)
        return ValidationResult(
            shown, False, first.code, _one_line(reason), kind, session_id, issues_clean, stats
        )
    except Exception as exc:  # the contract is one line per file, never a traceback
        return ValidationResult(
            shown, False, issues.INTERNAL_ERROR, _one_line(f"{type(exc).__name__}: {exc}")
        )


def expand_paths(paths: Iterable[str | os.PathLike[str]]) -> list[Path | tuple[Path, str]]:
    """Files to validate: files as given, directories expanded to their ``*.mcap`` (recursively,
    sorted). A path that cannot be used comes back as ``(path, problem)``."""
    out: list[Path | tuple[Path, str]] = []
    for raw in paths:
        path = Path(raw)
        if path.is_dir():
            found = sorted(p for p in path.rglob("*.mcap") if p.is_file() and not p.name.startswith("."))
            if not found:
                out.append((path, "directory contains no *.mcap files"))
            out.extend(found)
        elif path.exists():
            out.append(path)
        else:
            out.append((path, "no such file or directory"))
    return out


def validate_paths(paths: Iterable[str | os.PathLike[str]]) -> list[ValidationResult]:
    """Validate files and directories (every ``*.mcap`` inside), in a stable order."""
    results = []
    for item in expand_paths(paths):
        if isinstance(item, tuple):
            results.append(ValidationResult(str(item[0]), False, issues.IO_ERROR, item[1]))
        else:
            results.append(validate_file(item))
    return results
