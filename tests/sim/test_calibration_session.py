from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from motiontrans.calibration.board import board_size_m, chessboard_corners
from motiontrans.calibration.detect import BoardDetector, project_points
from motiontrans.geometry import invert, transform_points
from motiontrans.recording import read_session, validate_file
from motiontrans.sim.calibration_session import (
    DEFAULT_BOARD,
    CalibrationScene,
    board_pose_on_table,
    record_calibration_session,
    truth_path,
)
from motiontrans.sim.camera import CameraIntrinsics
from motiontrans.sim.headset import DEFAULT_TABLE_CENTER

SMALL = CameraIntrinsics.zed2_like(320, 180)
MEDIUM = CameraIntrinsics.zed2_like(640, 360)


@pytest.fixture(scope="module")
def small_session(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    path = tmp_path_factory.mktemp("calsim") / "cal_small.mcap"
    truth = record_calibration_session(path, session_id="cal_small", intrinsics=SMALL, seed=7, n_frames=3)
    return path, truth


def test_written_session_validates_and_reads_back(small_session: tuple[Path, object]) -> None:
    path, truth = small_session
    result = validate_file(path)
    assert result.ok, result.one_line()
    assert result.kind == "calibration" and result.session_id == "cal_small"
    with read_session(path) as session:
        assert session.board == DEFAULT_BOARD
        assert len(session.images) == 3
        assert session.images.decode(0).shape == (180, 320, 3)
        np.testing.assert_allclose(session.calibration.K, SMALL.K)
        assert session.calibration.width == 320 and session.calibration.height == 180
        assert len(session.anchor) == 1
        assert len(session.head_pose) > 30  # 30 Hz over the whole session
        assert list(session.images.t_ns) == list(truth.image_t_ns)
        assert int(session.anchor.t_ns[0]) == truth.anchor_t_ns
        # Every image lies inside the head-pose record; the anchor is read after the images.
        assert session.head_pose.t_ns[0] < truth.image_t_ns[0] < truth.image_t_ns[-1] < truth.anchor_t_ns
        assert truth.anchor_t_ns < session.head_pose.t_ns[-1]
        # The format pairs the anchor reading with a head pose of the same timestamp.
        at_anchor = np.flatnonzero(session.head_pose.t_ns == truth.anchor_t_ns)
        assert len(at_anchor) == 1
        np.testing.assert_allclose(session.head_pose.T[at_anchor[0]], truth.T_world_headset_anchor, atol=1e-9)
        np.testing.assert_allclose(
            session.anchor.T[0],
            invert(truth.T_world_headset_anchor) @ truth.T_world_board @ truth.T_board_anchor,
            atol=1e-9,
        )


def test_truth_sidecar(small_session: tuple[Path, object]) -> None:
    path, truth = small_session
    data = json.loads(truth_path(path).read_text())
    assert truth_path(path).name == "cal_small.mcap.truth.json"
    vr_to_camera = np.array(data["vr_to_camera"])
    assert vr_to_camera.shape == (4, 4)
    np.testing.assert_allclose(vr_to_camera, invert(np.array(data["T_headset_camera"])), atol=1e-12)
    np.testing.assert_array_equal(np.array(data["T_world_board"]), truth.T_world_board)
    assert data["anchor_noise_mm"] == 3.0
    offset = np.array(data["anchor_offset_mm"])
    assert offset[2] == 0.0  # height snapped to the table
    assert 0.0 < np.linalg.norm(offset) < 15.0


def test_same_seed_gives_identical_files(tmp_path: Path) -> None:
    kwargs = {"session_id": "cal_det", "intrinsics": SMALL, "seed": 3, "n_frames": 2}
    a, b = tmp_path / "a" / "cal.mcap", tmp_path / "b" / "cal.mcap"
    record_calibration_session(a, **kwargs)
    record_calibration_session(b, **kwargs)
    assert a.read_bytes() == b.read_bytes()
    assert truth_path(a).read_bytes() == truth_path(b).read_bytes()
    c = tmp_path / "c" / "cal.mcap"
    record_calibration_session(c, **{**kwargs, "seed": 4})
    assert c.read_bytes() != a.read_bytes()


def test_zero_anchor_noise_reads_the_board_origin(tmp_path: Path) -> None:
    truth = record_calibration_session(
        tmp_path / "c.mcap", session_id="cal_exact", intrinsics=SMALL, seed=1, n_frames=1, anchor_noise_mm=0.0
    )
    np.testing.assert_array_equal(truth.T_board_anchor, np.eye(4))


def test_board_lies_face_up_with_z_into_the_table() -> None:
    T = board_pose_on_table(DEFAULT_BOARD, DEFAULT_TABLE_CENTER)
    np.testing.assert_allclose(T[:3, 2], [0.0, -1.0, 0.0], atol=1e-12)  # board z = down
    np.testing.assert_allclose(T[:3, 0], [1.0, 0.0, 0.0], atol=1e-12)  # x to the user's right
    width, height = board_size_m(DEFAULT_BOARD)
    centre = transform_points(T, [[width / 2, height / 2, 0.0]])[0]
    np.testing.assert_allclose(centre[[0, 2]], np.array(DEFAULT_TABLE_CENTER)[[0, 2]], atol=1e-12)
    assert 0.0 < centre[1] - DEFAULT_TABLE_CENTER[1] < 0.002


def test_rendered_board_matches_its_object_points(tmp_path: Path) -> None:
    """Texture orientation and scale: corners projected through the true pose land on detections."""
    truth = record_calibration_session(
        tmp_path / "c.mcap", session_id="cal_proj", intrinsics=MEDIUM, seed=2, n_frames=1
    )
    T_world_camera = np.array(truth.extra["T_world_headset_images"][0]) @ truth.T_headset_camera
    with CalibrationScene(DEFAULT_BOARD, truth.T_world_board, MEDIUM) as scene:
        rgb = scene.render(T_world_camera)
    detection = BoardDetector(DEFAULT_BOARD, MEDIUM.K, np.zeros(5)).detect(rgb)
    assert detection.ok and len(detection.ids) >= 15
    T_camera_board = invert(T_world_camera) @ truth.T_world_board
    corners = chessboard_corners(DEFAULT_BOARD)[detection.ids]
    np.testing.assert_array_equal(corners, detection.object_points)
    error = np.linalg.norm(
        project_points(corners, T_camera_board, MEDIUM.K, np.zeros(5)) - detection.image_points, axis=1
    )
    assert error.max() < 0.6, error
    assert error.mean() < 0.25
    # The camera sits above the printed side: negative z in the board frame.
    assert invert(T_camera_board)[2, 3] < -0.2


def test_rejects_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(ValueError):
        record_calibration_session(tmp_path / "x.mcap", session_id="x", intrinsics=SMALL, n_frames=0)
    with pytest.raises(ValueError):
        record_calibration_session(
            tmp_path / "x.mcap", session_id="x", intrinsics=SMALL, anchor_noise_mm=-1.0
        )
    assert not (tmp_path / "x.mcap").exists()
