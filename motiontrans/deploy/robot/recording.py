"""Real-robot rollouts as recordings: each rollout the client runs is written as a **robot session**
in recording format v1 (``motiontrans.recording``), the channels of a teleoperated robot session:
measured Franka state and flange pose, measured hand joints (hardware radians), the commanded
action (flange pose + hand), the camera calibration and extrinsic, a JPEG per tick that has a
frame. It validates like any robot session (``motiontrans validate``) and opens in Foxglove.

The rollout's facts are metadata ``extra`` keys, named as the sim evaluation names them:
``evaluation_policy`` (the policy id from the server's metadata), ``evaluation_index`` (the
arrangement number of the rubric sheet); the session id is the sheet's ``rollout_id``. Watchdog
holds and safety clamps are session events (``hold``, ``resume``, ``clamp``), so a reviewer sees
them on the timeline.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from motiontrans.contract.types import FloatArray, RobotCommand, RobotFrame
from motiontrans.deploy.robot.loop import EpisodeLog
from motiontrans.deploy.robot.robot import CameraInfo
from motiontrans.recording import SessionMeta, SessionWriter
from motiontrans.robots.hand_units import hardware_rad_from_model_q
from motiontrans.robots.params import flange_from_hand_base

TICK_NS = 50_000_000  # 20 Hz
START_NS = 1_000_000_000  # recordings start at 1 s (the writer needs no wall clock)
RECORDING_SUFFIX = ".mcap"


@dataclass(frozen=True)
class RolloutFacts:
    """What the rubric sheet and the recording agree on."""

    rollout_id: str  # the session id and the file name (``<rollout_id>.mcap``)
    task: str
    task_prompt: str
    arrangement: int
    policy_id: str
    operator: str
    robot_serial: str
    hand_serial: str
    scene: str = ""

    def meta(self, camera: CameraInfo) -> SessionMeta:
        return SessionMeta(
            session_id=self.rollout_id,
            session_kind="robot",
            task_name=self.task,
            task_prompt=self.task_prompt,
            scene=self.scene,
            operator=self.operator,
            camera_serial=camera.serial,
            robot_serial=self.robot_serial,
            hand_serial=self.hand_serial,
            extra={
                "embodiment": "franka_inspire",
                "evaluation_policy": self.policy_id,
                "evaluation_index": str(self.arrangement),
            },
        )


def _base_flange(T_base_camera: FloatArray, T_camera_wrist: FloatArray) -> FloatArray:
    return flange_from_hand_base(np.asarray(T_base_camera) @ np.asarray(T_camera_wrist))


class RolloutRecorder:
    """A :class:`~motiontrans.deploy.robot.loop.TickSink` writing one rollout; ``finish`` closes the file
    (atomically: an aborted rollout leaves no file)."""

    wants_images = True

    def __init__(self, folder: Path | str, facts: RolloutFacts, camera: CameraInfo, jpeg_quality: int = 90):
        self.path = Path(folder) / f"{facts.rollout_id}{RECORDING_SUFFIX}"
        self.facts = facts
        self.camera = camera
        self.jpeg_quality = jpeg_quality
        self._writer: SessionWriter | None = None
        self._last_ns = START_NS

    def _start(self, frame: RobotFrame) -> SessionWriter:
        writer = SessionWriter(self.path, self.facts.meta(self.camera))
        cam = self.camera
        writer.write_event(START_NS, "recording_start")
        writer.write_camera_calibration(START_NS, cam.K, cam.D, cam.width, cam.height)
        writer.write_camera_extrinsic(START_NS, frame.T_base_camera)
        return writer

    def on_tick(self, tick: int, frame: RobotFrame, command: RobotCommand) -> None:
        if frame.arm_q is None or frame.arm_dq is None:
            raise ValueError("recording a rollout needs the arm's measured joints (RobotFrame.arm_q/arm_dq)")
        if self._writer is None:
            self._writer = self._start(frame)
        w = self._writer
        t_ns = START_NS + (tick + 1) * TICK_NS  # after the start records
        w.write_franka_state(
            t_ns, frame.arm_q, frame.arm_dq, _base_flange(frame.T_base_camera, frame.wrist_pose)
        )
        w.write_hand_joints(t_ns, hardware_rad_from_model_q(frame.hand_joints))
        w.write_action(
            t_ns,
            _base_flange(frame.T_base_camera, command.wrist_pose),
            hardware_rad_from_model_q(command.hand_joints),
        )
        if frame.image is not None:
            ok, jpeg = cv2.imencode(
                ".jpg",
                cv2.cvtColor(frame.image, cv2.COLOR_RGB2BGR),
                [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality],
            )
            if not ok:
                raise ValueError("JPEG encoding of a camera frame failed")
            w.write_image(t_ns, jpeg.tobytes())
        self._last_ns = t_ns

    def finish(self, log: EpisodeLog) -> Path:
        """Write the loop's holds, resumes, clamps and policy errors as events; close the file."""
        if self._writer is None:
            raise ValueError(f"{self.path}: the rollout had no tick to record")
        w, self._writer = self._writer, None
        last = START_NS  # the recording_start event; event times must increase strictly
        for event in log.events:
            if event.kind in ("hold", "resume", "clamp", "policy_error"):
                last = max(START_NS + (event.tick + 1) * TICK_NS, last + 1)
                detail = ", ".join(f"{k}={v}" for k, v in sorted(event.detail.items()))
                w.write_event(last, event.kind, detail)
        w.write_event(max(self._last_ns + 1_000_000, last + 1), "recording_stop")
        return w.close()

    def abort(self) -> None:
        if self._writer is not None:
            self._writer.abort()
            self._writer = None
