"""Shared fixtures: kinematics objects (cheap, but built once) and seeded random joint samplers."""

from __future__ import annotations

import numpy as np
import pytest

from motiontrans.robots import params as P
from motiontrans.robots.kinematics import FrankaInspireKinematics, FrankaKinematics, InspireHandKinematics


@pytest.fixture(scope="module")
def hand_kin() -> InspireHandKinematics:
    return InspireHandKinematics()


@pytest.fixture(scope="module")
def arm_kin() -> FrankaKinematics:
    return FrankaKinematics()


@pytest.fixture(scope="module")
def robot_kin() -> FrankaInspireKinematics:
    return FrankaInspireKinematics()


def random_hand_q(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(P.HAND_JOINT_LOWER, P.HAND_JOINT_UPPER, size=(n, 6))


def random_arm_q(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(P.PANDA_JOINT_LOWER, P.PANDA_JOINT_UPPER, size=(n, 7))
