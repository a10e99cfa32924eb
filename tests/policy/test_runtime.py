"""The one torch set-up of every entry point (``policy.kernels.torch_runtime``): the pin before
torch loads, the thread count, the native override a child of an unpinned parent gets; and the
policy config's encoder names (read without torch) equal the encoder registry's."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from motiontrans.policy.config import ENCODER_NAMES, PolicyConfig
from motiontrans.policy.encoders import ENCODERS
from motiontrans.policy.kernels import (
    NATIVE_KERNELS_ENV,
    PINNED_KERNELS,
    child_kernel_environment,
    kernels_pinned,
    torch_runtime,
    torch_threads,
)

ROOT = Path(__file__).resolve().parents[2]

# A fresh process that starts the way ``serve-policy --threads 2`` does: the set-up, then torch.
_ENTRY = """
import json, os, sys
from motiontrans.policy.kernels import PINNED_KERNELS, torch_runtime
pinned = torch_runtime(2)
import torch
print(json.dumps({
    "pinned": pinned,
    "threads": torch.get_num_threads(),
    "env": {name: os.environ.get(name) for name in PINNED_KERNELS},
    "capability": torch.backends.cpu.get_cpu_capability(),
}))
"""


def _entry(extra_env: dict[str, str]) -> dict[str, object]:
    env = {k: v for k, v in os.environ.items() if k not in PINNED_KERNELS and k != NATIVE_KERNELS_ENV}
    out = subprocess.run(
        [sys.executable, "-c", _ENTRY],
        env={**env, "PYTHONPATH": str(ROOT), **extra_env},
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    result: dict[str, object] = json.loads(out.stdout)
    return result


def test_an_entry_point_pins_the_kernels_and_sets_the_threads() -> None:
    result = _entry({})
    assert result["pinned"] is True
    assert result["threads"] == 2
    assert result["env"] == dict(PINNED_KERNELS)
    assert result["capability"] == "AVX2"


def test_the_native_override_leaves_the_kernels_to_the_cpu() -> None:
    result = _entry({NATIVE_KERNELS_ENV: "1"})
    assert result["pinned"] is False
    assert result["threads"] == 2
    assert result["env"] == dict.fromkeys(PINNED_KERNELS)


def test_a_child_of_this_process_runs_its_kernels(monkeypatch: pytest.MonkeyPatch) -> None:
    for name, value in PINNED_KERNELS.items():
        monkeypatch.setenv(name, value)
    assert kernels_pinned() and child_kernel_environment() == {}
    monkeypatch.delenv("MKL_CBWR")
    assert not kernels_pinned()
    assert child_kernel_environment() == {NATIVE_KERNELS_ENV: "1"}


def test_torch_threads_sets_and_restores() -> None:
    import torch

    before = torch.get_num_threads()
    with torch_threads(3):
        assert torch.get_num_threads() == 3
    assert torch.get_num_threads() == before
    with torch_threads(0):  # 0: as they are
        assert torch.get_num_threads() == before
    with pytest.raises(ValueError, match="at least 1"):
        torch_runtime(0)


def test_the_config_knows_the_registered_encoders() -> None:
    assert list(ENCODER_NAMES) == ENCODERS.names()
    for name in ENCODER_NAMES:
        assert PolicyConfig(encoder=name).encoder == name
