"""The training loop: weighted cotraining loss, AdamW (a pretrained encoder at lr x ``encoder_lr_scale``),
warmup + cosine, EMA (diffusers' EMAModel), dvclive metrics, a progress bar, and an atomic resume
checkpoint every ``checkpoint_every`` steps.

Determinism: the model is initialised from ``seed``; the batch of step k and every random draw in
it (crop, jitter, noise, diffusion step) come from (seed, k) alone. So a run killed at any point
and rerun continues from its last checkpoint and ends with the same weights as an uninterrupted
run (CPU, deterministic mode).

Validation (``validate_every`` > 0 and the loader holds episodes out, see
:mod:`motiontrans.train.validate`): every K steps and at the end, open-loop figures of the EMA
weights on the held-out episodes go to dvclive as ``val/*`` and into ``validation.png``; the EMA
weights of the step with the lowest ``val/position_mm`` are what ``ema.safetensors`` holds at the
end (``model.safetensors`` stays the last step's raw weights), the step in ``policy.json`` under
``validation.selected_step``. The history and the best-so-far weights are in the resume checkpoint.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import os
import shutil
import time
from collections import deque
from collections.abc import Iterator, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from diffusers.training_utils import EMAModel
from tqdm import tqdm

from motiontrans.config import to_mapping
from motiontrans.dataset.images import ImageTransform
from motiontrans.dataset.loader import LoaderConfig, ShardDataset, validation_split
from motiontrans.dataset.normalize import Affine
from motiontrans.errors import ConfigError
from motiontrans.io import atomic_dir, write_json_atomic
from motiontrans.policy.checkpoint import (
    METRICS_FILE,
    PLOTS_DIR,
    dataset_fingerprint,
    write_policy_files,
)
from motiontrans.policy.kernels import torch_threads
from motiontrans.policy.model import WHOLE_BATCH, BatchShare, DiffusionPolicy
from motiontrans.policy.policy import build_model, policy_metadata
from motiontrans.train.card import model_card
from motiontrans.train.config import TrainConfig
from motiontrans.train.state import LIVE_DIR, ResumeState, load_state, save_state
from motiontrans.train.validate import Validator, plot_validation, validation_set

log = logging.getLogger(__name__)
_STEP_SEED = 1_000_003  # per-step generator: seed * _STEP_SEED + step
# Wall-clock figures of a run (samples/s, data-wait share) go to this file beside the policy, not
# into metrics.json or the dvclive plots: those are DVC outputs and must be the same bytes on every
# run of the same inputs, which a timing never is. The file is git-ignored and not a DVC output.
TIMINGS_FILE = "timings.json"
VALIDATION_PLOT = "validation.png"


@dataclass(frozen=True)
class WarmStart:
    """How a finetuning run starts: the pretrained weights (None: from scratch, the baseline), the
    pretrained policy's normalisers (kept, whatever episodes are selected) and what goes into the
    new policy's metadata under ``finetune``. ``digest`` identifies the weights in the run key."""

    weights: Mapping[str, torch.Tensor] | None
    digest: str
    normalizers: tuple[Affine, Affine]
    pretrained_encoder: bool
    metadata: Mapping[str, Any] = field(default_factory=dict)


@dataclass
class TrainResult:
    steps: int
    resumed_from: int
    final_loss: float
    samples_per_s: float
    data_wait_share: float
    out_dir: Path


def run_key(
    config: TrainConfig,
    loader: LoaderConfig,
    image_transform: ImageTransform,
    fingerprint: str,
    start: WarmStart | None = None,
) -> str:
    blob = json.dumps(
        {
            "train": to_mapping(config),
            "loader": to_mapping(loader),
            "image": to_mapping(image_transform),
            "dataset": fingerprint,
            **({} if start is None else {"start": start.digest, "finetune": dict(start.metadata)}),
        },
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(blob.encode()).hexdigest()


def batch_indices(n: int, batch_size: int, seed: int, steps: range) -> Iterator[np.ndarray]:
    """The sample indices of each step: epochs of seeded permutations, full batches only (a
    dataset smaller than one batch is repeated)."""
    per_epoch = max(1, n // batch_size)
    cached: tuple[int, np.ndarray] | None = None
    for step in steps:
        epoch, k = divmod(step, per_epoch)
        if cached is None or cached[0] != epoch:
            perm = torch.randperm(n, generator=torch.Generator().manual_seed(seed * 7919 + epoch)).numpy()
            if n < batch_size:
                perm = np.resize(perm, batch_size)
            cached = (epoch, perm)
        yield cached[1][k * batch_size : (k + 1) * batch_size]


@dataclass(frozen=True)
class Ranks:
    """This process's place in a data-parallel run (``torchrun`` sets RANK / WORLD_SIZE)."""

    rank: int = 0
    world: int = 1

    @property
    def leader(self) -> bool:
        """The rank that logs, checkpoints and writes the policy."""
        return self.rank == 0

    def share(self, batch_size: int) -> BatchShare:
        """This rank's rows of each global batch (contiguous, equal sizes)."""
        if self.world == 1:
            return BatchShare()
        local = batch_size // self.world
        return BatchShare(self.rank * local, batch_size)

    def local_indices(self, indices: np.ndarray) -> np.ndarray:
        local = len(indices) // self.world
        return indices[self.rank * local : (self.rank + 1) * local]


def _ranks_from_env() -> Ranks:
    return Ranks(int(os.environ.get("RANK", "0")), int(os.environ.get("WORLD_SIZE", "1")))


def _device(config: TrainConfig, ranks: Ranks = Ranks()) -> torch.device:
    cuda = config.device == "cuda" or (config.device == "auto" and torch.cuda.is_available())
    if not cuda:
        return torch.device("cpu")
    return torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")) if ranks.world > 1 else 0)


@contextlib.contextmanager
def _deterministic_algorithms(on: bool) -> Iterator[None]:
    """torch's deterministic algorithms for the block (when ``on``), the previous setting after."""
    previous = torch.are_deterministic_algorithms_enabled()
    if on:
        torch.use_deterministic_algorithms(True)
    try:
        yield
    finally:
        torch.use_deterministic_algorithms(previous)


@contextlib.contextmanager
def _process_group(ranks: Ranks, config: TrainConfig, device: torch.device) -> Iterator[None]:
    """Join torchrun's process group for the run (gloo on CPU, nccl on GPUs), leave it after."""
    if ranks.world == 1:
        yield
        return
    import torch.distributed as dist

    if config.batch_size % ranks.world:
        raise ConfigError(
            f"train.batch_size {config.batch_size} is the global batch: it must divide among "
            f"{ranks.world} processes"
        )
    dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
    try:
        yield
    finally:
        dist.destroy_process_group()


def _barrier(ranks: Ranks) -> None:
    if ranks.world > 1:
        import torch.distributed as dist

        dist.barrier()


def _global_mean(value: torch.Tensor, ranks: Ranks) -> float:
    """The loss of the global batch (the ranks' losses are means over equal shares)."""
    if ranks.world == 1:
        return float(value)
    import torch.distributed as dist

    total = value.detach().clone()
    dist.all_reduce(total)
    return float(total) / ranks.world


def encoder_lr(config: TrainConfig, pretrained: bool) -> float:
    """The encoder's base learning rate: ``lr x encoder_lr_scale`` for pretrained weights (the
    paper's DINOv2 is tuned gently), the full ``lr`` for a randomly initialised encoder, which has
    everything to learn (measured: a random-init CNN at lr x 0.1 stayed blind, images shuffled
    across a batch changed its chunks by 3%)."""
    return config.lr * (config.encoder_lr_scale if pretrained else 1.0)


def _optimizer(model: DiffusionPolicy, config: TrainConfig, pretrained: bool) -> torch.optim.AdamW:
    encoder = encoder_lr(config, pretrained)
    groups = [
        {"params": model.head_parameters(), "lr": config.lr, "base_lr": config.lr},
        {"params": model.encoder_parameters(), "lr": encoder, "base_lr": encoder},
    ]
    return torch.optim.AdamW(groups, lr=config.lr, weight_decay=config.weight_decay, foreach=True)


def _ema_state(model: DiffusionPolicy, ema: EMAModel) -> dict[str, torch.Tensor]:
    names = [name for name, _ in model.named_parameters()]
    state = dict(model.state_dict())
    state.update(zip(names, ema.shadow_params, strict=True))
    return state


@dataclass(frozen=True)
class StepOutput:
    loss: torch.Tensor  # this process's loss of the step (detached)
    grad_norm: torch.Tensor  # the gradient's global L2 norm before clipping


def train_step(
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    ema: EMAModel,
    batch: Mapping[str, torch.Tensor],
    generator: torch.Generator,
    *,
    jitter: float = 0.0,
    share: BatchShare = WHOLE_BATCH,
    clip_norm: float | None = None,
) -> StepOutput:
    """One optimisation step: forward (the loss), backward, clip the gradient's global norm to
    ``clip_norm`` (None: no clipping), optimizer step, EMA step. ``model`` may be the DDP wrapper
    (its backward averages the ranks' gradients, so every rank clips the same gradient)."""
    optimizer.zero_grad(set_to_none=True)
    loss = model(batch, generator, jitter, share)
    loss.backward()
    params = [p for p in model.parameters() if p.grad is not None]
    # The norm is computed either way (read only: an unclipped run's weights are what they were);
    # the repeated filter narrows the type for mypy.
    grad_norm = torch.nn.utils.get_total_norm([p.grad for p in params if p.grad is not None])
    if clip_norm is not None:
        torch.nn.utils.clip_grads_with_norm_(params, clip_norm, grad_norm)
    optimizer.step()
    ema.step(model.parameters())
    return StepOutput(loss.detach(), grad_norm.detach())


def _ema_counters(ema: EMAModel) -> dict[str, Any]:
    return {k: v for k, v in ema.state_dict().items() if k != "shadow_params"}


def _validator(
    config: TrainConfig,
    held_out: ShardDataset | None,
    model: DiffusionPolicy,
    device: torch.device,
    ranks: Ranks,
) -> tuple[Validator | None, str]:
    """The run's validator (the leader's alone: it logs and checkpoints), or None and why not."""
    if not config.validate_every:
        return None, "validation off (train.validate_every: 0)"
    if held_out is None:
        return None, (
            "validation off: no held-out episodes (loader.validation_episodes_per_task is 0, or no "
            "task has an episode beyond its training ones)"
        )
    if not ranks.leader:
        return None, ""
    return Validator.create(
        validation_set(held_out, config.validation_samples), model, device, config.batch_size
    ), ""


def _validation_extra(validator: Validator | None) -> dict[str, Any]:
    return {} if validator is None else {"validation": validator.history}


def _finite(value: Any) -> Any:
    """NaN figures (e.g. a ratio over a zero error) as null: policy.json allows no NaN."""
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def _trim_live(live_dir: Path, start: int) -> None:
    """Drop dvclive rows logged after the checkpoint being resumed (they are logged again)."""
    for tsv in (live_dir / PLOTS_DIR).rglob("*.tsv"):
        lines = tsv.read_text().splitlines(keepends=True)
        if not lines:
            continue
        header, rows = lines[0], lines[1:]
        col = header.rstrip("\n").split("\t").index("step")
        kept = [r for r in rows if int(r.split("\t")[col]) < start]
        tsv.write_text(header + "".join(kept))


def _intra_op_threads(config: TrainConfig, device: torch.device) -> int:
    """The thread count of this run (0: leave torch's). Fixed whenever results must be reproducible:
    a parallel reduction's float rounding depends on how many threads split it."""
    if config.threads:
        return config.threads
    return 1 if device.type == "cpu" and config.deterministic else 0


def train(
    dataset_dir: Path | str,
    out_dir: Path | str,
    config: TrainConfig,
    loader: LoaderConfig,
    image_transform: ImageTransform,
    state_dir: Path | str,
    *,
    warm_start: WarmStart | None = None,
    stop_after: int | None = None,
    progress: bool = True,
) -> TrainResult | None:
    """Train, resuming from ``state_dir`` when it holds this run's checkpoint; write the policy to
    ``out_dir`` (atomically) and remove ``state_dir``. ``warm_start``: finetune (see :class:`WarmStart`).
    ``stop_after``: stop (as if killed) once that many steps are done and checkpointed, without
    writing ``out_dir`` (tests); returns None then.

    Under ``torchrun`` (WORLD_SIZE > 1) the run is data parallel (torch DDP, gloo on CPU, nccl on
    GPUs): ``batch_size`` is the global batch, each rank loads and computes its share of it, and rank
    0 alone logs, checkpoints and writes (``state_dir`` and ``out_dir`` must be on a filesystem all
    ranks see). The weights equal a single-process run's up to float rounding.
    The process's torch thread count is set for the run and restored afterwards."""
    ranks = _ranks_from_env()
    device = _device(config, ranks)
    deterministic = device.type == "cpu" and config.deterministic
    with (
        torch_threads(_intra_op_threads(config, device)),
        _deterministic_algorithms(deterministic),
        _process_group(ranks, config, device),
    ):
        return _train(
            Path(dataset_dir),
            Path(out_dir),
            config,
            loader,
            image_transform,
            Path(state_dir),
            ranks=ranks,
            device=device,
            warm_start=warm_start,
            stop_after=stop_after,
            progress=progress,
        )


def _train(
    dataset_dir: Path,
    out_dir: Path,
    config: TrainConfig,
    loader: LoaderConfig,
    image_transform: ImageTransform,
    state_dir: Path,
    *,
    ranks: Ranks,
    device: torch.device,
    warm_start: WarmStart | None,
    stop_after: int | None,
    progress: bool,
) -> TrainResult | None:
    from dvclive import Live

    dataset = ShardDataset(dataset_dir, loader)
    if warm_start is not None:
        dataset.use_normalizers(*warm_start.normalizers)
    # after the normalisers are final: the held-out samples are normalised with them
    held_out = validation_split(dataset) if config.validate_every else None
    fingerprint = dataset_fingerprint(dataset_dir)
    key = run_key(config, loader, image_transform, fingerprint, warm_start)

    torch.manual_seed(config.seed)
    model = build_model(config.policy, loader, len(dataset.tasks["task_name"])).to(device)
    if warm_start is not None and warm_start.weights is not None:
        model.load_state_dict(dict(warm_start.weights))
    pretrained = model.pretrained or (warm_start is not None and warm_start.pretrained_encoder)
    meta = policy_metadata(dataset, config.policy, image_transform, pretrained=pretrained)
    if warm_start is not None:
        meta["finetune"] = dict(warm_start.metadata)
    optimizer = _optimizer(model, config, pretrained)
    ema = EMAModel(
        model.parameters(), decay=config.ema_decay, use_ema_warmup=True, power=config.ema_power, foreach=True
    )

    validator, validation_note = _validator(config, held_out, model, device, ranks)
    resumed = load_state(state_dir, key)
    start, losses = 0, []
    if resumed is not None:
        model.load_state_dict(resumed.model)
        optimizer.load_state_dict(resumed.optimizer)
        ema.load_state_dict(
            {**resumed.ema_counters, "shadow_params": [resumed.ema[n] for n, _ in model.named_parameters()]}
        )
        start, losses = resumed.step, list(resumed.extra["losses"])
        if validator is not None:
            validator.restore(resumed.extra.get("validation", []), resumed.best)
        log.info("resuming from step %d (%s)", start, state_dir)
        if ranks.leader:
            _trim_live(state_dir / LIVE_DIR, start)
    elif state_dir.exists() and ranks.leader:
        shutil.rmtree(state_dir)  # another run's state, or a kill before the first checkpoint
    _barrier(ranks)  # nobody reads the state while the leader clears it
    live = (
        Live(
            str(state_dir / LIVE_DIR),
            resume=resumed is not None,
            dvcyaml=None,
            save_dvc_exp=False,
            report=None,
        )
        if ranks.leader
        else None
    )
    # DDP averages the ranks' gradients during backward; one process trains the model itself.
    step_model: torch.nn.Module = model
    if ranks.world > 1:
        from torch.nn.parallel import DistributedDataParallel

        step_model = DistributedDataParallel(
            model, device_ids=[device.index] if device.type == "cuda" else None
        )
    share = ranks.share(config.batch_size)

    steps = range(start, config.steps if stop_after is None else min(config.steps, stop_after))
    batches = (
        ranks.local_indices(b) for b in batch_indices(len(dataset), config.batch_size, config.seed, steps)
    )
    window = 2 * config.num_workers
    wait_total, step_total, timed_samples = 0.0, 0.0, 0
    bar = tqdm(
        total=config.steps, initial=start, desc="train", unit="step", disable=not (progress and ranks.leader)
    )
    model.train()
    with ThreadPoolExecutor(config.num_workers, thread_name_prefix="train-loader") as pool:
        pending: deque[Future[dict[str, torch.Tensor]]] = deque()

        def refill() -> None:
            while len(pending) < window:
                indices = next(batches, None)
                if indices is None:
                    return
                pending.append(pool.submit(dataset.get_batch, indices))

        refill()
        for step in steps:
            t0 = time.perf_counter()
            batch = {k: v.to(device) for k, v in pending.popleft().result().items()}
            refill()
            t1 = time.perf_counter()
            factor = config.lr_factor(step)
            for group in optimizer.param_groups:
                group["lr"] = group["base_lr"] * factor
            generator = torch.Generator().manual_seed(config.seed * _STEP_SEED + step)
            out = train_step(
                step_model,
                optimizer,
                ema,
                batch,
                generator,
                jitter=config.color_jitter,
                share=share,
                clip_norm=config.grad_clip_norm,
            )
            t2 = time.perf_counter()
            value = _global_mean(out.loss, ranks)
            losses.append(value)
            if step > start:  # the first step of a process pays for warm-up
                wait_total, step_total = wait_total + (t1 - t0), step_total + (t2 - t0)
                timed_samples += config.batch_size
            if live is not None:
                live.step = step
                live.log_metric("train/loss", value)
                live.log_metric("train/lr", config.lr * factor)
                live.log_metric("train/grad_norm", float(out.grad_norm))
            bar.update(1)
            bar.set_postfix(loss=f"{value:.4f}")
            done = step + 1
            if validator is not None and (done % config.validate_every == 0 or done == config.steps):
                # before the checkpoint of the same step, which must hold this validation
                row = validator.run(step, _ema_state(model, ema))
                if live is not None:
                    for name, figure in row.items():
                        if name != "step":
                            live.log_metric(f"val/{name}", figure)
            if (done % config.checkpoint_every == 0 or done == config.steps) and ranks.leader:
                save_state(
                    state_dir,
                    key,
                    ResumeState(
                        step=done,
                        model=model.state_dict(),
                        ema=_ema_state(model, ema),
                        ema_counters=_ema_counters(ema),
                        optimizer=optimizer.state_dict(),
                        extra={"losses": losses, **_validation_extra(validator)},
                        best=None if validator is None else validator.best_state,
                    ),
                )
    bar.close()
    _barrier(ranks)  # the checkpoint is whole before any rank goes on (or stops)
    if stop_after is not None and stop_after < config.steps:
        if live is not None:
            live.end()
        return None

    tail = losses[-max(1, len(losses) // 10) :]
    final_loss = float(np.mean(tail))
    samples_per_s = timed_samples / step_total if step_total else 0.0
    wait_share = wait_total / step_total if step_total else 0.0
    if live is not None:
        validation = None if validator is None else _finite(validator.summary(config.validate_every))
        live.summary = {
            "train": {"final_loss": final_loss, "steps": config.steps, "device": device.type},
            **({} if validation is None else {"val": {**validation["final"], "best": validation["best"]}}),
        }
        live.end()
        meta["training"] = {
            "steps": config.steps,
            "seed": config.seed,
            "final_loss": final_loss,
            "train": to_mapping(config),
        }
        meta["validation"] = validation if validation is not None else {"off": validation_note}
        timings = {
            "samples_per_s": samples_per_s,
            "data_wait_share": wait_share,
            "timed_steps": timed_samples // config.batch_size,  # this process's steps after its first
            "device": device.type,
        }
        _write_policy(out_dir, state_dir, model, ema, meta, dataset, losses, timings, validator)
    _barrier(ranks)
    return TrainResult(config.steps, start, final_loss, samples_per_s, wait_share, out_dir)


def _write_policy(
    out_dir: Path,
    state_dir: Path,
    model: DiffusionPolicy,
    ema: EMAModel,
    meta: dict[str, Any],
    dataset: ShardDataset,
    losses: list[float],
    timings: dict[str, Any],
    validator: Validator | None,
) -> None:
    """The policy folder, atomically; then the resume state goes. With validation the EMA weights
    written are the best validated ones."""
    best = None if validator is None else validator.best_state
    with atomic_dir(out_dir) as tmp:
        write_json_atomic(tmp / TIMINGS_FILE, timings)
        write_policy_files(
            tmp, model.state_dict(), best if best is not None else _ema_state(model, ema), meta
        )
        selected = meta["validation"].get("selected_step")
        plot_validation(
            [] if validator is None else validator.history,
            selected,
            tmp / VALIDATION_PLOT,
            note=meta["validation"].get("off", ""),
        )
        (tmp / "card.md").write_text(model_card(out_dir.name, meta, dataset, losses))
        live_dir = state_dir / LIVE_DIR
        shutil.copyfile(live_dir / METRICS_FILE, tmp / METRICS_FILE)
        shutil.copytree(live_dir / PLOTS_DIR, tmp / PLOTS_DIR)
    shutil.rmtree(state_dir)
