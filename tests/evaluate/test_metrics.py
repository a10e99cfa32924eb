import dataclasses
import json

from motiontrans.evaluate.metrics import RolloutOutcome, summarize, write_metrics
from motiontrans.sim.progress import score
from motiontrans.sim.tasks import TASKS


def outcome(task: str, achieved: int, success: bool, seed: int = 0) -> RolloutOutcome:
    rubric = TASKS.get(task).rubric
    hits = {stage.name: i < achieved for i, stage in enumerate(rubric)}
    return RolloutOutcome(task, seed, score(rubric, hits, success), "" if success else "timeout")


def test_means_are_over_tasks_per_side() -> None:
    rubric = TASKS.get("bread_bucket").rubric
    full = len(rubric)
    rows = [
        outcome("bread_bucket", full, True, 0),
        outcome("bread_bucket", 0, False, 1),
        outcome("press_stapler", 0, False, 0),
        outcome("mango_bowl", full, True, 0),
    ]
    metrics = summarize(rows)
    assert metrics["tasks"]["bread_bucket"] == {"embodiment": "human", "rollouts": 2, "sr": 0.5, "score": 0.5}
    assert metrics["mean"]["human_sr"] == 0.25  # (0.5 + 0.0) / 2: tasks weigh the same
    assert metrics["mean"]["human_score"] == 0.25
    assert metrics["mean"]["robot_sr"] == 1.0 and metrics["mean"]["robot_tasks"] == 1
    assert list(metrics["tasks"]) == ["bread_bucket", "mango_bowl", "press_stapler"]


def test_a_side_without_tasks_has_null_means(tmp_path) -> None:
    path = tmp_path / "metrics.json"
    write_metrics(path, [outcome("mango_bowl", 1, False)])
    metrics = json.loads(path.read_text())
    assert metrics["mean"]["human_sr"] is None and metrics["mean"]["human_tasks"] == 0
    assert metrics["tasks"]["mango_bowl"]["score"] == TASKS.get("mango_bowl").rubric[0].points / 8


def test_clamp_counts_per_task_when_the_rollouts_carry_them() -> None:
    base = outcome("bread_bucket", 0, False)
    rows = [
        dataclasses.replace(base, seed=0, clamps=4, unreachable_ticks=1),
        dataclasses.replace(base, seed=1, clamps=0, unreachable_ticks=0),
        dataclasses.replace(base, seed=2, clamps=5, unreachable_ticks=2),
        outcome("press_stapler", 0, False),  # no counts (the real-robot sheet): no keys
    ]
    tasks = summarize(rows)["tasks"]
    assert {k: tasks["bread_bucket"][k] for k in ("clamps", "clamps_mean")} == {
        "clamps": 9,
        "clamps_mean": 3.0,
    }
    assert (
        tasks["bread_bucket"]["unreachable_ticks"] == 3
        and tasks["bread_bucket"]["unreachable_ticks_mean"] == 1.0
    )
    assert "clamps" not in tasks["press_stapler"] and "unreachable_ticks" not in tasks["press_stapler"]
