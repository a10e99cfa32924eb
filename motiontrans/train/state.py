"""The resume checkpoint: everything the loop needs to continue bit for bit after a kill.

::

    <state_dir>/checkpoint/      written atomically (a kill leaves the previous one whole)
        state.json               run key, step, optimizer param groups, EMA counters
        model.safetensors        the weights
        ema.safetensors          the EMA weights (by parameter name)
        optimizer.safetensors    AdamW's per-parameter tensors ("<index>.<name>")
        best.safetensors         the best-so-far EMA weights by validation (only with validation)
    <state_dir>/live/            dvclive's files while training

The run key hashes the train/loader params, the image transform and the dataset fingerprint: a
state of another run is not resumed (it is replaced). Batch order and every random draw are
functions of (seed, step), so no generator state needs saving. The validation history lives in
``extra`` beside the loss history, so a resumed run selects the same best step.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from motiontrans.errors import SessionError
from motiontrans.io import atomic_dir
from motiontrans.policy.checkpoint import load_tensors, save_tensors

STATE_FORMAT_VERSION = 1
CHECKPOINT_DIR = "checkpoint"
LIVE_DIR = "live"
STATE_FILE = "state.json"
MODEL_FILE = "model.safetensors"
EMA_FILE = "ema.safetensors"
OPTIMIZER_FILE = "optimizer.safetensors"
BEST_FILE = "best.safetensors"


@dataclass
class ResumeState:
    step: int  # steps done
    model: dict[str, torch.Tensor]
    ema: dict[str, torch.Tensor]
    ema_counters: dict[str, Any]
    optimizer: dict[str, Any]  # torch optimizer state dict
    extra: dict[str, Any]  # the loop's own bookkeeping (loss and validation history)
    best: dict[str, torch.Tensor] | None = None  # the best EMA weights so far (validation on)


def save_state(state_dir: Path, run_key: str, state: ResumeState) -> None:
    tensors: dict[str, torch.Tensor] = {}
    for index, per_param in state.optimizer["state"].items():
        for name, value in per_param.items():
            tensors[f"{index}.{name}"] = value if torch.is_tensor(value) else torch.tensor(value)
    meta = {
        "format_version": STATE_FORMAT_VERSION,
        "run_key": run_key,
        "step": state.step,
        "param_groups": state.optimizer["param_groups"],
        "ema": state.ema_counters,
        "extra": state.extra,
    }
    with atomic_dir(state_dir / CHECKPOINT_DIR) as tmp:
        save_tensors(tmp / MODEL_FILE, state.model)
        save_tensors(tmp / EMA_FILE, state.ema)
        save_tensors(tmp / OPTIMIZER_FILE, tensors)
        if state.best is not None:
            save_tensors(tmp / BEST_FILE, state.best)
        (tmp / STATE_FILE).write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")


def load_state(state_dir: Path, run_key: str) -> ResumeState | None:
    """The saved state of this run, or None (nothing saved, or a state of another run)."""
    folder = state_dir / CHECKPOINT_DIR
    path = folder / STATE_FILE
    if not path.is_file():
        return None
    try:
        meta = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SessionError(
            path, f"corrupt resume state ({exc}); delete {state_dir} to start over", code="train.state"
        ) from None
    if meta.get("format_version") != STATE_FORMAT_VERSION or meta.get("run_key") != run_key:
        return None
    optimizer_state: dict[int, dict[str, torch.Tensor]] = {}
    for key, value in load_tensors(folder / OPTIMIZER_FILE).items():
        index, name = key.split(".", 1)
        optimizer_state.setdefault(int(index), {})[name] = value
    return ResumeState(
        step=int(meta["step"]),
        model=load_tensors(folder / MODEL_FILE),
        ema=load_tensors(folder / EMA_FILE),
        ema_counters=meta["ema"],
        optimizer={"state": optimizer_state, "param_groups": meta["param_groups"]},
        extra=meta["extra"],
        best=load_tensors(folder / BEST_FILE) if (folder / BEST_FILE).is_file() else None,
    )


def default_state_dir(out_dir: Path) -> Path:
    """Where a run writing ``out_dir`` keeps its resume state unless told: ``<out>.state`` beside it."""
    return out_dir.parent / f"{out_dir.name}.state"
