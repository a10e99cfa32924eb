"""The safety box: every command is clamped before it reaches a robot.

- The wrist (hand base) position is clamped to an axis-aligned workspace box in the **robot base**
  frame (the frame a lab measures its table in); the command's camera-frame pose is mapped through
  the frame's ``T_base_camera`` and back.
- A command moves the wrist at most ``max_speed_m_s`` from the last safe command (a new chunk after
  a watchdog hold cannot jump the arm).
- The wrist's orientation stays within ``max_rotation_from_reference_rad`` of the episode's start
  orientation (the robot's measured pose at its reset): a command beyond is projected onto the
  bound along the geodesic (the rotation vector of ``R_start^T R`` scaled back to the bound). The
  scripted robot demos turn the wrist well under it (at most 0.83 rad over the evaluated tasks,
  close_laptop; 0.46 rad over the default ones); a learned policy's drift past it (46-180 deg) is
  what sent the arm out of reach. Pouring and unplugging turn it 1.6-3.1 rad: set it null there.
- A command turns the wrist at most ``max_rotation_speed_rad_s`` from the last safe command (the
  relative rotation's angle scaled down, as slerp). Scripted demos turn at most 1.06 rad/s over the
  evaluated tasks (0.66 over the default ones, 1.26 over every task but pouring and unplugging).
- The rotation limits leave the position alone, and the position limits the orientation: a
  command that only one of them changes keeps the other bit for bit.
- The hand is clamped to joint limits, by default the Inspire model's (``motiontrans.robots.params``;
  spelled out here so that the robot side needs no robot model, and a test holds them equal).
- A command with a NaN or infinite value is refused: the last safe command is held instead.

Defaults: the simulated workspace (``motiontrans.workspace``; the base stands at (0.05, -0.4, 0)
with the world's axes) with a wide margin; a lab sets its own in the ``deploy`` params section.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from motiontrans.contract.poses import invert, matrix_from_rotvec, rotvec_from_matrix
from motiontrans.contract.types import FloatArray, RobotCommand

# The Inspire RH56 model's joint limits (model radians, canonical order): robots.params'.
INSPIRE_HAND_LOWER: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
INSPIRE_HAND_UPPER: tuple[float, ...] = (1.47, 1.47, 1.47, 1.47, 0.6, 1.308)


@dataclass(frozen=True)
class SafetyConfig:
    workspace_min: tuple[float, float, float] = (0.15, -0.10, 0.01)  # robot base frame, metres
    workspace_max: tuple[float, float, float] = (0.80, 0.85, 0.60)
    max_speed_m_s: float | None = 0.5  # wrist translation per second; None: no limit
    control_hz: float = 20.0
    max_rotation_speed_rad_s: float | None = 2.0  # wrist rotation per second; None: no limit
    # from the episode's start orientation; None: no bound. Below pi / 2, so that the allowed set
    # is geodesically convex and the rate limit's slerp from a safe command stays inside it.
    max_rotation_from_reference_rad: float | None = 1.2
    hand_lower: tuple[float, ...] = INSPIRE_HAND_LOWER  # model radians, canonical joint order
    hand_upper: tuple[float, ...] = INSPIRE_HAND_UPPER

    def __post_init__(self) -> None:
        if any(lo >= hi for lo, hi in zip(self.workspace_min, self.workspace_max, strict=True)):
            raise ValueError("workspace_min must be below workspace_max on every axis")
        if self.max_speed_m_s is not None and self.max_speed_m_s <= 0:
            raise ValueError("max_speed_m_s must be positive (or null for no limit)")
        if self.max_rotation_speed_rad_s is not None and self.max_rotation_speed_rad_s <= 0:
            raise ValueError("max_rotation_speed_rad_s must be positive (or null for no limit)")
        bound = self.max_rotation_from_reference_rad
        if bound is not None and not 0 < bound < math.pi / 2:
            raise ValueError("max_rotation_from_reference_rad must be in (0, pi/2) (or null for no bound)")
        if len(self.hand_lower) != 6 or len(self.hand_upper) != 6:
            raise ValueError("hand_lower and hand_upper need the 6 hand joints")
        if any(lo > hi for lo, hi in zip(self.hand_lower, self.hand_upper, strict=True)):
            raise ValueError("hand_lower must not exceed hand_upper")


@dataclass(frozen=True)
class Clamped:
    command: RobotCommand
    reasons: tuple[str, ...]  # empty when the command passed unchanged


class SafetyBox:
    def __init__(self, config: SafetyConfig | None = None) -> None:
        self.config = config or SafetyConfig()
        self._lo = np.asarray(self.config.workspace_min, dtype=np.float64)
        self._hi = np.asarray(self.config.workspace_max, dtype=np.float64)
        self._hand_lo = np.asarray(self.config.hand_lower, dtype=np.float64)
        self._hand_hi = np.asarray(self.config.hand_upper, dtype=np.float64)

    def clamp(
        self,
        command: RobotCommand,
        T_base_camera: FloatArray,
        last: RobotCommand | None,
        start_pose: FloatArray | None = None,
    ) -> Clamped:
        """``command`` made safe; ``last``: the last safe command (the one held if this is unusable);
        ``start_pose``: the episode's start wrist pose, the orientation bound's reference (None: no
        bound)."""
        pose = np.asarray(command.wrist_pose, dtype=np.float64)
        hand = np.asarray(command.hand_joints, dtype=np.float64)
        if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(hand))):
            if last is None:
                raise ValueError("the first command is not finite and there is no safe command to hold")
            return Clamped(RobotCommand(last.wrist_pose, last.hand_joints, hold=True), ("non-finite",))
        reasons = []
        T_base = np.asarray(T_base_camera, dtype=np.float64)
        p_base = T_base[:3, :3] @ pose[:3, 3] + T_base[:3, 3]
        p_safe = np.clip(p_base, self._lo, self._hi)
        if not np.array_equal(p_safe, p_base):
            reasons.append("workspace")
        if last is not None and self.config.max_speed_m_s is not None:
            prev = T_base[:3, :3] @ np.asarray(last.wrist_pose)[:3, 3] + T_base[:3, 3]
            step = p_safe - prev
            limit = self.config.max_speed_m_s / self.config.control_hz
            norm = float(np.linalg.norm(step))
            if norm > limit:
                p_safe = prev + step * (limit / norm)
                reasons.append("speed")
        position_changed = bool(reasons)
        # Orientation in the command's (camera) frame: a relative angle is the same in every frame.
        R_safe = pose[:3, :3]
        bound = self.config.max_rotation_from_reference_rad
        if start_pose is not None and bound is not None:
            R_safe, moved = limit_rotation(np.asarray(start_pose, dtype=np.float64)[:3, :3], R_safe, bound)
            if moved:
                reasons.append("orientation")
        if last is not None and self.config.max_rotation_speed_rad_s is not None:
            limit = self.config.max_rotation_speed_rad_s / self.config.control_hz
            R_last = np.asarray(last.wrist_pose, dtype=np.float64)[:3, :3]
            R_safe, moved = limit_rotation(R_last, R_safe, limit)
            if moved:
                reasons.append("rotation_speed")
        hand_safe = np.clip(hand, self._hand_lo, self._hand_hi)
        if not np.array_equal(hand_safe, hand):
            reasons.append("hand_limits")
        if not reasons:
            return Clamped(command, ())
        out = pose.copy()
        if position_changed:  # else the position stays bit for bit
            out[:3, 3] = (invert(T_base) @ np.append(p_safe, 1.0))[:3]
        out[:3, :3] = R_safe  # the command's own matrix unless a rotation limit moved it
        return Clamped(RobotCommand(out, hand_safe, hold=command.hold), tuple(reasons))


def limit_rotation(R_from: FloatArray, R: FloatArray, max_angle: float) -> tuple[FloatArray, bool]:
    """``R`` if it is within ``max_angle`` (rad) of ``R_from``, else the rotation that far from
    ``R_from`` on the geodesic towards ``R`` (the relative rotation vector scaled down: slerp, and
    the nearest rotation within the bound); and whether it moved."""
    relative = rotvec_from_matrix(R_from.T @ R)
    angle = float(np.linalg.norm(relative))
    if angle <= max_angle:
        return R, False
    step = matrix_from_rotvec(relative * (max_angle / angle))
    return R_from @ step, True
