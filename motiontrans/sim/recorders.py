"""Session recorders: simulated episodes written in the raw recording format (MCAP) through
:class:`~motiontrans.recording.SessionWriter`, with a ``<recording>.truth.json`` sidecar holding
the ground truth (never inside the MCAP).

Robot sessions: the ZED is fixed in the scene (an egocentric view from behind and above the
robot's workspace, a little different per session) and its pose in the robot base is recorded once
on ``/tf_static``; the 20 Hz loop writes the measured Franka state, the measured hand joints, the
commanded action and a 20 fps JPEG image per tick.

Human sessions: the ZED rides on the headset (``T_headset_camera``, the session's mount), the head
sits at a per-take viewpoint with small head motion, and the Quest-like stream writes the head pose
and the 26 right-hand joints at 30 Hz in the **VR world** frame (OpenXR-like: +y up, the seated
user faces -z), with a few millimetres of joint jitter and short tracking dropouts; images at
30 fps. The fixed VR-world -> sim-world transform is :data:`T_WORLD_VR`.

Hand joints of robot sessions are recorded in the robot model's joint radians
(``motiontrans.robots.params``: 0 = open, hardware order), the convention the retargeting and the
policy use.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from motiontrans.geometry import FloatArray, invert
from motiontrans.human.hand import DEFAULT_SKELETON, HAND_ANGLE_NAMES, HandSkeleton
from motiontrans.io import write_json_atomic
from motiontrans.recording import SessionMeta, SessionWriter, codec
from motiontrans.robots.hand_units import hardware_rad_from_model_q
from motiontrans.robots.portable import compose, matmul
from motiontrans.sim.calibration_session import DEFAULT_START_NS, truth_path
from motiontrans.sim.camera import look_at_opencv
from motiontrans.sim.episode import EpisodeOutcome, place_distractors, run_human_episode, run_robot_episode
from motiontrans.sim.grasp import GRASP_RULE
from motiontrans.sim.headset import DEFAULT_TABLE_CENTER, T_SIM_VR, head_motion, sample_viewpoint
from motiontrans.sim.human_demo import HEADSET_HZ, HumanFrame
from motiontrans.sim.render import EgoRenderer, encode_jpeg
from motiontrans.sim.robot_demo import ROBOT_HZ, RobotRig, RobotTick
from motiontrans.sim.tasks import Arrangement, Task
from motiontrans.sim.world import Placement, World
from motiontrans.workspace import WORKSPACE_CENTER

# --------------------------------------------------------------------------------------------
# Frames
# --------------------------------------------------------------------------------------------
# The fixed VR-world <-> sim-world transform is the headset module's (the calibration sessions use
# the same one, so human and calibration sessions share one VR world): sim +x (the user's forward)
# is vr -z, sim +y (left) is vr -x, sim +z (up) is vr +y, the tracking origin on the floor below the
# user, the workspace centre at the default table centre.
T_WORLD_VR = np.array(T_SIM_VR, dtype=np.float64)
T_WORLD_VR.setflags(write=False)
T_VR_WORLD = invert(T_WORLD_VR)
T_VR_WORLD.setflags(write=False)
_R_VR_WORLD = T_VR_WORLD[:3, :3]

# Robot ZED: nominal eye relative to the workspace centre (back, lateral, up) and aim point.
ROBOT_CAMERA_EYE = (-0.43, 0.0, 0.45)
ROBOT_CAMERA_AIM = (0.0, 0.0, 0.02)
ROBOT_CAMERA_JITTER_M = 0.01
ROBOT_CAMERA_JITTER_DEG = 1.0

TICK_NS = 1_000_000_000 // ROBOT_HZ
IMAGE_DELAY_NS = 2_000_000  # robot: image timestamp after the state sample of the same tick


@dataclass(frozen=True)
class RecorderConfig:
    jpeg_quality: int = 90
    camera_serial: str = "SIM-ZED2-0001"
    headset_serial: str = "SIM-QUEST3-0001"
    robot_serial: str = "SIM-FR3-0001"
    hand_serial: str = "SIM-RH56-0001"
    operator: str = "simulator"
    # Quest-like hand tracking imperfections
    joint_noise_mm: float = 2.0
    joint_noise_deg: float = 1.5
    dropout_start_prob: float = 0.015  # per sample, while tracked
    long_dropout_share: float = 0.03  # of dropouts: 8-20 samples instead of 1-3 (ingest rejects those)
    arrival_jitter_ms: float = 2.0  # headset samples are timestamped on arrival


@dataclass
class SessionSummary:
    session_id: str
    kind: str
    task: str
    path: Path
    scene: str
    success: bool
    score: float
    frames: int
    duration_s: float
    abandoned: bool
    calibration_session_id: str = ""
    first_rgb: np.ndarray | None = field(default=None, repr=False)

    def as_dict(self) -> dict[str, Any]:
        return {
            "session_id": self.session_id,
            "kind": self.kind,
            "task": self.task,
            "file": self.path.name,
            "scene": self.scene,
            "success": self.success,
            "score": self.score,
            "frames": self.frames,
            "duration_s": self.duration_s,
            "abandoned": self.abandoned,
            "calibration_session_id": self.calibration_session_id,
        }


def _m(T: FloatArray) -> list[list[float]]:
    return np.asarray(T, dtype=np.float64).tolist()


def arrangement_json(arrangement: Arrangement, distractors: Mapping[str, Placement]) -> dict[str, Any]:
    def place(p: Placement) -> dict[str, float]:
        return {"x": p.x, "y": p.y, "z": p.z, "yaw": p.yaw}

    return {
        "props": {k: place(v) for k, v in arrangement.placements.items()},
        "params": dict(arrangement.params),
        "distractors": {k: place(v) for k, v in distractors.items()},
    }


def _arrangement_json(outcome: EpisodeOutcome) -> dict[str, Any]:
    return arrangement_json(outcome.arrangement, outcome.distractors)


# Session metadata key (``extra``) of simulated sessions (human and robot): the arrangement as JSON, so
# the simulator can rebuild the scene from the recording alone (``arrangement_from_meta``).
META_ARRANGEMENT = "sim_arrangement"


def arrangement_from_meta(meta: SessionMeta) -> tuple[Arrangement, dict[str, Placement]]:
    """The arrangement (task props, params) and clutter a simulated session was recorded with."""
    text = meta.extra.get(META_ARRANGEMENT)
    if text is None:
        raise KeyError(f"session {meta.session_id} has no {META_ARRANGEMENT} metadata (not simulated?)")
    data = json.loads(text)

    def places(d: Mapping[str, Mapping[str, float]]) -> dict[str, Placement]:
        return {
            k: Placement(float(v["x"]), float(v["y"]), float(v["yaw"]), float(v["z"])) for k, v in d.items()
        }

    params = {k: float(v) for k, v in data["params"].items()}
    return Arrangement(places(data["props"]), params), places(data["distractors"])


def _draw_arrangement(
    world: World, task: Task, rng: np.random.Generator, distractor_share: float | None
) -> tuple[Arrangement, dict[str, Placement]]:
    """The arrangement an episode run on ``rng`` will draw (on a copy: ``rng`` is not advanced)."""
    probe = copy.deepcopy(rng)
    arrangement = task.arrange(task, probe)
    return arrangement, place_distractors(world, arrangement, probe, distractor_share)


def robot_camera_pose(rng: np.random.Generator) -> FloatArray:
    """World pose (OpenCV optical) of one robot session's fixed ZED: nominal plus a small jitter."""
    centre = np.asarray(WORKSPACE_CENTER)
    eye = (
        centre + np.asarray(ROBOT_CAMERA_EYE) + rng.uniform(-ROBOT_CAMERA_JITTER_M, ROBOT_CAMERA_JITTER_M, 3)
    )
    aim = centre + np.asarray(ROBOT_CAMERA_AIM)
    T = look_at_opencv(eye, aim)
    dr = np.radians(rng.uniform(-ROBOT_CAMERA_JITTER_DEG, ROBOT_CAMERA_JITTER_DEG, 3))
    T[:3, :3] = matmul(T[:3, :3], Rotation.from_rotvec(dr).as_matrix())
    return T


def _events_end(writer: SessionWriter, t_ns: int, abandon: bool) -> None:
    if abandon:
        writer.write_event(t_ns, "abandon", "operator discarded the take")
        t_ns += 1_000_000
    writer.write_event(t_ns, "recording_stop")


# --------------------------------------------------------------------------------------------
# Robot
# --------------------------------------------------------------------------------------------
def record_robot_session(
    path: Path | str,
    *,
    world: World,
    rig: RobotRig,
    renderer: EgoRenderer,
    task: Task,
    rng: np.random.Generator,
    session_id: str,
    config: RecorderConfig = RecorderConfig(),
    start_ns: int = DEFAULT_START_NS,
    abandon: bool = False,
    distractor_share: float | None = None,
    waypoint_noise_m: float = 0.0,
) -> SessionSummary:
    """Run one scripted robot episode, rendering and writing every 20 Hz tick (``waypoint_noise_m``:
    a demonstration with corrections, see ``run_robot_episode``)."""
    path = Path(path)
    T_world_camera = robot_camera_pose(rng)
    world.set_camera_pose(T_world_camera)
    T_base_camera = matmul(invert(world.T_world_base), T_world_camera)
    intr = world.intrinsics
    meta = SessionMeta(
        session_id=session_id,
        session_kind="robot",
        task_name=task.name,
        task_prompt=task.prompt,
        scene=world.scene.name,
        operator=config.operator,
        camera_serial=config.camera_serial,
        robot_serial=config.robot_serial,
        hand_serial=config.hand_serial,
        extra={
            "simulated": "true",
            "embodiment": "franka_inspire",
            # the episode's arrangement (drawn on a copy of rng, as run_robot_episode will draw it):
            # the labels oracle rebuilds the scene from the recording alone
            META_ARRANGEMENT: codec.json_bytes(
                arrangement_json(*_draw_arrangement(world, task, rng, distractor_share))
            ).decode(),
        },
    )
    first: list[np.ndarray] = []
    with SessionWriter(path, meta) as writer:
        writer.write_event(start_ns, "recording_start")
        writer.write_camera_calibration(start_ns, intr.K, np.zeros(5), intr.width, intr.height)
        writer.write_camera_extrinsic(start_ns, T_base_camera)

        def on_tick(tick: RobotTick) -> None:
            t_ns = start_ns + tick.index * TICK_NS
            writer.write_franka_state(t_ns, tick.q, tick.dq, tick.T_base_flange)
            # The hand's driver reports hardware radians (servo map), not the model's joint angles.
            writer.write_hand_joints(t_ns, hardware_rad_from_model_q(tick.hand_q))
            writer.write_action(t_ns, tick.T_base_flange_cmd, hardware_rad_from_model_q(tick.hand_cmd))
            world.update_camera()
            rgb = renderer.rgb()
            if not first:
                first.append(rgb.copy())
            writer.write_image(t_ns + IMAGE_DELAY_NS, encode_jpeg(rgb, config.jpeg_quality))

        outcome = run_robot_episode(
            world,
            rig,
            task,
            rng,
            distractor_share=distractor_share,
            waypoint_noise_m=waypoint_noise_m,
            on_tick=on_tick,
        )
        n = len(outcome.robot_ticks)
        _events_end(writer, start_ns + n * TICK_NS, abandon)
    truth = {
        "session_id": session_id,
        "kind": "robot",
        "task": task.name,
        "scene": world.scene.name,
        "T_world_base": _m(world.T_world_base),
        "T_world_camera": _m(T_world_camera),
        "T_base_camera": _m(T_base_camera),
        "arrangement": _arrangement_json(outcome),
        "progress": outcome.report.as_dict(),
        "success": outcome.report.success,
        "abandoned": abandon,
        "grasp_rule": GRASP_RULE.__dict__,
        "max_ik_error_m": outcome.max_ik_error,
        "held": [t.held or "" for t in outcome.robot_ticks],
        "hand_joint_convention": "robot model radians (motiontrans.robots.params), 0 = open, hardware order",
    }
    write_json_atomic(truth_path(path), truth)
    return SessionSummary(
        session_id,
        "robot",
        task.name,
        path,
        world.scene.name,
        outcome.report.success,
        outcome.report.score,
        n,
        n / ROBOT_HZ,
        abandon,
        first_rgb=first[0] if first else None,
    )


# --------------------------------------------------------------------------------------------
# Human
# --------------------------------------------------------------------------------------------
def world_points_to_vr(points: FloatArray) -> FloatArray:
    return points @ _R_VR_WORLD.T + T_VR_WORLD[:3, 3]


class _Tracking:
    """Quest-like imperfections: per-joint jitter and dropouts (1-3 samples, sometimes 8-20)."""

    def __init__(self, rng: np.random.Generator, config: RecorderConfig) -> None:
        self.rng = rng
        self.config = config
        self.left = 0

    def sample(
        self, positions: FloatArray, quats: FloatArray
    ) -> tuple[FloatArray | None, FloatArray | None, float, bool]:
        c, rng = self.config, self.rng
        # draw the noise every sample (fixed stream layout, whatever happens)
        dp = rng.normal(0.0, c.joint_noise_mm * 1e-3, size=positions.shape)
        dr = rng.normal(0.0, math.radians(c.joint_noise_deg), size=positions.shape)
        u = rng.uniform(size=3)
        if self.left == 0 and u[0] < c.dropout_start_prob:
            self.left = int(rng.integers(8, 21)) if u[1] < c.long_dropout_share else int(rng.integers(1, 4))
        if self.left > 0:
            self.left -= 1
            return None, None, 0.0, False
        noisy_q = (Rotation.from_rotvec(dr) * Rotation.from_quat(quats)).as_quat()
        return positions + dp, noisy_q, float(0.85 + 0.15 * u[2]), True


def record_human_session(
    path: Path | str,
    *,
    world: World,
    renderer: EgoRenderer,
    task: Task,
    rng: np.random.Generator,
    session_id: str,
    calibration_session_id: str,
    T_headset_camera: FloatArray,
    config: RecorderConfig = RecorderConfig(),
    start_ns: int = DEFAULT_START_NS,
    abandon: bool = False,
    distractor_share: float | None = None,
    skeleton: HandSkeleton = DEFAULT_SKELETON,
    operator: str | None = None,
) -> SessionSummary:
    """Run one scripted human take, rendering the head-mounted ZED and writing the headset stream.
    ``skeleton``: the operator's hand; ``operator``: their name (default: the recorder config's)."""
    path = Path(path)
    rng_view, rng_motion, rng_track, rng_time, rng_task = (
        np.random.default_rng(s) for s in np.random.SeedSequence(int(rng.integers(2**63))).spawn(5)
    )
    T_vr_headset0 = sample_viewpoint(rng_view, DEFAULT_TABLE_CENTER)
    # One smooth head-motion realisation per take (its sinusoids are fixed by this seed), evaluated
    # at each sample's time as the take unfolds.
    head_seed = int(rng_motion.integers(2**63))
    tracking = _Tracking(rng_track, config)
    intr = world.intrinsics
    meta = SessionMeta(
        session_id=session_id,
        session_kind="human",
        task_name=task.name,
        task_prompt=task.prompt,
        scene=world.scene.name,
        operator=operator or config.operator,
        camera_serial=config.camera_serial,
        headset_serial=config.headset_serial,
        calibration_session_id=calibration_session_id,
        extra={
            "simulated": "true",
            "hand": "right",
            META_ARRANGEMENT: codec.json_bytes(
                arrangement_json(*_draw_arrangement(world, task, rng_task, distractor_share))
            ).decode(),
        },
    )
    truth_frames: dict[str, list[Any]] = {
        "t_ns": [],
        "image_t_ns": [],
        "angles": [],
        "T_vr_wrist": [],
        "T_vr_headset": [],
        "tracked": [],
    }
    first: list[np.ndarray] = []
    period_ns = 1e9 / HEADSET_HZ
    with SessionWriter(path, meta) as writer:
        writer.write_event(start_ns, "recording_start")
        writer.write_camera_calibration(start_ns, intr.K, np.zeros(5), intr.width, intr.height)

        def on_frame(frame: HumanFrame) -> None:
            k = frame.index
            T_vr_headset = matmul(T_vr_headset0, head_motion(np.random.default_rng(head_seed), [frame.t])[0])
            T_world_camera = compose(T_WORLD_VR, T_vr_headset, T_headset_camera)
            world.set_camera_pose(T_world_camera)
            world.update_camera()
            rgb = renderer.rgb()
            if not first:
                first.append(rgb.copy())
            t_img = start_ns + round(k * period_ns)
            writer.write_image(t_img, encode_jpeg(rgb, config.jpeg_quality))
            t_hs = t_img + int(rng_time.uniform(0.0, config.arrival_jitter_ms * 1e6)) + 1
            writer.write_head_pose(t_hs, T_vr_headset)
            P = world_points_to_vr(frame.hand.positions)
            R = _R_VR_WORLD @ frame.hand.rotations()
            q = Rotation.from_matrix(R).as_quat()
            pos, quat, conf, tracked = tracking.sample(P, q)
            writer.write_hand(t_hs, "right", pos, quat, conf, tracked)
            truth_frames["t_ns"].append(t_hs)
            truth_frames["image_t_ns"].append(t_img)
            truth_frames["angles"].append(frame.angles.tolist())
            truth_frames["T_vr_wrist"].append(_m(T_VR_WORLD @ frame.T_world_wrist))
            truth_frames["T_vr_headset"].append(_m(T_vr_headset))
            truth_frames["tracked"].append(tracked)

        outcome = run_human_episode(
            world, task, rng_task, distractor_share=distractor_share, on_frame=on_frame, skeleton=skeleton
        )
        n = len(outcome.human_frames)
        _events_end(writer, start_ns + round(n * period_ns) + 5_000_000, abandon)
    truth = {
        "session_id": session_id,
        "kind": "human",
        "task": task.name,
        "scene": world.scene.name,
        "calibration_session_id": calibration_session_id,
        "vr_to_camera": _m(invert(T_headset_camera)),
        "T_headset_camera": _m(T_headset_camera),
        "T_world_vr": _m(T_WORLD_VR),
        "hand": "right",
        "operator": operator or config.operator,
        "hand_length_m": skeleton.hand_length,
        "angle_names": list(HAND_ANGLE_NAMES),
        "frames": truth_frames,
        "arrangement": _arrangement_json(outcome),
        "progress": outcome.report.as_dict(),
        "success": outcome.report.success,
        "abandoned": abandon,
    }
    write_json_atomic(truth_path(path), truth)
    return SessionSummary(
        session_id,
        "human",
        task.name,
        path,
        world.scene.name,
        outcome.report.success,
        outcome.report.score,
        n,
        n / HEADSET_HZ,
        abandon,
        calibration_session_id,
        first_rgb=first[0] if first else None,
    )
