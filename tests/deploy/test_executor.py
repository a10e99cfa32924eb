"""The chunk executor on hand-made chunks: exact set-points for re-planning, interpolation,
temporal ensembling, latency compensation and the watchdog."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from motiontrans.contract.protocol import ActionSpec
from motiontrans.dataset.poses import pose_from_state
from motiontrans.deploy.robot.executor import ChunkExecutor, ExecutorConfig, ensemble_weights
from tests.deploy.fakes import chunk_states, state

SPEC = ActionSpec(horizon=16, start=1)
W = np.exp(-0.1)  # the second-oldest chunk's weight


def _executor(**kwargs: object) -> ChunkExecutor:
    return ChunkExecutor(ExecutorConfig(**kwargs), SPEC)  # type: ignore[arg-type]


def _observe(ex: ChunkExecutor, tick: int, x: float = -1.0) -> int:
    return ex.observed(tick, pose_from_state(state(x)), np.full(6, 0.1))


def _x(ex: ChunkExecutor, tick: int) -> float | None:
    target = ex.target(tick)
    return None if target is None else float(target[0])


def test_weights_are_exp_minus_0_1_i_oldest_first() -> None:
    assert ensemble_weights(4, 0.1).tolist() == [1.0, np.exp(-0.1), np.exp(-0.2), np.exp(-0.3)]


def test_replanning_every_8_steps_on_step_boundaries() -> None:
    ex = _executor()
    assert ex.r == 2
    assert ex.plan_due(0)
    _observe(ex, 0)
    assert [t for t in range(40) if ex.plan_due(t)] == [16, 18, 20, 22, 24, 26, 28, 30, 32, 34, 36, 38]
    assert _observe(ex, 16) == 8
    assert [t for t in range(17, 40) if ex.plan_due(t)] == [32, 34, 36, 38]
    with pytest.raises(ValueError, match="step boundaries"):
        _observe(ex, 33)


def test_first_chunk_interpolates_from_the_observed_state() -> None:
    ex = _executor()
    _observe(ex, 0, x=-1.0)
    assert ex.add(chunk_states(np.arange(1.0, 17.0)), obs_step=0, tick=0) == 0  # action i -> step i + 1
    assert [_x(ex, t) for t in range(6)] == [-1.0, 0.0, 1.0, 1.5, 2.0, 2.5]
    assert _x(ex, 32) == 16.0  # step 16: the chunk's last action
    assert _x(ex, 33) is None  # step 17 is not covered: the watchdog holds, never extrapolates
    assert ex.target(34) is None


def test_two_overlapping_chunks_are_ensembled() -> None:
    ex = _executor()
    _observe(ex, 0)
    ex.add(chunk_states(np.arange(1.0, 17.0)), 0, 0)  # x = step
    _observe(ex, 16)
    ex.add(chunk_states(100.0 + np.arange(9.0, 25.0)), 8, 16)  # x = 100 + step
    assert _x(ex, 16) == 8.0  # step 8: only the first chunk
    assert _x(ex, 18) == pytest.approx((9.0 + W * 109.0) / (1.0 + W), abs=1e-12)
    assert _x(ex, 32) == pytest.approx((16.0 + W * 116.0) / (1.0 + W), abs=1e-12)
    assert _x(ex, 34) == 117.0  # step 17: the first chunk has ended
    mid = ((16.0 + W * 116.0) / (1.0 + W) + 117.0) / 2
    assert _x(ex, 33) == pytest.approx(mid, abs=1e-12)


def test_at_most_the_newest_4_chunks_are_ensembled() -> None:
    ex = _executor(execute_steps=2)
    for c in range(6):  # observations at steps 0, 2, ..., 10; chunk c: x = 10 c + step
        _observe(ex, 4 * c)
        ex.add(chunk_states(10.0 * c + np.arange(2 * c + 1.0, 2 * c + 17.0)), 2 * c, 4 * c)
    # step 12 is covered by all six; the newest four (c = 2..5) count, c = 2 weighing most
    values = np.array([10.0 * c + 12.0 for c in (2, 3, 4, 5)])
    w = np.exp(-0.1 * np.arange(4))
    assert _x(ex, 24) == pytest.approx(float((w * values).sum() / w.sum()), abs=1e-12)
    assert len(ex.chunks()) == 4


def test_without_ensembling_the_newest_covering_chunk_wins() -> None:
    ex = _executor(ensemble=False)
    _observe(ex, 0)
    ex.add(chunk_states(np.arange(1.0, 17.0)), 0, 0)
    _observe(ex, 16)
    ex.add(chunk_states(100.0 + np.arange(9.0, 25.0)), 8, 16)
    assert [_x(ex, t) for t in (16, 17, 18, 32, 34)] == [8.0, 58.5, 109.0, 116.0, 117.0]


def test_latency_compensation_drops_the_steps_that_went_by() -> None:
    ex = _executor()
    _observe(ex, 0)
    ex.add(chunk_states(np.arange(1.0, 17.0)), 0, 0)
    _observe(ex, 16)  # observation at step 8 ...
    late = chunk_states(100.0 + np.arange(9.0, 25.0))
    assert ex.add(late, obs_step=8, tick=22) == 2  # ... answered at step 11: steps 9 and 10 dropped
    (first_a, _), (first_b, states_b) = ex.chunks()
    assert (first_a, first_b) == (1, 11)
    assert states_b[0, 0] == 111.0
    assert _x(ex, 22) == pytest.approx((11.0 + W * 111.0) / (1.0 + W), abs=1e-12)


def test_without_compensation_a_late_chunk_is_executed_late() -> None:
    ex = _executor(latency_compensation=False)
    _observe(ex, 0)
    ex.add(chunk_states(np.arange(1.0, 17.0)), 0, 0)
    _observe(ex, 16)
    late = chunk_states(100.0 + np.arange(9.0, 25.0))  # meant for steps 9..24
    assert ex.add(late, obs_step=8, tick=22) == 0
    assert ex.chunks()[-1][0] == 12  # its first action (for step 9) now lands on step 12
    assert _x(ex, 24) == pytest.approx((12.0 + W * 109.0) / (1.0 + W), abs=1e-12)


def test_a_chunk_that_arrives_after_its_end_is_dropped_whole() -> None:
    ex = _executor()
    _observe(ex, 0)
    assert ex.add(chunk_states(np.arange(1.0, 17.0)), 0, tick=60) == 16
    assert ex.chunks() == []
    assert ex.target(60) is None


def test_failed_request_replans_at_the_next_boundary() -> None:
    ex = _executor()
    _observe(ex, 0)
    assert not ex.plan_due(2)
    ex.replan_now()
    assert not ex.plan_due(3) and ex.plan_due(4)
    _observe(ex, 4)
    assert not ex.plan_due(6)


def test_chunk_shape_is_checked() -> None:
    ex = _executor()
    with pytest.raises(ValueError, match=r"\(16, 15\)"):
        ex.add(np.zeros((8, 15)), 0, 0)


def test_config_checks() -> None:
    with pytest.raises(ValueError, match="whole multiple"):
        ExecutorConfig(control_hz=25.0, policy_hz=10.0)
    with pytest.raises(ValueError, match="at least 1"):
        ExecutorConfig(execute_steps=0)


def test_the_commanded_anchor_reads_the_set_point_the_robot_accepted() -> None:
    from motiontrans.contract.types import RobotCommand, RobotFrame
    from motiontrans.deploy.robot.executor import ANCHORS

    measured, sent, accepted = (np.eye(4) for _ in range(3))
    measured[0, 3], sent[0, 3], accepted[0, 3] = 0.1, 2.0, 0.12
    hand = np.full(6, 0.3)
    last = RobotCommand(sent, hand)
    frame = RobotFrame(0.0, None, measured, np.zeros(6), np.eye(4))
    anchor = ANCHORS.get("commanded")
    assert anchor(frame, None) is frame  # before any command: measured
    assert anchor(frame, last).wrist_pose[0, 3] == 2.0  # no report: the command sent
    reported = dataclasses.replace(frame, commanded_wrist_pose=accepted)
    got = anchor(reported, last)
    assert got.wrist_pose[0, 3] == 0.12 and np.array_equal(got.hand_joints, hand)
    assert ANCHORS.get("measured")(reported, last).wrist_pose[0, 3] == 0.1
