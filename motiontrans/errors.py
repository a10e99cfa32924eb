"""Error types shared across the pipeline.

Every error about input data names the file, the session (where known) and the problem, so that a
batch can quarantine one bad session with a one-line reason and go on.
"""

from __future__ import annotations

from pathlib import Path


class MotionTransError(Exception):
    """Base class of the project's own errors."""


class ConfigError(MotionTransError):
    """A params section does not map onto its stage config (unknown key, wrong type, bad value)."""


class SessionError(MotionTransError):
    """A recording or session artifact is unusable; carries a machine-readable code."""

    def __init__(self, path: Path | str, problem: str, *, code: str, session_id: str | None = None) -> None:
        self.path = Path(path)
        self.problem = problem
        self.code = code
        self.session_id = session_id
        super().__init__(self.one_line())

    def __reduce__(self) -> tuple[object, ...]:
        # picklable (keyword-only arguments): errors raised in worker processes reach the parent
        return (_session_error, (self.path, self.problem, self.code, self.session_id))

    def one_line(self) -> str:
        session = f" [session {self.session_id}]" if self.session_id else ""
        return f"{self.path}{session}: {self.code}: {self.problem}"


def _session_error(path: Path, problem: str, code: str, session_id: str | None) -> SessionError:
    return SessionError(path, problem, code=code, session_id=session_id)
