"""Few-shot finetuning: from the pretrained weights (or from scratch), with its normalisers."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from motiontrans.dataset.loader import LoaderConfig
from motiontrans.dataset.schema import STATS_FILE
from motiontrans.errors import ConfigError, SessionError
from motiontrans.policy.checkpoint import EMA_WEIGHTS_FILE, METADATA_FILE, WEIGHTS_FILE, load_tensors
from motiontrans.policy.policy import Policy
from motiontrans.train.finetune import FinetuneConfig, finetune, plan_finetune
from motiontrans.train.loop import train
from tests.policy.conftest import SMALL
from tests.train.test_train import QUICK

FEW = FinetuneConfig(tasks=("place_box",), shots=1, steps=2, batch_size=4, warmup_steps=1, checkpoint_every=1)


@pytest.fixture
def pretrained(colour_shards: Path, tmp_path: Path) -> Path:
    out = tmp_path / "pretrained"
    train(colour_shards, out, QUICK, LoaderConfig(), SMALL.transform(), tmp_path / "p.state", progress=False)
    return out


def _max_change(a: Path, b: Path) -> float:
    before, after = load_tensors(a / EMA_WEIGHTS_FILE), load_tensors(b / WEIGHTS_FILE)
    return max(float((before[k].float() - after[k].float()).abs().max()) for k in before)


def test_finetune_starts_from_the_pretrained_weights_and_keeps_its_normalisers(
    pretrained: Path, colour_shards: Path, tmp_path: Path
) -> None:
    warm = finetune(pretrained, colour_shards, tmp_path / "warm", FEW, tmp_path / "w.state", progress=False)
    scratch_config = replace(FEW, from_scratch=True, seed=1)  # seed 0 would redraw the pretrained init
    scratch = finetune(
        pretrained, colour_shards, tmp_path / "scratch", scratch_config, tmp_path / "s.state", progress=False
    )
    assert warm is not None and scratch is not None
    # two steps at lr 1e-4 stay next to the pretrained weights; a random init does not
    assert _max_change(pretrained, tmp_path / "warm") < 0.01 < _max_change(pretrained, tmp_path / "scratch")
    before = json.loads((pretrained / METADATA_FILE).read_text())
    for name in ("warm", "scratch"):
        meta = json.loads((tmp_path / name / METADATA_FILE).read_text())
        assert meta["normalizers"] == before["normalizers"] and meta["tasks"] == before["tasks"]
        assert meta["dataset"]["episodes"] == 1  # the one robot demo of place_box
        assert meta["loader"]["embodiments"] == ["robot"] and meta["loader"]["episodes_per_task"] == 1
        assert meta["training"]["train"]["lr"] == 1e-4
    assert json.loads((tmp_path / "scratch" / METADATA_FILE).read_text())["finetune"]["from_scratch"] is True
    Policy.from_checkpoint(tmp_path / "warm", dataset=colour_shards)


def test_finetune_rejects_what_it_cannot_run(pretrained: Path, colour_shards: Path, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"place_box \(1\)"):
        finetune(pretrained, colour_shards, tmp_path / "x", replace(FEW, shots=5), tmp_path / "x.state")
    with pytest.raises(ConfigError, match="not in the vocabulary"):
        plan_finetune(pretrained, colour_shards, replace(FEW, tasks=("fold_towel",)))
    with pytest.raises(ConfigError, match="at least one task"):
        FinetuneConfig()
    other = tmp_path / "other_shards"
    shutil.copytree(colour_shards, other)
    with (other / STATS_FILE).open("a") as f:
        f.write(" ")  # other bytes: another dataset as far as the checkpoint can tell
    with pytest.raises(SessionError, match="trained on dataset"):
        plan_finetune(pretrained, other, FEW)


def test_a_finetune_resumes_to_the_same_weights(
    pretrained: Path, colour_shards: Path, tmp_path: Path
) -> None:
    config = replace(FEW, steps=3)
    finetune(pretrained, colour_shards, tmp_path / "whole", config, tmp_path / "a", progress=False)
    assert (
        finetune(
            pretrained, colour_shards, tmp_path / "cut", config, tmp_path / "b", stop_after=1, progress=False
        )
        is None
    )
    done = finetune(pretrained, colour_shards, tmp_path / "cut", config, tmp_path / "b", progress=False)
    assert done is not None and done.resumed_from == 1
    a, b = load_tensors(tmp_path / "whole" / WEIGHTS_FILE), load_tensors(tmp_path / "cut" / WEIGHTS_FILE)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_finetuning_takes_the_demos_that_pretraining_held_out(colour_shards: Path, tmp_path: Path) -> None:
    held_out = LoaderConfig(exclude_robot_tasks=("place_box",))
    out = tmp_path / "zero_shot"
    train(colour_shards, out, QUICK, held_out, SMALL.transform(), tmp_path / "z.state", progress=False)
    assert json.loads((out / METADATA_FILE).read_text())["loader"]["exclude_robot_tasks"] == ["place_box"]
    plan = plan_finetune(out, colour_shards, FEW)
    assert plan.loader.exclude_robot_tasks == () and plan.loader.tasks == ("place_box",)
