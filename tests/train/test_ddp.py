"""Data-parallel training under torchrun (gloo, 2 CPU processes) equals one process with the same
global batch, up to float rounding (the gradient mean is summed in another order)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from motiontrans.dataset.loader import LoaderConfig
from motiontrans.policy.checkpoint import EMA_WEIGHTS_FILE, METADATA_FILE, WEIGHTS_FILE, load_tensors
from motiontrans.policy.policy import build_model
from tests.train.test_train import QUICK, ROOT, _params

# Adam divides by the root of the running squared gradient, so rounding-level gradient differences
# can move a weight by up to about lr per step; after 6 steps at lr 5e-4 that bounds the difference.
TOLERANCE = 6 * 5e-4


def _command(*launcher: str, dataset: Path, out: Path, params: Path) -> list[str]:
    return [
        sys.executable, *launcher, "-m", "commands.cli", "train", "--dataset", str(dataset),
        "--out", str(out), "--state", str(out.with_suffix(".state")), "--params", str(params),
        "--no-progress",
    ]  # fmt: skip


@pytest.mark.slow
def test_two_gloo_processes_train_like_one(colour_shards: Path, tmp_path: Path) -> None:
    config = replace(QUICK, steps=6, batch_size=4, checkpoint_every=3, num_workers=1)
    params = _params(tmp_path / "params.yaml", config)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    single = subprocess.run(
        _command(dataset=colour_shards, out=tmp_path / "one", params=params),
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert single.returncode == 0, single.stderr[-2000:]
    torchrun = ("-m", "torch.distributed.run", "--standalone", "--nproc-per-node=2")
    ddp = subprocess.run(
        _command(*torchrun, dataset=colour_shards, out=tmp_path / "two", params=params),
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert ddp.returncode == 0, ddp.stderr[-3000:]
    assert ddp.stdout.count("train: 6 steps") == 2  # every rank reports; rank 0 alone wrote
    assert not (tmp_path / "two.state").exists()
    for name in (WEIGHTS_FILE, EMA_WEIGHTS_FILE):
        one, two = load_tensors(tmp_path / "one" / name), load_tensors(tmp_path / "two" / name)
        assert one.keys() == two.keys()
        worst = max(float((one[k].double() - two[k].double()).abs().max()) for k in one)
        assert worst < TOLERANCE, f"{name}: largest difference {worst}"
    # training moved the weights far more than the ranks' difference (else the check says nothing)
    torch.manual_seed(config.seed)
    init = build_model(config.policy, LoaderConfig(), n_tasks=2).state_dict()
    one, two = load_tensors(tmp_path / "one" / WEIGHTS_FILE), load_tensors(tmp_path / "two" / WEIGHTS_FILE)
    moved = max(float((one[k].double() - init[k].double()).abs().max()) for k in one)
    apart = max(float((one[k].double() - two[k].double()).abs().max()) for k in one)
    assert moved > 10 * apart, (moved, apart)
    metas = [json.loads((tmp_path / run / METADATA_FILE).read_text()) for run in ("one", "two")]
    losses = [meta["training"].pop("final_loss") for meta in metas]
    assert metas[0] == metas[1] and abs(losses[0] - losses[1]) < 1e-6
