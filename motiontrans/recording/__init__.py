"""Raw recording format (version 1, MCAP): schema, writer, reader and validator.

See ``docs/recording-format.md``; the format itself is declared in :mod:`.schema`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from motiontrans.recording.schema import FORMAT_VERSION, ChArUcoBoard, SessionKind, SessionMeta

if TYPE_CHECKING:  # typed as before for mypy; imported on first use (below)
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
    "SessionWriter": "motiontrans.recording.writer",
    "read_session": "motiontrans.recording.reader",
    "Session": "motiontrans.recording.reader",
    "validate_file": "motiontrans.recording.validate",
    "ValidationResult": "motiontrans.recording.validate",
}


def __getattr__(name: str) -> Any:
    # The writer, reader and validator are imported on first use: writers (simulators, recorders)
    # do not pay for the reader, and a user of the schema alone (the robot side's unit conversions)
    # needs neither MCAP nor protobuf.
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(module), name)
