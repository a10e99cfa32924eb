"""import-lerobot: a LeRobot v3.0 robot dataset -> recording-format sessions that validate, ingest,
and hold the dataset's states and JPEG images bit for bit; bad input refused in one line."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from motiontrans.errors import SessionError
from motiontrans.ingest.session import IngestConfig, ingest_session
from motiontrans.lerobot import layout as L
from motiontrans.lerobot.export import ExportConfig, export_lerobot
from motiontrans.lerobot.import_ import CameraInfo, import_lerobot, task_name
from motiontrans.recording.reader import read_session
from motiontrans.recording.schema import INSPIRE_JOINTS
from motiontrans.recording.validate import validate_file
from tests.lerobot.conftest import ACTION_NAMES, STATE_NAMES, robot_camera

MakeDataset = Callable[..., tuple[Path, dict[str, Any]]]


def _same_rotation(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all(np.abs(np.abs(np.sum(a * b, axis=1)) - 1.0) < 1e-12))


def test_sessions_hold_the_datasets_states_and_images_bit_for_bit(
    make_robot_dataset: MakeDataset, tmp_path: Path
) -> None:
    root, made = make_robot_dataset()
    sessions = import_lerobot(root, tmp_path / "raw", robot_camera())
    assert [(s.session_id, s.frames, s.reencoded_images) for s in sessions] == [
        ("franka_demo-e000000", 6, 0),
        ("franka_demo-e000001", 5, 0),
    ]
    state = np.array(made["columns"]["state"])
    action = np.array(made["columns"]["action"])
    images = [v["bytes"] for v in made["columns"]["image"]]
    start = 0
    for s, n in zip(sessions, made["lengths"], strict=True):
        assert validate_file(s.path).ok, validate_file(s.path).one_line()
        session = read_session(s.path)
        rows = slice(start, start + n)
        assert session.meta.session_kind == "robot"
        assert session.meta.task_prompt == made["tasks"][s.episode_index % 2]
        assert session.meta.task_name == task_name(session.meta.task_prompt)
        assert session.franka.q.tobytes() == state[rows, 0:7].tobytes()
        assert session.franka.ee.position.tobytes() == state[rows, 7:10].tobytes()
        assert _same_rotation(session.franka.ee.orientation_xyzw, state[rows, 10:14])
        assert session.inspire.position.tobytes() == state[rows, 14:20].tobytes()
        assert session.action.ee_position.tobytes() == action[rows, 0:3].tobytes()
        assert _same_rotation(session.action.ee_orientation_xyzw, action[rows, 3:7])
        assert session.action.hand_position.tobytes() == action[rows, 7:13].tobytes()
        assert [session.images.encoded(i) for i in range(n)] == images[rows]
        assert np.allclose(session.extrinsic.T[0], robot_camera().T_base_camera, rtol=0, atol=1e-12)
        assert session.meta.extra["franka_velocity"].startswith("finite difference")
        start += n


def test_imported_sessions_go_through_ingest(make_robot_dataset: MakeDataset, tmp_path: Path) -> None:
    root, _ = make_robot_dataset(lengths=(12,))
    (session,) = import_lerobot(root, tmp_path / "raw", robot_camera())
    facts = ingest_session(session.path, tmp_path / "ingest" / session.session_id, IngestConfig(min_frames=4))
    assert facts["status"] == "ok", facts


def test_png_frames_are_jpeg_encoded_and_counted(make_robot_dataset: MakeDataset, tmp_path: Path) -> None:
    root, _ = make_robot_dataset(image_encoding="png")
    sessions = import_lerobot(root, tmp_path / "raw", robot_camera())
    assert [s.reencoded_images for s in sessions] == [6, 5]
    session = read_session(sessions[0].path)
    assert session.images.encoded(0)[:2] == b"\xff\xd8"
    assert session.meta.extra["images"] == "6 of 6 JPEG-encoded on import"


def _refusal(root: Path, tmp_path: Path, camera: CameraInfo | None = None) -> str:
    with pytest.raises(SessionError) as caught:
        import_lerobot(root, tmp_path / "raw", camera or robot_camera())
    message = caught.value.one_line()
    assert "\n" not in message
    assert not any((tmp_path / "raw").glob("*.mcap"))
    return message


def test_a_missing_meta_file_is_refused(make_robot_dataset: MakeDataset, tmp_path: Path) -> None:
    root, _ = make_robot_dataset()
    (root / L.INFO_PATH).unlink()
    message = _refusal(root, tmp_path)
    assert message.startswith(f"{root / L.INFO_PATH}: lerobot.missing_meta: missing meta file")
    root2, _ = make_robot_dataset("other")
    (root2 / L.DEFAULT_TASKS_PATH).unlink()
    assert _refusal(root2, tmp_path).startswith(f"{root2 / L.DEFAULT_TASKS_PATH}: lerobot.missing_meta")


def test_an_unsupported_codebase_version_is_refused(make_robot_dataset: MakeDataset, tmp_path: Path) -> None:
    root, _ = make_robot_dataset(codebase_version="v2.1")
    message = _refusal(root, tmp_path)
    assert message.startswith(f"{root / L.INFO_PATH}: lerobot.version: unsupported codebase version 'v2.1'")


def test_a_feature_shape_mismatch_is_refused(make_robot_dataset: MakeDataset, tmp_path: Path) -> None:
    root, _ = make_robot_dataset()
    info = json.loads((root / L.INFO_PATH).read_text())
    info["features"]["observation.state"]["shape"] = [21]
    info["features"]["observation.state"]["names"] = [*STATE_NAMES, "extra"]
    (root / L.INFO_PATH).write_text(json.dumps(info))
    message = _refusal(root, tmp_path)
    assert message == (
        f"{root / L.data_path(0, 0)}: lerobot.shape: feature shape mismatch: observation.state has 20..20 "
        "values per frame, info.json declares [21]"
    )
    info["features"]["action"]["shape"] = [len(ACTION_NAMES) + 1]
    (root / L.INFO_PATH).write_text(json.dumps(info))
    assert "lerobot.shape: feature shape mismatch: action has shape [14] but 13 names" in _refusal(
        root, tmp_path
    )


def test_no_hand_joints_or_no_ee_pose_is_refused(make_robot_dataset: MakeDataset, tmp_path: Path) -> None:
    root, _ = make_robot_dataset("gripper", state_names=STATE_NAMES[:14])  # arm + EE, no hand
    message = _refusal(root, tmp_path)
    assert "lerobot.missing_feature: no hand joints in observation.state (names pinky, ring" in message
    names = [n for n in STATE_NAMES if not n.startswith("ee.")] + ["ee.x", "ee.y", "ee.z", "a", "b", "c", "d"]
    root2, _ = make_robot_dataset("no_ee", state_names=names)
    assert "no EE pose in observation.state (names ee.x, ee.y" in _refusal(root2, tmp_path)
    assert len(INSPIRE_JOINTS) == 6


def test_missing_camera_calibration_and_an_old_export_of_ours_are_refused(
    make_robot_dataset: MakeDataset, make_shards: Callable[..., Path], tmp_path: Path
) -> None:
    root, _ = make_robot_dataset()
    with pytest.raises(SessionError, match="no camera calibration"):
        import_lerobot(root, tmp_path / "raw", None)
    export = tmp_path / "ours"
    shards = make_shards()
    export_lerobot(shards, export, ExportConfig())  # franka_q left out: no arm joints
    assert _refusal(export, tmp_path) == (
        f"{export / L.INFO_PATH}: lerobot.own_export: a motiontrans export without "
        "observation.joints.franka_q (no arm joints): export again with export_lerobot.include_franka_q: true"
    )
    export_lerobot(shards, export, ExportConfig(include_franka_q=True))
    with pytest.raises(SessionError, match="T_base_camera but no intrinsics"):
        import_lerobot(export, tmp_path / "raw", None)  # ours carries extrinsics, not intrinsics
    meta_path = export / L.MOTIONTRANS_META_PATH
    meta = json.loads(meta_path.read_text())
    meta["layout_version"] = 1  # before franka_q and camera_calibration
    meta_path.write_text(json.dumps(meta))
    assert "lerobot.own_export: a motiontrans export of layout 1" in _refusal(export, tmp_path)


def test_the_command_prints_one_line_and_exits_2(make_robot_dataset: MakeDataset, tmp_path: Path) -> None:
    import commands.import_lerobot

    app = typer.Typer()  # only this command: the full CLI would import every stage (torch, mujoco)
    app.callback()(lambda: None)
    commands.import_lerobot.register(app)
    root, _ = make_robot_dataset(codebase_version="v2.0")
    camera = robot_camera()
    info_file = tmp_path / "camera.json"
    info_file.write_text(
        json.dumps(
            {
                "K": camera.K.tolist(),
                "D": camera.D.tolist(),
                "width": camera.width,
                "height": camera.height,
                "T_base_camera": camera.T_base_camera.tolist(),
            }
        )
    )
    runner = CliRunner()
    args = ["import-lerobot", str(root), "--out", str(tmp_path / "raw"), "--camera-info", str(info_file)]
    result = runner.invoke(app, args)
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [
        f"error: {root / L.INFO_PATH}: lerobot.version: unsupported codebase version 'v2.0' (this importer "
        "reads v3.0; LeRobot's convert_dataset_v21_to_v30 upgrades older datasets)"
    ]
    info = json.loads((root / L.INFO_PATH).read_text())
    info["codebase_version"] = "v3.0"
    (root / L.INFO_PATH).write_text(json.dumps(info))
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "import-lerobot: 2 robot session(s), 11 frames" in result.output
