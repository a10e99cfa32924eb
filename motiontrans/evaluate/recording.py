"""Rollouts as recordings: each rollout is written as a robot session in recording format v1 (the
same channels a scripted robot session has: Franka state, hand joints, the commanded action, the
camera calibration and extrinsic, a JPEG per 20 Hz tick), so it opens in Foxglove and validates
like any robot session. The rollout's own facts (policy, seed set, arrangement index, outcome) are
metadata ``extra`` keys; the outcome is also an event at the end.

:class:`FrameSampler` keeps the first, middle and last frame of a rollout for the contact sheet.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from motiontrans.evaluate.metrics import RolloutOutcome
from motiontrans.geometry import invert
from motiontrans.recording import SessionMeta, SessionWriter
from motiontrans.robots.hand_units import hardware_rad_from_model_q
from motiontrans.sim.calibration_session import DEFAULT_START_NS
from motiontrans.sim.env import MotionTransEnv
from motiontrans.sim.recorders import IMAGE_DELAY_NS, TICK_NS, RecorderConfig
from motiontrans.sim.render import encode_jpeg


def rollout_session_id(task: str, index: int, policy: str) -> str:
    return f"eval-{policy}-{task}-{index:03d}"


class RolloutRecorder:
    """A :class:`~motiontrans.evaluate.rollout.RolloutSink` that writes one session file."""

    every_frame = True

    def __init__(
        self,
        path: Path,
        *,
        policy: str,
        seed_set: int,
        config: RecorderConfig | None = None,
        start_ns: int = DEFAULT_START_NS,
    ) -> None:
        self.path = path
        self.policy = policy
        self.seed_set = seed_set
        self.config = config if config is not None else RecorderConfig()
        self.start_ns = start_ns
        self._writer: SessionWriter | None = None
        self._tick = 0

    def start(self, env: MotionTransEnv) -> None:
        assert env.episode is not None
        task, world = env.task, env.world
        meta = SessionMeta(
            session_id=rollout_session_id(task.name, env.episode.index, self.policy),
            session_kind="robot",
            task_name=task.name,
            task_prompt=task.prompt,
            scene=world.scene.name,
            operator=f"policy:{self.policy}",
            camera_serial=self.config.camera_serial,
            robot_serial=self.config.robot_serial,
            hand_serial=self.config.hand_serial,
            extra={
                "simulated": "true",
                "embodiment": "franka_inspire",
                "evaluation_policy": self.policy,
                "evaluation_seed_set": str(self.seed_set),
                "evaluation_index": str(env.episode.index),
            },
        )
        writer = SessionWriter(self.path, meta)
        intr = world.intrinsics
        writer.write_event(self.start_ns, "recording_start")
        writer.write_camera_calibration(self.start_ns, intr.K, np.zeros(5), intr.width, intr.height)
        writer.write_camera_extrinsic(self.start_ns, invert(world.T_world_base) @ env.episode.T_world_camera)
        self._writer = writer
        self._tick = 0

    def tick(self, env: MotionTransEnv, image: np.ndarray) -> None:
        assert self._writer is not None
        tick = env.ticks[-1]
        t_ns = self.start_ns + self._tick * TICK_NS
        w = self._writer
        w.write_franka_state(t_ns, tick.q, tick.dq, tick.T_base_flange)
        w.write_hand_joints(t_ns, hardware_rad_from_model_q(tick.hand_q))
        w.write_action(t_ns, tick.T_base_flange_cmd, hardware_rad_from_model_q(tick.hand_cmd))
        w.write_image(t_ns + IMAGE_DELAY_NS, encode_jpeg(image, self.config.jpeg_quality))
        self._tick += 1

    def end(self, env: MotionTransEnv, outcome: RolloutOutcome) -> None:
        assert self._writer is not None
        t_ns = self.start_ns + self._tick * TICK_NS
        verdict = "success" if outcome.success else f"failure: {outcome.failure}"
        self._writer.write_event(t_ns, "note", f"evaluation {verdict}, score {outcome.score:.3f}")
        self._writer.write_event(t_ns + 1_000_000, "recording_stop")
        self._writer.close()
        self._writer = None

    def abort(self) -> None:
        if self._writer is not None:
            self._writer.abort()
            self._writer = None


@dataclass
class FrameSampler:
    """Keeps the first, the middle and the last frame (small copies, for the contact sheet)."""

    size: tuple[int, int] = (192, 108)
    frames: list[np.ndarray] = field(default_factory=list)
    picked: list[np.ndarray] = field(default_factory=list)
    every_frame = False  # a middle frame up to one re-planning interval old is fine

    def start(self, env: MotionTransEnv) -> None:
        self.frames, self.picked = [], []

    def tick(self, env: MotionTransEnv, image: np.ndarray) -> None:
        import cv2

        self.frames.append(cv2.resize(image, self.size, interpolation=cv2.INTER_AREA))

    def end(self, env: MotionTransEnv, outcome: RolloutOutcome) -> None:
        import cv2

        if self.frames:  # the last frame as the rollout ended, rendered now
            self.frames[-1] = cv2.resize(env.fresh_frame(), self.size, interpolation=cv2.INTER_AREA)
        n = len(self.frames)
        self.picked = [self.frames[0], self.frames[n // 2], self.frames[-1]] if n else []
        self.frames = []


@dataclass
class Sinks:
    """Several sinks as one."""

    sinks: list[RolloutRecorder | FrameSampler]

    @property
    def every_frame(self) -> bool:
        return any(s.every_frame for s in self.sinks)

    def start(self, env: MotionTransEnv) -> None:
        for s in self.sinks:
            s.start(env)

    def tick(self, env: MotionTransEnv, image: np.ndarray) -> None:
        for s in self.sinks:
            s.tick(env, image)

    def end(self, env: MotionTransEnv, outcome: RolloutOutcome) -> None:
        for s in self.sinks:
            s.end(env, outcome)
