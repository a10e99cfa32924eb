"""The multi-task Diffusion Policy network: image encoder + proprio MLP + task embedding -> FiLM
condition of the 1-D U-Net, which predicts the noise added to the normalised action chunk
(``prediction: epsilon``) or the clean chunk itself (``prediction: sample``).

Inputs are the loader's tensors: ``image`` uint8 (B, T_I, 3, H, W) at the shard resolution,
``proprio`` (B, T_P, 15) normalised, ``task_index`` (B,); training also uses ``action``
(B, T_A, 15), ``action_is_pad`` (B, T_A) and ``weight`` (B,). Images are cropped (random at train
time, centred at inference), resized to ``image_size`` and normalised here, on tensors, so
training and inference share this code too.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import torch
import torch.nn.functional as F
from diffusers import DDIMScheduler, DDPMScheduler
from torch import nn

from motiontrans.dataset.schema import STATE_DIM
from motiontrans.policy.config import PolicyConfig
from motiontrans.policy.encoders import ENCODERS, IMAGE_MEAN, IMAGE_STD
from motiontrans.policy.unet1d import ConditionalUnet1D


def weighted_masked_mse(
    pred: torch.Tensor, target: torch.Tensor, is_pad: torch.Tensor, weight: torch.Tensor
) -> torch.Tensor:
    """Cotraining loss: per sample the mean squared error over its real (unpadded) steps and all
    dimensions, then the mean over the batch of ``weight * sample loss``.

    pred, target (B, T, D); is_pad (B, T) bool; weight (B,) (the loader's weights average 1 over
    the dataset, so this is an unbiased estimate of the weighted dataset loss). A sample whose
    steps are all padded contributes 0.
    """
    keep = (~is_pad).to(pred.dtype)  # (B, T)
    per_step = (pred - target).pow(2).mean(dim=-1)  # (B, T)
    per_sample = (per_step * keep).sum(dim=1) / keep.sum(dim=1).clamp(min=1.0)
    return (weight.to(pred.dtype) * per_sample).mean()


@dataclass(frozen=True)
class BatchShare:
    """A batch that is rows ``offset .. offset + B`` of a global batch of ``total`` rows (one rank's
    share under data parallelism). Random draws are made for the global batch and sliced, so every
    sample gets the crop, jitter, noise and diffusion step it gets in a single-process run."""

    offset: int = 0
    total: int | None = None  # None: the batch is the whole batch

    def rows(self, b: int) -> tuple[int, int]:
        """(number of rows to draw for, first row of this batch) for a local batch of ``b``."""
        return (b if self.total is None else self.total), self.offset

    def per_row(self, k: int) -> BatchShare:
        """The same share counted in items, ``k`` items per row (images of an image history)."""
        return self if self.total is None else BatchShare(self.offset * k, self.total * k)

    def draw(self, b: int, draw: Callable[[int], torch.Tensor]) -> torch.Tensor:
        """``draw(n)`` makes n rows along dim 0; this batch's ``b`` of them."""
        total, first = self.rows(b)
        return draw(total)[first : first + b]


WHOLE_BATCH = BatchShare()


def color_jitter(
    images: torch.Tensor, strength: float, generator: torch.Generator, share: BatchShare = WHOLE_BATCH
) -> torch.Tensor:
    """Brightness, contrast and saturation factors in [1 - s, 1 + s], one set per image.
    images (N, 3, H, W) in [0, 1] (with ``share``: N per row of the batch, drawn globally)."""
    if strength <= 0:
        return images
    n = images.shape[0]
    total, first = share.rows(n)
    uniform = torch.rand((3, total, 1, 1, 1), generator=generator)[:, first : first + n]
    factors = (1.0 + strength * (2.0 * uniform - 1.0)).to(images.device)
    x = images * factors[0]
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    x = (x - mean) * factors[1] + mean
    grey = (0.299 * x[:, 0:1] + 0.587 * x[:, 1:2] + 0.114 * x[:, 2:3]).expand_as(x)
    x = (x - grey) * factors[2] + grey
    return x.clamp(0.0, 1.0)


class DiffusionPolicy(nn.Module):
    image_mean: torch.Tensor
    image_std: torch.Tensor
    train_scheduler: Any  # diffusers' schedulers carry no usable type information
    inference_scheduler: Any

    def __init__(
        self,
        config: PolicyConfig,
        *,
        n_tasks: int,
        proprio_horizon: int,
        action_horizon: int,
        image_history: int = 1,
    ) -> None:
        super().__init__()
        self.config = config
        self.action_horizon = action_horizon
        built = ENCODERS.get(config.encoder)(config)
        self.pretrained = built.pretrained
        self.encoder = built.module
        self.task_embedding = nn.Embedding(n_tasks, config.task_embedding_dim)
        layers: list[nn.Module] = []
        width = proprio_horizon * STATE_DIM
        for i in range(config.proprio_layers):
            last = i == config.proprio_layers - 1
            out = config.proprio_features if last else config.proprio_hidden
            layers.append(nn.Linear(width, out))
            if not last:
                layers.append(nn.Mish())
            width = out
        self.proprio_encoder = nn.Sequential(*layers)
        cond_dim = image_history * config.image_features + config.proprio_features + config.task_embedding_dim
        self.unet = ConditionalUnet1D(
            STATE_DIM,
            cond_dim,
            down_dims=config.down_dims,
            step_embedding_dim=config.step_embedding_dim,
            kernel_size=config.kernel_size,
            n_groups=config.n_groups,
        )
        self.register_buffer("image_mean", torch.tensor(IMAGE_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("image_std", torch.tensor(IMAGE_STD).view(1, 3, 1, 1), persistent=False)
        scheduler_args = {
            "num_train_timesteps": config.train_timesteps,
            "beta_schedule": config.beta_schedule,
            "clip_sample": config.clip_sample,
            "prediction_type": config.prediction,
        }
        self.train_scheduler = DDPMScheduler(**scheduler_args)
        self.inference_scheduler = DDIMScheduler(**scheduler_args)

    def encoder_parameters(self) -> list[nn.Parameter]:
        return list(self.encoder.parameters())

    def head_parameters(self) -> list[nn.Parameter]:
        encoder = {id(p) for p in self.encoder.parameters()}
        return [p for p in self.parameters() if id(p) not in encoder]

    # -- conditioning ---------------------------------------------------------------------------
    def preprocess_images(
        self,
        image: torch.Tensor,
        generator: torch.Generator | None = None,
        jitter: float = 0.0,
        share: BatchShare = WHOLE_BATCH,
    ) -> torch.Tensor:
        """uint8 (B, T_I, 3, H, W) -> normalised float (B * T_I, 3, S, S). With a generator: random
        crop (and colour jitter); without: the centre crop."""
        b, t, c, h, w = image.shape
        x = image.reshape(b * t, c, h, w)
        ch = max(1, round(h * self.config.crop_ratio))
        cw = max(1, round(w * self.config.crop_ratio))
        if generator is None:
            y0, x0 = (h - ch) // 2, (w - cw) // 2
            x = x[:, :, y0 : y0 + ch, x0 : x0 + cw]
        else:
            items = share.per_row(t)
            ys = items.draw(b * t, lambda k: torch.randint(0, h - ch + 1, (k,), generator=generator)).tolist()
            xs = items.draw(b * t, lambda k: torch.randint(0, w - cw + 1, (k,), generator=generator)).tolist()
            x = torch.stack(
                [x[i, :, y : y + ch, z : z + cw] for i, (y, z) in enumerate(zip(ys, xs, strict=True))]
            )
        x = x.float() / 255.0
        size = self.config.image_size
        if (ch, cw) != (size, size):
            x = F.interpolate(x, size=(size, size), mode="bilinear", align_corners=False, antialias=False)
        if generator is not None:  # colour jitter at the encoder's size (cheaper, same effect)
            x = color_jitter(x, jitter, generator, share.per_row(t))
        return (x - self.image_mean) / self.image_std

    def condition(
        self,
        batch: Mapping[str, torch.Tensor],
        generator: torch.Generator | None = None,
        jitter: float = 0.0,
        share: BatchShare = WHOLE_BATCH,
    ) -> torch.Tensor:
        image = batch["image"]
        b = image.shape[0]
        features = self.encoder(self.preprocess_images(image, generator, jitter, share)).reshape(b, -1)
        proprio = self.proprio_encoder(batch["proprio"].reshape(b, -1))
        task = self.task_embedding(batch["task_index"].long())
        return torch.cat([features, proprio, task], dim=-1)

    # -- training -------------------------------------------------------------------------------
    def loss(
        self,
        batch: Mapping[str, torch.Tensor],
        generator: torch.Generator,
        jitter: float = 0.0,
        share: BatchShare = WHOLE_BATCH,
    ) -> torch.Tensor:
        """The denoising loss (against the noise, or the clean chunk with ``prediction: sample``),
        weighted per sample, padded action steps masked out. ``share``: this batch is one rank's
        rows of a global batch (data parallel)."""
        action = batch["action"]
        b, horizon, dim = action.shape
        cond = self.condition(batch, generator, jitter, share)
        noise = share.draw(b, lambda k: torch.randn((k, horizon, dim), generator=generator)).to(action.device)
        steps = share.draw(
            b, lambda k: torch.randint(0, self.config.train_timesteps, (k,), generator=generator)
        ).to(action.device)
        noisy = self.train_scheduler.add_noise(action, noise, steps)
        pred = self.unet(noisy, steps, cond)
        target = action if self.config.prediction == "sample" else noise
        return weighted_masked_mse(pred, target, batch["action_is_pad"], batch["weight"])

    def forward(
        self,
        batch: Mapping[str, torch.Tensor],
        generator: torch.Generator,
        jitter: float = 0.0,
        share: BatchShare = WHOLE_BATCH,
    ) -> torch.Tensor:
        """The training loss (so that DistributedDataParallel's forward is the loss)."""
        return self.loss(batch, generator, jitter, share)

    # -- inference ------------------------------------------------------------------------------
    @torch.no_grad()
    def sample(self, batch: Mapping[str, torch.Tensor], generator: torch.Generator) -> torch.Tensor:
        """Normalised action chunk (B, T_A, 15) by DDIM (``inference_steps``, eta 0)."""
        cond = self.condition(batch)
        scheduler = self.inference_scheduler
        scheduler.set_timesteps(self.config.inference_steps)
        x = torch.randn((cond.shape[0], self.action_horizon, STATE_DIM), generator=generator).to(cond.device)
        for t in scheduler.timesteps:
            out = self.unet(x, t.expand(x.shape[0]), cond)  # noise or clean chunk (prediction)
            x = scheduler.step(out, t, x).prev_sample
        return x
