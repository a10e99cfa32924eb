"""The batched hand kinematics agree with pinocchio (positions, Jacobians) and with finite
differences (second derivatives)."""

from __future__ import annotations

import numpy as np
import pytest

from motiontrans.retarget.chain import HandChain
from motiontrans.robots import params as P

FRAMES = (P.HAND_BASE_FRAME, *P.FINGERTIP_FRAMES, "hand_thumb_distal_link", "hand_index_intermediate_link")


@pytest.fixture(scope="module")
def chain(hand_kinematics) -> HandChain:
    return HandChain(hand_kinematics.model, P.HAND_JOINT_NAMES, FRAMES)


def test_limits_and_sparsity(chain):
    np.testing.assert_array_equal(chain.lower, P.HAND_JOINT_LOWER)
    np.testing.assert_array_equal(chain.upper, P.HAND_JOINT_UPPER)
    # Canonical order: pinky, ring, middle, index, thumb_bend, thumb_rotation.
    expected = np.zeros((len(FRAMES), 6), dtype=bool)
    expected[1, [4, 5]] = True  # thumb tip: bend + rotation
    expected[2, 3] = expected[3, 2] = expected[4, 1] = expected[5, 0] = True
    expected[6, [4, 5]] = True
    expected[7, 3] = True
    np.testing.assert_array_equal(chain.dependency, expected)


def test_matches_pinocchio(chain, hand_kinematics):
    rng = np.random.default_rng(0)
    Q = rng.uniform(chain.lower, chain.upper, size=(40, 6))
    pos, J = chain.positions_and_jacobians(Q)
    np.testing.assert_allclose(chain.positions(Q), pos, atol=0, rtol=0)
    for n in range(len(Q)):
        tips, Jtips = hand_kinematics.fingertip_jacobians(Q[n])
        np.testing.assert_allclose(pos[n, 1:6], tips, atol=1e-12)
        np.testing.assert_allclose(J[n, 1:6], Jtips, atol=1e-12)
        T = hand_kinematics.frame_pose(Q[n], "hand_index_intermediate_link")
        np.testing.assert_allclose(pos[n, 7], T[:3, 3], atol=1e-12)
    np.testing.assert_array_equal(pos[:, 0], 0.0)
    np.testing.assert_array_equal(J[:, 0], 0.0)


def test_q_zero_fingertips_are_the_published_ones(chain):
    pos = chain.positions(np.zeros((1, 6)))[0]
    np.testing.assert_allclose(pos[2], (0.003, 0.029, 0.214), atol=1e-12)  # index
    np.testing.assert_allclose(pos[1], (0.044, 0.113, 0.119), atol=1e-12)  # thumb


def test_second_derivatives_match_finite_differences(chain):
    rng = np.random.default_rng(1)
    Q = rng.uniform(chain.lower, chain.upper, size=(8, 6))
    H = chain.hessians(Q)  # (N, F, 3, nq, nq)
    np.testing.assert_allclose(H, np.swapaxes(H, -1, -2), atol=1e-14)
    eps = 1e-6
    for a in range(6):
        dq = np.zeros(6)
        dq[a] = eps
        fd = (chain.positions_and_jacobians(Q + dq)[1] - chain.positions_and_jacobians(Q - dq)[1]) / (2 * eps)
        np.testing.assert_allclose(H[..., a, :], fd, atol=1e-8)


def test_rejects_unknown_names(hand_kinematics):
    with pytest.raises(KeyError):
        HandChain(hand_kinematics.model, P.HAND_JOINT_NAMES, ("no_such_frame",))
    with pytest.raises(ValueError):
        HandChain(hand_kinematics.model, P.HAND_JOINT_NAMES[:5], FRAMES)
