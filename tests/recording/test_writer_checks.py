"""The writer refuses bad input at the call (producers find their bugs early)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from motiontrans.recording import ChArUcoBoard, SessionWriter

from .factories import BOARD, D, H, K, W, calibration_meta, human_meta, robot_meta, tiny_jpeg

POS = np.zeros((26, 3))
QUAT = np.tile([0.0, 0.0, 0.0, 1.0], (26, 1))


def _writer(tmp_path: Path, meta=None) -> SessionWriter:
    return SessionWriter(tmp_path / "s.mcap", meta or human_meta())


def test_rejects_invalid_metadata(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="calibration_session_id"):
        SessionWriter(tmp_path / "a.mcap", human_meta(calibration_session_id=""))
    with pytest.raises(ValueError, match="session_kind"):
        SessionWriter(tmp_path / "a.mcap", human_meta(session_kind="cat"))
    with pytest.raises(ValueError, match="snake_case"):
        SessionWriter(tmp_path / "a.mcap", human_meta(task_name="BreadBucket"))
    with pytest.raises(ValueError, match="collides"):
        SessionWriter(tmp_path / "a.mcap", human_meta(extra={"scene": "x"}))
    with pytest.raises(ValueError, match="task_name must be empty"):
        SessionWriter(tmp_path / "a.mcap", calibration_meta(task_name="x"))
    with pytest.raises(ValueError, match="robot_serial"):
        SessionWriter(tmp_path / "a.mcap", robot_meta(robot_serial=""))
    assert list(tmp_path.iterdir()) == []


def test_rejects_non_monotonic_per_topic(tmp_path: Path) -> None:
    with _writer(tmp_path) as w:
        w.write_head_pose(10, np.eye(4))
        w.write_image(10, tiny_jpeg(0))  # another topic may reuse the instant
        for t in (10, 9):
            with pytest.raises(ValueError, match="not after"):
                w.write_head_pose(t, np.eye(4))
        w.write_hand(10, "right", POS, QUAT, 1.0, True)
        with pytest.raises(ValueError, match="not after"):
            w.write_hand(10, "right", POS, QUAT, 1.0, True)
        w.write_hand(10, "left", POS, QUAT, 1.0, True)  # per side
        w.write_head_pose(11, np.eye(4))


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_rejects_non_finite(tmp_path: Path, bad: float) -> None:
    T = np.eye(4)
    T[0, 3] = bad
    with _writer(tmp_path) as w:
        with pytest.raises(ValueError, match="NaN"):
            w.write_head_pose(0, T)
        pos = POS.copy()
        pos[3, 1] = bad
        with pytest.raises(ValueError, match="NaN"):
            w.write_hand(0, "left", pos, QUAT, 0.5, True)
        with pytest.raises(ValueError):
            w.write_hand(0, "left", POS, QUAT, bad, True)
        with pytest.raises(ValueError, match="NaN"):
            w.write_camera_calibration(0, K, [0, 0, 0, bad, 0], W, H)
    with SessionWriter(tmp_path / "r.mcap", robot_meta()) as w:
        with pytest.raises(ValueError, match="NaN"):
            w.write_hand_joints(0, [0, 0, 0, 0, 0, bad])
        with pytest.raises(ValueError, match="NaN"):
            w.write_franka_state(0, [bad] * 7, [0] * 7, np.eye(4))
        with pytest.raises(ValueError, match="NaN"):
            w.write_action(0, np.eye(4), [bad] * 6)


def test_rejects_bad_shapes_and_values(tmp_path: Path) -> None:
    with _writer(tmp_path) as w:
        with pytest.raises(ValueError, match="shape"):
            w.write_hand(0, "right", np.zeros((21, 3)), QUAT[:21], 1.0, True)
        with pytest.raises(ValueError, match="side"):
            w.write_hand(0, "middle", POS, QUAT, 1.0, True)
        with pytest.raises(ValueError, match="unit norm"):
            w.write_hand(0, "right", POS, QUAT * 2, 1.0, True)
        with pytest.raises(ValueError, match=r"\[0, 1\]"):
            w.write_hand(0, "right", POS, QUAT, 1.5, True)
        with pytest.raises(ValueError, match="required when tracked"):
            w.write_hand(0, "right", None, None, 1.0, True)
        with pytest.raises(ValueError, match="rotation"):
            w.write_head_pose(0, np.diag([1.0, 1.0, -1.0, 1.0]))  # a reflection
        with pytest.raises(ValueError, match="last row"):
            w.write_head_pose(0, np.ones((4, 4)))
        with pytest.raises(ValueError, match="JPEG"):
            w.write_image(0, b"\x89PNG....")
        with pytest.raises(ValueError, match="integer"):
            w.write_image(0.5, tiny_jpeg(0))  # type: ignore[arg-type]
        with pytest.raises(ValueError, match="outside"):
            w.write_image(-1, tiny_jpeg(0))
        with pytest.raises(ValueError, match="5 \\(plumb_bob\\)"):
            w.write_camera_calibration(0, K, [0.0] * 4, W, H)
        with pytest.raises(ValueError, match="width"):
            w.write_camera_calibration(0, K, D, 0, H)
        with pytest.raises(ValueError, match="non-empty"):
            w.write_event(0, "")
    with SessionWriter(tmp_path / "c.mcap", calibration_meta()) as w:
        with pytest.raises(ValueError, match="marker_length_m"):
            w.write_board(ChArUcoBoard(marker_length_m=0.05, square_length_m=0.04))
        w.write_board(BOARD)
        with pytest.raises(ValueError, match="already"):
            w.write_board(BOARD)


def test_write_after_close_is_refused(tmp_path: Path) -> None:
    w = _writer(tmp_path)
    w.write_image(0, tiny_jpeg(0))
    path = w.close()
    assert path.exists() and w.close() == path
    with pytest.raises(ValueError, match="closed"):
        w.write_image(1, tiny_jpeg(1))
    # A refused write does not break the file: it is still complete and readable.
    assert path.stat().st_size > 0


def test_abort_leaves_nothing(tmp_path: Path) -> None:
    w = _writer(tmp_path)
    w.write_image(0, tiny_jpeg(0))
    w.abort()
    assert list(tmp_path.iterdir()) == []


def test_dropped_writer_leaves_nothing(tmp_path: Path) -> None:
    import gc

    w = _writer(tmp_path)
    w.write_image(0, tiny_jpeg(0))
    del w
    gc.collect()
    assert list(tmp_path.iterdir()) == []
