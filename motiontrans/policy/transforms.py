"""Observation -> model inputs, and model outputs -> absolute actions, through the SAME functions
the loader uses: the prepare stage's crop/resize + JPEG (``dataset.images.ImageTransform``), the
pose representation (``dataset.poses.POSE_REPRESENTATIONS``: relative poses + rot6d; its inverse
``contract.actions``) and the normalisers (``dataset.normalize.Affine``). Their state comes from the
checkpoint. :class:`Observation` and :class:`ActionChunk` are the contract's
(``motiontrans.contract.types``).

A run-time frame goes through the same JPEG round trip as the training frames (the prepare stage
stored JPEG q90 and the loader decodes it), so the network sees the same pixels for the same scene.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import torch
from numpy.typing import NDArray

from motiontrans.contract.actions import absolute_chunk
from motiontrans.contract.types import EMBODIMENTS, ActionChunk, FloatArray, Observation
from motiontrans.dataset.images import ImageTransform, decode_rgb_into
from motiontrans.dataset.normalize import Affine
from motiontrans.dataset.poses import POSE_REPRESENTATIONS, PoseInputs
from motiontrans.errors import ConfigError


def affine_to_json(affine: Affine) -> dict[str, Any]:
    return {"scale": affine.scale.tolist(), "offset": affine.offset.tolist()}


def affine_from_json(data: Mapping[str, Any]) -> Affine:
    return Affine(
        scale=np.asarray(data["scale"], dtype=np.float64), offset=np.asarray(data["offset"], dtype=np.float64)
    )


@dataclass(frozen=True)
class PolicyTransform:
    """The run-time half of the loader, with the loader's state."""

    image_transform: ImageTransform
    pose: str
    proprio_normalizer: Affine
    action_normalizer: Affine
    tasks: tuple[str, ...]  # task_index -> name (meta/tasks.parquet order)
    proprio_horizon: int
    image_history: int = 1
    jpeg_roundtrip: bool = True

    def image(self, frame_rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """Raw RGB frame -> the (h, w, 3) RGB pixels the loader would return for it."""
        frame = np.ascontiguousarray(frame_rgb, dtype=np.uint8)
        if frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(f"expected an (H, W, 3) RGB frame, got shape {frame.shape}")
        shown = self.image_transform.apply(frame)
        if not self.jpeg_roundtrip:
            return shown
        jpeg = self.image_transform.encode(np.asarray(cv2.cvtColor(shown, cv2.COLOR_RGB2BGR), dtype=np.uint8))
        out = np.empty_like(shown)
        decode_rgb_into(jpeg, out)
        return out

    def embodiment_code(self, name: str) -> int:
        if name not in EMBODIMENTS:
            raise ConfigError(f"unknown embodiment {name!r} (known: {', '.join(EMBODIMENTS)})")
        return EMBODIMENTS.index(name)

    def inputs(self, obs: Observation) -> dict[str, torch.Tensor]:
        """One observation -> the loader's keys for a batch of one (image, proprio, task_index,
        embodiment)."""
        if obs.task not in self.tasks:
            raise ConfigError(f"unknown task {obs.task!r} (this policy knows: {', '.join(self.tasks)})")
        frames = obs.image if obs.image.ndim == 4 else obs.image[None]
        if len(frames) != self.image_history:
            raise ValueError(f"expected {self.image_history} image(s), got {len(frames)}")
        poses = np.asarray(obs.wrist_poses, dtype=np.float64)
        hand = np.asarray(obs.hand_joints, dtype=np.float64)
        if poses.shape != (self.proprio_horizon, 4, 4) or hand.shape != (self.proprio_horizon, 6):
            raise ValueError(
                f"expected wrist_poses ({self.proprio_horizon}, 4, 4) and hand_joints "
                f"({self.proprio_horizon}, 6), got {poses.shape} and {hand.shape}"
            )
        images = np.stack([self.image(f) for f in frames])  # (T_I, h, w, 3)
        embodiment = np.asarray([self.embodiment_code(obs.embodiment)], dtype=np.int64)
        current = poses[-1][None]
        # The representation also builds an action chunk; at run time there is none (a dummy one).
        rep = POSE_REPRESENTATIONS.get(self.pose)(
            PoseInputs(current, poses[None], hand[None], current[:, None], hand[-1:][None])
        )
        proprio = self.proprio_normalizer.normalize(rep.proprio, embodiment).astype(np.float32)
        return {
            "image": torch.from_numpy(images).permute(0, 3, 1, 2)[None],
            "proprio": torch.from_numpy(proprio),
            "task_index": torch.tensor([self.tasks.index(obs.task)], dtype=torch.int64),
            "embodiment": torch.from_numpy(embodiment),
        }

    def actions(self, normalized: FloatArray, current_pose: FloatArray, embodiment: int) -> ActionChunk:
        """One normalised chunk (T_A, 15) -> absolute wrist poses + hand joints."""
        codes = np.asarray([embodiment], dtype=np.int64)
        represented = self.action_normalizer.unnormalize(
            np.asarray(normalized, dtype=np.float64)[None], codes
        )
        return absolute_chunk(self.pose, current_pose, represented[0])
