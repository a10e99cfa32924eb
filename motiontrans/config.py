"""Strict mapping of params sections onto frozen config dataclasses.

Each pipeline stage has one frozen dataclass config and one section in ``params.yaml``. The CLI
reads the section and maps it here; stages themselves never read ``params.yaml``. Unknown keys,
missing required keys and wrong types are errors that name the section and the key.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import yaml

from motiontrans.errors import ConfigError

C = TypeVar("C")


def from_mapping(cls: type[C], data: Mapping[str, Any] | None, where: str = "") -> C:
    """Build the frozen dataclass ``cls`` from ``data``; strict about keys and types."""
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    data = {} if data is None else data
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where or cls.__name__}: expected a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(
            f"{where or cls.__name__}: unknown key(s) {', '.join(unknown)} "
            f"(allowed: {', '.join(sorted(fields))})"
        )
    kwargs: dict[str, Any] = {}
    for name, field in fields.items():
        key_where = f"{where}.{name}" if where else name
        if name in data:
            kwargs[name] = _coerce(hints[name], data[name], key_where)
        elif field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
            raise ConfigError(f"{key_where}: required key is missing")
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where or cls.__name__}: {exc}") from exc


# Field metadata key: a field added to a config after files were written with it. While it holds
# its default it is left out of ``to_mapping``, so checkpoints, manifests and run keys written
# under the old defaults stay byte-identical (``from_mapping`` fills the default back in).
ADDED_FIELD = "motiontrans_added_field"


def added_field(default: Any = dataclasses.MISSING, *, default_factory: Any = dataclasses.MISSING) -> Any:
    """A dataclass field that ``to_mapping`` omits while it equals its default (see ADDED_FIELD)."""
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata={ADDED_FIELD: True})
    return dataclasses.field(default=default, metadata={ADDED_FIELD: True})


def _at_added_default(config: Any, f: dataclasses.Field) -> bool:
    if not f.metadata.get(ADDED_FIELD):
        return False
    default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
    return bool(getattr(config, f.name) == default)


def to_mapping(config: Any) -> Any:
    """Plain YAML/JSON-able view of a config (tuples as lists, paths as strings); an
    :func:`added_field` at its default is left out."""
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        return {
            f.name: to_mapping(getattr(config, f.name))
            for f in dataclasses.fields(config)
            if not _at_added_default(config, f)
        }
    if isinstance(config, tuple | list):
        return [to_mapping(v) for v in config]
    if isinstance(config, Mapping):
        return {str(k): to_mapping(v) for k, v in config.items()}
    if isinstance(config, Path):
        return str(config)
    return config


def load_params(path: Path | str, section: str, cls: type[C], *, shared: Sequence[str] = ()) -> C:
    """Read ``section`` of a params file and map it onto ``cls``.

    ``shared`` names sections that several stages read (``chunking``): each fills the field of
    the same name in ``cls`` whole, and may not be set inside ``section`` too (one owner). A stage
    that needs several sections declares them this way; unknown keys stay errors in each.
    """
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text()) or {}
    except FileNotFoundError:
        raise ConfigError(f"{path}: params file not found") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    if not isinstance(document, Mapping):
        raise ConfigError(f"{path}: expected a mapping of sections, got {type(document).__name__}")
    for name in (section, *shared):
        if name not in document:
            raise ConfigError(f"{path}: no section {name!r}")
    data = document[section]
    mapping = dict(data) if isinstance(data, Mapping) else data
    if shared and isinstance(mapping, dict):
        hints = typing.get_type_hints(cls)
        for name in shared:
            if name not in hints:
                raise TypeError(f"{cls.__name__} has no field {name!r} for the shared section")
            if name in mapping:
                raise ConfigError(
                    f"{path.name}:{section}.{name}: set in the {name!r} section, which several stages share"
                )
            mapping[name] = from_mapping(hints[name], document[name], where=f"{path.name}:{name}")
    return from_mapping(cls, mapping, where=f"{path.name}:{section}")


def _coerce(tp: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(arg, value, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(f"{where}: {value!r} matches none of {tp}")
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{where}: {value!r} is not one of {', '.join(map(repr, args))}")
        return value
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if isinstance(value, tp):  # already built (a shared section)
            return value
        return from_mapping(tp, value, where)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{where}: expected a list, got {type(value).__name__}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(f"{where}: expected {len(args)} values, got {len(value)}")
        return tuple(_coerce(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if origin in (dict, Mapping, typing.Mapping):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
        key_t, val_t = args or (str, Any)
        return types.MappingProxyType(
            {_coerce(key_t, k, where): _coerce(val_t, v, f"{where}.{k}") for k, v in value.items()}
        )
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true/false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    if tp is Path:
        if not isinstance(value, str | Path):
            raise ConfigError(f"{where}: expected a path, got {value!r}")
        return Path(value)
    raise ConfigError(f"{where}: unsupported config type {tp!r}")
