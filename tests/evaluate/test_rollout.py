"""Rollouts through the executor, their recordings and an evaluation folder."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import polars as pl
import pytest
from scipy.spatial.transform import Rotation

from motiontrans.dataset.poses import state_from_pose
from motiontrans.deploy.robot.client import PolicyLink
from motiontrans.evaluate.policies import PolicySpec, SimPolicyLink, make_policy
from motiontrans.evaluate.recording import RolloutRecorder
from motiontrans.evaluate.rollout import run_rollout
from motiontrans.evaluate.run import (
    TIMINGS_FILE,
    EvaluateConfig,
    Job,
    JobResult,
    ReplayInputs,
    evaluate,
    rollout_rows,
    table_markdown,
    timing_summary,
)
from motiontrans.evaluate.sim_robot import SimRobot
from motiontrans.recording import validate_file
from motiontrans.sim.env import FAILURE_TIMEOUT, MotionTransEnv

TASK = "press_mouse"
SIZE = {"width": 48, "height": 27}


@pytest.fixture(scope="module")
def env():
    env = MotionTransEnv(TASK, **SIZE)
    yield env
    env.close()


def test_scripted_rollout_succeeds_with_full_score(env, tmp_path) -> None:
    path = tmp_path / "r.mcap"
    recorder = RolloutRecorder(path, policy="scripted", seed_set=0)
    result = run_rollout(env, make_policy(PolicySpec("scripted")), EvaluateConfig().loop(), 0, sink=recorder)
    assert result.outcome.success and result.outcome.score == 1.0 and result.outcome.failure == ""
    assert result.plans == -(-result.steps // 16)  # one plan every 8 policy steps = 16 ticks
    # through the deployment's loop: the safety box never moved the demonstrator's wrist, the
    # watchdog never held
    assert result.log is not None and result.log.hold_ticks == 0
    reasons = {r for e in result.log.of_kind("clamp") for r in e.detail["reasons"]}
    assert not reasons & {"workspace", "speed", "non-finite"}
    checked = validate_file(path)
    assert checked.ok, checked.one_line()


def test_do_nothing_scores_zero_with_reason_timeout(env) -> None:
    result = run_rollout(
        env, make_policy(PolicySpec("hold")), EvaluateConfig().loop(), 1, options={"max_steps": 40}
    )
    assert not result.outcome.success and result.outcome.score == 0.0
    assert result.outcome.failure == FAILURE_TIMEOUT and result.steps == 40


def test_evaluation_folder(tmp_path) -> None:
    config = EvaluateConfig(
        policy="scripted", tasks=(TASK, "press_stapler"), arrangements=1, workers=1, width=48, height=27
    )
    result = evaluate(config, tmp_path)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics == result.metrics
    assert metrics["mean"] == {
        "human_sr": 1.0,
        "human_score": 1.0,
        "human_tasks": 1,
        "robot_sr": 1.0,
        "robot_score": 1.0,
        "robot_tasks": 1,
    }
    rows = pl.read_parquet(tmp_path / "rollouts.parquet")
    assert rows["task"].to_list() == ["press_mouse", "press_stapler"]
    # the loop's clamp events (the scripted hand may touch its joint limits), never out of reach
    assert rows.schema["clamps"] == pl.Int64 and rows.schema["unreachable_ticks"] == pl.Int64
    assert rows["clamps"].to_list() == [len(r.result.log.of_kind("clamp")) for r in result.results]
    assert rows["unreachable_ticks"].to_list() == [0, 0]
    assert metrics["tasks"]["press_mouse"]["clamps"] == rows["clamps"][0]
    assert metrics["tasks"]["press_mouse"]["unreachable_ticks_mean"] == 0.0
    assert rows["failure"].to_list() == ["", ""] and rows["success"].all()
    assert rows["stages"][0].to_list()[0]["counted"] is True
    assert not any(name.endswith("_s") for name in rows.columns)  # measured times: timings.parquet
    times = pl.read_parquet(tmp_path / TIMINGS_FILE)
    assert times.select("task", "index", "session_id").equals(rows.select("task", "index", "session_id"))
    assert times.columns[3:] == ["wall_s", "render_s", "physics_s", "ik_s", "policy_s"]
    assert (times["wall_s"] > 0).all() and all((times[c] >= 0).all() for c in times.columns[4:])
    assert timing_summary(result.timings).startswith("2 rollouts: ")
    assert sorted(p.name for p in (tmp_path / "rollouts").iterdir()) == [
        "eval-scripted-press_mouse-000.mcap",
        "eval-scripted-press_stapler-000.mcap",
    ]
    for name in ("tasks.png", "contact_sheet.png", "table.md"):
        assert (tmp_path / name).stat().st_size > 0
    assert "| press_stapler | human | 1 | 1.00 | 1.000 |" in result.table
    with_replay = table_markdown(metrics, "h", {"tasks": {"press_stapler": {"sr": 0.5}}})
    assert "| press_stapler | human | 1 | 1.00 | 1.000 | 0.50 |" in with_replay
    assert "| press_mouse | robot | 1 | 1.00 | 1.000 | - |" in with_replay


def test_replay_of_robot_tasks_only_is_an_empty_evaluation(tmp_path: Path) -> None:
    """No human episode to replay (a robot-only experiment): every declared output, no rows."""
    folders = [tmp_path / name for name in ("prepared", "raw", "calibration")]
    for folder in folders:
        folder.mkdir()
    config = EvaluateConfig(policy="replay", tasks=("push_cube",), record=False, width=48, height=27)
    result = evaluate(config, tmp_path / "out", replay=ReplayInputs(*folders))
    assert result.results == [] and result.metrics["tasks"] == {}
    assert result.metrics["mean"]["human_tasks"] == 0 and result.metrics["mean"]["human_sr"] is None
    out = tmp_path / "out"
    assert pl.read_parquet(out / "rollouts.parquet").height == 0
    assert (out / "contact_sheet.png").read_bytes()[:4] == b"\x89PNG" and (out / "tasks.png").is_file()
    assert list((out / "rollouts").iterdir()) == []


class _ReachOut:
    """Commands 1 m along the optical axis from the observed pose, the wrist turned 3 rad: out of
    the workspace, the orientation bound and the arm's reach (a policy gone astray)."""

    action_horizon = 16

    def reset(self, episode, seed: int) -> None:
        pass

    def act(self, obs, t: float) -> np.ndarray:
        pose = obs.wrist_poses[0].copy()
        pose[:3, 3] += (0.0, 0.0, 1.0)
        pose[:3, :3] = pose[:3, :3] @ Rotation.from_rotvec([0.0, 0.0, 3.0]).as_matrix()
        return np.repeat(state_from_pose(pose, obs.hand_joints[0])[None], self.action_horizon, axis=0)


class _ReachOutPolicy:
    uses_images = False

    def link(self, robot: SimRobot) -> PolicyLink:
        return SimPolicyLink(_ReachOut(), robot, "reach_out")

    def close(self) -> None:
        pass


def test_a_policy_out_of_reach_is_clamped_to_the_time_limit(env) -> None:
    config = EvaluateConfig()
    result = run_rollout(env, _ReachOutPolicy(), config.loop(), 0, options={"max_steps": 30})
    o = result.outcome
    assert o.failure == FAILURE_TIMEOUT and result.steps == 30  # never ends at the first miss
    assert result.log is not None
    reasons = {r for e in result.log.of_kind("clamp") for r in e.detail["reasons"]}
    assert {"workspace", "orientation", "rotation_speed"} <= reasons
    assert o.clamps == 30  # the safety box changed every command
    assert 0 < o.unreachable_ticks == env.unreachable_ticks < 30
    row = rollout_rows(config, [JobResult(Job(TASK, 0), result)]).to_pylist()[0]
    assert (row["clamps"], row["unreachable_ticks"]) == (30, o.unreachable_ticks)
