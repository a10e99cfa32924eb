"""Round trip: shards -> export-lerobot (JPEG images) -> import-lerobot -> robot sessions that hold
the robot episodes' arm joints, camera extrinsics and JPEG bytes bit for bit, and that go through
ingest, retarget and prepare back to the same states."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from motiontrans.dataset.imagestore import ImageStoreReader
from motiontrans.dataset.poses import pose_from_state, state_from_pose
from motiontrans.dataset.prepare import PrepareConfig
from motiontrans.geometry import pose_matrix
from motiontrans.ingest.session import IngestConfig, ingest_session
from motiontrans.lerobot import layout as L
from motiontrans.lerobot.export import FRANKA_FILL, FRANKA_KEY, FRANKA_VALID_KEY, ExportConfig, export_lerobot
from motiontrans.lerobot.import_ import CameraInfo, ImportedSession, import_lerobot
from motiontrans.recording.reader import read_session
from motiontrans.recording.validate import validate_file
from motiontrans.retarget.frames import robot_hand_base_in_camera
from motiontrans.robots.hand_units import hardware_rad_from_model_q, model_q_from_hardware_rad
from stages.prepare import run_prepare
from stages.retarget import run_retarget

# The exported frames are the shards' 32x32 JPEGs; the intrinsics are not in the export.
CAMERA = CameraInfo(np.array([[30.0, 0, 15.5], [0, 30.0, 15.5], [0, 0, 1.0]]), np.zeros(5), 32, 32, np.eye(4))


def _fixed(table: pa.Table, name: str, width: int) -> np.ndarray:
    return table.column(name).combine_chunks().flatten().to_numpy().reshape(-1, width)


@pytest.fixture
def round_trip(make_shards: Callable[..., Path], tmp_path: Path) -> tuple[Path, list[ImportedSession]]:
    shards = make_shards()
    export_lerobot(shards, tmp_path / "export", ExportConfig(images="jpeg", include_franka_q=True))
    return shards, import_lerobot(tmp_path / "export", tmp_path / "raw", CAMERA)


def test_the_export_carries_franka_q_and_the_extrinsics(
    round_trip: tuple[Path, list[ImportedSession]], tmp_path: Path
) -> None:
    shards, _ = round_trip
    info = json.loads((tmp_path / "export" / L.INFO_PATH).read_text())
    assert info["features"][FRANKA_KEY]["shape"] == [7]
    meta = json.loads((tmp_path / "export" / L.MOTIONTRANS_META_PATH).read_text())
    episodes = pq.read_table(shards / "meta/episodes.parquet").to_pydict()
    robot = [e for e, emb in enumerate(episodes["embodiment"]) if emb == "robot"]
    assert sorted(meta["camera_calibration"]["T_base_camera"]) == [str(e) for e in robot]
    data = pq.read_table(tmp_path / "export/data/chunk-000/file-000.parquet")
    arm = _fixed(data, FRANKA_KEY, 7)
    human = np.asarray(data.column("embodiment").to_pylist()) == "human"
    assert (arm[human] == FRANKA_FILL).all() and np.isfinite(arm[~human]).all()
    valid = np.asarray(data.column(FRANKA_VALID_KEY).to_numpy())
    assert valid.tolist() == (~human).astype(np.float32).tolist()
    stats = json.loads((tmp_path / "export" / L.STATS_PATH).read_text())[FRANKA_KEY]
    assert stats["count"] == [len(arm)]  # the values as stored, fill included (LeRobot's own stats)
    assert stats["min"] == arm.min(axis=0).tolist()


def test_robot_episodes_come_back_bit_for_bit(round_trip: tuple[Path, list[ImportedSession]]) -> None:
    shards, sessions = round_trip
    episodes = pq.read_table(shards / "meta/episodes.parquet").to_pydict()
    frames = pq.read_table(shards / "data/frames.parquet")
    state, arm = _fixed(frames, "state", 15), frames.column("franka_q").to_pylist()
    images = ImageStoreReader(shards / "images.zarr")
    robot = [e for e, emb in enumerate(episodes["embodiment"]) if emb == "robot"]
    assert [s.episode_index for s in sessions] == robot  # the human episodes are left out
    for s in sessions:
        e = s.episode_index
        rows = slice(episodes["dataset_from_index"][e], episodes["dataset_to_index"][e])
        assert validate_file(s.path).ok, validate_file(s.path).one_line()
        session = read_session(s.path)
        assert session.meta.session_kind == "robot"
        assert session.meta.extra["motiontrans_session_id"] == episodes["session_id"][e]
        T_bc = np.asarray(episodes["T_base_camera"][e]).reshape(4, 4)
        # bit for bit: arm joints and JPEG bytes; the extrinsics to the last bit or so (the recording
        # format keeps a transform as position + quaternion)
        assert session.franka.q.tobytes() == np.asarray(arm[rows]).tobytes()
        np.testing.assert_allclose(session.extrinsic.T[0], T_bc, rtol=0, atol=1e-15)
        assert [session.images.encoded(i) for i in range(s.frames)] == [
            bytes(images.get(i)) for i in range(rows.start, rows.stop)
        ]
        assert session.inspire.position.tobytes() == hardware_rad_from_model_q(state[rows, 9:]).tobytes()
        # the flange pose maps back onto the state (float rounding of two rigid transforms)
        back = state_from_pose(
            robot_hand_base_in_camera(session.franka.ee.T, T_bc),
            model_q_from_hardware_rad(session.inspire.position),
        )
        np.testing.assert_allclose(back, state[rows], rtol=0, atol=1e-12)
        np.testing.assert_allclose(pose_from_state(state[rows])[:, 3, 3], 1.0)


def test_imported_robot_sessions_prepare_back_to_the_same_episode(
    round_trip: tuple[Path, list[ImportedSession]], tmp_path: Path
) -> None:
    shards, sessions = round_trip
    episodes = pq.read_table(shards / "meta/episodes.parquet").to_pydict()
    frames = pq.read_table(shards / "data/frames.parquet")
    state, arm = _fixed(frames, "state", 15), frames.column("franka_q").to_pylist()
    for s in sessions:
        rows = slice(
            episodes["dataset_from_index"][s.episode_index], episodes["dataset_to_index"][s.episode_index]
        )
        ingest, retarget = tmp_path / "ingest" / s.session_id, tmp_path / "retarget" / s.session_id
        facts = ingest_session(s.path, ingest, IngestConfig(min_frames=4))
        assert facts["status"] == "ok", facts
        run_retarget(ingest, None, retarget)
        episode = run_prepare(
            ingest,
            retarget,
            tmp_path / "prepared" / s.session_id,
            PrepareConfig(image_width=32, image_height=32),
        )
        assert episode.meta["length"] == s.frames
        T_bc = np.asarray(episodes["T_base_camera"][s.episode_index]).reshape(4, 4)
        np.testing.assert_allclose(episode.meta["T_base_camera"], T_bc, rtol=0, atol=1e-15)
        got = episode.frames
        # on the 10 fps grid again: every step samples a knot, so the arm joints are the same bits
        assert _fixed(got, "franka_q", 7).tobytes() == np.asarray(arm[rows]).tobytes()
        T = pose_matrix(_fixed(got, "wrist_position", 3), _fixed(got, "wrist_quat_xyzw", 4))
        np.testing.assert_allclose(
            state_from_pose(T, _fixed(got, "hand_joints", 6)), state[rows], rtol=0, atol=1e-9
        )
