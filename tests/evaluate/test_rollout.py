"""Rollouts through the executor, their recordings and an evaluation folder."""

from __future__ import annotations

import json
from pathlib import Path

import polars as pl
import pytest

from motiontrans.evaluate.policies import PolicySpec, make_policy
from motiontrans.evaluate.recording import RolloutRecorder
from motiontrans.evaluate.rollout import run_rollout
from motiontrans.evaluate.run import (
    TIMINGS_FILE,
    EvaluateConfig,
    ReplayInputs,
    evaluate,
    table_markdown,
    timing_summary,
)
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
