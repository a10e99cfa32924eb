"""``replay``: recorded motion executed chunk-relative from the robot's measured pose."""

from __future__ import annotations

import numpy as np
import pytest

from motiontrans.dataset.poses import pose_from_state
from motiontrans.evaluate.policies import PolicySpec, replay_policy
from motiontrans.evaluate.replay import ReplayData, relative_chunk, replay_options
from motiontrans.evaluate.rollout import run_rollout
from motiontrans.evaluate.run import EvaluateConfig
from motiontrans.geometry import FloatArray
from motiontrans.sim.env import MotionTransEnv
from motiontrans.sim.tasks import Arrangement


def _translations(xs: list[float]) -> FloatArray:
    T = np.tile(np.eye(4), (len(xs), 1, 1))
    T[:, 0, 3] = xs
    return T


def _data(T: FloatArray, hand: FloatArray, T_world_camera: FloatArray | None = None) -> ReplayData:
    return ReplayData(
        T, hand, 10.0, np.eye(4) if T_world_camera is None else T_world_camera, Arrangement({}), {}
    )


def test_chunks_are_relative_to_the_recorded_pose_and_applied_to_the_measured_one() -> None:
    data = _data(_translations([0.0, 0.1, 0.3, 0.6]), np.arange(24, dtype=float).reshape(4, 6))
    T_now = _translations([5.0])[0]
    T_now[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # turned 90 deg about z
    states = relative_chunk(data, T_now, 0.1, 3)  # at frame 1: the steps to frames 2, 3, 3 (held)
    poses = pose_from_state(states)
    np.testing.assert_allclose(
        poses[:, :3, 3], [[5.0, 0.2, 0.0], [5.0, 0.5, 0.0], [5.0, 0.5, 0.0]], atol=1e-12
    )
    np.testing.assert_array_equal(states[:, 9:], data.hand[[2, 3, 3]])


@pytest.mark.parametrize(("task", "anchor"), [("bread_pad", "measured"), ("press_mouse", "commanded")])
def test_replaying_the_scripted_motion_succeeds(task: str, anchor: str) -> None:
    """The scripted demo of an arrangement, sampled at 10 fps in the camera frame, replayed from
    the demo's start: the replay machinery loses nothing a demo needs. (Pressing needs the
    commanded anchor: from the measured pose, every chunk gives back the penetration the servo
    could not follow.)"""
    env = MotionTransEnv(task, width=48, height=27, render_images=False)
    try:
        episode = env.draw(0)
        assert episode.trajectory is not None
        times = np.arange(0.0, episode.trajectory.duration + 0.1, 0.1)
        samples = [episode.trajectory.sample(t) for t in times]
        data = ReplayData(
            np.stack([episode.T_camera_world @ T for T, _ in samples]),
            np.stack([q for _, q in samples]),
            10.0,
            episode.T_world_camera,
            episode.arrangement,
            dict(episode.distractors),
        )
        options = replay_options(data, 2.0)
        np.testing.assert_allclose(options["start"][0], episode.start_wrist, atol=1e-12)
        policy = replay_policy(PolicySpec("replay"), data)
        result = run_rollout(env, policy, EvaluateConfig(anchor=anchor).loop(), 0, options=options)
    finally:
        env.close()
    assert result.outcome.success and result.outcome.score == pytest.approx(1.0)
