from __future__ import annotations

import numpy as np

from motiontrans.robots import hand_units as hu
from motiontrans.robots.params import HAND_JOINT_UPPER


def test_open_and_closed_ends() -> None:
    open_hw = hu.hardware_rad_from_model_q(np.zeros(6))
    np.testing.assert_allclose(open_hw, [0.3377, 0.3377, 0.3377, 0.3377, 0.0, 0.3367])
    closed_hw = hu.hardware_rad_from_model_q(np.asarray(HAND_JOINT_UPPER))
    np.testing.assert_allclose(closed_hw, [1.6467, 1.6467, 1.6467, 1.6467, 0.4712, 1.4990])
    np.testing.assert_allclose(hu.servo_from_model_q(np.zeros(6)), np.full(6, 1000.0))


def test_round_trip() -> None:
    q = np.random.default_rng(0).uniform(0.0, 1.0, (50, 6)) * np.asarray(HAND_JOINT_UPPER)
    np.testing.assert_allclose(hu.model_q_from_hardware_rad(hu.hardware_rad_from_model_q(q)), q, atol=1e-12)
    mid = hu.model_q_from_servo(np.full(6, 500.0))
    np.testing.assert_allclose(mid, np.asarray(HAND_JOINT_UPPER) / 2)
