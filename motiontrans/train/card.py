"""The model card (Markdown) written beside the weights: data, params, steps, losses, pretrained,
and the open-loop validation figures beside the hold-the-pose baseline."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import numpy as np

from motiontrans.dataset.loader import ShardDataset
from motiontrans.dataset.schema import EMBODIMENTS


def _finetune_lines(meta: dict[str, Any]) -> list[str]:
    if "finetune" not in meta:
        return []
    ft = meta["finetune"]
    start = "from scratch (baseline)" if ft["from_scratch"] else f"from `{ft['from']}`"
    params = ft["finetune"]
    return [
        f"- few-shot finetuning {start} (weights sha256 `{ft['from_weights_sha256'][:16]}`): "
        f"{params['shots']} robot demos of {', '.join(params['tasks'])}"
    ]


_FIGURES = (  # (key, label, format); each error beside its hold_ baseline
    ("loss", "loss", "{:.4f}"),
    ("position_mm", "wrist position error (mm)", "{:.1f}"),
    ("rotation_deg", "wrist rotation error (deg)", "{:.2f}"),
    ("hand_rad", "hand joint error (rad)", "{:.3f}"),
    ("image_shuffle_ratio", "image-shuffle ratio (shuffled / unshuffled position error)", "{:.2f}"),
)


def _figure(row: dict[str, Any], key: str, fmt: str) -> str:
    value = row.get(key)
    return "n/a" if value is None else fmt.format(value)


def _validation_lines(meta: dict[str, Any]) -> list[str]:
    val = meta.get("validation")
    if val is None:
        return []
    if "off" in val:
        return ["## Validation", f"- {val['off']}", ""]
    final, best = val["final"], val["best"]
    lines = [
        "## Validation (open loop, held-out episodes)",
        f"- {val['samples']} samples of held-out episodes {', '.join(map(str, val['episodes']))}, every "
        f"{val['every']} steps and at the end; EMA weights, DDIM-sampled chunks against the labels",
        f"- `ema.safetensors` holds the EMA weights after {best['step'] + 1} steps ({val['criterion']})",
        "",
        f"| figure | final (after {final['step'] + 1} steps) | best (after {best['step'] + 1} steps) "
        "| hold the current pose |",
        "| --- | --- | --- | --- |",
    ]
    for key, label, fmt in _FIGURES:
        hold = _figure(final, f"hold_{key}", fmt) if f"hold_{key}" in final else "-"
        lines.append(f"| {label} | {_figure(final, key, fmt)} | {_figure(best, key, fmt)} | {hold} |")
    lines.append("")
    position, hold_position = best.get("position_mm"), best.get("hold_position_mm")
    if position is None or hold_position is None or not position < hold_position:
        lines += [
            f"**Not better than holding still**: the best chunk position error "
            f"({_figure(best, 'position_mm', '{:.1f}')} mm) is not below the hold-the-current-pose "
            f"baseline ({_figure(best, 'hold_position_mm', '{:.1f}')} mm) on the held-out episodes.",
            "",
        ]
    return lines


def model_card(name: str, meta: dict[str, Any], dataset: ShardDataset, losses: Sequence[float]) -> str:
    """Deterministic for a given run (no timings: they live in metrics.json)."""
    training = meta["training"]
    counts = {e: int(np.sum(dataset.sample_embodiment == i)) for i, e in enumerate(EMBODIMENTS)}
    quarter = max(1, len(losses) // 4)
    policy, train, image = meta["policy"], training["train"], meta["image_transform"]
    size = policy["image_size"]
    lines = [
        f"# Policy `{name}`",
        "",
        "Multi-task Diffusion Policy (MotionTrans recipe): image encoder + proprio MLP + task embedding,",
        "FiLM 1-D U-Net over the action chunk, epsilon prediction, EMA weights in `ema.safetensors`",
        "(with validation: those of the best validated step).",
        "",
        "## Data",
        f"- shards: fingerprint `{meta['dataset']['fingerprint'][:16]}`, dataset format "
        f"v{meta['dataset']['format_version']}",
        f"- samples: {len(dataset)} ({counts['human']} human, {counts['robot']} robot) from "
        f"{len(dataset.selected_episodes)} episodes; cotraining a = {dataset.cotrain_alpha:.3f} "
        f"({dataset.config.cotrain_weighting})",
        f"- tasks ({len(meta['tasks'])}): {', '.join(meta['tasks'])}",
        "",
        "## Model",
        f"- encoder: `{meta['encoder']}`, pretrained: {'true' if meta['pretrained'] else 'false'}",
        f"- image: shards {image['out_width']}x{image['out_height']} -> {size}x{size} "
        f"(crop {policy['crop_ratio']})",
        f"- U-Net down dims {meta['policy']['down_dims']}, {meta['policy']['train_timesteps']} train / "
        f"{meta['policy']['inference_steps']} DDIM steps",
        "",
        "## Training",
        *_finetune_lines(meta),
        f"- steps: {training['steps']}, batch {train['batch_size']}, lr {train['lr']} "
        f"(encoder x{train['encoder_lr_scale'] if meta.get('pretrained') else 1.0}), seed {training['seed']}",
        f"- loss: first quarter {np.mean(losses[:quarter]):.4f}, "
        f"last quarter {np.mean(losses[-quarter:]):.4f}, final (last 10%) {training['final_loss']:.4f}",
        "",
        *_validation_lines(meta),
        "## Params",
        "```json",
        json.dumps(
            {"policy": meta["policy"], "loader": meta["loader"], "train": training["train"]},
            indent=2,
            sort_keys=True,
        ),
        "```",
        "",
    ]
    return "\n".join(lines)
