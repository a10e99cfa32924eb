"""End-to-end calibration on simulated sessions (1280x720 where accuracy matters, few frames)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import typer
import yaml
from typer.testing import CliRunner

from motiontrans.calibration import (
    CalibrationConfig,
    CalibrationResult,
    calibrate,
    load_calibration,
    write_calibration,
)
from motiontrans.calibration.aggregate import rotation_distance_rad
from motiontrans.calibration.board import chessboard_corners
from motiontrans.calibration.detect import BoardDetector, project_points
from motiontrans.errors import ConfigError, SessionError
from motiontrans.geometry import invert, transform_points
from motiontrans.recording import read_session
from motiontrans.sim.calibration_session import (
    DEFAULT_ANCHOR_NOISE_MM,
    DEFAULT_BOARD,
    CalibrationTruth,
    record_calibration_session,
)
from motiontrans.sim.camera import CameraIntrinsics
from motiontrans.sim.headset import HeadMotionConfig
from stages.calibrate import register

HD = CameraIntrinsics.zed2_like(1280, 720)
N_FRAMES = 4


def _errors(estimate: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """(translation mm, rotation deg) between two T_camera_headset."""
    t_mm = 1e3 * float(np.linalg.norm(estimate[:3, 3] - truth[:3, 3]))
    r_deg = math.degrees(float(rotation_distance_rad(estimate[:3, :3], truth[:3, :3])))
    return t_mm, r_deg


@pytest.fixture(scope="module")
def exact_session(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, CalibrationTruth]:
    path = tmp_path_factory.mktemp("cal") / "cal_exact.mcap"
    truth = record_calibration_session(
        path, session_id="cal_exact", intrinsics=HD, seed=11, n_frames=N_FRAMES, anchor_noise_mm=0.0
    )
    return path, truth


@pytest.fixture(scope="module")
def noisy_session(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, CalibrationTruth]:
    path = tmp_path_factory.mktemp("cal") / "cal_noisy.mcap"
    truth = record_calibration_session(
        path, session_id="cal_noisy", intrinsics=HD, seed=12, n_frames=N_FRAMES
    )
    return path, truth


@pytest.mark.parametrize("aggregation", ["median", "mean", "joint"])
def test_recovers_vr_to_camera_without_anchor_noise(
    exact_session: tuple[Path, CalibrationTruth], aggregation: str
) -> None:
    path, truth = exact_session
    result = calibrate(path, CalibrationConfig(aggregation=aggregation))
    t_mm, r_deg = _errors(result.vr_to_camera, truth.vr_to_camera)
    print(f"\n[{aggregation}] no anchor noise: {t_mm:.3f} mm, {r_deg:.4f} deg")
    assert t_mm < 2.0 and r_deg < 0.3
    assert result.passed and result.failures == ()
    assert result.frames_used == result.frames_total == N_FRAMES
    assert result.frame_status == ("used",) * N_FRAMES
    assert 0.0 < result.reprojection_error_px < 0.5
    assert result.session_id == "cal_exact" and result.source == "cal_exact.mcap"
    np.testing.assert_allclose(result.K, HD.K)
    np.testing.assert_array_equal(result.vr_to_camera[3], [0.0, 0.0, 0.0, 1.0])
    R = result.vr_to_camera[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)


def test_vr_world_points_reach_the_camera_through_the_head_pose(
    exact_session: tuple[Path, CalibrationTruth],
) -> None:
    """The documented use: p_camera = vr_to_camera @ inv(T_world_headset(t)) @ p_world."""
    path, truth = exact_session
    vr_to_camera = calibrate(path).vr_to_camera
    with read_session(path) as session:
        detector = BoardDetector(session.board, session.calibration.K, session.calibration.D)
        for i, T_world_headset in enumerate(truth.extra["T_world_headset_images"]):
            detection = detector.detect(session.images.decode(i))
            corners_world = transform_points(
                truth.T_world_board, chessboard_corners(DEFAULT_BOARD)[detection.ids]
            )
            corners_camera = transform_points(vr_to_camera @ invert(np.array(T_world_headset)), corners_world)
            pixels = project_points(corners_camera, np.eye(4), session.calibration.K, session.calibration.D)
            assert np.abs(pixels - detection.image_points).max() < 2.0


def test_default_anchor_noise_error_follows_the_placement_error(
    noisy_session: tuple[Path, CalibrationTruth],
) -> None:
    path, truth = noisy_session
    result = calibrate(path)
    t_mm, r_deg = _errors(result.vr_to_camera, truth.vr_to_camera)
    placement_mm = 1e3 * float(np.linalg.norm(truth.T_board_anchor[:3, 3]))
    print(
        f"\nanchor noise {DEFAULT_ANCHOR_NOISE_MM} mm/axis: placement error {placement_mm:.2f} mm -> "
        f"calibration error {t_mm:.3f} mm, {r_deg:.4f} deg"
    )
    assert placement_mm > 0.5
    # An in-plane placement error is a pure translation of the board frame: it passes one-to-one
    # into the translation and leaves the rotation alone (the vision part adds well under 2 mm).
    assert abs(t_mm - placement_mm) < 2.0
    assert r_deg < 0.3
    assert result.passed  # the anchor error is invisible to the image-side checks


def test_head_motion_is_compensated_through_the_head_poses(tmp_path: Path) -> None:
    path = tmp_path / "cal_moving.mcap"
    truth = record_calibration_session(
        path,
        session_id="cal_moving",
        intrinsics=HD,
        seed=13,
        n_frames=N_FRAMES,
        anchor_noise_mm=0.0,
        head_motion_config=HeadMotionConfig(translation_mm=10.0, rotation_deg=1.5),
    )
    with_head = calibrate(path)
    still_head = calibrate(
        path, CalibrationConfig(use_head_pose=False, outlier_translation_mm=1e3, outlier_rotation_deg=90.0)
    )
    t_mm, r_deg = _errors(with_head.vr_to_camera, truth.vr_to_camera)
    t_still, r_still = _errors(still_head.vr_to_camera, truth.vr_to_camera)
    print(
        f"\nmoving head: with head poses {t_mm:.3f} mm {r_deg:.4f} deg; "
        f"assuming a still head {t_still:.2f} mm {r_still:.3f} deg"
    )
    assert t_mm < 2.0 and r_deg < 0.3
    assert t_still > 3.0 * t_mm and t_still > 3.0
    assert still_head.spread_mm > with_head.spread_mm


def test_too_few_frames_is_a_session_error(
    tmp_path: Path, exact_session: tuple[Path, CalibrationTruth]
) -> None:
    path, _ = exact_session
    with pytest.raises(SessionError) as info:
        calibrate(path, CalibrationConfig(min_frames=N_FRAMES + 1))
    error = info.value
    assert error.code == "calibration_too_few_frames" and error.session_id == "cal_exact"
    assert "cal_exact.mcap" in str(error) and f"only {N_FRAMES} of {N_FRAMES} frames" in str(error)

    # Images too small for the markers to be read: the board is found in none of them.
    tiny = tmp_path / "cal_tiny.mcap"
    record_calibration_session(
        tiny, session_id="cal_tiny", intrinsics=CameraIntrinsics.zed2_like(160, 90), n_frames=3
    )
    with pytest.raises(SessionError) as info:
        calibrate(tiny)
    assert info.value.code == "calibration_too_few_frames"
    assert "only 0 of 3 frames" in str(info.value) and "board not found x3" in str(info.value)
    assert "[session cal_tiny]" in str(info.value)


def test_missing_file_is_a_session_error(tmp_path: Path) -> None:
    with pytest.raises(SessionError) as info:
        calibrate(tmp_path / "nope.mcap")
    assert info.value.code == "calibration_missing"


def test_limits_decide_passed(exact_session: tuple[Path, CalibrationTruth]) -> None:
    path, _ = exact_session
    result = calibrate(path, CalibrationConfig(max_reprojection_error_px=1e-3, max_spread_mm=1e-4))
    assert not result.passed
    assert len(result.failures) == 2 and "reprojection error" in result.failures[0]


def test_frames_above_the_frame_limit_are_dropped(exact_session: tuple[Path, CalibrationTruth]) -> None:
    path, _ = exact_session
    with pytest.raises(SessionError) as info:
        calibrate(path, CalibrationConfig(max_frame_reprojection_error_px=1e-3))
    assert "above the frame limit" in str(info.value)


def test_result_json_round_trip_and_determinism(
    tmp_path: Path, exact_session: tuple[Path, CalibrationTruth]
) -> None:
    path, _ = exact_session
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    write_calibration(a, calibrate(path))
    write_calibration(b, calibrate(path))
    assert a.read_bytes() == b.read_bytes()
    data = json.loads(a.read_text())
    assert np.array(data["vr_to_camera"]).shape == (4, 4)
    assert set(data["intrinsics"]) == {"K", "D", "width", "height"}
    assert data["frames_used"] == data["frames_total"] == N_FRAMES and data["passed"] is True
    assert len(data["frame_errors_px"]) == N_FRAMES
    loaded = load_calibration(a)
    assert isinstance(loaded, CalibrationResult)
    assert loaded.to_json() == data
    a.write_text("{}")
    with pytest.raises(SessionError):
        load_calibration(a)


def test_config_is_checked() -> None:
    with pytest.raises(ConfigError, match="unknown calibration aggregation"):
        CalibrationConfig(aggregation="mode")
    with pytest.raises(ConfigError, match="min_frames"):
        CalibrationConfig(min_frames=0)
    with pytest.raises(ConfigError, match="max_reprojection_error_px"):
        CalibrationConfig(max_reprojection_error_px=0.0)


def test_cli(tmp_path: Path, exact_session: tuple[Path, CalibrationTruth]) -> None:
    path, truth = exact_session
    app = typer.Typer()
    register(app)

    @app.command("noop")
    def noop() -> None:  # a second command keeps typer from collapsing the app into one command
        pass

    runner = CliRunner()
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({"calibrate": {"min_frames": 2, "aggregation": "mean"}}))
    out = tmp_path / "out" / "cal.json"
    run = runner.invoke(app, ["calibrate", str(path), "--out", str(out), "--params", str(params)])
    assert run.exit_code == 0, run.output
    assert "cal_exact: passed" in run.output
    result = load_calibration(out)
    assert result.aggregation == "mean"
    assert _errors(result.vr_to_camera, truth.vr_to_camera)[0] < 2.0

    params.write_text(yaml.safe_dump({"calibrate": {"max_reprojection_error_px": 1e-3}}))
    strict = tmp_path / "strict.json"
    run = runner.invoke(
        app, ["calibrate", str(path), "--out", str(strict), "--params", str(params), "--strict"]
    )
    assert run.exit_code == 1 and "cal_exact: FAILED (reprojection error" in run.output
    assert load_calibration(strict).passed is False  # written all the same

    params.write_text(yaml.safe_dump({"calibrate": {"min_frame": 2}}))
    run = runner.invoke(
        app, ["calibrate", str(path), "--out", str(tmp_path / "x.json"), "--params", str(params)]
    )
    assert run.exit_code == 2 and "unknown key(s) min_frame" in run.output
    assert not (tmp_path / "x.json").exists()

    run = runner.invoke(app, ["calibrate", str(tmp_path / "none.mcap"), "--out", str(tmp_path / "x.json")])
    assert run.exit_code == 2 and "calibration_missing" in run.output
