"""The batched solver: same answer as the frame-by-frame loop, exact on the robot's own fingertips,
joint limits respected, filter reset per episode."""

from __future__ import annotations

import numpy as np
import pytest

from motiontrans.retarget.config import MethodConfig, SolverConfig
from motiontrans.retarget.retargeter import HandRetargeter
from motiontrans.retarget.solver import huber, low_pass
from tests.retarget.factories import motion_keypoints


@pytest.mark.parametrize("method", ["vector", "dexpilot", "position"])
def test_parallel_equals_sequential(method):
    kp = motion_keypoints(40, seed=3)
    par = HandRetargeter(MethodConfig(name=method))
    seq = HandRetargeter(MethodConfig(name=method), SolverConfig(schedule="sequential"))
    q_par, st_par = par.solve(kp)
    q_seq, st_seq = seq.solve(kp)
    assert st_par.converged and st_seq.converged
    np.testing.assert_allclose(q_par, q_seq, atol=1e-6)
    assert np.all(q_par >= par.lower) and np.all(q_par <= par.upper)


def _robot_keypoints(retargeter: HandRetargeter, Q: np.ndarray) -> np.ndarray:
    """MANO-shaped keypoints whose wrist and fingertips are the Inspire's own (hand base frame)."""
    kp = np.zeros((len(Q), 21, 3))
    kp[:, [4, 8, 12, 16, 20]] = retargeter.fingertip_vectors(Q)
    return kp


def test_robot_fingertips_come_back_exactly_without_regularisation():
    r = HandRetargeter(MethodConfig(scaling=1.0, regularization=0.0, low_pass_alpha=1.0))
    rng = np.random.default_rng(0)
    Q = rng.uniform(r.lower, r.upper, size=(200, 6))
    q, stats = r.solve(_robot_keypoints(r, Q))
    assert stats.converged
    np.testing.assert_allclose(q, Q, atol=1e-6)


def test_robot_fingertips_come_back_within_002_rad_with_defaults():
    """Default objective (regularised towards the previous frame): random poses, each held for 20
    frames, are recovered by the end of each hold; the output after the filter converges too."""
    r = HandRetargeter(MethodConfig(scaling=1.0))
    rng = np.random.default_rng(1)
    Q = rng.uniform(r.lower, r.upper, size=(12, 6))
    held = np.repeat(Q, 20, axis=0)
    result = r.retarget(_robot_keypoints(r, held))
    assert result.stats.converged
    ends = np.arange(19, len(held), 20)
    assert np.abs(result.q_raw[ends] - Q).max() < 0.02
    assert result.residual_raw[ends].max() < 1e-3


def test_episode_reset_gives_identical_results(retargeter):
    kp = motion_keypoints(30, seed=5)
    a = retargeter.retarget(kp)
    retargeter.retarget(motion_keypoints(30, seed=6))
    b = retargeter.retarget(kp)
    np.testing.assert_array_equal(a.q, b.q)


def test_low_pass_filter():
    x = np.array([[1.0, 0.0], [3.0, 2.0], [3.0, 2.0], [0.0, 0.0]])
    y = low_pass(x, 0.25)
    expected = [x[0]]
    for t in range(1, len(x)):
        expected.append(expected[-1] + 0.25 * (x[t] - expected[-1]))
    np.testing.assert_allclose(y, np.array(expected), atol=1e-15)
    np.testing.assert_array_equal(low_pass(x, 1.0), x)
    assert low_pass(np.zeros((0, 6)), 0.1).shape == (0, 6)


def test_huber_is_smooth_l1():
    d = np.array([0.0, 0.01, 0.02, 0.05])
    np.testing.assert_allclose(huber(d, 0.02), [0.0, 0.5 * 1e-4 / 0.02, 0.01, 0.04])


def test_empty_episode(retargeter):
    result = retargeter.retarget(np.zeros((0, 21, 3)))
    assert result.q.shape == (0, 6) and result.residual.shape == (0,)
