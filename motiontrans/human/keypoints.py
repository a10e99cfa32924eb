"""Human hand keypoint layouts (OpenXR 26 joints, MANO/MediaPipe 21) and the stabilised wrist frame.

OpenXR XR_EXT_hand_tracking order (also Unity XR Hands and the Quest 3 stream):
0 palm, 1 wrist, 2-5 thumb metacarpal/proximal/distal/tip, 6-10 index
metacarpal/proximal/intermediate/distal/tip, 11-15 middle, 16-20 ring, 21-25 little.
MANO/MediaPipe order: 0 wrist, 1-4 thumb (CMC, MCP, IP, tip), 5-8 index (MCP, PIP, DIP, tip),
9-12 middle, 13-16 ring, 17-20 pinky. OpenXR's thumb metacarpal joint is the thumb CMC and a
finger's proximal joint is its MCP knuckle; MANO has no palm and no finger metacarpal bases.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from motiontrans.geometry import FloatArray
from motiontrans.recording.schema import OPENXR_HAND_JOINTS

# The joint order is the recording format's (declared once, in the schema).
OPENXR_JOINT_NAMES: tuple[str, ...] = OPENXR_HAND_JOINTS
NUM_OPENXR_JOINTS = 26
OPENXR_INDEX: dict[str, int] = {n: i for i, n in enumerate(OPENXR_JOINT_NAMES)}

MANO_JOINT_NAMES: tuple[str, ...] = (
    "wrist",
    "thumb_cmc",
    "thumb_mcp",
    "thumb_ip",
    "thumb_tip",
    *(f"{f}_{b}" for f in ("index", "middle", "ring", "pinky") for b in ("mcp", "pip", "dip", "tip")),
)
NUM_MANO_JOINTS = 21
# MANO joint k is OpenXR joint OPENXR_TO_MANO[k].
OPENXR_TO_MANO: tuple[int, ...] = (1, 2, 3, 4, 5, 7, 8, 9, 10, 12, 13, 14, 15, 17, 18, 19, 20, 22, 23, 24, 25)
MANO_TIPS: tuple[int, ...] = (4, 8, 12, 16, 20)  # thumb, index, middle, ring, pinky

# Keypoints the stabilised wrist frame is built from (MANO indices). The published rule reads
# x = n(n(pinky0 - thumb1) + n(ring0 - index0)), z = n(middle1 - wrist), y = z x x. We read each
# name as the finger's knuckle on the palm, because those points move with the palm only (hence
# "stabilised"; a PIP would swing with finger flexion): pinky0/ring0/index0 = MCP knuckles
# (17, 13, 5), middle1 = the middle MCP knuckle (9, the second middle joint counting OpenXR's
# metacarpal base as the first), thumb1 = the thumb MCP (2, the second thumb joint after the CMC).
STAB_WRIST, STAB_THUMB, STAB_INDEX, STAB_MIDDLE, STAB_RING, STAB_PINKY = 0, 2, 5, 9, 13, 17


def openxr_to_mano(joints: ArrayLike) -> FloatArray:
    """(..., 26, D) OpenXR joints -> (..., 21, D) MANO keypoints (positions or anything per joint)."""
    joints = np.asarray(joints, dtype=np.float64)
    if joints.shape[-2] != NUM_OPENXR_JOINTS:
        raise ValueError(f"expected 26 OpenXR joints on axis -2, got shape {joints.shape}")
    return joints[..., OPENXR_TO_MANO, :]


def as_mano(keypoints: ArrayLike) -> FloatArray:
    """Accept (..., 21, 3) MANO or (..., 26, 3) OpenXR positions; return MANO (..., 21, 3)."""
    kp = np.asarray(keypoints, dtype=np.float64)
    if kp.ndim < 2 or kp.shape[-1] != 3 or kp.shape[-2] not in (NUM_MANO_JOINTS, NUM_OPENXR_JOINTS):
        raise ValueError(f"expected (..., 21, 3) or (..., 26, 3) keypoints, got shape {kp.shape}")
    return openxr_to_mano(kp) if kp.shape[-2] == NUM_OPENXR_JOINTS else kp


def _normalise(v: FloatArray) -> FloatArray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n < 1e-12):
        raise ValueError("degenerate keypoints: two points of the wrist frame coincide")
    return v / n


def stabilised_wrist_frame(keypoints: ArrayLike) -> FloatArray:
    """Stabilised wrist frame(s) ``T_world_stabwrist`` (..., 4, 4) from MANO-21 or OpenXR-26
    positions (..., N, 3) in any frame.

    x = n(n(pinky_mcp - thumb_mcp) + n(ring_mcp - index_mcp)) (thumb/index side -> pinky side),
    z = n(middle_mcp - wrist) re-orthogonalised against x (exactly the published z when it is
    already perpendicular; otherwise z keeps its direction within the plane normal to x),
    y = z x x (out of the palm for a right hand, out of the back for a left hand), origin at the
    wrist. Always orthonormal and right-handed. 26-joint input is mapped to MANO first, so both
    inputs give the same frame.
    """
    kp = as_mano(keypoints)
    wrist = kp[..., STAB_WRIST, :]
    x = _normalise(
        _normalise(kp[..., STAB_PINKY, :] - kp[..., STAB_THUMB, :])
        + _normalise(kp[..., STAB_RING, :] - kp[..., STAB_INDEX, :])
    )
    z = _normalise(kp[..., STAB_MIDDLE, :] - wrist)
    # The published rule takes y = z x x with z as is; x and z are not exactly perpendicular on
    # real hands, so project z to keep the rotation orthonormal.
    z = _normalise(z - np.sum(z * x, axis=-1, keepdims=True) * x)
    y = np.cross(z, x)
    T = np.zeros((*kp.shape[:-2], 4, 4))
    T[..., :3, 0] = x
    T[..., :3, 1] = y
    T[..., :3, 2] = z
    T[..., :3, 3] = wrist
    T[..., 3, 3] = 1.0
    return T
