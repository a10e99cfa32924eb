"""Real-robot evaluation logging: rollouts recorded as valid robot sessions, the rubric sheet from
the task registry, ``eval-sheet`` scoring it like the sim evaluator and rejecting bad sheets."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from commands.cli import app
from motiontrans.deploy.robot.loop import ControlLoop
from motiontrans.deploy.robot.recording import RolloutFacts, RolloutRecorder
from motiontrans.deploy.robot.robot import CameraInfo, ManualClock
from motiontrans.evaluate.sheet import check_sheet, rubric_sheet
from motiontrans.recording import read_session, validate_file
from motiontrans.sim.tasks import TASKS
from tests.deploy.fakes import FakePolicy, FakeRobot

runner = CliRunner()
POLICY = "sha256:0123456789abcdef"
CAMERA = CameraInfo(np.array([[50.0, 0, 32], [0, 50.0, 24], [0, 0, 1]]), np.zeros(5), 64, 48, "ZED-TEST")
ROLLOUTS = (("push_cube", 1), ("push_cube", 2), ("banana_plate", 1))


def _rid(task: str, n: int) -> str:
    return f"real-{task}-{n:03d}"


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("rollouts")
    for task, n in ROLLOUTS:
        clock = ManualClock()
        facts = RolloutFacts(
            _rid(task, n), task, TASKS.get(task).prompt, n, POLICY, "tester", "FR3-1", "RH56-1"
        )
        recorder = RolloutRecorder(folder, facts, CAMERA)
        log = ControlLoop(FakeRobot(clock), FakePolicy(clock, fail_from=1), clock).run(
            task, seed=n, ticks=36, sink=recorder
        )
        recorder.finish(log)
    return folder


def test_rollouts_are_valid_robot_sessions_with_the_evaluation_facts(recordings: Path) -> None:
    path = recordings / "real-push_cube-002.mcap"
    result = validate_file(path)
    assert result.ok, result.one_line()
    meta = read_session(path).meta
    assert (meta.session_kind, meta.session_id, meta.task_name) == (
        "robot",
        "real-push_cube-002",
        "push_cube",
    )
    assert meta.extra["evaluation_policy"] == POLICY and meta.extra["evaluation_index"] == "2"
    session = read_session(path)
    assert len(session.images) == 36
    kinds = [e.type for e in session.events]
    assert kinds[0] == "recording_start" and kinds[-1] == "recording_stop"
    assert "hold" in kinds and "policy_error" in kinds  # the watchdog is on the timeline
    cli = runner.invoke(app, ["validate", str(recordings)])
    assert cli.exit_code == 0, cli.output


def test_sheet_is_generated_from_the_registry() -> None:
    text = rubric_sheet(["push_cube", "banana_plate"], 2, POLICY)
    lines = text.splitlines()
    assert lines[0] == (
        "rollout_id,task,arrangement,policy_id,reach_push,contact,show_push,push,"
        "reach_grasp,grasp,reach_put,put,put_height,success,notes"
    )
    assert lines[1] == f"real-push_cube-001,push_cube,1,{POLICY},,,,,-,-,-,-,-,,"
    assert lines[4] == f"real-banana_plate-002,banana_plate,2,{POLICY},-,-,-,-,,,,,,,"
    assert len(lines) == 5


FILLED = {  # rollout -> (stage marks in the row's rubric order, success, notes)
    "real-push_cube-001": ("1111", "1", ""),
    "real-push_cube-002": ("1011", "0", "lost contact"),  # in order: reach only -> 2/8
    "real-banana_plate-001": ("11000", "0", ""),  # reach_grasp 1 + grasp 2 -> 3/8
}


def _filled(
    folder: Path, drop: str = "", task_for: dict[str, str] | None = None, extra_column: str = ""
) -> Path:
    text = rubric_sheet(["push_cube", "banana_plate"], 1, POLICY) + (
        f"real-push_cube-002,push_cube,2,{POLICY},,,,,-,-,-,-,-,,\n"
    )
    lines = text.splitlines()
    header = lines[0].split(",")
    out = [header + ([extra_column] if extra_column else [])]
    for line in lines[1:]:
        cells = line.split(",")
        rid = cells[0]
        if rid == drop:
            continue
        marks, success, notes = FILLED[rid]
        stages = [s.name for s in TASKS.get(cells[1]).rubric]
        for stage, mark in zip(stages, marks, strict=True):
            cells[header.index(stage)] = mark
        cells[header.index("success")], cells[header.index("notes")] = success, notes
        if task_for and rid in task_for:
            cells[1] = task_for[rid]
        out.append(cells + (["1"] if extra_column else []))
    path = folder / "sheet.csv"
    path.write_text("\n".join(",".join(c) for c in out) + "\n")
    return path


def test_eval_sheet_scores_like_the_sim_evaluator(recordings: Path, tmp_path: Path) -> None:
    sheet = _filled(tmp_path)
    result = runner.invoke(
        app, ["eval-sheet", str(sheet), "--recordings", str(recordings), "--out", str(tmp_path / "a")]
    )
    assert result.exit_code == 0, result.output
    metrics = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert metrics["tasks"]["push_cube"] == {"embodiment": "robot", "rollouts": 2, "sr": 0.5, "score": 0.625}
    assert metrics["tasks"]["banana_plate"] == {
        "embodiment": "human",
        "rollouts": 1,
        "sr": 0.0,
        "score": 0.375,
    }
    assert metrics["mean"]["robot_sr"] == 0.5 and metrics["mean"]["human_score"] == 0.375
    assert (tmp_path / "a" / "tasks.png").read_bytes()[:4] == b"\x89PNG"
    again = runner.invoke(
        app, ["eval-sheet", str(sheet), "--recordings", str(recordings), "--out", str(tmp_path / "b")]
    )
    assert again.exit_code == 0
    for name in ("metrics.json", "tasks.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    outcomes = {o.extra["rollout_id"]: o for o in check_sheet(sheet, recordings).outcomes}
    assert outcomes["real-push_cube-002"].failure == "lost contact"
    assert outcomes["real-push_cube-002"].report.points == 2


def _problems(recordings: Path, sheet: Path) -> list[str]:
    result = runner.invoke(app, ["eval-sheet", str(sheet), "--recordings", str(recordings)])
    assert result.exit_code == 1
    assert not (sheet.parent / "metrics.json").exists()
    lines = result.stderr.splitlines()
    assert lines[-1].endswith("nothing written")
    return lines[:-1]


def test_a_missing_rollout_is_rejected(recordings: Path, tmp_path: Path) -> None:
    lines = _problems(recordings, _filled(tmp_path, drop="real-push_cube-002"))
    assert lines == [
        f"{recordings / 'real-push_cube-002.mcap'}: missing rollout: the recording has no row in "
        f"{tmp_path / 'sheet.csv'}"
    ]


def test_an_unknown_task_is_rejected(recordings: Path, tmp_path: Path) -> None:
    lines = _problems(recordings, _filled(tmp_path, task_for={"real-push_cube-001": "juggle"}))
    assert lines == [f"{tmp_path / 'sheet.csv'}: line 2 (real-push_cube-001): unknown task 'juggle'"]


def test_a_stage_column_outside_the_rubric_is_rejected(recordings: Path, tmp_path: Path) -> None:
    lines = _problems(recordings, _filled(tmp_path, extra_column="wave"))
    sheet = tmp_path / "sheet.csv"
    assert lines[0] == (
        f"{sheet}: column 'wave' is not a rubric stage of the sheet's tasks (banana_plate, push_cube)"
    )
    assert len(lines) == 1


def test_bad_cells_and_mismatched_recordings_are_one_line_each(recordings: Path, tmp_path: Path) -> None:
    sheet = _filled(tmp_path)
    text = sheet.read_text().replace(
        f"real-push_cube-001,push_cube,1,{POLICY},1,", f"real-push_cube-001,push_cube,3,{POLICY},y,"
    )
    sheet.write_text(text)
    lines = _problems(recordings, sheet)
    assert lines == [
        f"{sheet}: line 2 (real-push_cube-001): reach_push is 'y', expected 1 or 0",
    ]
    sheet.write_text(text.replace(",y,", ",1,"))
    lines = _problems(recordings, sheet)
    assert lines == [
        f"{recordings / 'real-push_cube-001.mcap'}: line 2 (real-push_cube-001): the recording's arrangement "
        "is '1', the sheet says '3'"
    ]
