"""Open-loop validation during training, on the loader's held-out episodes.

A fixed subset of the held-out samples (``train.validation_samples``, drawn once from
``VALIDATION_SEED``, not from ``train.seed``: every run on the same data and loader params is
scored on the same samples) is scored every ``train.validate_every`` steps and at the end, with the
EMA weights (what ``ema.safetensors`` holds and ``Policy.from_checkpoint`` loads) in a separate
copy of the model in eval mode, so training itself is untouched:

- ``loss``: the training loss (epsilon MSE, cotraining-weighted, padded steps masked) with a fixed
  generator (fixed crops, noise and diffusion steps) and no colour jitter;
- ``position_mm``, ``rotation_deg``, ``hand_rad``: a full DDIM-sampled chunk (``model.sample``, a
  fixed start noise) against the label chunk, both un-normalised into the loader's pose
  representation: the mean over the real (unpadded) steps of the wrist position's euclidean error,
  the geodesic angle between the rot6d-decoded rotations and the mean absolute hand joint error;
- ``hold_*``: the same errors of the chunk that holds the current pose (the current pose in the
  pose representation, i.e. relative to itself: the identity with the current hand joints for
  ``relative``, the current state for ``absolute``). A policy whose chunk is not better than this
  has learnt nothing about where to go;
- ``image_shuffle_ratio``: ``shuffled_position_mm`` (the sampled chunk's position error with the
  images permuted among the validation samples, same start noise) over ``position_mm``. Near 1:
  the policy ignores the camera.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from motiontrans.dataset.loader import ShardDataset
from motiontrans.dataset.poses import POSE_REPRESENTATIONS, PoseInputs
from motiontrans.dataset.schema import HAND_SLICE, POSITION_SLICE, ROT6D_SLICE
from motiontrans.geometry import matrix_from_rot6d
from motiontrans.policy.model import DiffusionPolicy

VALIDATION_SEED = 0
SELECTION_METRIC = "position_mm"  # the best checkpoint has the lowest of this
# The logged figures (dvclive ``val/<name>``), in the order of the card and the plot.
FIGURES = (
    "loss",
    "position_mm",
    "rotation_deg",
    "hand_rad",
    "hold_position_mm",
    "hold_rotation_deg",
    "hold_hand_rad",
    "shuffled_position_mm",
    "image_shuffle_ratio",
)
ERRORS = ("position_mm", "rotation_deg", "hand_rad")  # each beside its hold_ baseline


@dataclass(frozen=True)
class ChunkErrors:
    position_mm: float
    rotation_deg: float
    hand_rad: float

    def named(self, prefix: str = "") -> dict[str, float]:
        return {
            f"{prefix}position_mm": self.position_mm,
            f"{prefix}rotation_deg": self.rotation_deg,
            f"{prefix}hand_rad": self.hand_rad,
        }


def chunk_errors(pred: NDArray, label: NDArray, is_pad: NDArray) -> ChunkErrors:
    """Errors of un-normalised chunks pred, label (B, T, 15) over the steps where ``is_pad`` (B, T)
    is False, pooled over samples and steps (NaN when every step is padding). Positions are in
    metres, reported in mm."""
    keep = ~np.asarray(is_pad, dtype=bool)
    if not keep.any():
        return ChunkErrors(math.nan, math.nan, math.nan)
    pred, label = np.asarray(pred, dtype=np.float64)[keep], np.asarray(label, dtype=np.float64)[keep]
    position = np.linalg.norm(pred[:, POSITION_SLICE] - label[:, POSITION_SLICE], axis=-1)
    r_pred, r_label = matrix_from_rot6d(pred[:, ROT6D_SLICE]), matrix_from_rot6d(label[:, ROT6D_SLICE])
    cos = (np.einsum("nij,nij->n", r_pred, r_label) - 1.0) / 2.0  # trace(R_p^T R_l)
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    hand = np.abs(pred[:, HAND_SLICE] - label[:, HAND_SLICE]).mean(axis=-1)
    return ChunkErrors(float(position.mean() * 1000.0), float(angle.mean()), float(hand.mean()))


def hold_chunk(pose: str, T_current: NDArray, hand_current: NDArray, horizon: int) -> NDArray:
    """The chunk (B, horizon, 15) that stays at the current pose (B, 4, 4) with the current hand
    joints (B, 6), in the pose representation ``pose``: the current pose relative to itself."""
    T_seq = np.repeat(np.asarray(T_current, dtype=np.float64)[:, None], horizon, axis=1)
    hand_seq = np.repeat(np.asarray(hand_current, dtype=np.float64)[:, None], horizon, axis=1)
    inputs = PoseInputs(np.asarray(T_current, dtype=np.float64), T_seq, hand_seq, T_seq, hand_seq)
    return POSE_REPRESENTATIONS.get(pose)(inputs).action


@dataclass
class ValidationSet:
    """The fixed validation samples, their un-normalised labels and the image permutation."""

    dataset: ShardDataset
    indices: NDArray[np.int64]  # sample indices into ``dataset``
    batch: dict[str, torch.Tensor]  # the loader's tensors of those samples (CPU)
    labels: NDArray[np.float64]  # (N, T_A, 15) un-normalised
    hold: ChunkErrors
    shuffle: NDArray[np.int64]  # sample i is shown the images of sample shuffle[i] (never its own)


def validation_set(dataset: ShardDataset, samples: int) -> ValidationSet:
    n = len(dataset)
    rng = np.random.default_rng(VALIDATION_SEED)
    indices = np.sort(rng.choice(n, size=min(samples, n), replace=False)).astype(np.int64)
    batch = {k: v.clone() for k, v in dataset.get_batch(indices).items()}
    embodiment = batch["embodiment"].numpy()
    labels = dataset.action_normalizer.unnormalize(batch["action"].double().numpy(), embodiment)
    rows = dataset.sample_rows[indices]
    horizon = labels.shape[1]
    hold = hold_chunk(dataset.config.pose, dataset.T[rows], dataset.hand[rows], horizon)
    # A random cycle through the samples: no sample keeps its own image, and neighbours in
    # episode order (nearly the same frame) are not what it gets instead.
    order = rng.permutation(len(indices))
    shuffle = np.empty(len(indices), dtype=np.int64)
    shuffle[order] = np.roll(order, -1)
    return ValidationSet(
        dataset, indices, batch, labels, chunk_errors(hold, labels, batch["action_is_pad"].numpy()), shuffle
    )


def _parts(
    batch: Mapping[str, torch.Tensor], size: int, device: torch.device
) -> list[dict[str, torch.Tensor]]:
    n = len(batch["index"])
    return [{k: v[s : s + size].to(device) for k, v in batch.items()} for s in range(0, n, size)]


def _sampled_errors(
    model: DiffusionPolicy, vset: ValidationSet, batch: Mapping[str, torch.Tensor], parts: list[dict]
) -> ChunkErrors:
    generator = torch.Generator().manual_seed(VALIDATION_SEED + 1)  # the same start noise every time
    pred = torch.cat([model.sample(part, generator).cpu() for part in parts]).double().numpy()
    chunk = vset.dataset.action_normalizer.unnormalize(pred, batch["embodiment"].numpy())
    return chunk_errors(chunk, vset.labels, batch["action_is_pad"].numpy())


@torch.no_grad()
def validate(
    model: DiffusionPolicy, vset: ValidationSet, device: torch.device, batch_size: int
) -> dict[str, float]:
    """The figures of the module docstring for ``model`` (in eval mode: call on a copy)."""
    model.eval()
    parts = _parts(vset.batch, batch_size, device)
    generator = torch.Generator().manual_seed(VALIDATION_SEED)
    loss = sum(float(model.loss(part, generator)) * len(part["index"]) for part in parts) / len(vset.indices)
    sampled = _sampled_errors(model, vset, vset.batch, parts)
    shuffled_batch = {
        **vset.batch,
        "image": vset.batch["image"][vset.shuffle],
        "image_is_pad": vset.batch["image_is_pad"][vset.shuffle],
    }
    shuffled = _sampled_errors(model, vset, shuffled_batch, _parts(shuffled_batch, batch_size, device))
    ratio = shuffled.position_mm / sampled.position_mm if sampled.position_mm > 0 else math.nan
    return {
        "loss": loss,
        **sampled.named(),
        **vset.hold.named("hold_"),
        "shuffled_position_mm": shuffled.position_mm,
        "image_shuffle_ratio": ratio,
    }


def _better(value: float, best: float) -> bool:
    return (value < best) or (math.isnan(best) and not math.isnan(value))


@dataclass
class Validator:
    """Validation during one run: the set, a model copy for the EMA weights, the history and the
    best-so-far EMA state (both go into the resume checkpoint)."""

    vset: ValidationSet
    model: DiffusionPolicy
    device: torch.device
    batch_size: int
    history: list[dict[str, float]] = field(default_factory=list)  # {"step": dvclive step, figures}
    best_state: dict[str, torch.Tensor] | None = None

    @classmethod
    def create(
        cls, vset: ValidationSet, model: DiffusionPolicy, device: torch.device, batch_size: int
    ) -> Validator:
        return cls(vset, copy.deepcopy(model), device, batch_size)

    def best(self) -> dict[str, float] | None:
        """The row of the lowest ``SELECTION_METRIC`` (the first of equals)."""
        best: dict[str, float] | None = None
        for row in self.history:
            if best is None or _better(row[SELECTION_METRIC], best[SELECTION_METRIC]):
                best = row
        return best

    def run(self, step: int, ema_state: Mapping[str, torch.Tensor]) -> dict[str, float]:
        """Score the EMA weights ``ema_state`` after dvclive step ``step``; keep them if best."""
        self.model.load_state_dict(dict(ema_state))
        row = {"step": step, **validate(self.model, self.vset, self.device, self.batch_size)}
        best = self.best()
        self.history.append(row)
        if best is None or _better(row[SELECTION_METRIC], best[SELECTION_METRIC]):
            self.best_state = {k: v.detach().to("cpu", copy=True) for k, v in ema_state.items()}
        return row

    def restore(
        self, history: Sequence[Mapping[str, float]], best_state: dict[str, torch.Tensor] | None
    ) -> None:
        # in the order of a fresh row (the state's JSON sorts keys; metrics.json keeps the order)
        self.history = [{"step": row["step"], **{name: row[name] for name in FIGURES}} for row in history]
        self.best_state = best_state

    def summary(self, every: int) -> dict[str, Any]:
        """What goes into metrics.json and the policy's metadata under ``validation``."""
        best = self.best()
        assert best is not None, "summary of a run that never validated"
        dataset = self.vset.dataset
        return {
            "selected_step": int(best["step"]),
            "criterion": f"lowest val/{SELECTION_METRIC}",
            "every": every,
            "samples": len(self.vset.indices),
            "episodes": [int(dataset.episodes["episode_index"][i]) for i in dataset.selected_episodes],
            "final": dict(self.history[-1]),
            "best": dict(best),
        }


def plot_validation(
    history: Sequence[Mapping[str, float]], best_step: int | None, path: Path, note: str = ""
) -> None:
    """The validation curves as a PNG (byte-stable: no timestamp or software tag). No history:
    a figure that says why (``note``), so the stage's output always exists."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not history:
        fig, ax = plt.subplots(figsize=(6, 2), dpi=100)
        ax.axis("off")
        ax.text(0.5, 0.5, note or "no validation", ha="center", va="center", fontsize=9, wrap=True)
        fig.savefig(path, format="png", metadata={"Software": None})
        plt.close(fig)
        return
    panels = (
        ("loss", "val loss (epsilon MSE)"),
        ("position_mm", "wrist position error (mm)"),
        ("rotation_deg", "wrist rotation error (deg)"),
        ("hand_rad", "hand joint error (rad)"),
        ("image_shuffle_ratio", "image-shuffle ratio (shuffled / unshuffled)"),
    )
    fig, grid = plt.subplots(2, 3, figsize=(13, 6.5), dpi=100)
    axes = list(grid.flat)
    steps = [row["step"] for row in history]
    for ax, (key, title) in zip(axes, panels, strict=False):
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("step", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.plot(steps, [row[key] for row in history], marker="o", markersize=3, label="policy (EMA)")
        if f"hold_{key}" in history[0]:
            hold = [row[f"hold_{key}"] for row in history]
            ax.plot(steps, hold, linestyle="--", color="grey", label="hold the current pose")
        if key == "position_mm":
            shuffled = [row["shuffled_position_mm"] for row in history]
            ax.plot(steps, shuffled, linestyle=":", color="tab:red", label="images shuffled")
        if key == "image_shuffle_ratio":
            ax.axhline(1.0, linestyle=":", color="grey", linewidth=1)
        if best_step is not None:
            ax.axvline(best_step, linestyle=":", color="tab:green", linewidth=1, label="selected (ema)")
        ax.legend(fontsize=7)
    axes[-1].axis("off")
    best = next((row for row in history if row["step"] == best_step), None)
    if best is not None:
        lines = [f"selected: step {int(best['step'])}"] + [
            f"{key}: {best[key]:.4g}"
            + (f"  (hold {best[f'hold_{key}']:.4g})" if f"hold_{key}" in best else "")
            for key, _ in panels
        ]
        axes[-1].text(0.0, 1.0, "\n".join(lines), va="top", fontsize=9, family="monospace")
    fig.tight_layout()
    fig.savefig(path, format="png", metadata={"Software": None})
    plt.close(fig)
