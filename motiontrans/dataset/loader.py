"""The training loader: a torch ``Dataset`` over the shards.

One sample per frame of the selected episodes (the "current step" t):

======================  =======================  ==============================================
key                     dtype, shape             content
======================  =======================  ==============================================
``image``               uint8 (T_I, 3, H, W)     RGB frames t-T_I+1 .. t (channels-last memory)
``image_is_pad``        bool (T_I,)              True where the step lies before the episode
``proprio``             float32 (T_P, 15)        states t-T_P+1 .. t (relative to pose t by default)
``proprio_is_pad``      bool (T_P,)
``action``              float32 (T_A, 15)        states t+s .. t+s+T_A-1 (s = action_start, 1),
                                                 wrist poses relative to pose t by default
``action_is_pad``       bool (T_A,)              True past the episode's end
``task_index``          int64 ()                 row of meta/tasks.parquet
``embodiment``          int64 ()                 0 human, 1 robot (``schema.EMBODIMENTS``)
``weight``              float32 ()               cotraining loss weight (mean 1 over the dataset)
``index``               int64 ()                 global frame row
``episode_index``       int64 ()
======================  =======================  ==============================================

Padded steps repeat the episode's edge frame. Proprio and actions come normalised (see
``normalize``); ``dataset.action_normalizer.unnormalize`` undoes it. Indexing with a sequence of
indices returns a whole batch (same keys, a leading batch dimension) built with vectorised pose
math and JPEG decodes straight into the batch buffer; :class:`ThreadedLoader` (recommended) and
:func:`make_dataloader` use that path.
"""

from __future__ import annotations

import json
import sys
import threading
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
import pyarrow.parquet as pq
import torch
from numpy.typing import NDArray
from torch.utils.data import BatchSampler, DataLoader, Dataset, RandomSampler, Sampler, SequentialSampler

from motiontrans.config import added_field
from motiontrans.dataset.chunking import ChunkingConfig
from motiontrans.dataset.images import decode_rgb_into
from motiontrans.dataset.imagestore import ImageStoreReader
from motiontrans.dataset.normalize import NORMALIZERS, Affine, build_affine
from motiontrans.dataset.poses import (
    POSE_REPRESENTATIONS,
    STATS_KEYS,
    PoseInputs,
    history_offsets,
    window_indices,
)
from motiontrans.dataset.schema import (
    DATASET_FORMAT_NAME,
    DATASET_FORMAT_VERSION,
    EMBODIMENTS,
    EPISODES_FILE,
    FRAMES_FILE,
    IMAGES_STORE,
    INFO_FILE,
    STATS_FILE,
    TASKS_FILE,
)
from motiontrans.dataset.stats import compute_stats
from motiontrans.errors import ConfigError, SessionError
from motiontrans.geometry import pose_matrix
from motiontrans.registry import Registry

# --- weighted cotraining ----------------------------------------------------------------------
# name -> (alpha, embodiment code per episode, length per episode) -> per-sample weight per episode
Weighting = Callable[[float, NDArray[np.int64], NDArray[np.int64]], NDArray[np.float64]]
COTRAIN_WEIGHTINGS: Registry[Weighting] = Registry("cotraining weighting")
_HUMAN, _ROBOT = EMBODIMENTS.index("human"), EMBODIMENTS.index("robot")


@COTRAIN_WEIGHTINGS.register("episode_count")
def episode_count_weights(alpha: float, embodiment: NDArray[np.int64], length: NDArray[np.int64]) -> NDArray:
    """The reference implementation: every robot sample a / N_robot_episodes, every human sample
    (1 - a) / N_human_episodes (before renormalising)."""
    n_robot = max(1, int(np.sum(embodiment == _ROBOT)))
    n_human = max(1, int(np.sum(embodiment == _HUMAN)))
    return np.where(embodiment == _ROBOT, alpha / n_robot, (1.0 - alpha) / n_human)


@COTRAIN_WEIGHTINGS.register("episode_spread")
def episode_spread_weights(alpha: float, embodiment: NDArray[np.int64], length: NDArray[np.int64]) -> NDArray:
    """Each episode's share (a / N_robot or (1 - a) / N_human) spread evenly over its samples, so
    robot samples sum to exactly a and human samples to 1 - a whatever the episode lengths."""
    return episode_count_weights(alpha, embodiment, length) / np.maximum(length, 1)


@COTRAIN_WEIGHTINGS.register("uniform")
def uniform_weights(alpha: float, embodiment: NDArray[np.int64], length: NDArray[np.int64]) -> NDArray:
    """No reweighting (every sample 1)."""
    return np.ones(len(embodiment))


@dataclass(frozen=True)
class LoaderConfig:
    """Params section ``loader``: what a training sample contains and the ablation switches."""

    chunking: ChunkingConfig = ChunkingConfig()  # T_P, T_A, action start: from the ``chunking`` section
    image_history: int = 1  # images t-T_I+1 .. t
    pose: str = "relative"  # POSE_REPRESENTATIONS: "relative" (paper) | "absolute" (ablation)
    normalizer: str = "minmax"  # NORMALIZERS: "minmax" (reference code) | "zscore" (paper) | "identity"
    normalize_rot6d: bool = False
    stats_scope: Literal["unified", "per_embodiment"] = "unified"  # per_embodiment = ED-Norm ablation
    stats_source: Literal["shards", "selection"] = "shards"  # selection: recompute over chosen episodes
    tasks: tuple[str, ...] = ()  # train on these tasks only (empty: all)
    # The first N selected episodes of each task, in episode order (0: all). Few-shot finetuning
    # takes its 5 or 20 robot demos a task this way.
    episodes_per_task: int = 0
    embodiments: tuple[Literal["human", "robot"], ...] = ("human", "robot")  # human-/robot-only
    # Robot episodes of these tasks stay out (their human episodes stay in): zero-shot training on
    # shards that also hold the few-shot robot demos of the human tasks. Finetuning resets it.
    exclude_robot_tasks: tuple[str, ...] = added_field(())
    cotrain_alpha: float | None = 0.5  # robot share a; None: |D_h| / (|D_h| + |D_r|) in episodes
    cotrain_weighting: str = "episode_count"  # COTRAIN_WEIGHTINGS
    # Held-out validation split: the last N selected episodes of each task (episode order) are not
    # trained on (``ShardDataset(..., split="validation")`` reads them). A task always keeps at least
    # one training episode, and ``episodes_per_task`` shots come first: a task holds out at most
    # (its episodes - max(1, episodes_per_task)). 0: nothing held out (checkpoints from before).
    validation_episodes_per_task: int = added_field(0)

    def __post_init__(self) -> None:
        if self.image_history < 1:
            raise ValueError("image_history must be at least 1")
        if self.episodes_per_task < 0:
            raise ValueError("episodes_per_task must be >= 0 (0: all)")
        if self.validation_episodes_per_task < 0:
            raise ValueError("validation_episodes_per_task must be >= 0 (0: none held out)")
        if not self.embodiments:
            raise ValueError("embodiments must not be empty")
        if self.cotrain_alpha is not None and not 0.0 <= self.cotrain_alpha <= 1.0:
            raise ValueError("cotrain_alpha must be in [0, 1]")
        for registry, name in (
            (POSE_REPRESENTATIONS, self.pose),
            (NORMALIZERS, self.normalizer),
            (COTRAIN_WEIGHTINGS, self.cotrain_weighting),
        ):
            registry.get(name)  # raises ConfigError naming the known variants


def cotrain_weights(
    config: LoaderConfig, embodiment: NDArray[np.int64], length: NDArray[np.int64]
) -> tuple[NDArray[np.float64], float]:
    """Per-sample weight of each episode, renormalised so the mean over all samples is 1; and a."""
    n_human = int(np.sum(embodiment == _HUMAN))
    n_robot = int(np.sum(embodiment == _ROBOT))
    alpha = config.cotrain_alpha if config.cotrain_alpha is not None else n_human / max(1, n_human + n_robot)
    per_episode = COTRAIN_WEIGHTINGS.get(config.cotrain_weighting)(alpha, embodiment, length)
    total = float(np.sum(per_episode * length))
    if total <= 0:  # e.g. a = 1 with no robot episodes selected: fall back to uniform
        return np.ones(len(length)), alpha
    return per_episode * (float(np.sum(length)) / total), alpha


def read_info(root: Path) -> dict[str, Any]:
    path = Path(root) / INFO_FILE
    try:
        info = json.loads(path.read_text())
    except FileNotFoundError:
        raise SessionError(path, "not a shard directory (no meta/info.json)", code="loader.missing") from None
    if info.get("format") != DATASET_FORMAT_NAME or info.get("format_version") != DATASET_FORMAT_VERSION:
        raise SessionError(
            path,
            f"format {info.get('format')!r} v{info.get('format_version')!r}, "
            f"expected {DATASET_FORMAT_NAME} v{DATASET_FORMAT_VERSION}",
            code="loader.format",
        )
    return info


def _fixed(table: Any, name: str, width: int) -> NDArray[np.float64]:
    return table.column(name).combine_chunks().flatten().to_numpy().reshape(-1, width)


class BufferPool:
    """Reuses batch image buffers that nothing references any more.

    A fresh 9.6 MB buffer per batch costs its page faults again each time (about a third of the
    decode cost here); a buffer is handed out again only when its reference count shows that no
    tensor, view or array made from it is alive, so reuse can never overwrite a batch in use.
    numpy allocates the buffers (it asks for transparent huge pages, torch.empty does not).
    """

    def __init__(self, capacity: int = 16) -> None:
        self.capacity = capacity
        self._buffers: list[NDArray[np.uint8]] = []
        self._lock = threading.Lock()
        probe = [np.empty(1, np.uint8)]
        self._idle_refs = sys.getrefcount(probe[0])  # held by the list alone (+ the call's argument)

    def take(self, shape: tuple[int, ...]) -> NDArray[np.uint8]:
        with self._lock:
            for i in range(len(self._buffers)):
                if self._buffers[i].shape == shape and sys.getrefcount(self._buffers[i]) == self._idle_refs:
                    return self._buffers[i]
            buffer = np.empty(shape, dtype=np.uint8)
            if len(self._buffers) < self.capacity:
                self._buffers.append(buffer)
            return buffer

    def __getstate__(self) -> dict[str, Any]:
        return {"capacity": self.capacity}

    def __setstate__(self, state: dict[str, Any]) -> None:
        BufferPool.__init__(self, state["capacity"])


Split = Literal["train", "validation"]


class ShardDataset(Dataset):
    """Training samples over a shard directory (see the module docstring for the keys)."""

    def __init__(
        self, root: Path | str, config: LoaderConfig = LoaderConfig(), split: Split = "train"
    ) -> None:
        """``split``: "train" (the selection less the held-out episodes) or "validation" (the
        held-out episodes alone; use :func:`validation_split` to get the training normalisers)."""
        if split not in ("train", "validation"):
            raise ValueError(f"split must be 'train' or 'validation', not {split!r}")
        self.root = Path(root)
        self.config = config
        self.split = split
        self.info = read_info(self.root)
        frames = pq.read_table(
            self.root / FRAMES_FILE, columns=["wrist_position", "wrist_quat_xyzw", "hand_joints"]
        )
        self.T = pose_matrix(_fixed(frames, "wrist_position", 3), _fixed(frames, "wrist_quat_xyzw", 4))
        self.hand = _fixed(frames, "hand_joints", 6)
        self.episodes = pq.read_table(self.root / EPISODES_FILE).to_pydict()
        self.tasks = pq.read_table(self.root / TASKS_FILE).to_pydict()
        self._select_episodes()
        self._build_normalizers(json.loads((self.root / STATS_FILE).read_text()))
        self.images = ImageStoreReader(self.root / IMAGES_STORE)
        self.image_shape = (
            int(self.info["image_store"]["height"]),
            int(self.info["image_store"]["width"]),
            3,
        )
        self._represent = POSE_REPRESENTATIONS.get(config.pose)
        self._hist_off = config.chunking.history_offsets()
        self._act_off = config.chunking.action_offsets()
        self._img_off = history_offsets(config.image_history)
        self._buffers = BufferPool()

    # -- selection, weights, normalisers --------------------------------------------------------
    def _select_episodes(self) -> None:
        cfg = self.config
        known = set(self.tasks["task_name"])
        for key, names in (("tasks", cfg.tasks), ("exclude_robot_tasks", cfg.exclude_robot_tasks)):
            unknown = sorted(set(names) - known)
            if unknown:
                raise ConfigError(
                    f"loader.{key}: unknown task(s) {', '.join(unknown)} (known: {', '.join(sorted(known))})"
                )
        ep = self.episodes

        def wanted(i: int) -> bool:
            embodiment, task = ep["embodiment"][i], ep["task_name"][i]
            held_out = embodiment == "robot" and task in cfg.exclude_robot_tasks
            return embodiment in cfg.embodiments and (not cfg.tasks or task in cfg.tasks) and not held_out

        keep = [i for i in range(len(ep["episode_index"])) if wanted(i)]
        if not keep:
            raise ConfigError("loader: the task/embodiment selection leaves no episodes")
        keep, held_out = self._hold_out(keep)
        if cfg.episodes_per_task:
            keep = self._first_per_task(keep, cfg.episodes_per_task)
        # row numbers in meta/episodes.parquet of the held-out episodes (either split knows them)
        self.held_out_episodes = np.asarray(held_out, dtype=np.int64)
        if self.split == "validation":
            if not held_out:
                raise ConfigError(
                    f"loader.validation_episodes_per_task = {cfg.validation_episodes_per_task}: "
                    "no task of the selection has an episode to hold out"
                )
            keep = held_out
        self.selected_episodes = np.asarray(keep, dtype=np.int64)
        start = np.asarray(ep["dataset_from_index"], dtype=np.int64)[keep]
        end = np.asarray(ep["dataset_to_index"], dtype=np.int64)[keep]
        length = end - start
        embodiment = np.asarray([EMBODIMENTS.index(ep["embodiment"][i]) for i in keep], dtype=np.int64)
        weights, self.cotrain_alpha = cotrain_weights(cfg, embodiment, length)
        self.sample_rows = np.concatenate(
            [np.arange(s, e, dtype=np.int64) for s, e in zip(start, end, strict=True)]
        )

        def repeat(values: Any) -> NDArray:
            return np.repeat(np.asarray(values), length)

        self.sample_episode_start = repeat(start)
        self.sample_episode_end = repeat(end)
        self.sample_embodiment = repeat(embodiment)
        self.sample_task = repeat(np.asarray(ep["task_index"], dtype=np.int64)[keep])
        self.sample_episode = repeat(self.selected_episodes)
        self.sample_weight = repeat(weights).astype(np.float32)
        self._episode_bounds = (start, end, embodiment)

    def _by_task(self, keep: list[int]) -> dict[str, list[int]]:
        """``keep`` grouped by task, each group in episode order."""
        ep = self.episodes
        by_task: dict[str, list[int]] = {}
        for i in sorted(keep, key=lambda i: ep["episode_index"][i]):
            by_task.setdefault(ep["task_name"][i], []).append(i)
        return by_task

    def _hold_out(self, keep: list[int]) -> tuple[list[int], list[int]]:
        """(training, held-out) rows of ``keep``: the last ``validation_episodes_per_task`` of each
        task in episode order, never a task's last training episode nor one of its few-shot shots
        (so a task with one episode, or with just its ``episodes_per_task``, holds none out)."""
        n = self.config.validation_episodes_per_task
        if not n:
            return keep, []
        train_min = max(1, self.config.episodes_per_task)
        held: list[int] = []
        for rows in self._by_task(keep).values():
            count = min(n, max(0, len(rows) - train_min))
            held.extend(rows[len(rows) - count :])
        return sorted(set(keep) - set(held)), sorted(held)

    def _first_per_task(self, keep: list[int], n: int) -> list[int]:
        """The first ``n`` of ``keep`` (episode order) per task; fewer than ``n`` is an error, since
        a few-shot run with fewer shots than asked would report the wrong experiment."""
        by_task = self._by_task(keep)
        short = sorted(f"{task} ({len(rows)})" for task, rows in by_task.items() if len(rows) < n)
        if short:
            raise ConfigError(
                f"loader.episodes_per_task = {n}: {self.root} has fewer selected episodes for "
                f"{', '.join(short)}"
            )
        return sorted(i for rows in by_task.values() for i in rows[:n])

    def use_normalizers(self, proprio: Affine, action: Affine) -> None:
        """Replace the normalisers (finetuning keeps the pretrained policy's, whatever the selection)."""
        self.proprio_normalizer, self.action_normalizer = proprio, action

    def _build_normalizers(self, shard_stats: dict[str, Any]) -> None:
        cfg = self.config
        stored = ChunkingConfig(
            shard_stats["proprio_horizon"], shard_stats["action_horizon"], shard_stats["action_start"]
        )
        everything = len(self.selected_episodes) == len(self.episodes["episode_index"])
        if cfg.stats_source == "selection" and not everything:
            shard_stats = self._recompute_stats(selection_only=True)
        elif cfg.chunking != stored:  # the shards' stats are for other windows: same data, these windows
            shard_stats = self._recompute_stats(selection_only=False)
        self.stats = shard_stats
        proprio_key, action_key = STATS_KEYS[cfg.pose]

        def make(key: str) -> Affine:
            return build_affine(
                shard_stats,
                key,
                normalizer=cfg.normalizer,
                scope=cfg.stats_scope,
                normalize_rot6d=cfg.normalize_rot6d,
            )

        self.proprio_normalizer = make(proprio_key)
        self.action_normalizer = make(action_key)

    def _recompute_stats(self, *, selection_only: bool) -> dict[str, Any]:
        if selection_only:
            start, end, embodiment = self._episode_bounds
            rows = self.sample_rows
            names = [EMBODIMENTS[e] for e in embodiment]
        else:
            start = np.asarray(self.episodes["dataset_from_index"], dtype=np.int64)
            end = np.asarray(self.episodes["dataset_to_index"], dtype=np.int64)
            rows = np.arange(len(self.T))
            names = list(self.episodes["embodiment"])
        return compute_stats(
            self.T[rows],
            self.hand[rows],
            np.cumsum(end - start),
            names,
            self.config.chunking,
        )

    # -- access ---------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.sample_rows)

    def __getitem__(self, index: int | Sequence[int] | NDArray[np.int64]) -> dict[str, torch.Tensor]:
        if isinstance(index, int | np.integer):
            batch = self.get_batch(np.asarray([int(index)]))
            return {key: value[0] for key, value in batch.items()}
        return self.get_batch(np.asarray(index, dtype=np.int64))

    def _rows(self, idx: NDArray[np.int64]) -> NDArray[np.int64]:
        n = len(self)
        if np.any(idx < -n) or np.any(idx >= n):
            raise IndexError("sample index out of range")
        return np.where(idx < 0, idx + n, idx)

    def get_lowdim(self, idx: NDArray[np.int64]) -> dict[str, NDArray]:
        """Everything of a batch but the images, as numpy (cheap: no JPEG decoding)."""
        idx = self._rows(np.asarray(idx, dtype=np.int64))
        rows = self.sample_rows[idx]
        lo, hi = self.sample_episode_start[idx], self.sample_episode_end[idx]
        hist, hist_pad = window_indices(rows, lo, hi, self._hist_off)
        act, act_pad = window_indices(rows, lo, hi, self._act_off)
        rep = self._represent(
            PoseInputs(self.T[rows], self.T[hist], self.hand[hist], self.T[act], self.hand[act])
        )
        embodiment = self.sample_embodiment[idx]
        return {
            "proprio": self.proprio_normalizer.normalize(rep.proprio, embodiment).astype(np.float32),
            "proprio_is_pad": hist_pad,
            "action": self.action_normalizer.normalize(rep.action, embodiment).astype(np.float32),
            "action_is_pad": act_pad,
            "task_index": self.sample_task[idx],
            "embodiment": embodiment,
            "weight": self.sample_weight[idx],
            "index": rows,
            "episode_index": self.sample_episode[idx],
        }

    def get_batch(self, idx: NDArray[np.int64]) -> dict[str, torch.Tensor]:
        idx = self._rows(np.asarray(idx, dtype=np.int64))
        rows = self.sample_rows[idx]
        lo, hi = self.sample_episode_start[idx], self.sample_episode_end[idx]
        img, img_pad = window_indices(rows, lo, hi, self._img_off)
        images = self._buffers.take((len(idx), len(self._img_off), *self.image_shape))
        image_tensor = torch.from_numpy(images)
        for b, frame_rows in enumerate(img.tolist()):
            for i, row in enumerate(frame_rows):
                decode_rgb_into(self.images.get(row), images[b, i])
        lowdim = {key: torch.from_numpy(value) for key, value in self.get_lowdim(idx).items()}
        image = image_tensor.permute(0, 1, 4, 2, 3)
        return {"image": image, "image_is_pad": torch.from_numpy(img_pad), **lowdim}


def validation_split(train: ShardDataset) -> ShardDataset | None:
    """The held-out episodes of ``train``'s selection as a dataset normalised with ``train``'s
    normalisers (the model sees validation inputs exactly as it sees training inputs); None when
    nothing is held out."""
    if train.config.validation_episodes_per_task == 0 or len(train.held_out_episodes) == 0:
        return None
    held_out = ShardDataset(train.root, train.config, split="validation")
    held_out.use_normalizers(train.proprio_normalizer, train.action_normalizer)
    return held_out


def _worker_init(_: int) -> None:
    # One decode thread per worker: the workers are the parallelism.
    cv2.setNumThreads(1)
    torch.set_num_threads(1)


def make_dataloader(
    dataset: ShardDataset,
    *,
    batch_size: int = 64,
    num_workers: int = 2,
    shuffle: bool = True,
    seed: int = 0,
    drop_last: bool = False,
    prefetch_factor: int | None = 4,
    persistent_workers: bool = False,
    num_samples: int | None = None,
    multiprocessing_context: str | None = "forkserver",
) -> DataLoader:
    """A DataLoader whose workers build whole batches (``dataset[list_of_indices]``).

    ``num_samples`` (shuffled loaders only) sets the samples per pass, e.g. more than one epoch.
    Workers start from a forkserver by default: forking a process that already runs threads (zarr's
    event loop, a Prefect client, torch's pools) can deadlock a worker on an inherited lock.
    """
    generator = torch.Generator().manual_seed(seed)
    base: Sampler[int]
    if shuffle:
        base = RandomSampler(dataset, num_samples=num_samples, generator=generator)
    else:
        base = SequentialSampler(dataset)
    return DataLoader(
        dataset,
        sampler=BatchSampler(base, batch_size=batch_size, drop_last=drop_last),
        batch_size=None,
        num_workers=num_workers,
        worker_init_fn=_worker_init if num_workers else None,
        prefetch_factor=prefetch_factor if num_workers else None,
        persistent_workers=persistent_workers and num_workers > 0,
        multiprocessing_context=multiprocessing_context if num_workers else None,
    )


class ThreadedLoader:
    """Batches built by ``num_workers`` threads in this process (the fast path; no worker processes).

    JPEG decoding (libjpeg-turbo through imagecodecs) and ``pread`` release the GIL, so threads
    decode in parallel; and a batch never crosses a process boundary. With worker processes every
    batch's pixels (9.6 MB at 64 x 224 x 224 x 3) are copied into fresh shared memory, which on this
    kind of machine (no huge pages for shmem) adds a third to a half of the decode cost.
    Batches come in sampler order; ``num_workers * prefetch_factor`` batches are in flight.
    """

    def __init__(
        self,
        dataset: ShardDataset,
        *,
        batch_size: int = 64,
        num_workers: int = 2,
        shuffle: bool = True,
        seed: int = 0,
        drop_last: bool = False,
        prefetch_factor: int = 2,
        num_samples: int | None = None,
    ) -> None:
        if num_workers < 1 or prefetch_factor < 1:
            raise ValueError("num_workers and prefetch_factor must be at least 1")
        self.dataset = dataset
        self.num_workers = num_workers
        self.prefetch_factor = prefetch_factor
        self._seed = seed
        self._epoch = 0
        self._shuffle = shuffle
        self._num_samples = num_samples
        self._batch_size = batch_size
        self._drop_last = drop_last

    def _sampler(self) -> BatchSampler:
        base: Sampler[int]
        if self._shuffle:
            generator = torch.Generator().manual_seed(self._seed + self._epoch)
            base = RandomSampler(self.dataset, num_samples=self._num_samples, generator=generator)
        else:
            base = SequentialSampler(self.dataset)
        return BatchSampler(base, batch_size=self._batch_size, drop_last=self._drop_last)

    def __len__(self) -> int:
        return len(self._sampler())

    def __iter__(self) -> Iterator[dict[str, torch.Tensor]]:
        sampler = self._sampler()
        self._epoch += 1  # a new order each pass, reproducible from the seed
        window = self.num_workers * self.prefetch_factor
        with ThreadPoolExecutor(self.num_workers, thread_name_prefix="shard-loader") as pool:
            pending: deque[Future[dict[str, torch.Tensor]]] = deque()
            try:
                for indices in sampler:
                    pending.append(pool.submit(self.dataset.get_batch, np.asarray(indices, dtype=np.int64)))
                    if len(pending) >= window:
                        yield pending.popleft().result()
                while pending:
                    yield pending.popleft().result()
            finally:
                for future in pending:
                    future.cancel()
