"""The synth stage: campaign layout, mount grouping, determinism, CLI, preview, abandoned takes."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from motiontrans.errors import ConfigError
from motiontrans.human.hand import (
    ADULT_HAND_LENGTH_M,
    ADULT_HAND_LENGTH_SD_M,
    hand_forward,
    operator_hand_length,
    skeleton_of_length,
)
from motiontrans.recording import read_session, validate_file
from motiontrans.sim.calibration_session import truth_path
from motiontrans.sim.synth import (
    MANIFEST_NAME,
    SynthConfig,
    group_operator,
    operator_hand_lengths,
    plan_sessions,
    synth,
)

TINY = {"width": 96, "height": 54, "calibration_frames": 2}


def _files(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    config = SynthConfig(
        tasks=("press_mouse", "press_stapler"), episodes=3, takes_per_mount=2, seed=5, **TINY
    )
    out = tmp_path_factory.mktemp("synth_a")
    result = synth(config, out, preview=out / "preview.png")
    return config, out, result


def test_every_written_session_validates(campaign) -> None:
    config, out, _ = campaign
    mcaps = sorted(out.glob("*.mcap"))
    assert len(mcaps) == plan_sessions(config) == 3 + 3 + 2
    for path in mcaps:
        assert validate_file(path).ok, path
        assert truth_path(path).exists()


def test_human_takes_are_grouped_under_a_mount_and_its_calibration(campaign) -> None:
    _, out, result = campaign
    takes = [s for s in result.sessions if s.kind == "human"]
    assert [s.calibration_session_id for s in takes] == [
        "press_stapler-c00",
        "press_stapler-c00",
        "press_stapler-c01",
    ]
    truths = [json.loads(truth_path(s.path).read_text()) for s in takes]
    calib = {
        c: json.loads(truth_path(out / f"{c}.mcap").read_text())
        for c in ("press_stapler-c00", "press_stapler-c01")
    }
    for s, truth in zip(takes, truths, strict=True):
        assert read_session(s.path).meta.calibration_session_id == s.calibration_session_id
        np.testing.assert_allclose(
            truth["vr_to_camera"], calib[s.calibration_session_id]["vr_to_camera"], atol=1e-12
        )
    assert not np.allclose(
        calib["press_stapler-c00"]["vr_to_camera"], calib["press_stapler-c01"]["vr_to_camera"]
    )
    # a new viewpoint for every take
    heads = [np.asarray(t["frames"]["T_vr_headset"][0]) for t in truths]
    assert np.linalg.norm(heads[0][:3, 3] - heads[1][:3, 3]) > 0.005


def test_manifest_and_preview(campaign) -> None:
    _, out, result = campaign
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert manifest["counts"] == {"robot": 3, "human": 3, "calibration": 2, "abandoned": 0}
    assert [s["session_id"] for s in manifest["sessions"]] == sorted(s.session_id for s in result.sessions)
    assert manifest["tasks"]["press_mouse"]["success_rate"] == 1.0
    sheet = cv2.imread(str(out / "preview.png"))
    assert sheet is not None and sheet.shape == (180, 640, 3)


def test_same_seed_gives_identical_files_with_any_worker_count(campaign, tmp_path) -> None:
    config, out, _ = campaign
    again = tmp_path / "again"
    synth(dataclasses.replace(config, workers=2), again, preview=again / "preview.png")
    assert _files(again) == _files(out)


def test_other_seed_gives_other_sessions(campaign, tmp_path) -> None:
    _, out, _ = campaign
    other = tmp_path / "other"
    synth(SynthConfig(tasks=("press_mouse",), episodes=1, seed=6, **TINY), other)
    assert (other / "press_mouse-r0000.mcap").read_bytes() != (out / "press_mouse-r0000.mcap").read_bytes()


def test_abandoned_takes_carry_the_event(tmp_path) -> None:
    result = synth(SynthConfig(tasks=("press_mouse",), episodes=1, abandon_share=1.0, **TINY), tmp_path)
    (summary,) = result.sessions
    assert summary.abandoned
    session = read_session(summary.path, strict=False)
    assert "abandon" in [e.type for e in session.events]
    assert validate_file(summary.path).code == "abandoned"


def test_config_is_checked() -> None:
    with pytest.raises(ConfigError, match="unknown task"):
        SynthConfig(tasks=("juggle_oranges",))
    with pytest.raises(ConfigError, match="unknown scene"):
        SynthConfig(scene="moon")
    with pytest.raises(ConfigError):
        SynthConfig(episodes=-1)


def test_cli_with_params_and_overrides(tmp_path) -> None:
    from commands.cli import app

    params = tmp_path / "params.yaml"
    params.write_text(
        yaml.safe_dump(
            {"synth": {"tasks": ["flip_down_bottle"], "episodes": 1, "seed": 2, "calibration_frames": 2}}
        )
    )
    out = tmp_path / "out"
    res = CliRunner().invoke(
        app,
        [
            "synth",
            "--out",
            str(out),
            "--params",
            str(params),
            "--size",
            "96x54",
            "--scene",
            "white_lab",
            "--preview",
            str(tmp_path / "p.png"),
            "-q",
        ],
    )
    assert res.exit_code == 0, res.output
    (path,) = sorted(out.glob("*.mcap"))
    session = read_session(path)
    assert path.name == "flip_down_bottle-r0000.mcap" and session.meta.scene == "white_lab"
    assert (session.calibration.width, session.calibration.height) == (96, 54)
    assert (tmp_path / "p.png").exists()
    bad = CliRunner().invoke(app, ["synth", "--out", str(out), "--tasks", "nope"])
    assert bad.exit_code == 2 and "unknown task" in bad.output


def test_human_takes_carry_their_operators_hand(campaign) -> None:
    # press_stapler: 3 takes in 2 mount groups; each group's operator and hand length are recorded
    # (meta + truth) and the avatar's joints have that hand's bone lengths.
    config, out, _ = campaign
    lengths = operator_hand_lengths(config)
    assert lengths == operator_hand_lengths(config)  # deterministic per (seed, operator)
    assert len(set(lengths.values())) == config.operators
    lo, hi = (
        config.hand_length_m - 2 * config.hand_length_sd_m,
        config.hand_length_m + 2 * config.hand_length_sd_m,
    )
    assert all(lo <= v <= hi for v in lengths.values())
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert manifest["operators"] == {n: {"hand_length_m": v} for n, v in lengths.items()}
    for index in range(3):
        sid = f"press_stapler-h{index:04d}"
        operator = group_operator(config, "press_stapler", index // config.takes_per_mount)
        truth = json.loads(truth_path(out / f"{sid}.mcap").read_text())
        assert truth["operator"] == operator and truth["hand_length_m"] == pytest.approx(lengths[operator])
        session = read_session(out / f"{sid}.mcap")
        assert session.meta.operator == operator
        # A tracked sample: the recorded joints are the true ones (this hand size) plus mm of jitter.
        k = truth["frames"]["tracked"].index(True)
        angles, T = np.asarray(truth["frames"]["angles"][k]), np.asarray(truth["frames"]["T_vr_wrist"][k])
        expected = hand_forward(angles, T, skeleton=skeleton_of_length(lengths[operator])).positions
        assert np.abs(session.hands["right"].positions[k] - expected).max() < 0.012


def test_operator_hand_length_distribution() -> None:
    rng_lengths = [operator_hand_length(np.random.default_rng(s)) for s in range(2000)]
    assert np.mean(rng_lengths) == pytest.approx(ADULT_HAND_LENGTH_M, abs=0.001)
    assert min(rng_lengths) >= ADULT_HAND_LENGTH_M - 2 * ADULT_HAND_LENGTH_SD_M - 1e-12
    assert operator_hand_length(np.random.default_rng(0), 0.19, 0.0) == 0.19
    with pytest.raises(ConfigError, match="hand_length"):
        SynthConfig(hand_length_m=0.12)


def test_robot_demos_of_a_human_task_leave_its_human_takes_unchanged(tmp_path) -> None:
    from motiontrans.config import to_mapping

    base = SynthConfig(tasks=("press_stapler",), episodes=1, **TINY)
    with_demos = SynthConfig(tasks=("press_stapler",), episodes=1, robot_demos={"press_stapler": 1}, **TINY)
    synth(base, tmp_path / "plain")
    demos = synth(with_demos, tmp_path / "demos")
    assert [(s.session_id, s.kind) for s in demos.sessions] == [
        ("press_stapler-h0000", "human"),
        ("press_stapler-r0000", "robot"),
    ]
    assert plan_sessions(with_demos) == len(list((tmp_path / "demos").glob("*.mcap"))) == 3
    assert read_session(tmp_path / "demos" / "press_stapler-r0000.mcap").meta.session_kind == "robot"
    for name in ("press_stapler-h0000.mcap", "press_stapler-c00.mcap"):
        assert (tmp_path / "plain" / name).read_bytes() == (tmp_path / "demos" / name).read_bytes()
    manifest = json.loads((tmp_path / "demos" / MANIFEST_NAME).read_text())
    assert manifest["tasks"]["press_stapler/robot_demos"]["sessions"] == 1
    assert "robot_demos" not in to_mapping(base)  # the default manifest stays byte-identical
    assert "robot_demos" not in json.loads((tmp_path / "plain" / MANIFEST_NAME).read_text())["config"]
    with pytest.raises(ConfigError, match="robot_demos: press_mouse not among the human tasks"):
        SynthConfig(tasks=("press_mouse",), robot_demos={"press_mouse": 1})


def test_robot_episodes_sets_the_robot_tasks_count_only() -> None:
    config = SynthConfig(tasks=("press_stapler", "bread_pad", "push_cube"), episodes=3, robot_episodes=7)
    assert [config.episodes_of(t) for t in config.tasks] == [3, 7, 7]
    # 3 takes + 1 calibration session (takes_per_mount 5) + 2 robot tasks x 7
    assert plan_sessions(config) == 3 + 1 + 14
    assert SynthConfig(tasks=("bread_pad",), episodes=3).episodes_of("bread_pad") == 3
    with pytest.raises(ConfigError, match="robot_episodes"):
        SynthConfig(tasks=("bread_pad",), robot_episodes=-1)
