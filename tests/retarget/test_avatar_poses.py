"""The avatar's known poses retarget to plausible robot hand closures."""

from __future__ import annotations

import numpy as np
import pytest

from motiontrans.human.hand import hand_forward, preset
from motiontrans.retarget.config import MethodConfig
from motiontrans.retarget.retargeter import HandRetargeter
from tests.retarget.factories import preset_keypoints

FINGERS = slice(0, 4)  # pinky, ring, middle, index


@pytest.fixture(scope="module", params=["vector", "dexpilot", "position"])
def raw_retargeter(request) -> HandRetargeter:
    return HandRetargeter(MethodConfig(name=request.param, low_pass_alpha=1.0))


def _pose(r: HandRetargeter, name: str) -> np.ndarray:
    return r.retarget(preset_keypoints(name, 25)).q[-1]


def test_open_is_open_and_fist_is_closed(raw_retargeter):
    open_q, fist_q = _pose(raw_retargeter, "open"), _pose(raw_retargeter, "fist")
    # index, middle (and ring) stay straight for the open hand; the avatar's pinky is ~20% shorter
    # than the Inspire's after scaling, so vector matching curls it part way.
    assert open_q[1:4].max() < 0.2
    assert open_q[0] < 0.75 * fist_q[0]
    assert fist_q[FINGERS].min() > 1.3  # every finger near its 1.47 limit
    assert fist_q[FINGERS].mean() > open_q[FINGERS].mean() + 1.0


def test_closure_grows_from_open_to_relaxed_to_fist(retargeter):
    closure = [
        retargeter.retarget(preset_keypoints(n, 40)).q[-1][FINGERS].mean()
        for n in ("open", "relaxed", "fist")
    ]
    assert closure[0] < closure[1] < closure[2]


def test_pinch_brings_thumb_and_index_tips_together(raw_retargeter):
    tips = {n: raw_retargeter.fingertip_vectors(_pose(raw_retargeter, n)[None])[0] for n in ("open", "pinch")}
    gap = {n: np.linalg.norm(t[0] - t[1]) for n, t in tips.items()}
    assert gap["pinch"] < 0.5 * gap["open"]


def test_point_keeps_the_index_straight(retargeter):
    q = retargeter.retarget(preset_keypoints("point", 40)).q[-1]
    assert q[3] < 0.2 and q[:3].min() > 1.2


def test_result_does_not_depend_on_where_the_hand_is(retargeter):
    """Keypoints go through the stabilised wrist frame, so a rigid move of the hand changes nothing."""
    from scipy.spatial.transform import Rotation

    from motiontrans.retarget.frames import hand_base_from_keypoints, keypoints_in_hand_base

    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec([0.4, -1.0, 2.0]).as_matrix()
    T[:3, 3] = [0.3, -0.2, 1.1]
    kp = np.stack([hand_forward(preset("pinch")).mano21(), hand_forward(preset("pinch"), T).mano21()])
    kh = keypoints_in_hand_base(kp, hand_base_from_keypoints(kp))
    np.testing.assert_allclose(kh[0], kh[1], atol=1e-12)
