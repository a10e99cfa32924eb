"""Raw recording format (version 1, MCAP): schema, writer, reader and validator.

See ``docs/recording-format.md``; the format itself is declared in :mod:`.schema`.
"""

from __future__ import annotations

from typing import Any

from motiontrans.recording.schema import FORMAT_VERSION, ChArUcoBoard, SessionKind, SessionMeta
from motiontrans.recording.writer import SessionWriter

__all__ = [
    "FORMAT_VERSION",
    "ChArUcoBoard",
    "Session",
    "SessionKind",
    "SessionMeta",
    "SessionWriter",
    "ValidationResult",
    "read_session",
    "validate_file",
]

_LAZY = {
    "read_session": "motiontrans.recording.reader",
    "Session": "motiontrans.recording.reader",
    "validate_file": "motiontrans.recording.validate",
    "ValidationResult": "motiontrans.recording.validate",
}


def __getattr__(name: str) -> Any:
    # The reader and validator are imported on first use: writers (simulators, recorders) do not
    # pay for them.
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(module), name)
