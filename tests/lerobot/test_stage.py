"""The export_lerobot stage: its params section (the YAML proposed for params.yaml) and its CLI."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import typer
import yaml
from typer.testing import CliRunner

import stages.export_lerobot as stage
from motiontrans.dataset.loader import LoaderConfig
from motiontrans.lerobot.export import ExportConfig
from stages.common import stage_config

SECTION = """
export_lerobot:                     # the shards as a LeRobotDataset v3.0 folder (exports/dvc.yaml)
  images: jpeg                      # jpeg (the JPEG bytes as they are) | video (AV1 mp4 through PyAV)
  camera: zed_left                  # the image feature is observation.images.zed_left
  robot_type: franka_inspire
  chunks_size: 1000                 # LeRobot's defaults (datasets/utils.py)
  data_files_size_in_mb: 100
  video_files_size_in_mb: 200
  video_crf: 30
  video_gop: 2
  include_franka_q: false           # observation.joints.franka_q (0.0 on human frames) + franka_q_valid
                                    # (import-lerobot needs them; LeRobot feeds observation.* to policies)
"""


def _app() -> typer.Typer:
    app = typer.Typer()  # only this stage: the full CLI would import every stage (torch, mujoco)
    app.callback()(lambda: None)
    stage.register(app)
    return app


def test_the_proposed_params_section_maps_onto_the_config(tmp_path: Path) -> None:
    params = tmp_path / "params.yaml"
    params.write_text(SECTION + "loader:\n  cotrain_alpha: 0.25\n")
    config = stage_config(ExportConfig, params, stage.PARAMS_SECTION, stage.SHARED_SECTIONS)
    assert config == ExportConfig(loader=LoaderConfig(cotrain_alpha=0.25))
    assert set(yaml.safe_load(SECTION)["export_lerobot"]) == set(ExportConfig.__dataclass_fields__) - {
        "loader"
    }


def test_the_stage_command_exports_and_refuses_in_one_line(
    make_shards: Callable[..., Path], tmp_path: Path
) -> None:
    runner = CliRunner()
    out = tmp_path / "lerobot"
    result = runner.invoke(_app(), ["export-lerobot", "--dataset", str(make_shards()), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert result.output.strip() == f"export-lerobot: 5 episodes, 71 frames, 3 tasks, LeRobot v3.0 -> {out}"
    assert json.loads((out / "meta/info.json").read_text())["total_frames"] == 71
    result = runner.invoke(
        _app(), ["export-lerobot", "--dataset", str(tmp_path), "--out", str(tmp_path / "x")]
    )
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [
        f"error: {tmp_path / 'meta/info.json'}: loader.missing: not a shard directory (no meta/info.json)"
    ]


def test_the_franka_q_flag_overrides_the_params(make_shards: Callable[..., Path], tmp_path: Path) -> None:
    runner = CliRunner()
    shards = str(make_shards())
    features = []
    for flag in ("--include-franka-q", "--no-franka-q"):
        out = tmp_path / flag.strip("-")
        result = runner.invoke(_app(), ["export-lerobot", "--dataset", shards, "--out", str(out), flag])
        assert result.exit_code == 0, result.output
        features.append(json.loads((out / "meta/info.json").read_text())["features"])
    assert ("observation.joints.franka_q" in features[0], "franka_q_valid" in features[0]) == (True, True)
    assert ("observation.joints.franka_q" in features[1], "franka_q_valid" in features[1]) == (False, False)
