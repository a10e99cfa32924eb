"""The grasp assist rule (shared by demonstrations and evaluation)."""

from __future__ import annotations

import numpy as np
import pytest

from motiontrans.robots import params as RP
from motiontrans.sim.camera import CameraIntrinsics
from motiontrans.sim.episode import episode_rng, run_robot_episode
from motiontrans.sim.grasp import GRASP_RULE, GraspAssist, robot_closure
from motiontrans.sim.motion import HandPose
from motiontrans.sim.robot_demo import RobotRig, robot_hand_q
from motiontrans.sim.scenes import SCENES
from motiontrans.sim.tasks import TASKS
from motiontrans.sim.world import Placement, World


def test_closure_is_the_mean_finger_command() -> None:
    assert robot_closure(np.zeros(6)) == 0.0
    assert robot_closure(np.array([1.47, 1.47, 1.47, 1.47, 0.0, 0.0])) == 1.0
    assert robot_closure(np.array([0.735, 0.735, 0.0, 0.0, 0.6, 1.3])) == pytest.approx(0.25)


def test_hand_poses_sit_on_the_right_side_of_the_thresholds() -> None:
    # pre-shaping never attaches, a grasp does, and opening (even with the thumb kept) releases
    assert robot_closure(robot_hand_q(HandPose("open", 1.0))) <= GRASP_RULE.release_threshold
    assert robot_closure(robot_hand_q(HandPose("grasp", 0.55))) >= GRASP_RULE.close_threshold
    assert robot_closure(robot_hand_q(HandPose("point", 1.0))) >= GRASP_RULE.close_threshold
    assert GRASP_RULE.release_threshold < GRASP_RULE.close_threshold


@pytest.fixture(scope="module")
def rig() -> RobotRig:
    task = TASKS.get("bread_pad")
    world = World(
        SCENES.get("green_table"),
        task.props,
        "robot",
        CameraIntrinsics.zed2_like(96, 54),
        with_distractors=False,
    )
    return RobotRig(world)


def test_a_closed_hand_away_from_props_attaches_nothing(rig: RobotRig) -> None:
    world = rig.world
    world.reset({"bread": Placement(0.5, 0.1, 1.6), "red_pad": Placement(0.5, -0.15)})
    rig.set_configuration(np.asarray(RP.PANDA_HOME_Q), robot_hand_q(HandPose("grasp", 0.8)))
    assist = GraspAssist(world, rig.thumb_geoms, rig.other_geoms)
    assert assist.update(0.8) is None
    assert not any(world.data.eq_active[eid] for eid in world.weld_id.values())


def test_weld_follows_the_rule_during_a_demo(rig: RobotRig) -> None:
    task = TASKS.get("bread_pad")
    outcome = run_robot_episode(rig.world, rig, task, episode_rng(0, "bread_pad", 3))
    held = np.array([t.held == "bread" for t in outcome.robot_ticks])
    closure = np.array([robot_closure(t.hand_cmd) for t in outcome.robot_ticks])
    assert held.any()
    assert np.all(closure[held] > GRASP_RULE.release_threshold)
    first = int(np.argmax(held))
    assert closure[first] >= GRASP_RULE.close_threshold
    # while held, the bread moves rigidly with the hand (the weld holds it within a few mm)
    idx = np.flatnonzero(held)
    grasp = outcome.trace.grasp()[idx]
    bread = outcome.trace.pos("bread")[idx]
    offsets = bread - grasp
    assert np.max(np.linalg.norm(offsets - offsets[0], axis=1)) < 0.01
    assert not held[-1] and outcome.report.success
