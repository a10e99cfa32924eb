"""MotionTrans-v0: Gymnasium conventions, determinism, held-out seeds, termination reasons."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import motiontrans.sim  # noqa: F401 - registers MotionTrans-v0
from motiontrans.errors import ConfigError
from motiontrans.recording import read_session
from motiontrans.sim import episode as E
from motiontrans.sim.calibration_session import truth_path
from motiontrans.sim.env import ENV_ID, FAILURE_TIMEOUT, FAILURE_UNREACHABLE, MotionTransEnv
from motiontrans.sim.recorders import arrangement_from_meta, arrangement_json
from motiontrans.sim.synth import SynthConfig, synth

TASK = "press_mouse"  # the shortest robot demo
SIZE = {"width": 48, "height": 27}


@pytest.fixture(scope="module")
def env():
    env = MotionTransEnv(TASK, **SIZE)
    yield env
    env.close()


def test_check_env_passes() -> None:
    made = gym.make(ENV_ID, task=TASK, **SIZE)
    try:
        check_env(made.unwrapped, skip_render_check=False)
    finally:
        made.close()


def test_reset_is_deterministic_for_a_seed(env) -> None:
    obs_a, info_a = env.reset(seed=3)
    other = MotionTransEnv(TASK, **SIZE)
    try:
        obs_b, info_b = other.reset(seed=3)
        _, info_c = other.reset(seed=4)
    finally:
        other.close()
    assert info_a["episode"].arrangement == info_b["episode"].arrangement
    assert info_a["episode"].arrangement != info_c["episode"].arrangement
    for key in ("image", "wrist_pose", "hand_joints"):
        assert np.array_equal(obs_a[key], obs_b[key]), key
    assert np.array_equal(info_a["episode"].T_world_camera, info_b["episode"].T_world_camera)


def test_holding_still_times_out(env) -> None:
    env.reset(seed=0, options={"max_steps": 5})
    hold = env.wrist_state()
    for k in range(5):
        _, reward, terminated, truncated, info = env.step(hold)
        assert not terminated and truncated == (k == 4) and reward == 0.0
    assert info["failure"] == FAILURE_TIMEOUT and info["score"] == 0.0 and info["steps"] == 5
    with pytest.raises(RuntimeError, match="ended"):
        env.step(hold)


def test_an_unreachable_command_is_clamped_and_the_rollout_goes_on(env) -> None:
    assert env.config.on_unreachable == "clamp"  # the default
    env.reset(seed=0, options={"max_steps": 4})
    start = env.wrist_state()
    far = start.copy()
    far[:3] += (0.0, 0.0, 2.5)  # 2.5 m along the optical axis: beyond the arm
    distances = []
    for k in range(3):
        _, _, terminated, truncated, info = env.step(far)
        assert not terminated and not truncated and info["clamped"]
        assert env.unreachable_ticks == k + 1
        # the arm was sent to a reachable pose (its IK solve reaches it), not after the command
        assert info["ik_error_m"] <= env.config.unreachable_m
        distances.append(float(np.linalg.norm(env.wrist_state()[:3] - far[:3])))
    assert distances[0] < 2.5 and distances[2] <= distances[0]  # towards the command, never back
    # the commanded pose the robot reports is the clamped set-point, within reach, not the command
    commanded = env.commanded_wrist_pose()
    assert commanded is not None
    assert np.linalg.norm(commanded[:3, 3] - far[:3]) > 1.0
    assert env.T_world_sent is not None
    assert env.rig.ik(env.T_world_sent, env.controller.q_cmd)[1] <= env.config.unreachable_m
    assert np.allclose(env.episode.T_world_camera @ commanded, env.T_world_sent)
    _, _, terminated, truncated, info = env.step(env.wrist_state())  # reachable: sent as it is
    assert not info["clamped"] and truncated and not terminated
    assert info["failure"] == FAILURE_TIMEOUT and info["unreachable_ticks"] == 3 == env.unreachable_ticks
    env.reset(seed=0)
    assert env.unreachable_ticks == 0 and env.commanded_wrist_pose() is None


def test_reaches_answers_as_the_full_solve_does_and_gives_up_early_out_of_reach(env) -> None:
    from motiontrans.sim.robot_demo import IK_FULL_ITERS

    env.reset(seed=0)
    rig, q = env.rig, env.controller.q_cmd
    T_world_here = rig.T_world_base @ rig.kin.hand_base_pose(q)
    near = T_world_here.copy()
    near[:3, 3] += (0.05, 0.0, -0.03)  # 6 cm away, within reach: more than a per-tick solve's way
    far = T_world_here.copy()
    far[:3, 3] += (0.0, 0.0, 2.0)  # 2 m up: beyond the arm
    for target, reachable in ((T_world_here, True), (near, True), (far, False)):
        assert (rig.ik(target, q, iters=IK_FULL_ITERS)[1] <= 0.02) is reachable
        assert rig.reaches(target, q, 0.02) is reachable
    rig.ik(far, q, iters=IK_FULL_ITERS)
    assert rig.ik_iterations == IK_FULL_ITERS  # the full solve runs to its last iteration
    rig.reaches(far, q, 0.02)
    assert rig.ik_iterations < IK_FULL_ITERS // 3  # given up once stalled


def test_an_unreachable_command_ends_the_rollout_with_stop() -> None:
    env = MotionTransEnv(TASK, **SIZE, on_unreachable="stop")
    try:
        env.reset(seed=0)
        far = env.wrist_state()
        far[:3] += (0.0, 0.0, 2.5)
        _, _, terminated, truncated, info = env.step(far)
    finally:
        env.close()
    assert terminated and not truncated
    assert info["failure"] == FAILURE_UNREACHABLE and not info["success"]
    assert not info["clamped"] and info["unreachable_ticks"] == 0


def test_unknown_on_unreachable_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="on_unreachable"):
        MotionTransEnv(TASK, **SIZE, on_unreachable="ignore")


def test_unknown_task_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="unknown task"):
        MotionTransEnv("no_such_task")


def test_evaluation_seeds_are_disjoint_from_data_seeds(tmp_path, monkeypatch) -> None:
    """Every seed text a (small) synth campaign hashes starts with its integer seed; every
    evaluation text starts with the evaluation namespace: no evaluation seed made data."""
    texts: list[str] = []
    real = E._sequence

    def spy(text: str):
        texts.append(text)
        return real(text)

    monkeypatch.setattr(E, "_sequence", spy)
    config = SynthConfig(
        tasks=("press_mouse", "press_stapler"), episodes=1, width=48, height=27, calibration_frames=3
    )
    synth(config, tmp_path / "raw")
    data = set(texts)
    assert data and all(t.split("/")[0] == str(config.seed) for t in data)
    texts.clear()
    env = MotionTransEnv(TASK, **SIZE, seed_set=config.seed)
    try:
        for i in range(10):
            env.reset(seed=i)
    finally:
        env.close()
    evaluation = set(texts)
    assert len(evaluation) == 10 and all(t.startswith(f"{E.EVALUATION_NAMESPACE}/") for t in evaluation)
    assert not data & evaluation
    # The human take's arrangement is in its recording's metadata, equal to the ground truth.
    take = tmp_path / "raw" / "press_stapler-h0000.mcap"
    arrangement, distractors = arrangement_from_meta(read_session(take).meta)
    truth = json.loads(truth_path(take).read_text())["arrangement"]
    assert arrangement_json(arrangement, distractors) == truth
