"""Session recorders: what robot and human sessions contain, in which frames, and their truth."""

from __future__ import annotations

import json

import numpy as np
import pytest

from motiontrans.geometry import invert
from motiontrans.recording import read_session, validate_file
from motiontrans.robots.kinematics import FrankaKinematics
from motiontrans.sim.calibration_session import truth_path
from motiontrans.sim.camera import CameraIntrinsics
from motiontrans.sim.episode import episode_rng
from motiontrans.sim.headset import nominal_mount, sample_mount
from motiontrans.sim.recorders import T_VR_WORLD, RecorderConfig, record_human_session, record_robot_session
from motiontrans.sim.render import EgoRenderer
from motiontrans.sim.robot_demo import RobotRig
from motiontrans.sim.scenes import SCENES
from motiontrans.sim.tasks import TASKS
from motiontrans.sim.world import World


@pytest.fixture(scope="module")
def robot_session(tmp_path_factory):
    task = TASKS.get("bread_pad")
    world = World(SCENES.get("green_table"), task.props, "robot", CameraIntrinsics.zed2_like(96, 54))
    path = tmp_path_factory.mktemp("robot") / "r-0001.mcap"
    with EgoRenderer(world) as renderer:
        summary = record_robot_session(
            path,
            world=world,
            rig=RobotRig(world),
            renderer=renderer,
            task=task,
            rng=episode_rng(0, "bread_pad", 0),
            session_id="r-0001",
        )
    return summary, world


@pytest.fixture(scope="module")
def human_session(tmp_path_factory):
    task = TASKS.get("banana_plate")
    world = World(SCENES.get("green_table"), task.props, "human", CameraIntrinsics.zed2_like(160, 90))
    path = tmp_path_factory.mktemp("human") / "h-0001.mcap"
    mount = sample_mount(np.random.default_rng(7))
    config = RecorderConfig(dropout_start_prob=0.08)
    with EgoRenderer(world) as renderer:
        summary = record_human_session(
            path,
            world=world,
            renderer=renderer,
            task=task,
            rng=episode_rng(0, "banana_plate", 0),
            session_id="h-0001",
            calibration_session_id="c-0001",
            T_headset_camera=mount,
            config=config,
        )
    return summary, mount


def test_robot_session_is_valid_and_complete(robot_session) -> None:
    summary, world = robot_session
    assert validate_file(summary.path).ok
    s = read_session(summary.path)
    assert s.meta.session_kind == "robot" and s.meta.task_name == "bread_pad"
    assert s.meta.task_prompt == "put bread to the red pad." and s.meta.robot_serial and s.meta.hand_serial
    n = summary.frames
    assert len(s.franka.t_ns) == len(s.inspire.t_ns) == len(s.action.t_ns) == len(s.images) == n > 100
    np.testing.assert_array_equal(np.diff(s.franka.t_ns), 50_000_000)  # 20 Hz
    np.testing.assert_array_equal(np.diff(s.images.t_ns), 50_000_000)  # 20 fps
    np.testing.assert_allclose(s.calibration.K, world.intrinsics.K)
    assert (s.calibration.width, s.calibration.height) == (96, 54)
    assert [e.type for e in s.events] == ["recording_start", "recording_stop"]
    truth = json.loads(truth_path(summary.path).read_text())
    assert len(s.extrinsic.t_ns) == 1
    np.testing.assert_allclose(s.extrinsic.T[0], truth["T_base_camera"], atol=1e-9)
    np.testing.assert_allclose(
        np.asarray(truth["T_base_camera"]),
        invert(truth["T_world_base"]) @ np.asarray(truth["T_world_camera"]),
        atol=1e-12,
    )
    assert truth["success"] and truth["progress"]["score"] == 1.0


def test_robot_state_is_consistent_with_the_kinematics(robot_session) -> None:
    summary, _ = robot_session
    s = read_session(summary.path)
    kin = FrankaKinematics()
    for i in (0, len(s.franka.t_ns) // 2, len(s.franka.t_ns) - 1):
        np.testing.assert_allclose(kin.flange_pose(s.franka.q[i]), s.franka.ee.T[i], atol=1e-6)
    # the commanded pose leads the measured one by a little (servo tracking), never by much
    err = np.linalg.norm(s.action.ee_position - s.franka.ee.position, axis=1)
    assert err.max() < 0.03
    assert s.inspire.position.min() > -0.03 and s.inspire.position[:, :4].max() > 0.5  # the hand closed


def test_human_session_is_valid_and_in_the_vr_frame(human_session) -> None:
    summary, mount = human_session
    assert validate_file(summary.path).ok
    s = read_session(summary.path)
    assert s.meta.session_kind == "human" and s.meta.calibration_session_id == "c-0001"
    hand = s.hands["right"]
    n = summary.frames
    assert len(s.images) == len(s.head_pose.t_ns) == len(hand.t_ns) == n
    period = np.diff(s.images.t_ns)
    assert np.all(np.abs(period - 1e9 / 30) <= 1)  # 30 fps
    assert 2.0 < summary.duration_s < 8.0
    # VR world: y up (head and hands well above the floor, head above the hands), user facing -z
    assert np.all(s.head_pose.position[:, 1] > 1.0)
    tracked = hand.tracked
    assert np.all(hand.positions[tracked][:, :, 1] > 0.7)
    assert np.all(s.head_pose.position[:, 1] > hand.positions[:, 1, 1])
    truth = json.loads(truth_path(summary.path).read_text())
    np.testing.assert_allclose(truth["vr_to_camera"], invert(mount), atol=1e-12)
    np.testing.assert_allclose(truth["T_headset_camera"], mount, atol=1e-12)
    assert len(truth["frames"]["angles"]) == n and len(truth["frames"]["angles"][0]) == 20
    np.testing.assert_array_equal(truth["frames"]["tracked"], tracked)
    # recorded wrists are the true ones plus a few millimetres of jitter
    true_wrist = np.array(truth["frames"]["T_vr_wrist"])[:, :3, 3]
    dev = np.linalg.norm(hand.positions[tracked, 1] - true_wrist[tracked], axis=1)
    assert 0.0005 < np.median(dev) < 0.006 and dev.max() < 0.02


def test_human_dropouts_are_short_and_untracked(human_session) -> None:
    summary, _ = human_session
    hand = read_session(summary.path).hands["right"]
    assert not hand.tracked.all() and hand.tracked.mean() > 0.5
    assert np.all(hand.confidence[~hand.tracked] == 0.0) and np.all(hand.confidence[hand.tracked] > 0.8)
    runs, run = [], 0
    for t in hand.tracked:
        if not t:
            run += 1
        elif run:
            runs.append(run)
            run = 0
    assert runs and np.median(runs) <= 3


def test_hand_keypoints_project_onto_the_rendered_hand(human_session) -> None:
    """End to end: VR-frame joints -> camera with the head pose and vr_to_camera -> K -> skin pixels."""
    summary, _ = human_session
    s = read_session(summary.path)
    truth = json.loads(truth_path(summary.path).read_text())
    T_cam_headset = np.asarray(truth["vr_to_camera"])
    K = s.calibration.K
    hand = s.hands["right"]
    hits = checked = 0
    for i in range(0, len(s.images), 3):
        if not hand.tracked[i]:
            continue
        p = np.append(hand.positions[i, 0], 1.0)  # palm joint
        cam = T_cam_headset @ invert(s.head_pose.T[i]) @ p
        if cam[2] <= 0:
            continue
        u, v = (K @ cam[:3])[:2] / cam[2]
        if not (3 <= u < s.calibration.width - 3 and 3 <= v < s.calibration.height - 3):
            continue
        img = s.images.decode(i).astype(int)
        patch = img[int(v) - 2 : int(v) + 3, int(u) - 2 : int(u) + 3].reshape(-1, 3)
        skin = (patch[:, 0] > patch[:, 1]) & (patch[:, 1] > patch[:, 2]) & (patch[:, 0] - patch[:, 2] > 25)
        checked += 1
        hits += bool(skin.any())
    assert checked >= 10 and hits / checked > 0.8


def test_nominal_mount_is_a_rigid_transform() -> None:
    T = nominal_mount()
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose((T_VR_WORLD @ invert(T_VR_WORLD))[:3, :3], np.eye(3), atol=1e-12)
