"""Named params sets: every key exists in params.yaml, --apply keeps the file's comments and
gives params that the stage configs accept."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml

from motiontrans.config import load_params
from motiontrans.errors import ConfigError
from motiontrans.evaluate.run import EvaluateConfig
from motiontrans.findings.presets import (
    GPU,
    LEARN,
    PRESETS,
    apply_preset,
    apply_preset_file,
    preset_overrides,
    preset_text,
)
from motiontrans.sim.synth import SynthConfig
from motiontrans.train.config import TrainConfig

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", ["learn", "gpu"])
def test_apply_writes_every_key_and_keeps_comments(name: str, tmp_path: Path) -> None:
    params = tmp_path / "params.yaml"
    shutil.copyfile(ROOT / "params.yaml", params)
    before = params.read_text()
    preset = PRESETS.get(name)
    changed = apply_preset_file(params, preset)
    assert changed
    after = params.read_text()
    document = yaml.safe_load(after)
    for key, value in preset_overrides(preset).items():  # a key set twice: its last value
        section, _, field = key.partition(".")
        assert document[section][field] == value
    # comments of untouched lines survive the round trip, nulls stay nulls
    assert "# One section per stage" in after
    assert "pretrained_dir: null" in after
    assert after.count("\n") <= before.count("\n")
    train = load_params(params, "train", TrainConfig, shared=("policy",))
    evaluate = load_params(params, "evaluate", EvaluateConfig)
    synth = load_params(params, "synth", SynthConfig)
    assert train.policy.encoder == dict(preset.run)["policy.encoder"]
    assert evaluate.tasks == tuple(dict(preset.run)["evaluate.tasks"])
    assert synth.episodes == dict(preset.data)["synth.episodes"]
    assert apply_preset_file(params, preset) == []  # applying twice changes nothing


def test_a_key_params_does_not_have_is_an_error() -> None:
    with pytest.raises(ConfigError, match=r"policy\.no_such_key"):
        apply_preset({"policy": {}}, type(LEARN)("x", (), (("policy.no_such_key", 1),), ""))


def test_the_gpu_preset_overrides_the_shared_recipe_and_prints_a_dvc_line() -> None:
    text = preset_text(GPU)
    assert "policy.encoder: dinov2_small" in text
    assert "policy.encoder: keypoint_cnn" not in text  # the later value wins
    assert text.strip().splitlines()[-1].startswith("# dvc exp run -n gpu -S ")
