"""Detection/PnP on a warped OpenCV board image (no renderer) and the SE(3) aggregators."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motiontrans.calibration.aggregate import (
    AGGREGATORS,
    AggregationContext,
    FrameObservation,
    geodesic_median_rotation,
    median_pose,
    rotation_distance_rad,
)
from motiontrans.calibration.board import aruco_dictionary, board_image, chessboard_corners, cv_board
from motiontrans.calibration.detect import BoardDetector, pose_from_rvec_tvec, reprojection_rms
from motiontrans.geometry import invert
from motiontrans.recording import ChArUcoBoard

BOARD = ChArUcoBoard("DICT_4X4_50", 7, 5, 0.05, 0.037)
K = np.array([[527.0, 0.0, 319.5], [0.0, 527.0, 239.5], [0.0, 0.0, 1.0]])
PX_PER_SQUARE, MARGIN_PX = 60, 30


def _warped_board(T_camera_board: np.ndarray, size: tuple[int, int] = (640, 480)) -> np.ndarray:
    """The printed board seen by a pinhole camera: homography from texture pixels to the image.

    Texture pixel centres (integers) lie at board coordinates ((u + 0.5 - margin) * s, ...), with
    s = square / px_per_square; the plane z = 0 maps through K [r1 r2 t].
    """
    texture = board_image(BOARD, PX_PER_SQUARE, MARGIN_PX)
    s = BOARD.square_length_m / PX_PER_SQUARE
    A = np.array([[s, 0.0, (0.5 - MARGIN_PX) * s], [0.0, s, (0.5 - MARGIN_PX) * s], [0.0, 0.0, 1.0]])
    H = K @ T_camera_board[:3, [0, 1, 3]] @ A
    return cv2.warpPerspective(texture, H, size, flags=cv2.INTER_LINEAR, borderValue=128)


def _camera_board(rotvec: list[float], t: list[float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:3, 3] = t
    return T


def test_board_image_and_corners_follow_opencv() -> None:
    image = board_image(BOARD, PX_PER_SQUARE, MARGIN_PX)
    assert image.shape == (5 * 60 + 60, 7 * 60 + 60) and image.dtype == np.uint8
    corners = chessboard_corners(BOARD)
    assert corners.shape == (6 * 4, 3)
    np.testing.assert_allclose(corners[0], [0.05, 0.05, 0.0])
    np.testing.assert_allclose(corners[1], [0.10, 0.05, 0.0])  # ids run along x first
    assert cv_board(BOARD).getChessboardSize() == (7, 5)
    with pytest.raises(ValueError):
        aruco_dictionary("DICT_NOPE")


@pytest.mark.parametrize(
    ("rotvec", "t"),
    [([0.0, 0.0, 0.0], [-0.175, -0.125, 0.55]), ([0.5, -0.2, 0.1], [-0.15, -0.1, 0.5])],
)
def test_detect_and_pnp_on_a_warped_board(rotvec: list[float], t: list[float]) -> None:
    T_camera_board = _camera_board(rotvec, t)
    detection = BoardDetector(BOARD, K, np.zeros(5)).detect(_warped_board(T_camera_board))
    assert detection.ok, detection.reason
    assert len(detection.ids) == 24
    assert detection.rms_px is not None and detection.rms_px < 0.2
    T_board_camera = detection.T_board_camera
    assert T_board_camera is not None
    truth = invert(T_camera_board)
    assert 1e3 * np.linalg.norm(T_board_camera[:3, 3] - truth[:3, 3]) < 1.0
    assert math.degrees(float(rotation_distance_rad(T_board_camera[:3, :3], truth[:3, :3]))) < 0.1


def test_unusable_frames_say_why() -> None:
    detector = BoardDetector(BOARD, K, np.zeros(5))
    blank = np.full((480, 640), 200, np.uint8)
    detection = detector.detect(blank)
    assert not detection.ok and detection.reason == "board not found" and detection.rms_px is None
    # Only a sliver of the board in view: too few corners for a pose.
    image = _warped_board(_camera_board([0.0, 0.0, 0.0], [0.15, -0.125, 0.55]))
    few = BoardDetector(BOARD, K, np.zeros(5), min_corners=12).detect(image)
    assert not few.ok and few.reason == "only 8 corners (need 12)" and len(few.ids) == 8


def test_reprojection_rms_is_zero_for_exact_points() -> None:
    T = _camera_board([0.1, 0.2, 0.0], [0.0, 0.0, 0.6])
    obj = chessboard_corners(BOARD)
    rvec = cv2.Rodrigues(T[:3, :3])[0]
    img, _ = cv2.projectPoints(obj.reshape(-1, 1, 3), rvec, T[:3, 3], K, np.zeros(5))
    assert reprojection_rms(obj, img.reshape(-1, 2), T, K, np.zeros(5)) < 1e-9
    np.testing.assert_allclose(pose_from_rvec_tvec(rvec, T[:3, 3]), T, atol=1e-12)


def _noisy_poses(centre: np.ndarray, n: int, seed: int, t_mm: float = 0.5, r_deg: float = 0.05) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = np.repeat(centre[None], n, axis=0)
    for T in out:
        T[:3, :3] = T[:3, :3] @ Rotation.from_rotvec(rng.normal(0, math.radians(r_deg), 3)).as_matrix()
        T[:3, 3] += rng.normal(0, t_mm * 1e-3, 3)
    return out


def test_median_resists_outliers_and_mean_does_not() -> None:
    centre = _camera_board([0.3, -0.2, 1.0], [0.05, -0.03, 0.09])
    poses = _noisy_poses(centre, 9, seed=0)
    poses[0, :3, 3] += [0.05, 0.0, 0.0]  # a 5 cm outlier
    poses[1, :3, :3] = poses[1, :3, :3] @ Rotation.from_rotvec([0.0, 0.2, 0.0]).as_matrix()
    frames = [FrameObservation(T, np.eye(4), np.zeros((0, 3)), np.zeros((0, 2))) for T in poses]
    context = AggregationContext(K, np.zeros(5))
    median = AGGREGATORS.get("median")(frames, context)
    mean = AGGREGATORS.get("mean")(frames, context)
    assert 1e3 * np.linalg.norm(median[:3, 3] - centre[:3, 3]) < 1.0
    assert math.degrees(float(rotation_distance_rad(median[:3, :3], centre[:3, :3]))) < 0.1
    assert 1e3 * np.linalg.norm(mean[:3, 3] - centre[:3, 3]) > 4.0
    np.testing.assert_allclose(median_pose(np.repeat(centre[None], 3, axis=0)), centre, atol=1e-12)


def test_geodesic_median_of_identical_rotations_is_that_rotation() -> None:
    R = Rotation.from_rotvec([0.4, 0.1, -0.7]).as_matrix()
    np.testing.assert_allclose(geodesic_median_rotation(np.repeat(R[None], 4, axis=0)), R, atol=1e-12)


def test_joint_fit_recovers_the_transform_from_consistent_frames() -> None:
    X_true = _camera_board([2.9, 0.0, 0.0], [0.06, -0.02, -0.09])  # T_camera_headset
    obj = chessboard_corners(BOARD)
    frames = []
    rng = np.random.default_rng(4)
    for i in range(3):
        T_board_headset = _camera_board(rng.normal(0, 0.05, 3), [0.15 + 0.01 * i, 0.5, -0.35])
        T_board_headset[:3, :3] = T_board_headset[:3, :3] @ Rotation.from_rotvec([2.2, 0.0, 0.0]).as_matrix()
        T_camera_board = X_true @ invert(T_board_headset)
        img, _ = cv2.projectPoints(
            obj.reshape(-1, 1, 3),
            cv2.Rodrigues(T_camera_board[:3, :3])[0],
            T_camera_board[:3, 3],
            K,
            np.zeros(5),
        )
        X_guess = _noisy_poses(X_true, 1, seed=i, t_mm=2.0, r_deg=0.3)[0]
        frames.append(FrameObservation(X_guess, T_board_headset, obj, img.reshape(-1, 2)))
    X = AGGREGATORS.get("joint")(frames, AggregationContext(K, np.zeros(5)))
    assert 1e3 * np.linalg.norm(X[:3, 3] - X_true[:3, 3]) < 1e-3
    assert rotation_distance_rad(X[:3, :3], X_true[:3, :3]) < 1e-6
    assert AGGREGATORS.names() == ["joint", "mean", "median"]
