"""``Policy.from_checkpoint(dir).act(obs)``: a run-time observation in, the absolute chunk out.

The model, the loader's transform state and the checkpoint metadata are tied together here; the
training stage writes checkpoints with :func:`policy_metadata` and the same layout.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from motiontrans.config import from_mapping, to_mapping
from motiontrans.dataset.images import ImageTransform
from motiontrans.dataset.loader import LoaderConfig, ShardDataset
from motiontrans.dataset.schema import DATASET_FORMAT_VERSION, EMBODIMENTS
from motiontrans.errors import ConfigError, SessionError
from motiontrans.policy.checkpoint import (
    EMA_WEIGHTS_FILE,
    METADATA_FILE,
    POLICY_FORMAT_NAME,
    POLICY_FORMAT_VERSION,
    WEIGHTS_FILE,
    check_dataset,
    dataset_fingerprint,
    load_state_into,
    read_metadata,
)
from motiontrans.policy.config import PolicyConfig
from motiontrans.policy.model import DiffusionPolicy
from motiontrans.policy.transforms import (
    ActionChunk,
    Observation,
    PolicyTransform,
    affine_from_json,
    affine_to_json,
)
from motiontrans.version import __version__


def build_model(config: PolicyConfig, loader: LoaderConfig, n_tasks: int) -> DiffusionPolicy:
    return DiffusionPolicy(
        config,
        n_tasks=n_tasks,
        proprio_horizon=loader.chunking.proprio_horizon,
        action_horizon=loader.chunking.action_horizon,
        image_history=loader.image_history,
    )


def policy_metadata(
    dataset: ShardDataset,
    config: PolicyConfig,
    image_transform: ImageTransform,
    *,
    pretrained: bool,
    jpeg_roundtrip: bool = True,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Everything but the weights: what ``from_checkpoint`` needs to rebuild model and transforms."""
    store = dataset.info["image_store"]
    if (store["height"], store["width"]) != (image_transform.out_height, image_transform.out_width):
        raise ConfigError(
            f"image transform gives {image_transform.out_width}x{image_transform.out_height}, "
            f"the shards at {dataset.root} hold {store['width']}x{store['height']} (prepare params differ)"
        )
    names = dataset.tasks["task_name"]
    order = np.argsort(np.asarray(dataset.tasks["task_index"]))
    return {
        "format": POLICY_FORMAT_NAME,
        "format_version": POLICY_FORMAT_VERSION,
        "created_by": f"motiontrans {__version__}",
        "policy": to_mapping(config),
        "loader": to_mapping(dataset.config),
        "image_transform": to_mapping(image_transform),
        "jpeg_roundtrip": jpeg_roundtrip,
        "tasks": [str(names[i]) for i in order],
        "embodiments": list(EMBODIMENTS),
        "normalizers": {
            "proprio": affine_to_json(dataset.proprio_normalizer),
            "action": affine_to_json(dataset.action_normalizer),
        },
        "dataset": {
            "format_version": DATASET_FORMAT_VERSION,
            "fingerprint": dataset_fingerprint(dataset.root),
            "samples": len(dataset),
            "episodes": len(dataset.selected_episodes),
        },
        "encoder": config.encoder,
        "pretrained": pretrained,
        **(extra or {}),
    }


def transform_from_metadata(meta: dict[str, Any], loader: LoaderConfig) -> PolicyTransform:
    return PolicyTransform(
        image_transform=from_mapping(ImageTransform, meta["image_transform"], "image_transform"),
        pose=loader.pose,
        proprio_normalizer=affine_from_json(meta["normalizers"]["proprio"]),
        action_normalizer=affine_from_json(meta["normalizers"]["action"]),
        tasks=tuple(meta["tasks"]),
        proprio_horizon=loader.chunking.proprio_horizon,
        image_history=loader.image_history,
        jpeg_roundtrip=bool(meta["jpeg_roundtrip"]),
    )


class Policy:
    """A trained policy with its transforms. ``act`` is deterministic for a given ``seed`` and
    call sequence (the DDIM start noise comes from the policy's own generator)."""

    def __init__(
        self, model: DiffusionPolicy, transform: PolicyTransform, metadata: dict[str, Any], seed: int = 0
    ):
        self.model = model.eval()
        self.transform = transform
        self.metadata = metadata
        self.generator = torch.Generator().manual_seed(seed)

    @classmethod
    def from_checkpoint(
        cls, model_dir: Path | str, *, ema: bool = True, dataset: Path | str | None = None, seed: int = 0
    ) -> Policy:
        """``dataset``: when given, the checkpoint must have been trained on it (fingerprint)."""
        model_dir = Path(model_dir)
        meta = read_metadata(model_dir)
        if dataset is not None:
            check_dataset(model_dir, meta, dataset)
        try:
            config = from_mapping(PolicyConfig, {**meta["policy"], "pretrained_dir": None}, "policy")
            loader = from_mapping(LoaderConfig, meta["loader"], "loader")
            transform = transform_from_metadata(meta, loader)
        except (ConfigError, KeyError, TypeError, ValueError) as exc:
            raise SessionError(
                model_dir / METADATA_FILE, f"unusable metadata ({exc})", code="checkpoint.corrupt"
            ) from None
        model = build_model(config, loader, len(transform.tasks))
        load_state_into(model, model_dir / (EMA_WEIGHTS_FILE if ema else WEIGHTS_FILE))
        return cls(model, transform, meta, seed=seed)

    def inputs(self, obs: Observation) -> dict[str, torch.Tensor]:
        """The model inputs for one observation: the loader's tensors for the same sample."""
        return self.transform.inputs(obs)

    @torch.no_grad()
    def act(self, obs: Observation) -> ActionChunk:
        batch = self.inputs(obs)
        normalized = self.model.sample(batch, self.generator)[0].double().numpy()
        return self.transform.actions(
            normalized, np.asarray(obs.wrist_poses, dtype=np.float64)[-1], int(batch["embodiment"][0])
        )
