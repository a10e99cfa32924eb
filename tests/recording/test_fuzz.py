"""Damaged files never make the validator raise, and are never reported valid."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motiontrans.recording import validate_file
from motiontrans.recording.validate import ValidationResult

from .factories import write_robot

FUZZ = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def seed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, bytes]:
    """A valid robot session with several small chunks, and a directory for damaged copies."""
    folder = tmp_path_factory.mktemp("fuzz")
    path = write_robot(folder / "valid.mcap", n=4, chunk_size=1500).path
    assert validate_file(path).ok
    return folder, path.read_bytes()


def _check(folder: Path, data: bytes, name: str) -> ValidationResult:
    path = folder / name
    path.write_bytes(data)
    result = validate_file(path)
    assert isinstance(result, ValidationResult)
    assert result.code != "internal_error", result.one_line()
    assert "\n" not in result.one_line()
    return result


@FUZZ
@given(fraction=st.floats(min_value=0.0, max_value=1.0, exclude_max=True))
def test_random_truncation(seed: tuple[Path, bytes], fraction: float) -> None:
    folder, data = seed
    result = _check(folder, data[: int(len(data) * fraction)], "truncated.mcap")
    assert not result.ok
    assert result.code in {"truncated", "corrupt"}  # "corrupt": a cut right behind a stray magic


@FUZZ
@given(
    flips=st.lists(
        st.tuples(st.floats(0.0, 1.0, exclude_max=True), st.integers(1, 255)), min_size=1, max_size=3
    )
)
def test_random_byte_flips(seed: tuple[Path, bytes], flips: list[tuple[float, int]]) -> None:
    folder, valid = seed
    data = bytearray(valid)
    for where, xor in flips:
        data[int(where * len(data))] ^= xor
    result = _check(folder, bytes(data), "flipped.mcap")
    if bytes(data) != valid:
        # Every byte is under a CRC, a magic or the record framing.
        assert not result.ok, result.one_line()
