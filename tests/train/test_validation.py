"""Open-loop validation during training: the figures, the hold baseline, the best checkpoint,
gradient clipping, and resume determinism with validation on."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from diffusers.training_utils import EMAModel

from motiontrans.dataset.loader import LoaderConfig, ShardDataset, validation_split
from motiontrans.dataset.poses import relative_states, state_from_pose
from motiontrans.geometry import pose_matrix
from motiontrans.policy.checkpoint import (
    CARD_FILE,
    EMA_WEIGHTS_FILE,
    METADATA_FILE,
    METRICS_FILE,
    WEIGHTS_FILE,
)
from motiontrans.policy.policy import Policy, build_model
from motiontrans.train.card import _validation_lines
from motiontrans.train.finetune import FinetuneConfig, finetune
from motiontrans.train.loop import VALIDATION_PLOT, train, train_step
from motiontrans.train.validate import FIGURES, chunk_errors, hold_chunk, validate, validation_set
from tests.policy.conftest import SMALL, TINY
from tests.train.test_train import QUICK

# pick_cup and place_box two episodes each (the second held out), wipe_table one (kept).
SESSIONS = (
    ("h-a", "human", "pick_cup", 22),
    ("h-b", "human", "pick_cup", 20),
    ("h-c", "human", "wipe_table", 16),
    ("r-a", "robot", "place_box", 21),
    ("r-b", "robot", "place_box", 18),
)
LOADER = LoaderConfig(validation_episodes_per_task=1)
VALIDATED = replace(QUICK, validate_every=2, validation_samples=8)


@pytest.fixture
def val_shards(make_shards: Callable[..., Path]) -> Path:
    return make_shards(SESSIONS, name="val_shards")


def _rot_z(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])


def test_the_hold_baseline_of_a_known_chunk() -> None:
    """Steps j = 1..4 move (3j, 4j, 0) mm and turn 2j degrees about z relative to the current pose,
    hand joint 0 opens 0.1j rad; step 4 is padding. Holding still is off by the mean of
    5j mm, 2j degrees and 0.1j / 6 rad over j = 1..3: 10 mm, 4 degrees, 0.2 / 6 rad."""
    T_now = pose_matrix([0.4, -0.1, 0.3], [0.1, 0.2, 0.3, 0.927])[None]  # (1, 4, 4)
    hand_now = np.array([[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]])
    steps = np.arange(1, 5)
    T_rel = np.tile(np.eye(4), (4, 1, 1))
    T_rel[:, :3, :3] = [_rot_z(2.0 * j) for j in steps]
    T_rel[:, :3, 3] = np.stack([0.003 * steps, 0.004 * steps, 0 * steps], axis=1)
    T_future = T_now[0] @ T_rel  # (4, 4, 4) absolute
    hand_future = np.repeat(hand_now, 4, axis=0)
    hand_future[:, 0] += 0.1 * steps
    label = relative_states(T_now[0], T_future, hand_future)[None]  # (1, 4, 15)
    is_pad = np.array([[False, False, False, True]])

    hold = hold_chunk("relative", T_now, hand_now, 4)
    identity = np.array([0, 0, 0, 1, 0, 0, 0, 1, 0], dtype=float)
    assert np.allclose(hold[0], np.concatenate([identity, hand_now[0]])[None].repeat(4, axis=0))
    errors = chunk_errors(hold, label, is_pad)
    assert errors.position_mm == pytest.approx(10.0)
    assert errors.rotation_deg == pytest.approx(4.0)
    assert errors.hand_rad == pytest.approx(0.2 / 6)
    # absolute: the current state itself, and the same errors (holding is the same motion)
    hold_abs = hold_chunk("absolute", T_now, hand_now, 4)
    assert np.allclose(hold_abs[0], state_from_pose(T_now[0], hand_now[0])[None].repeat(4, axis=0))
    label_abs = state_from_pose(T_future, hand_future)[None]
    absolute = chunk_errors(hold_abs, label_abs, is_pad)
    assert absolute.position_mm == pytest.approx(10.0) and absolute.rotation_deg == pytest.approx(4.0)
    assert chunk_errors(label, label, is_pad).position_mm == 0.0


def test_grad_clipping_bounds_the_update(colour_dataset: ShardDataset) -> None:
    """Plain SGD at lr 1: the update is the (clipped) gradient, so its norm is the clip norm; the
    norm reported is the one before clipping."""
    batch = colour_dataset.get_batch(np.arange(4))

    def step(clip: float | None) -> tuple[float, float]:
        torch.manual_seed(0)
        model = build_model(TINY, LoaderConfig(), n_tasks=2)
        before = torch.cat([p.detach().flatten().clone() for p in model.parameters()])
        optimizer = torch.optim.SGD(model.parameters(), lr=1.0)
        ema = EMAModel(model.parameters())
        out = train_step(model, optimizer, ema, batch, torch.Generator().manual_seed(3), clip_norm=clip)
        after = torch.cat([p.detach().flatten() for p in model.parameters()])
        return float((after - before).norm()), float(out.grad_norm)

    free_update, free_norm = step(None)
    clipped_update, clipped_norm = step(1e-3)
    assert free_norm > 1e-2 and clipped_norm == free_norm  # the pre-clip norm either way
    assert free_update == pytest.approx(free_norm, rel=1e-4)
    assert clipped_update == pytest.approx(1e-3, rel=1e-3)


def _outputs(folder: Path) -> dict[str, bytes]:
    names = [WEIGHTS_FILE, EMA_WEIGHTS_FILE, METRICS_FILE, VALIDATION_PLOT]
    names += [str(p.relative_to(folder)) for p in sorted((folder / "plots").rglob("*.tsv"))]
    return {name: (folder / name).read_bytes() for name in names}


@pytest.mark.slow
def test_validation_figures_best_checkpoint_and_resume(val_shards: Path, tmp_path: Path) -> None:
    image = SMALL.transform()
    whole = train(val_shards, tmp_path / "whole", VALIDATED, LOADER, image, tmp_path / "s1", progress=False)
    assert whole is not None
    # killed after the checkpoint of step 2 (which holds the validation of step 2), then resumed
    stopped = train(
        val_shards,
        tmp_path / "split",
        VALIDATED,
        LOADER,
        image,
        tmp_path / "s2",
        stop_after=3,
        progress=False,
    )
    assert stopped is None
    split = train(val_shards, tmp_path / "split", VALIDATED, LOADER, image, tmp_path / "s2", progress=False)
    assert split is not None and split.resumed_from == 2
    assert _outputs(tmp_path / "whole") == _outputs(tmp_path / "split")  # byte for byte

    out = tmp_path / "whole"
    metrics = json.loads((out / METRICS_FILE).read_text())
    assert set(FIGURES) <= set(metrics["val"]) and set(FIGURES) <= set(metrics["val"]["best"])
    for name in ("loss", "position_mm", "hold_position_mm", "image_shuffle_ratio", "hand_rad"):
        rows = (out / "plots" / "metrics" / "val" / f"{name}.tsv").read_text().splitlines()[1:]
        assert [int(r.split("\t")[0]) for r in rows] == [1, 3, 5]  # after steps 2, 4, 6
    assert metrics["val"]["hold_position_mm"] > 0 and metrics["val"]["position_mm"] > 0
    grad_rows = (out / "plots" / "metrics" / "train" / "grad_norm.tsv").read_text().splitlines()[1:]
    assert len(grad_rows) == VALIDATED.steps and all(float(r.split("\t")[-1]) > 0 for r in grad_rows)

    meta = json.loads((out / METADATA_FILE).read_text())
    val = meta["validation"]
    assert val["episodes"] == [1, 4] and val["samples"] == 8  # h-b and r-b
    assert meta["dataset"]["episodes"] == 3  # h-a, h-c, r-a train
    best = val["best"]
    assert best["position_mm"] == min(r["position_mm"] for r in (val["final"], best))
    assert val["selected_step"] == best["step"] and best["step"] in (1, 3, 5)
    # ema.safetensors holds the selected step's EMA weights: they score the best row again
    policy = Policy.from_checkpoint(out, dataset=val_shards)
    dataset = ShardDataset(val_shards, LOADER)
    held = validation_split(dataset)
    assert held is not None
    again = validate(policy.model, validation_set(held, 8), torch.device("cpu"), VALIDATED.batch_size)
    for name in FIGURES:
        assert again[name] == pytest.approx(best[name], rel=1e-4, abs=1e-6), name
    card = (out / CARD_FILE).read_text()
    assert "## Validation (open loop, held-out episodes)" in card and "hold the current pose" in card
    assert "**Not better than holding still**" in card  # 6 steps learn nothing

    # finetuning validates the same way: place_box's second robot demo is held out from 1 shot
    few = FinetuneConfig(
        tasks=("place_box",), shots=1, steps=2, batch_size=4, warmup_steps=1, checkpoint_every=1
    )
    tuned = finetune(out, val_shards, tmp_path / "tuned", few, tmp_path / "t.state", progress=False)
    assert tuned is not None
    tuned_meta = json.loads((tmp_path / "tuned" / METADATA_FILE).read_text())
    assert tuned_meta["validation"]["episodes"] == [4] and tuned_meta["dataset"]["episodes"] == 1
    assert (tmp_path / "tuned" / VALIDATION_PLOT).is_file()


def test_without_held_out_episodes_validation_is_off_and_says_why(
    colour_shards: Path, tmp_path: Path
) -> None:
    out = tmp_path / "off"
    train(colour_shards, out, VALIDATED, LOADER, SMALL.transform(), tmp_path / "s", progress=False)
    meta = json.loads((out / METADATA_FILE).read_text())
    assert "no held-out episodes" in meta["validation"]["off"]  # one episode per task: none held out
    assert (out / VALIDATION_PLOT).read_bytes().startswith(b"\x89PNG")
    assert "val" not in json.loads((out / METRICS_FILE).read_text())
    assert "## Validation\n- validation off: no held-out episodes" in (out / CARD_FILE).read_text()


def test_the_card_compares_with_the_hold_baseline() -> None:
    def meta(position: float) -> dict:
        row = {name: 1.0 for name in FIGURES} | {"step": 9, "position_mm": position, "hold_position_mm": 20.0}
        return {
            "validation": {
                "selected_step": 9, "criterion": "lowest val/position_mm", "every": 10, "samples": 64,
                "episodes": [3, 7], "final": row, "best": row,
            }
        }  # fmt: skip

    better = "\n".join(_validation_lines(meta(12.5)))
    assert "| wrist position error (mm) | 12.5 | 12.5 | 20.0 |" in better
    assert "EMA weights after 10 steps" in better and "Not better" not in better
    worse = "\n".join(_validation_lines(meta(20.0)))
    assert "**Not better than holding still**: the best chunk position error (20.0 mm)" in worse


class _ChunkModel(torch.nn.Module):
    """A stand-in policy whose sampled chunk is given (normalised, one row per sample ``index``)."""

    def __init__(self, chunk: torch.Tensor, index: np.ndarray) -> None:
        super().__init__()
        self.chunk, self.index = chunk, index

    def loss(self, batch: dict[str, torch.Tensor], generator: torch.Generator) -> torch.Tensor:
        return torch.zeros(())

    def sample(self, batch: dict[str, torch.Tensor], generator: torch.Generator) -> torch.Tensor:
        rows = [int(np.flatnonzero(self.index == i)[0]) for i in batch["index"].tolist()]
        return self.chunk[rows]


def test_the_label_scores_zero_and_the_hold_chunk_scores_the_baseline(val_shards: Path) -> None:
    dataset = ShardDataset(val_shards, LOADER)
    held = validation_split(dataset)
    assert held is not None
    vset = validation_set(held, 8)
    assert len(vset.indices) == 8 and np.all(vset.shuffle != np.arange(8))  # nobody sees its own image
    assert np.array_equal(vset.indices, validation_set(held, 8).indices)  # fixed, whatever ran before
    embodiment = vset.batch["embodiment"].numpy()
    rows = held.sample_rows[vset.indices]
    hold = hold_chunk("relative", held.T[rows], held.hand[rows], vset.labels.shape[1])
    for chunk, expected in (
        (vset.batch["action"], {"position_mm": 0.0, "rotation_deg": 0.0, "hand_rad": 0.0}),
        (torch.from_numpy(held.action_normalizer.normalize(hold, embodiment)).float(), vset.hold.named()),
    ):
        model = _ChunkModel(chunk, vset.batch["index"].numpy())
        got = validate(model, vset, torch.device("cpu"), batch_size=3)  # type: ignore[arg-type]
        for name, value in expected.items():
            assert got[name] == pytest.approx(value, abs=0.05), name
    assert vset.hold.position_mm > 1.0  # the episodes move: holding still is not free
