"""The strict params -> frozen dataclass mapping."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import FrozenInstanceError, dataclass, field
from pathlib import Path
from typing import Literal

import pytest

from motiontrans.config import from_mapping, load_params, to_mapping
from motiontrans.errors import ConfigError


@dataclass(frozen=True)
class Inner:
    alpha: float = 0.1
    method: Literal["vector", "position"] = "vector"


@dataclass(frozen=True)
class Outer:
    name: str
    episodes: int = 2
    size: tuple[int, int] = (1280, 720)
    tasks: tuple[str, ...] = ("bread_pad",)
    inner: Inner = field(default_factory=Inner)
    factors: dict[str, float] = field(default_factory=dict)
    out: Path | None = None


def test_maps_nested_values_exactly() -> None:
    cfg = from_mapping(
        Outer,
        {
            "name": "x",
            "episodes": 3,
            "size": [320, 180],
            "tasks": ["a", "b"],
            "inner": {"alpha": 1},
            "factors": {"bread_bucket": 2},
            "out": "data/raw",
        },
    )
    assert cfg == Outer("x", 3, (320, 180), ("a", "b"), Inner(1.0, "vector"), cfg.factors, Path("data/raw"))
    assert dict(cfg.factors) == {"bread_bucket": 2.0}
    assert isinstance(cfg.inner.alpha, float)
    with pytest.raises(FrozenInstanceError):
        cfg.name = "y"  # type: ignore[misc]


def test_unknown_key_is_an_error_naming_section_and_key() -> None:
    with pytest.raises(ConfigError, match=r"synth: unknown key\(s\) episods"):
        from_mapping(Outer, {"name": "x", "episods": 3}, where="synth")


def test_nested_unknown_key_names_its_path() -> None:
    with pytest.raises(ConfigError, match=r"synth.inner: unknown key\(s\) beta"):
        from_mapping(Outer, {"name": "x", "inner": {"beta": 1}}, where="synth")


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({}, "name: required key is missing"),
        ({"name": "x", "episodes": "3"}, "episodes: expected an integer"),
        ({"name": "x", "episodes": True}, "episodes: expected an integer"),
        ({"name": "x", "size": [1, 2, 3]}, "size: expected 2 values"),
        ({"name": "x", "inner": {"method": "dexpilotx"}}, "is not one of"),
    ],
)
def test_type_errors(data: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        from_mapping(Outer, data)


def test_load_params_reads_one_section(tmp_path: Path) -> None:
    params = tmp_path / "params.yaml"
    params.write_text("synth:\n  name: demo\n  size: [64, 48]\nother:\n  ignored: 1\n")
    cfg = load_params(params, "synth", Outer)
    assert cfg.name == "demo" and cfg.size == (64, 48)
    with pytest.raises(ConfigError, match="no section 'missing'"):
        load_params(params, "missing", Outer)


def test_to_mapping_round_trips() -> None:
    cfg = Outer("x", inner=Inner(0.5, "position"))
    assert from_mapping(Outer, to_mapping(cfg)) == cfg


def test_an_added_field_is_left_out_while_at_its_default() -> None:
    from types import MappingProxyType

    from motiontrans.config import added_field

    @dataclass(frozen=True)
    class Grown:
        old: int = 1
        new: tuple[str, ...] = added_field(())
        table: Mapping[str, int] = added_field(default_factory=lambda: MappingProxyType({}))

    assert to_mapping(Grown()) == {"old": 1}
    assert to_mapping(Grown(new=("a",), table={"b": 2})) == {"old": 1, "new": ["a"], "table": {"b": 2}}
    assert from_mapping(Grown, {"old": 1}) == Grown()
