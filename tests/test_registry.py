from __future__ import annotations

import pytest

from motiontrans.errors import ConfigError
from motiontrans.registry import Registry


def test_register_and_get() -> None:
    registry: Registry[int] = Registry("method")
    registry.add("b", 2)

    @registry.register("a")
    def _a() -> int:
        return 1

    assert registry.names() == ["a", "b"]
    assert registry.get("b") == 2
    assert "a" in registry and len(registry) == 2


def test_unknown_and_duplicate_names() -> None:
    registry: Registry[int] = Registry("retargeting method")
    registry.add("vector", 1)
    with pytest.raises(ConfigError, match="unknown retargeting method 'dexpilot' \\(known: vector\\)"):
        registry.get("dexpilot")
    with pytest.raises(ValueError, match="registered twice"):
        registry.add("vector", 3)
