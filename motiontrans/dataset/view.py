"""The training view of the shards under one loader config (the ``loader`` params section).

It runs the loader's low-dimensional path over every sample and records what the paper's data
ablations change: the normalised action distributions of human and robot samples, how far apart
they are (the "embodiment gap", in pooled standard deviations), and how the cotraining weights
split between the sources. ``dvc exp run -S loader.pose=absolute`` (or ``loader.stats_scope``,
``prepare.human_slowdown``, ``loader.tasks``...) then shows its effect in ``dvc exp show`` before
any policy is trained.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from motiontrans.dataset.loader import LoaderConfig, ShardDataset
from motiontrans.dataset.schema import EMBODIMENTS, HAND_SLICE, POSITION_SLICE, ROT6D_SLICE, STATE_NAMES
from motiontrans.io import atomic_dir, write_json_atomic

GROUPS = {"position": POSITION_SLICE, "rot6d": ROT6D_SLICE, "hand": HAND_SLICE}
BATCH = 4096


def _collect(dataset: ShardDataset) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Valid (non-padded) action steps with their embodiment, and per-sample embodiment + weight."""
    actions, action_emb, sample_emb, weights = [], [], [], []
    for start in range(0, len(dataset), BATCH):
        batch = dataset.get_lowdim(np.arange(start, min(start + BATCH, len(dataset))))
        valid = ~batch["action_is_pad"]
        actions.append(batch["action"][valid])
        action_emb.append(np.repeat(batch["embodiment"], valid.sum(axis=1)))
        sample_emb.append(batch["embodiment"])
        weights.append(batch["weight"])
    return (
        np.concatenate(actions),
        np.concatenate(action_emb),
        np.concatenate(sample_emb),
        np.concatenate(weights),
    )


def embodiment_gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per dimension |mean_a - mean_b| / pooled std (0 where both are constant)."""
    pooled = np.sqrt((a.var(axis=0) + b.var(axis=0)) / 2.0)
    gap = np.abs(a.mean(axis=0) - b.mean(axis=0))
    return np.divide(gap, pooled, out=np.zeros_like(gap), where=pooled > 1e-12)


def summarise(dataset: ShardDataset) -> tuple[dict[str, Any], np.ndarray, np.ndarray]:
    actions, action_emb, sample_emb, weights = _collect(dataset)
    metrics: dict[str, Any] = {
        "samples": len(dataset),
        "cotrain_alpha": round(float(dataset.cotrain_alpha), 6),
        "pose": dataset.config.pose,
        "normalizer": dataset.config.normalizer,
        "stats_scope": dataset.config.stats_scope,
    }
    for code, name in enumerate(EMBODIMENTS):
        mask = sample_emb == code
        metrics[f"{name}_samples"] = int(mask.sum())
        metrics[f"{name}_weight_share"] = round(float(weights[mask].sum() / max(weights.sum(), 1e-12)), 6)
        acts = actions[action_emb == code]
        if len(acts):
            metrics[f"{name}_action_mean"] = dict(
                zip(STATE_NAMES, np.round(acts.mean(0), 5).tolist(), strict=True)
            )
            metrics[f"{name}_action_std"] = dict(
                zip(STATE_NAMES, np.round(acts.std(0), 5).tolist(), strict=True)
            )
    human, robot = actions[action_emb == 0], actions[action_emb == 1]
    if len(human) and len(robot):
        gap = embodiment_gap(human, robot)
        metrics["embodiment_gap"] = {g: round(float(gap[s].mean()), 5) for g, s in GROUPS.items()}
        metrics["embodiment_gap"]["all"] = round(float(gap.mean()), 5)
    return metrics, human, robot


def action_distributions(human: np.ndarray, robot: np.ndarray) -> dict[str, Any]:
    """Per-dimension mean and std of the normalised actions of each source."""
    out: dict[str, Any] = {}
    for name, acts in (("human", human), ("robot", robot)):
        if len(acts):
            out[name] = {
                "mean": dict(zip(STATE_NAMES, np.round(acts.mean(0), 5).tolist(), strict=True)),
                "std": dict(zip(STATE_NAMES, np.round(acts.std(0), 5).tolist(), strict=True)),
            }
    return out


def _plot(human: np.ndarray, robot: np.ndarray, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dims = [0, 1, 2, 9, 12]  # x, y, z, pinky, thumb_bend
    fig, axes = plt.subplots(1, len(dims), figsize=(3 * len(dims), 2.8))
    for ax, d in zip(axes, dims, strict=True):
        values = [v[:, d] for v in (human, robot) if len(v)]
        lo, hi = (min(v.min() for v in values), max(v.max() for v in values)) if values else (0, 1)
        for data, name, color in ((human, "human", "#d9822b"), (robot, "robot", "#2b6cd9")):
            if len(data):
                ax.hist(
                    data[:, d],
                    bins=40,
                    range=(lo, hi + 1e-9),
                    alpha=0.55,
                    density=True,
                    color=color,
                    label=name,
                )
        ax.set_title(STATE_NAMES[d])
    axes[0].legend()
    fig.suptitle(title)
    fig.savefig(path, dpi=100, metadata={"Software": None}, bbox_inches="tight")
    plt.close(fig)


def build_view(dataset_dir: Path, out_dir: Path, config: LoaderConfig) -> dict[str, Any]:
    """Write ``metrics.json`` (the figures ``dvc exp show`` compares), ``actions.json`` (per-dimension
    action statistics) and ``actions.png`` (normalised actions, human vs robot) atomically."""
    metrics, human, robot = summarise(ShardDataset(dataset_dir, config))
    with atomic_dir(out_dir) as tmp:
        write_json_atomic(tmp / "metrics.json", metrics)
        write_json_atomic(tmp / "actions.json", action_distributions(human, robot))
        title = f"normalised actions ({config.pose} pose, {config.normalizer}, {config.stats_scope} stats)"
        _plot(human, robot, tmp / "actions.png", title)
    return metrics
