"""``replay``: the transformed human data of one episode played on the simulated robot.

What a human session becomes after calibrate -> ingest -> retarget -> prepare (wrist poses of the
robot hand base in the camera frame at 10 fps, slowed down, and the retargeted hand joints) is
executed the way a policy's output is: as chunk-relative actions (``inv(T_k) @ T_{k+j}``) applied
to the robot's measured pose when the chunk is planned, hand joints absolute. Its success rate
per human task measures how robot-executable the transformed motions are before any learning.

The scene is rebuilt from the recording alone: the arrangement from the session's metadata
(``sim_arrangement``, written by the simulator's recorder), the robot's fixed camera at the human
camera's pose at the episode's first prepared frame (head pose from the recording, headset ->
camera from the calibration stage's result, the simulator's VR-world placement), and the robot
starts at the first prepared wrist pose it can reach (``trim_to_reachable_start``). Nothing is
read from ``.truth.json``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pyarrow.parquet as pq

from motiontrans.buckets import session_folders
from motiontrans.dataset.poses import state_from_pose
from motiontrans.errors import SessionError
from motiontrans.geometry import FloatArray, invert
from motiontrans.sim.recorders import T_WORLD_VR, arrangement_from_meta
from motiontrans.sim.robot_demo import ROBOT_HZ
from motiontrans.sim.tasks import Arrangement
from motiontrans.sim.world import Placement

EPISODE_FILE = "episode.json"
FRAMES_FILE = "frames.parquet"


@dataclass(frozen=True)
class ReplaySource:
    """Where one human episode's pieces are."""

    session_id: str
    task: str
    scene: str
    recording: Path  # the raw human session (.mcap)
    calibration: Path  # the calibrate stage's result for its calibration session (.json)
    prepared: Path  # the prepared episode folder


@dataclass(frozen=True)
class ReplayData:
    T_camera_wrist: FloatArray  # (N, 4, 4) prepared wrist poses
    hand: FloatArray  # (N, 6)
    fps: float
    T_world_camera: FloatArray  # the human camera at the first prepared frame
    arrangement: Arrangement
    distractors: dict[str, Placement]

    @property
    def duration_s(self) -> float:
        return (len(self.hand) - 1) / self.fps


def find_sources(
    prepared_dir: Path, raw_dir: Path, calibration_dir: Path, tasks: Sequence[str]
) -> list[ReplaySource]:
    """The human episodes of ``tasks`` under ``prepared_dir`` that the pipeline kept (status ok),
    sorted by session id."""
    recordings = {p.stem: p for p in sorted(raw_dir.rglob("*.mcap"))}
    out = []
    for episode_file in (f / EPISODE_FILE for f in session_folders(prepared_dir, EPISODE_FILE).values()):
        facts = json.loads(episode_file.read_text())
        if facts.get("embodiment") != "human" or facts.get("task_name") not in tasks:
            continue
        if facts.get("status") != "ok" or not facts.get("length"):
            continue  # rejected upstream (ingest, retarget): no transformed motion to replay
        sid = str(facts["session_id"])
        calib = facts.get("quality", {}).get("ingest", {}).get("calibration_session_id") or ""
        if sid not in recordings:
            raise SessionError(
                episode_file, f"no recording {sid}.mcap under {raw_dir}", code="replay.missing"
            )
        out.append(
            ReplaySource(
                sid,
                str(facts["task_name"]),
                str(facts.get("scene", "")),
                recordings[sid],
                calibration_dir / f"{calib}.json",
                episode_file.parent,
            )
        )
    return out


def _quat_matrix(quat_xyzw: FloatArray) -> FloatArray:
    from scipy.spatial.transform import Rotation

    return np.asarray(Rotation.from_quat(quat_xyzw).as_matrix(), dtype=np.float64)


def load_replay(source: ReplaySource) -> ReplayData:
    from motiontrans.recording import read_session

    frames = pq.read_table(source.prepared / FRAMES_FILE).to_pydict()
    if not frames["frame_index"]:
        raise SessionError(source.prepared / FRAMES_FILE, "no frames", code="replay.empty")
    facts = json.loads((source.prepared / EPISODE_FILE).read_text())
    n = len(frames["frame_index"])
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = _quat_matrix(np.asarray(frames["wrist_quat_xyzw"], dtype=np.float64))
    T[:, :3, 3] = np.asarray(frames["wrist_position"], dtype=np.float64)
    session = read_session(source.recording, strict=False)
    try:
        arrangement, distractors = arrangement_from_meta(session.meta)
    except KeyError as exc:
        raise SessionError(source.recording, str(exc), code="replay.no_arrangement") from None
    head = session.head_pose
    if len(head) == 0:
        raise SessionError(source.recording, "no head poses", code="replay.no_head_pose")
    t0 = int(frames["source_t_ns"][0])
    i = int(np.argmin(np.abs(head.t_ns - t0)))
    calibration = json.loads(source.calibration.read_text())
    T_camera_headset = np.asarray(calibration["vr_to_camera"], dtype=np.float64)  # headset -> camera
    T_world_camera = T_WORLD_VR @ head.T[i] @ invert(T_camera_headset)
    return ReplayData(
        T,
        np.asarray(frames["hand_joints"], dtype=np.float64),
        float(facts["fps"]),
        T_world_camera,
        arrangement,
        distractors,
    )


def trim_to_reachable_start(
    data: ReplayData, reachable: Callable[[FloatArray], bool]
) -> tuple[ReplayData, int]:
    """The episode from its first frame the arm can start at (world hand-base pose), and how many
    frames were dropped before it. A human often starts with the hand nearer the body than the
    arm reaches; the robot cannot teleport there, so the replay starts where it can. All frames
    unreachable: the episode unchanged (its start fails as ``unreachable_start``)."""
    for k, T in enumerate(data.T_camera_wrist):
        if reachable(data.T_world_camera @ T):
            if k == 0:
                return data, 0
            return dataclasses.replace(data, T_camera_wrist=data.T_camera_wrist[k:], hand=data.hand[k:]), k
    return data, 0


class RecordedEpisode(Protocol):
    """What a replayed episode (human: :class:`ReplayData`, robot: the labels oracle's) gives the
    scene: its prepared wrist poses and hand joints, camera, arrangement and clutter."""

    @property
    def T_camera_wrist(self) -> FloatArray: ...  # noqa: N802 - the project's T_a_b naming

    @property
    def hand(self) -> FloatArray: ...

    @property
    def T_world_camera(self) -> FloatArray: ...  # noqa: N802

    @property
    def arrangement(self) -> Arrangement: ...

    @property
    def distractors(self) -> dict[str, Placement]: ...

    @property
    def duration_s(self) -> float: ...


def replay_options(data: RecordedEpisode, time_limit_factor: float) -> dict[str, Any]:
    """``MotionTransEnv.reset`` options that set the episode's scene up: its arrangement and
    clutter, its camera, the start at its first frame, ``time_limit_factor`` x its duration."""
    return {
        "arrangement": data.arrangement,
        "distractors": data.distractors,
        "T_world_camera": data.T_world_camera,
        "start": (data.T_world_camera @ data.T_camera_wrist[0], data.hand[0]),
        "max_steps": max(1, math.ceil(time_limit_factor * data.duration_s * ROBOT_HZ)),
    }


def relative_chunk(data: ReplayData, T_now: FloatArray, t: float, horizon: int) -> FloatArray:
    """The chunk the recorded motion gives at time ``t``, applied to the measured pose ``T_now``:
    ``T_now @ inv(T_k) @ T_{k+j}`` for j = 1..horizon (the last frame held past the end)."""
    last = len(data.hand) - 1
    k = min(round(t * data.fps), last)
    T_k_inv = invert(data.T_camera_wrist[k])
    idx = np.minimum(np.arange(k + 1, k + 1 + horizon), last)
    poses = T_now[None] @ (T_k_inv[None] @ data.T_camera_wrist[idx])
    return state_from_pose(poses, data.hand[idx])
