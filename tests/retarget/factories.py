"""Small synthetic inputs for the retarget tests."""

from __future__ import annotations

import math

import numpy as np

from motiontrans.human.hand import hand_forward, interpolate_angles, preset
from motiontrans.retarget.frames import hand_base_from_keypoints, keypoints_in_hand_base


def preset_keypoints(name: str, frames: int = 1) -> np.ndarray:
    """MANO keypoints of an avatar preset in the robot hand base frame, repeated ``frames`` times."""
    kp = hand_forward(preset(name)).mano21()[None].repeat(frames, axis=0)
    return keypoints_in_hand_base(kp, hand_base_from_keypoints(kp))


def motion_keypoints(
    frames: int, names: tuple[str, ...] = ("open", "fist", "pinch", "open"), seed: int = 0
) -> np.ndarray:
    """Smooth blends between presets, hand base frame, with 1 mm noise: (frames, 21, 3)."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, len(names) - 1, frames)
    k = np.minimum(s.astype(int), len(names) - 2)
    u = 0.5 - 0.5 * np.cos(math.pi * (s - k))
    kp = np.stack(
        [
            hand_forward(interpolate_angles(preset(names[a]), preset(names[a + 1]), b)).mano21()
            for a, b in zip(k, u, strict=True)
        ]
    )
    kp = kp + rng.normal(0.0, 1e-3, kp.shape)
    return keypoints_in_hand_base(kp, hand_base_from_keypoints(kp))
