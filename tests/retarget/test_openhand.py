"""The operator's rest hand re-zeroed as the robot's open hand (``motiontrans.retarget.openhand``)."""

from __future__ import annotations

import numpy as np
import pytest

from motiontrans.human import hand as H
from motiontrans.human.keypoints import as_mano
from motiontrans.retarget.config import AlignmentConfig, MethodConfig
from motiontrans.retarget.frames import hand_base_from_keypoints, keypoints_in_hand_base
from motiontrans.retarget.openhand import open_at_rest, rest_reference
from motiontrans.robots import params as P
from motiontrans.sim.grasp import GRASP_RULE, robot_closure


def _retargeted(retargeter, name: str) -> np.ndarray:
    """The retargeted joints (6,) of one avatar preset held still for 2 s at 30 Hz."""
    kp = as_mano(np.asarray(H.hand_forward(H.preset(name)).positions)[None])
    kp_hb = keypoints_in_hand_base(kp, hand_base_from_keypoints(kp, AlignmentConfig().rotation()))
    return retargeter.retarget(np.repeat(kp_hb, 60, axis=0)).q[-1]


def test_rest_reference_is_the_median_of_the_first_window() -> None:
    t_ns = np.arange(10) * 100_000_000  # 10 Hz
    q = np.zeros((10, 6))
    q[:, 0] = [0.5, 0.7, 0.6, 0.6, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0]
    assert rest_reference(q, t_ns, 0.3)[0] == pytest.approx(0.6)  # frames 0..3
    assert rest_reference(q, t_ns, 0.0)[0] == pytest.approx(0.5)  # the first frame at least
    assert rest_reference(np.zeros((0, 6)), np.zeros(0, dtype=np.int64), 0.3).shape == (4,)


def test_open_at_rest_maps_rest_to_open_and_keeps_the_curled_limit() -> None:
    upper = np.asarray(P.HAND_JOINT_UPPER)
    rest = np.array([0.9, 0.6, 0.4, 0.5])
    q = np.stack([np.r_[rest, 0.1, 0.7], upper, np.r_[rest - 0.2, 0.1, 0.7]])
    out = open_at_rest(q, rest)
    assert np.allclose(out[0, :4], 0.0) and np.allclose(out[1, :4], upper[:4])
    assert np.allclose(out[2, :4], 0.0)  # more open than at rest: open
    assert np.array_equal(out[:, 4:], q[:, 4:])  # the thumb is left as retargeted
    assert np.all(
        np.diff(open_at_rest(np.linspace(0, 1.47, 20)[:, None] * np.ones(6), rest)[:, :4], axis=0) >= 0
    )


def test_relaxed_avatar_hand_releases_and_its_grasp_still_holds(retargeter) -> None:
    # Without the zero, the relaxed hand (how every demonstration starts and lets go) is "closed"
    # for the grasp rule; with it, it is open and the power grasp stays above the close threshold.
    relaxed, grasp = _retargeted(retargeter, "relaxed"), _retargeted(retargeter, "power_grasp")
    assert robot_closure(relaxed) > GRASP_RULE.close_threshold
    rest = relaxed[:4]
    assert robot_closure(open_at_rest(relaxed[None], rest)[0]) <= GRASP_RULE.release_threshold
    assert robot_closure(open_at_rest(grasp[None], rest)[0]) >= GRASP_RULE.close_threshold


def test_window_must_be_non_negative() -> None:
    with pytest.raises(ValueError):
        MethodConfig(open_at_rest_s=-1.0)
    assert MethodConfig().open_at_rest_s == 0.3
