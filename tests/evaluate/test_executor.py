"""The chunk executor: 10 Hz chunks to 20 Hz commands, re-planning, temporal ensembling."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motiontrans.errors import ConfigError
from motiontrans.evaluate.executor import ChunkExecutor, ExecutionConfig

IDENTITY_ROT6D = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)


def state(x: float, hand: float = 0.0) -> np.ndarray:
    return np.array([x, 0.0, 0.0, *IDENTITY_ROT6D, *([hand] * 6)])


def chunk(xs: list[float]) -> np.ndarray:
    return np.stack([state(x, x) for x in xs])


def test_commands_interpolate_from_the_command_in_force() -> None:
    ex = ChunkExecutor(ExecutionConfig(action_horizon=4, execute_steps=2))
    assert ex.due(0)
    ex.add(0, state(0.0), chunk([1.0, 2.0, 3.0, 4.0]))
    # chunk step j is the target at plan tick + 2 (j + 1): odd ticks fall halfway
    assert [ex.command(k)[0] for k in (1, 2, 3, 4)] == [0.5, 1.0, 1.5, 2.0]
    assert ex.command(3)[9] == 1.5  # hand joints too
    assert ex.command(20)[0] == 4.0  # past the end: the last step
    assert not ex.due(3) and ex.due(4)  # 2 policy steps = 4 control ticks


def test_a_new_chunk_replaces_the_old_without_ensembling() -> None:
    ex = ChunkExecutor(ExecutionConfig(action_horizon=4, execute_steps=2))
    ex.add(0, state(0.0), chunk([1.0, 2.0, 3.0, 4.0]))
    ex.add(4, state(2.0), chunk([10.0, 10.0, 10.0, 10.0]))
    assert ex.command(6)[0] == 10.0 and ex.plans == 2


def test_ensembling_weights_the_oldest_most() -> None:
    config = ExecutionConfig(action_horizon=4, execute_steps=2, ensemble=True)
    ex = ChunkExecutor(config)
    ex.add(0, state(0.0), chunk([1.0, 2.0, 3.0, 4.0]))  # at tick 6: 3.0
    ex.add(4, state(2.0), chunk([5.0, 5.0, 5.0, 5.0]))  # at tick 6: 5.0
    w0, w1 = 1.0, math.exp(-0.1)
    assert ex.command(6)[0] == pytest.approx((w0 * 3.0 + w1 * 5.0) / (w0 + w1), abs=1e-12)
    assert ex.command(9)[0] == 5.0  # the first chunk ended at tick 8


def test_rotations_stay_orthonormal() -> None:
    ex = ChunkExecutor(ExecutionConfig(action_horizon=1, execute_steps=1))
    turned = state(0.0)
    turned[3:9] = (0.0, 1.0, 0.0, -1.0, 0.0, 0.0)  # 90 degrees about z
    ex.add(0, state(0.0), turned[None])
    r6 = ex.command(1)[3:9]
    a, b = r6[:3], r6[3:]
    assert np.linalg.norm(a) == pytest.approx(1.0) and np.linalg.norm(b) == pytest.approx(1.0)
    assert float(a @ b) == pytest.approx(0.0, abs=1e-12)


def test_bad_schedules_are_config_errors() -> None:
    with pytest.raises(ConfigError):
        ExecutionConfig(control_hz=20, policy_hz=15)
    with pytest.raises(ConfigError):
        ExecutionConfig(action_horizon=16, execute_steps=17)
