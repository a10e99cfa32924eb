"""The grasp-centre placement's constants against the simulated hands they stand for."""

from __future__ import annotations

import numpy as np
import pytest

from motiontrans.human.hand import DEFAULT_SKELETON, hand_forward, preset
from motiontrans.retarget.alignment import HANDBASE_IN_OPENXR_WRIST
from motiontrans.retarget.placement import (
    HUMAN_GRASP_CENTRE_M,
    REFERENCE_PALM_LENGTH_M,
    ROBOT_GRASP_CENTRE_M,
    grasp_centre_offset,
    palm_length,
    shifted,
)
from motiontrans.sim import human_demo, robot_demo


def test_grasp_centres_are_the_simulated_hands_grasp_frames() -> None:
    human = HANDBASE_IN_OPENXR_WRIST.T @ human_demo.T_WRIST_GRASP[:3, 3]
    np.testing.assert_allclose(HUMAN_GRASP_CENTRE_M, human, atol=1e-9)
    np.testing.assert_allclose(ROBOT_GRASP_CENTRE_M, robot_demo.T_HANDBASE_GRASP[:3, 3], atol=1e-9)


@pytest.mark.parametrize("scale", [0.85, 1.0, 1.12])
def test_palm_length_measures_the_operator_and_scales_the_human_centre(scale: float) -> None:
    skeleton = DEFAULT_SKELETON.scaled(scale)
    kp = np.stack(
        [hand_forward(preset(n), skeleton=skeleton).mano21() for n in ("open", "power_grasp", "fist")]
    )
    assert palm_length(kp) == pytest.approx(scale * REFERENCE_PALM_LENGTH_M, abs=2e-5)
    # the demonstrator's grasp frame scales with its hand (human_demo.scaled_wrist_frames)
    human = HANDBASE_IN_OPENXR_WRIST.T @ human_demo.scaled_wrist_frames(scale)["grasp"][:3, 3]
    np.testing.assert_allclose(grasp_centre_offset(kp), human - np.asarray(ROBOT_GRASP_CENTRE_M), atol=3e-5)


def test_shifted_moves_along_the_frames_own_axes() -> None:
    T = np.eye(4)
    T[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = [1.0, 2.0, 3.0]
    out = shifted(T[None], [0.1, 0.0, -0.2])
    np.testing.assert_allclose(out[0, :3, 3], [1.0, 2.1, 2.8])
    np.testing.assert_array_equal(out[0, :3, :3], T[:3, :3])
    assert T[0, 3] == 1.0  # the input is not modified
