"""Shared fixtures of the retarget tests."""

from __future__ import annotations

import pytest

from motiontrans.retarget.retargeter import HandRetargeter
from motiontrans.robots.kinematics import InspireHandKinematics


@pytest.fixture(scope="session")
def hand_kinematics() -> InspireHandKinematics:
    return InspireHandKinematics()


@pytest.fixture(scope="session")
def retargeter() -> HandRetargeter:
    """The default retargeter (vector, scaling 1.1, alpha 0.1)."""
    return HandRetargeter()
