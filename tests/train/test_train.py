"""Training: a run killed and rerun ends with the same weights as an uninterrupted one."""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest
import yaml

from motiontrans.config import to_mapping
from motiontrans.dataset.loader import LoaderConfig
from motiontrans.policy.checkpoint import (
    CARD_FILE,
    EMA_WEIGHTS_FILE,
    METADATA_FILE,
    METRICS_FILE,
    WEIGHTS_FILE,
)
from motiontrans.policy.policy import Policy
from motiontrans.train.config import TrainConfig
from motiontrans.train.loop import TIMINGS_FILE, train
from motiontrans.train.state import CHECKPOINT_DIR, STATE_FILE
from tests.policy.conftest import SMALL, TINY

ROOT = Path(__file__).resolve().parents[2]
QUICK = TrainConfig(policy=TINY, steps=6, batch_size=4, warmup_steps=2, checkpoint_every=2, num_workers=1)


def _weights(folder: Path) -> tuple[bytes, bytes]:
    return (folder / WEIGHTS_FILE).read_bytes(), (folder / EMA_WEIGHTS_FILE).read_bytes()


def test_lr_warms_up_then_decays() -> None:
    config = TrainConfig(steps=100, warmup_steps=10)
    factors = [config.lr_factor(s) for s in range(100)]
    assert factors[0] == pytest.approx(0.1) and factors[9] == pytest.approx(1.0)
    assert all(a >= b for a, b in itertools.pairwise(factors[10:])) and factors[-1] < 0.01


def test_resume_ends_with_the_same_weights(colour_shards: Path, tmp_path: Path) -> None:
    image = SMALL.transform()
    whole = train(
        colour_shards, tmp_path / "whole", QUICK, LoaderConfig(), image, tmp_path / "s1", progress=False
    )
    assert whole is not None and not (tmp_path / "s1").exists()
    assert (
        train(
            colour_shards,
            tmp_path / "split",
            QUICK,
            LoaderConfig(),
            image,
            tmp_path / "s2",
            stop_after=3,
            progress=False,
        )
        is None
    )
    assert json.loads((tmp_path / "s2" / CHECKPOINT_DIR / STATE_FILE).read_text())["step"] == 2
    split = train(
        colour_shards, tmp_path / "split", QUICK, LoaderConfig(), image, tmp_path / "s2", progress=False
    )
    assert split is not None and split.resumed_from == 2
    assert _weights(tmp_path / "whole") == _weights(tmp_path / "split")
    card_whole = (tmp_path / "whole" / CARD_FILE).read_text().split("\n", 1)[1]
    assert card_whole == (tmp_path / "split" / CARD_FILE).read_text().split("\n", 1)[1]  # name aside
    metrics = json.loads((tmp_path / "split" / METRICS_FILE).read_text())
    assert metrics["train"]["steps"] == QUICK.steps and "speed" not in metrics
    # the DVC outputs hold no wall-clock figure: the same bytes whether the run was split or not
    for name in (METRICS_FILE, *(f"plots/metrics/train/{m}.tsv" for m in ("loss", "lr", "grad_norm"))):
        assert (tmp_path / "whole" / name).read_bytes() == (tmp_path / "split" / name).read_bytes(), name
    tsvs = sorted(p.name for p in (tmp_path / "split" / "plots").rglob("*.tsv"))
    assert tsvs == ["grad_norm.tsv", "loss.tsv", "lr.tsv"]  # validation off: no val/ figures
    timings = json.loads((tmp_path / "split" / TIMINGS_FILE).read_text())
    assert timings["samples_per_s"] > 0 and 0.0 <= timings["data_wait_share"] <= 1.0
    assert timings["timed_steps"] == QUICK.steps - 2 - 1  # resumed at step 2, the first step not timed
    assert split.samples_per_s == timings["samples_per_s"]
    loss_rows = (tmp_path / "split" / "plots" / "metrics" / "train" / "loss.tsv").read_text().splitlines()
    assert [int(r.split("\t")[0]) for r in loss_rows[1:]] == list(range(QUICK.steps))  # no duplicates
    # a state of other params is not resumed
    other = replace(QUICK, seed=1)
    assert (
        train(
            colour_shards,
            tmp_path / "o",
            other,
            LoaderConfig(),
            image,
            tmp_path / "s3",
            stop_after=2,
            progress=False,
        )
        is None
    )
    done = train(colour_shards, tmp_path / "o", QUICK, LoaderConfig(), image, tmp_path / "s3", progress=False)
    assert (
        done is not None
        and done.resumed_from == 0
        and _weights(tmp_path / "o") == _weights(tmp_path / "whole")
    )
    # the trained model loads and acts
    Policy.from_checkpoint(tmp_path / "whole", dataset=colour_shards)
    assert json.loads((tmp_path / "whole" / METADATA_FILE).read_text())["pretrained"] is False


def _params(path: Path, config: TrainConfig) -> Path:
    doc = yaml.safe_load((ROOT / "params.yaml").read_text())
    train_section = to_mapping(config)
    doc["policy"] = train_section.pop("policy")
    doc["train"] = train_section
    doc["prepare"].update(image_width=SMALL.image_width, image_height=SMALL.image_height)
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.slow
def test_kill_9_and_rerun_gives_the_uninterrupted_weights(colour_shards: Path, tmp_path: Path) -> None:
    """Both runs are fresh CLI processes, as a user runs them (no state of this test process)."""
    config = replace(QUICK, steps=40, checkpoint_every=5)
    params = _params(tmp_path / "params.yaml", config)

    def command(out: str, state: str) -> list[str]:
        return [
            sys.executable, "-m", "commands.cli", "train", "--dataset", str(colour_shards),
            "--out", str(tmp_path / out), "--state", str(tmp_path / state), "--params", str(params),
            "--no-progress",
        ]  # fmt: skip

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    whole = subprocess.run(
        command("whole", "s1"), cwd=ROOT, env=env, capture_output=True, text=True, timeout=300
    )
    assert whole.returncode == 0, whole.stderr[-2000:]
    cmd = command("killed", "state")
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    state = tmp_path / "state" / CHECKPOINT_DIR / STATE_FILE
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if state.is_file() and json.loads(state.read_text())["step"] >= 10:
            break
        time.sleep(0.02)
    if proc.poll() is not None:
        pytest.fail(f"the run ended before it was killed: {proc.communicate()[0].decode()[-2000:]}")
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (tmp_path / "killed").exists()
    rerun = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    assert "resumed at step" in rerun.stdout
    assert _weights(tmp_path / "killed") == _weights(tmp_path / "whole")
