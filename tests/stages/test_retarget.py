"""Stage ``retarget`` over a small synthetic ingest output (own factory; the real ingest stage is
written elsewhere): human, robot and dropped sessions, atomic deterministic outputs, the CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from motiontrans.errors import SessionError
from motiontrans.geometry import invert, pose_matrix
from motiontrans.human.hand import hand_forward, interpolate_angles, preset
from motiontrans.human.keypoints import stabilised_wrist_frame
from motiontrans.interim import HUMAN_FRAMES_SCHEMA, ROBOT_FRAMES_SCHEMA, TRAJECTORY_SCHEMA
from motiontrans.retarget.config import (
    AVATAR_ALIGNMENT_ROTVEC_DEG,
    AlignmentConfig,
    ReachabilityConfig,
    RetargetConfig,
)
from motiontrans.robots import params as P
from motiontrans.robots.hand_units import hardware_rad_from_model_q, model_q_from_hardware_rad
from motiontrans.robots.kinematics import FrankaKinematics
from motiontrans.sim.headset import nominal_mount
from stages.retarget import run_retarget, run_retarget_batch

N_HUMAN, N_ROBOT = 24, 16
FAST = RetargetConfig(reachability=ReachabilityConfig(restarts=0, max_iterations=40))


def _facts(sid: str, kind: str, n: int, status: str = "ok", **extra) -> dict:
    return {
        "interim_format_version": 1,
        "session_id": sid,
        "session_kind": kind,
        "task_name": "pick",
        "task_prompt": "pick it",
        "scene": "green_table",
        "source_file": f"{sid}.mcap",
        "source_sha256": "0" * 64,
        "image_width": 1280,
        "image_height": 720,
        "camera_fps": 30.0,
        "camera_K": [[700.0, 0.0, 640.0], [0.0, 700.0, 360.0], [0.0, 0.0, 1.0]],
        "n_frames": n,
        "status": status,
        "reason": "" if status == "ok" else "too short",
        "counts": {},
        "calibration_session_id": "cal01" if kind == "human" else "",
        "T_base_camera": None,
        **extra,
    }


def _lists(a: np.ndarray, schema: pa.Schema, name: str) -> pa.Array:
    return pa.array([list(map(float, r)) for r in a.reshape(len(a), -1)], type=schema.field(name).type)


def _timeline(n: int) -> dict:
    return {
        "frame_index": pa.array(np.arange(n, dtype=np.int32)),
        "t_ns": pa.array(np.arange(n, dtype=np.int64) * 33_333_333 + 10**9),
        "image_index": pa.array(np.arange(n, dtype=np.int32) + 2),
    }


def human_frames(n: int) -> tuple[pa.Table, np.ndarray, np.ndarray]:
    """A seated user's head (VR world, y up) and a right hand closing in front of it."""
    heads, joints, quats = [], [], []
    for t in range(n):
        u = 0.5 - 0.5 * math.cos(math.pi * t / (n - 1))
        head = np.eye(4)
        head[:3, :3] = Rotation.from_rotvec([-0.5 - 0.05 * u, 0.03 * u, 0.0]).as_matrix()
        head[:3, 3] = (0.0, 1.2, 0.0)
        wrist = np.eye(4)
        wrist[:3, :3] = Rotation.from_rotvec([0.0, 0.0, -0.3]).as_matrix()  # fingers forward (-z)
        wrist[:3, 3] = (0.08 + 0.05 * u, 0.85, -0.25 - 0.05 * u)
        pose = hand_forward(interpolate_angles(preset("open"), preset("power_grasp"), u), wrist)
        heads.append(head)
        joints.append(pose.positions)
        quats.append(pose.orientations)
    H = np.stack(heads)
    J = np.stack(joints)
    head_q = Rotation.from_matrix(H[:, :3, :3]).as_quat()
    cols = {
        **_timeline(n),
        "head_position": _lists(H[:, :3, 3], HUMAN_FRAMES_SCHEMA, "head_position"),
        "head_quat_xyzw": _lists(head_q, HUMAN_FRAMES_SCHEMA, "head_quat_xyzw"),
        "hand_positions": _lists(J, HUMAN_FRAMES_SCHEMA, "hand_positions"),
        "hand_quats_xyzw": _lists(np.stack(quats), HUMAN_FRAMES_SCHEMA, "hand_quats_xyzw"),
        "hand_confidence": pa.array(np.ones(n)),
        "hand_repaired": pa.array(np.zeros(n, dtype=bool)),
    }
    return pa.Table.from_pydict(cols, schema=HUMAN_FRAMES_SCHEMA), pose_matrix(H[:, :3, 3], head_q), J


def robot_frames(n: int) -> tuple[pa.Table, np.ndarray, np.ndarray]:
    kin = FrankaKinematics()
    q = np.array(P.PANDA_HOME_Q) + np.linspace(0.0, 0.3, n)[:, None] * np.array(
        [1, 0.5, 0, 0.3, 0, -0.2, 0.4]
    )
    T = np.stack([kin.flange_pose(qq) for qq in q])
    quat = Rotation.from_matrix(T[:, :3, :3]).as_quat()
    # Recorded like the real hand reports them: hardware radians (servo map).
    hand = hardware_rad_from_model_q(np.linspace(0.0, 1.0, n)[:, None] * np.array(P.HAND_JOINT_UPPER))
    S = ROBOT_FRAMES_SCHEMA
    cols = {
        **_timeline(n),
        "franka_q": _lists(q, S, "franka_q"),
        "flange_position": _lists(T[:, :3, 3], S, "flange_position"),
        "flange_quat_xyzw": _lists(quat, S, "flange_quat_xyzw"),
        "hand_joints": _lists(hand, S, "hand_joints"),
        "action_flange_position": _lists(T[:, :3, 3], S, "action_flange_position"),
        "action_flange_quat_xyzw": _lists(quat, S, "action_flange_quat_xyzw"),
        "action_hand_joints": _lists(hand, S, "action_hand_joints"),
    }
    return pa.Table.from_pydict(cols, schema=S), T, hand


T_BASE_CAMERA = ReachabilityConfig().T_base_camera()
VR_TO_CAMERA = invert(nominal_mount())


@pytest.fixture(scope="module")
def ingest(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("ingest")
    human, head, joints = human_frames(N_HUMAN)
    robot, T_bf, hand = robot_frames(N_ROBOT)
    for sid, table, facts in (
        ("h1", human, _facts("h1", "human", N_HUMAN)),
        ("r1", robot, _facts("r1", "robot", N_ROBOT, T_base_camera=T_BASE_CAMERA.tolist())),
        ("h2_dropped", None, _facts("h2_dropped", "human", 0, status="dropped")),
    ):
        (root / sid).mkdir()
        if table is not None:
            pq.write_table(table, root / sid / "frames.parquet")
        (root / sid / "facts.json").write_text(json.dumps(facts))
    cal = root.parent / "cal01.json"
    cal.write_text(json.dumps({"format": "motiontrans.calibration", "session_id": "cal01", "passed": True,
                               "vr_to_camera": VR_TO_CAMERA.tolist()}))  # fmt: skip
    return {"root": root, "cal": cal, "head": head, "joints": joints, "T_bf": T_bf, "hand": hand}


@pytest.fixture(scope="module")
def outputs(ingest, tmp_path_factory) -> tuple[Path, list]:
    out = tmp_path_factory.mktemp("retarget")
    return out, run_retarget_batch(ingest["root"], ingest["cal"], out, FAST)


def _read(path: Path) -> tuple[pa.Table, dict]:
    return pq.read_table(path / "trajectory.parquet"), json.loads((path / "facts.json").read_text())


def test_statuses_and_files(outputs):
    out, outcomes = outputs
    assert [(o.session_id, o.status) for o in outcomes] == [
        ("h1", "ok"),
        ("h2_dropped", "dropped"),
        ("r1", "ok"),
    ]
    dropped = json.loads((out / "h2_dropped" / "facts.json").read_text())
    assert dropped["status"] == "dropped" and dropped["reason"] == "too short" and dropped["n_frames"] == 0
    assert not (out / "h2_dropped" / "trajectory.parquet").exists()
    assert sorted(p.name for p in out.iterdir()) == ["h1", "h2_dropped", "r1"]  # no temp folders left


def test_human_session(outputs, ingest):
    table, facts = _read(outputs[0] / "h1")
    assert table.schema.equals(TRAJECTORY_SCHEMA, check_metadata=False)
    assert len(table) == N_HUMAN and facts["n_frames"] == N_HUMAN
    pos = np.array(table.column("wrist_position").to_pylist())
    quat = np.array(table.column("wrist_quat_xyzw").to_pylist())
    q = np.array(table.column("hand_joints").to_pylist())
    # Independent chain: camera <- headset <- VR world, stabilised wrist, mounting, hand alignment.
    T_align = np.eye(4)
    T_align[:3, :3] = Rotation.from_rotvec(np.radians(AVATAR_ALIGNMENT_ROTVEC_DEG)).as_matrix()
    assert facts["config"]["alignment"] == {"enabled": True, "rotvec_deg": list(AVATAR_ALIGNMENT_ROTVEC_DEG)}
    np.testing.assert_allclose(facts["hand_alignment"], T_align[:3, :3], atol=1e-15)
    for t in (0, N_HUMAN - 1):
        T_cam = VR_TO_CAMERA @ invert(ingest["head"][t]) @ stabilised_wrist_frame(ingest["joints"][t])
        T_cam = T_cam @ P.T_STABWRIST_HANDBASE @ T_align
        # the default placement shifts the hand base along its own axes (the grasp centres meet)
        offset = np.array(facts["hand_base_placement"]["offset_m"])
        np.testing.assert_allclose(pos[t], T_cam[:3, 3] + T_cam[:3, :3] @ offset, atol=1e-9)
        np.testing.assert_allclose(Rotation.from_quat(quat[t]).as_matrix(), T_cam[:3, :3], atol=1e-9)
    assert np.all(np.sum(quat[1:] * quat[:-1], axis=1) > 0)  # continuous quaternion signs
    wrist0 = pos[0] - Rotation.from_quat(quat[0]).as_matrix() @ offset
    assert 0.3 < wrist0[2] < 0.8  # the hand (its wrist) is in front of the camera
    assert q[-1, :4].mean() > q[0, :4].mean() + 0.5  # the hand closes
    residual = np.array(table.column("retarget_residual"))
    assert residual.min() > 0 and facts["residual_m"]["mean"] == pytest.approx(residual.mean())
    assert facts["solver"]["converged"]
    assert facts["reachability"]["checked"] and facts["reachability"]["camera_placement"] == "nominal"
    reachable = np.array(table.column("reachable"))
    assert facts["unreachable_share"] == pytest.approx(1 - reachable.mean())
    assert facts["calibration_session_id"] == "cal01"
    assert facts["hand_joint_order"] == ["pinky", "ring", "middle", "index", "thumb_bend", "thumb_rotation"]


def test_alignment_ablation_is_the_upstream_frame(outputs, ingest, tmp_path):
    # retarget.alignment.enabled = false: the hand base sits on the stabilised wrist frame as is.
    config = RetargetConfig(reachability=FAST.reachability, alignment=AlignmentConfig(enabled=False))
    run_retarget(ingest["root"] / "h1", ingest["cal"], tmp_path / "h1", config)
    table, facts = _read(tmp_path / "h1")
    aligned, _ = _read(outputs[0] / "h1")
    quat = np.array(table.column("wrist_quat_xyzw").to_pylist())
    T_cam = VR_TO_CAMERA @ invert(ingest["head"][0]) @ stabilised_wrist_frame(ingest["joints"][0])
    np.testing.assert_allclose(
        Rotation.from_quat(quat[0]).as_matrix(), (T_cam @ P.T_STABWRIST_HANDBASE)[:3, :3], atol=1e-9
    )
    np.testing.assert_array_equal(facts["hand_alignment"], np.eye(3))

    # Same origin before the placement shift (which runs along each hand base's own axes); the
    # alignment only turns the hand base (and so the keypoints the fingers see).
    def origin(t: pa.Table, offset: list[float]) -> np.ndarray:
        R = Rotation.from_quat(np.array(t.column("wrist_quat_xyzw").to_pylist())).as_matrix()
        return np.array(t.column("wrist_position").to_pylist()) - R @ np.array(offset)

    aligned_facts = json.loads((outputs[0] / "h1" / "facts.json").read_text())
    np.testing.assert_allclose(
        origin(table, facts["hand_base_placement"]["offset_m"]),
        origin(aligned, aligned_facts["hand_base_placement"]["offset_m"]),
        atol=1e-12,
    )


def test_robot_session(outputs, ingest):
    table, facts = _read(outputs[0] / "r1")
    pos = np.array(table.column("wrist_position").to_pylist())
    quat = np.array(table.column("wrist_quat_xyzw").to_pylist())
    for t in range(N_ROBOT):
        T = np.linalg.inv(T_BASE_CAMERA) @ ingest["T_bf"][t] @ P.T_FLANGE_HANDBASE
        np.testing.assert_allclose(pos[t], T[:3, 3], atol=1e-9)
        np.testing.assert_allclose(Rotation.from_quat(quat[t]).as_matrix(), T[:3, :3], atol=1e-9)
    q = np.array(table.column("hand_joints").to_pylist())
    np.testing.assert_allclose(q, model_q_from_hardware_rad(ingest["hand"]), atol=1e-12)
    np.testing.assert_allclose(q[0], np.zeros(6), atol=1e-12)  # the open hand is the model's zero
    assert np.all(np.array(table.column("retarget_residual")) == 0.0)
    assert np.all(np.array(table.column("reachable")))
    assert facts["unreachable_share"] == 0.0


def test_rerun_is_byte_identical(outputs, ingest, tmp_path):
    run_retarget_batch(ingest["root"], ingest["cal"], tmp_path, FAST)
    for sid in ("h1", "r1", "h2_dropped"):
        for name in ("facts.json", "trajectory.parquet"):
            a, b = outputs[0] / sid / name, tmp_path / sid / name
            assert a.exists() == b.exists()
            if a.exists():
                assert a.read_bytes() == b.read_bytes(), (sid, name)


def test_single_session_run_matches_the_batch(outputs, ingest, tmp_path):
    outcome = run_retarget(ingest["root"] / "h1", ingest["cal"], tmp_path / "h1", FAST)
    assert outcome.status == "ok" and outcome.session_id == "h1"
    for name in ("facts.json", "trajectory.parquet"):
        assert (tmp_path / "h1" / name).read_bytes() == (outputs[0] / "h1" / name).read_bytes()
    with pytest.raises(SessionError, match=r"no facts\.json"):
        run_retarget(ingest["root"], ingest["cal"], tmp_path / "x", FAST)


def test_calibration_problems_reject_human_sessions(ingest, tmp_path):
    outcomes = run_retarget_batch(ingest["root"], None, tmp_path / "none", FAST)
    human = next(o for o in outcomes if o.session_id == "h1")
    assert human.status == "rejected" and "calibration" in human.reason
    assert next(o for o in outcomes if o.session_id == "r1").status == "ok"
    other = tmp_path / "cal99.json"
    other.write_text(
        json.dumps({"session_id": "cal99", "vr_to_camera": VR_TO_CAMERA.tolist(), "passed": True})
    )
    outcomes = run_retarget_batch(ingest["root"], other, tmp_path / "other", FAST)
    assert "cal01" in next(o for o in outcomes if o.session_id == "h1").reason


def test_cli(ingest, tmp_path):
    from commands.cli import app

    params = tmp_path / "params.yaml"
    params.write_text("retarget:\n  method:\n    name: dexpilot\n  reachability:\n    enabled: false\n")
    out = tmp_path / "out"
    result = CliRunner().invoke(
        app,
        [
            "retarget",
            str(ingest["root"] / "h1"),
            "--out",
            str(out / "h1"),
            "--calibration",
            str(ingest["cal"]),
            "--params",
            str(params),
        ],
    )
    assert result.exit_code == 0, result.output
    assert "h1: ok" in result.output
    facts = json.loads((out / "h1" / "facts.json").read_text())
    assert facts["config"]["method"]["name"] == "dexpilot" and not facts["reachability"]["checked"]
    bad = tmp_path / "bad.yaml"
    bad.write_text("retarget:\n  method:\n    nmae: vector\n")
    result = CliRunner().invoke(
        app, ["retarget", str(ingest["root"] / "h1"), "--out", str(out / "h1"), "--params", str(bad)]
    )
    assert result.exit_code != 0 and "nmae" in result.output


def test_calibration_failure_record_rejects_its_human_sessions(ingest, tmp_path):
    """A calibration session with no visible board: `calibrate --record-failure` writes a failure
    record and exits 0 (the DAG goes on); the human session is then rejected with the reason."""
    from commands.cli import app
    from tests.recording.factories import write_calibration

    raw = write_calibration(tmp_path / "cal01.mcap").path
    record = tmp_path / "cal01.json"
    failed = CliRunner().invoke(app, ["calibrate", str(raw), "--out", str(record)])
    assert failed.exit_code == 2 and not record.exists()  # plain run: a clear error, nothing written
    result = CliRunner().invoke(app, ["calibrate", str(raw), "--out", str(record), "--record-failure"])
    assert result.exit_code == 0, result.output
    data = json.loads(record.read_text())
    assert data["passed"] is False and data["vr_to_camera"] is None
    assert data["error_code"] == "calibration_too_few_frames"
    data["session_id"] = "cal01"  # the fixture's human session names calibration session cal01
    record.write_text(json.dumps(data))
    outcome = run_retarget(ingest["root"] / "h1", record, tmp_path / "h1", FAST)
    assert outcome.status == "rejected"
    assert "calibration 'cal01' did not pass" in outcome.reason and "too_few_frames" in outcome.reason


def test_grasp_centre_placement_shifts_only_the_hand_base(ingest, tmp_path):
    # retarget.alignment.placement: the hand base moves along its own axes by the grasp-centre
    # offset of the operator's hand size; rotations and the fitted hand joints stay as they are.
    from motiontrans.retarget.placement import REFERENCE_PALM_LENGTH_M, grasp_centre_offset

    runs = {}
    for placement in ("wrist", "grasp_centre"):
        alignment = AlignmentConfig(placement=placement)
        config = RetargetConfig(reachability=FAST.reachability, alignment=alignment)
        run_retarget(ingest["root"] / "h1", ingest["cal"], tmp_path / placement, config)
        runs[placement] = _read(tmp_path / placement)
    (wrist, _), (moved, facts) = runs["wrist"], runs["grasp_centre"]
    R = Rotation.from_quat(np.array(wrist.column("wrist_quat_xyzw").to_pylist())).as_matrix()
    p0 = np.array(wrist.column("wrist_position").to_pylist())
    p1 = np.array(moved.column("wrist_position").to_pylist())
    offset = np.array(facts["hand_base_placement"]["offset_m"])
    np.testing.assert_allclose(p1, p0 + R @ offset, atol=1e-12)
    # the fixture's operator has the reference hand: the centres differ 4.3 cm along the fingers
    assert facts["hand_base_placement"]["palm_length_m"] == pytest.approx(REFERENCE_PALM_LENGTH_M, abs=1e-4)
    np.testing.assert_allclose(offset, [-0.009, 0.008, -0.043], atol=5e-4)
    for name in ("wrist_quat_xyzw", "hand_joints", "retarget_residual"):
        assert moved.column(name).to_pylist() == wrist.column(name).to_pylist()
    np.testing.assert_allclose(grasp_centre_offset(np.zeros((0, 21, 3)), 0.5), 0.5 * offset, atol=5e-4)
