"""The safety box: every command is clamped before it reaches a robot.

- The wrist (hand base) position is clamped to an axis-aligned workspace box in the **robot base**
  frame (the frame a lab measures its table in); the command's camera-frame pose is mapped through
  the frame's ``T_base_camera`` and back. Orientation is not changed.
- A command moves the wrist at most ``max_speed_m_s`` from the last safe command (a new chunk after
  a watchdog hold cannot jump the arm).
- The hand is clamped to the Inspire model's joint limits (``motiontrans.robots.params``).
- A command with a NaN or infinite value is refused: the last safe command is held instead.

Defaults: the simulated workspace (``motiontrans.workspace``; the base stands at (0.05, -0.4, 0)
with the world's axes) with a wide margin; a lab sets its own in the ``deploy`` params section.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motiontrans.deploy.robot import RobotCommand
from motiontrans.geometry import FloatArray, invert
from motiontrans.robots.params import HAND_JOINT_LOWER, HAND_JOINT_UPPER


@dataclass(frozen=True)
class SafetyConfig:
    workspace_min: tuple[float, float, float] = (0.15, -0.10, 0.01)  # robot base frame, metres
    workspace_max: tuple[float, float, float] = (0.80, 0.85, 0.60)
    max_speed_m_s: float | None = 0.5  # wrist translation per second; None: no limit
    control_hz: float = 20.0

    def __post_init__(self) -> None:
        if any(lo >= hi for lo, hi in zip(self.workspace_min, self.workspace_max, strict=True)):
            raise ValueError("workspace_min must be below workspace_max on every axis")
        if self.max_speed_m_s is not None and self.max_speed_m_s <= 0:
            raise ValueError("max_speed_m_s must be positive (or null for no limit)")


@dataclass(frozen=True)
class Clamped:
    command: RobotCommand
    reasons: tuple[str, ...]  # empty when the command passed unchanged


class SafetyBox:
    def __init__(self, config: SafetyConfig | None = None) -> None:
        self.config = config or SafetyConfig()
        self._lo = np.asarray(self.config.workspace_min, dtype=np.float64)
        self._hi = np.asarray(self.config.workspace_max, dtype=np.float64)
        self._hand_lo = np.asarray(HAND_JOINT_LOWER, dtype=np.float64)
        self._hand_hi = np.asarray(HAND_JOINT_UPPER, dtype=np.float64)

    def clamp(self, command: RobotCommand, T_base_camera: FloatArray, last: RobotCommand | None) -> Clamped:
        """``command`` made safe; ``last``: the last safe command (the one held if this is unusable)."""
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
        hand_safe = np.clip(hand, self._hand_lo, self._hand_hi)
        if not np.array_equal(hand_safe, hand):
            reasons.append("hand_limits")
        if not reasons:
            return Clamped(command, ())
        out = pose.copy()
        if "workspace" in reasons or "speed" in reasons:  # else the position stays bit for bit
            out[:3, 3] = (invert(T_base) @ np.append(p_safe, 1.0))[:3]
        return Clamped(RobotCommand(out, hand_safe, hold=command.hold), tuple(reasons))
