"""The placement height of a pick-place rollout: where the hand lets the object go."""

from __future__ import annotations

import json
import math

import numpy as np
import polars as pl

from motiontrans.evaluate.metrics import RolloutOutcome, release_height, summarize
from motiontrans.evaluate.run import EvaluateConfig, evaluate
from motiontrans.sim.progress import Trace, score
from motiontrans.sim.tasks import TASKS

TASK = "bread_bucket"


def _trace(task_name: str, held: list[bool], z: list[float]) -> Trace:
    """A trace whose ``object`` stands upright at heights ``z`` (its bottom is its origin then)."""
    task = TASKS.get(task_name)
    obj = task.prop("object") if task.skill == "pick_place" else task.props[0]
    trace = Trace(tuple(p.name for p in task.props), task.joint_names)
    for i, (h, height) in enumerate(zip(held, z, strict=True)):
        poses = {p.name: np.eye(4) for p in task.props}
        poses[obj.name] = np.eye(4)
        poses[obj.name][:3, 3] = (0.5, 0.1, height)
        trace.add(
            i / 20.0,
            np.zeros(3),
            np.zeros(3),
            0.0,
            obj.name if h else None,
            poses,
            {j: 0.0 for j in task.joint_names},
            {},
        )
    return trace


def test_release_height_of_hand_built_traces() -> None:
    task = TASKS.get(TASK)
    z = [0.0, 0.05, 0.10, 0.25, 0.20, 0.15, 0.12, 0.30]
    assert release_height(task, _trace(TASK, [False] * 8, z)) is None  # never held
    assert release_height(task, Trace(("bread",), ())) is None  # empty trace
    assert release_height(task, None) is None
    # held on ticks 1..4, released at tick 5: the height at tick 4, the last held one
    assert release_height(task, _trace(TASK, [False, True, True, True, True, False, False, False], z)) == 0.20
    # still held at the end (after an earlier release): no release
    assert release_height(task, _trace(TASK, [False, True, True, False, False, True, True, True], z)) is None
    # two held intervals: the last one's release (tick 6)
    assert release_height(task, _trace(TASK, [True, True, False, False, True, True, True, False], z)) == 0.12
    # no pick-place: null even when something was held and let go
    press = TASKS.get("press_stapler")
    assert press.skill != "pick_place"
    assert release_height(press, _trace("press_stapler", [True, False], [0.1, 0.0])) is None


def test_a_rolled_object_releases_at_its_lowest_point() -> None:
    task = TASKS.get(TASK)
    trace = _trace(TASK, [True, False], [0.2, 0.2])
    # rolled 90 degrees about x: the centre of its bounding height is level with its origin
    trace.poses[task.prop("object").name][0][:3, :3] = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]
    assert math.isclose(release_height(task, trace), 0.2 - task.prop("object").height / 2.0)


def test_summary_carries_the_mean_release_height_only_when_asked() -> None:
    rubric = TASKS.get(TASK).rubric
    report = score(rubric, {}, False)
    rows = [
        RolloutOutcome(TASK, 0, report, "timeout", release_height_m=0.1),
        RolloutOutcome(TASK, 1, report, "timeout", release_height_m=0.2),
        RolloutOutcome(TASK, 2, report, "timeout"),
        RolloutOutcome("press_stapler", 0, score(TASKS.get("press_stapler").rubric, {}, False), "timeout"),
    ]
    plain = summarize(rows)
    assert "release_height_m" not in plain["tasks"][TASK] and "releases" not in plain["tasks"][TASK]
    tasks = summarize(rows, release_heights=True)["tasks"]
    assert math.isclose(tasks[TASK]["release_height_m"], 0.15) and tasks[TASK]["releases"] == 2
    assert tasks["press_stapler"]["release_height_m"] is None and tasks["press_stapler"]["releases"] == 0
    assert {k: v for k, v in tasks[TASK].items() if k not in ("release_height_m", "releases")} == plain[
        "tasks"
    ][TASK]


def test_scripted_bread_bucket_rollout_reports_its_release_height(tmp_path) -> None:
    config = EvaluateConfig(
        policy="scripted", tasks=(TASK,), arrangements=1, workers=1, width=48, height=27, record=False
    )
    result = evaluate(config, tmp_path)
    (job,) = result.results
    height = job.result.outcome.release_height_m
    assert height is not None and math.isfinite(height) and 0.0 < height < 0.4
    rows = pl.read_parquet(tmp_path / "rollouts.parquet")
    assert rows.schema["release_height_m"] == pl.Float64
    assert rows["release_height_m"].to_list() == [height]
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["tasks"][TASK]["releases"] == 1
    assert metrics["tasks"][TASK]["release_height_m"] == height
    assert [p.name for p in (tmp_path / "rollouts").iterdir()] == []  # record off: the output, empty
