"""``labels``: the dataset's own action chunks executed on the simulated robot (the oracle).

For each robot episode of the evaluated tasks in a shard dataset, the robot is set up in the
episode's own scene, rebuilt from the recording alone: the scene name and the arrangement (task
props, params) with its clutter from the session's metadata (``sim_arrangement``, written by the
simulator's recorder), the fixed camera from the recording's camera extrinsic
(``T_world_camera = T_world_base @ T_base_camera``), and the start at the episode's first dataset
frame. At each policy step ``k = round(t * fps)`` the chunk is the loader's normalised action
chunk of the episode's frame ``k`` (:meth:`ShardDataset.get_lowdim`), decoded by the very function
that decodes a trained policy's outputs (:meth:`PolicyTransform.actions`: un-normalise,
relative -> absolute at the observation's current pose ``obs.wrist_poses[-1]``, rot6d), with the
dataset's normalisers; then the same chunk executor, anchor, safety box and controller as a model.

So ``labels`` must succeed wherever the scripted demonstrator does: when a learned policy fails and
``labels`` succeeds, the fault is in learning, not in the data, the transforms or the execution.
Nothing is read from ``.truth.json``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from motiontrans.dataset.chunking import ChunkingConfig
from motiontrans.dataset.images import ImageTransform
from motiontrans.dataset.loader import LoaderConfig, ShardDataset
from motiontrans.dataset.schema import EMBODIMENTS, EPISODES_FILE
from motiontrans.errors import ConfigError, SessionError
from motiontrans.geometry import FloatArray
from motiontrans.policy.transforms import PolicyTransform
from motiontrans.sim.recorders import arrangement_from_meta
from motiontrans.sim.tasks import Arrangement
from motiontrans.sim.world import Placement, robot_base_matrix

_ROBOT = EMBODIMENTS.index("robot")


@dataclass(frozen=True)
class LabelSource:
    """Where one robot episode's pieces are: its row in the shard dataset and its recording."""

    session_id: str
    task: str
    scene: str  # the dataset's record of it (the recording's name wins, see load_labels)
    dataset: Path  # the shard folder
    recording: Path  # the raw robot session (.mcap)


@dataclass(frozen=True)
class LabelData:
    """One robot episode as the labels policy executes it."""

    chunks: FloatArray  # (N, T_A, 15) the loader's normalised action chunk of each frame
    T_camera_wrist: FloatArray  # (N, 4, 4) the dataset's wrist poses (the start is frame 0)
    hand: FloatArray  # (N, 6)
    fps: float
    action_start: int  # the chunk's first action is for step k + action_start
    transform: PolicyTransform  # the dataset's normalisers, as a checkpoint would carry them
    scene: str
    T_world_camera: FloatArray
    arrangement: Arrangement
    distractors: dict[str, Placement]

    @property
    def duration_s(self) -> float:
        return (len(self.hand) - 1) / self.fps

    @property
    def action_horizon(self) -> int:
        return int(self.chunks.shape[1])


def labels_loader(dataset: Path) -> LoaderConfig:
    """The loader view the labels are read with: the robot episodes, the windows the shards' stats
    were computed for (so the normalisers are the shards' own, as in training), the rest default."""
    import json

    from motiontrans.dataset.schema import STATS_FILE

    path = Path(dataset) / STATS_FILE
    try:
        stats = json.loads(path.read_text())
    except FileNotFoundError:
        raise SessionError(
            path, "not a shard directory (no meta/stats.json)", code="labels.missing"
        ) from None
    chunking = ChunkingConfig(
        int(stats["proprio_horizon"]), int(stats["action_horizon"]), int(stats["action_start"])
    )
    return LoaderConfig(chunking=chunking, embodiments=("robot",))


def find_label_sources(dataset: Path, raw_dir: Path, tasks: Sequence[str]) -> list[LabelSource]:
    """The robot episodes of ``tasks`` in the shard folder ``dataset``, sorted by (task, session id);
    each needs its recording ``<session id>.mcap`` under ``raw_dir``."""
    import pyarrow.parquet as pq

    path = Path(dataset) / EPISODES_FILE
    if not path.is_file():
        raise SessionError(path, "not a shard directory (no meta/episodes.parquet)", code="labels.missing")
    ep = pq.read_table(path, columns=["session_id", "task_name", "embodiment", "scene"]).to_pydict()
    recordings = {p.stem: p for p in sorted(Path(raw_dir).rglob("*.mcap"))}
    out = []
    for sid, task, embodiment, scene in zip(
        ep["session_id"], ep["task_name"], ep["embodiment"], ep["scene"], strict=True
    ):
        if embodiment != "robot" or task not in tasks:
            continue
        if sid not in recordings:
            raise SessionError(
                path, f"robot episode {sid}: no recording {sid}.mcap under {raw_dir}", code="labels.missing"
            )
        out.append(LabelSource(str(sid), str(task), str(scene), Path(dataset), recordings[sid]))
    return sorted(out, key=lambda s: (s.task, s.session_id))


class LabelDataset:
    """A shard folder opened once (a worker's lifetime): its loader view and its transform."""

    def __init__(self, root: Path, loader: LoaderConfig | None = None) -> None:
        self.root = Path(root)
        self.dataset = ShardDataset(self.root, loader or labels_loader(self.root))
        store = self.dataset.info["image_store"]
        chunking = self.dataset.config.chunking
        # The run-time half of the loader, with the loader's state, as a checkpoint would carry it
        # (policy.checkpoint.transform_from_metadata); the labels never look at images.
        self.transform = PolicyTransform(
            image_transform=ImageTransform(out_width=int(store["width"]), out_height=int(store["height"])),
            pose=self.dataset.config.pose,
            proprio_normalizer=self.dataset.proprio_normalizer,
            action_normalizer=self.dataset.action_normalizer,
            tasks=tuple(str(t) for t in self.dataset.tasks["task_name"]),
            proprio_horizon=chunking.proprio_horizon,
        )
        self.fps = float(self.dataset.info["fps"])
        self.action_start = chunking.action_start

    def samples(self, session_id: str) -> np.ndarray:
        """The sample indices of the episode's frames 0..N-1 (the loader's current steps)."""
        ds = self.dataset
        rows = [i for i in ds.selected_episodes.tolist() if ds.episodes["session_id"][i] == session_id]
        if not rows:
            raise SessionError(
                self.root / EPISODES_FILE,
                f"no robot episode {session_id} in the dataset",
                code="labels.missing",
            )
        idx = np.flatnonzero(ds.sample_episode == rows[0])
        if len(idx) == 0:
            raise SessionError(
                self.root / EPISODES_FILE, f"robot episode {session_id} has no frames", code="labels.empty"
            )
        return idx

    def load(self, source: LabelSource) -> LabelData:
        from motiontrans.recording import read_session

        idx = self.samples(source.session_id)
        lowdim = self.dataset.get_lowdim(idx)
        rows = self.dataset.sample_rows[idx]
        if np.any(self.dataset.sample_embodiment[idx] != _ROBOT):
            raise SessionError(source.recording, "not a robot episode", code="labels.embodiment")
        session = read_session(source.recording, strict=False)
        try:
            meta, T_base_camera = session.meta, session.T_base_camera
        finally:
            session.close()
        try:
            arrangement, distractors = arrangement_from_meta(meta)
        except KeyError as exc:
            raise SessionError(source.recording, str(exc), code="labels.no_arrangement") from None
        if T_base_camera is None:
            raise SessionError(
                source.recording, "no camera extrinsic (T_base_camera)", code="labels.no_extrinsic"
            )
        return LabelData(
            chunks=np.asarray(lowdim["action"], dtype=np.float64),
            T_camera_wrist=self.dataset.T[rows].copy(),
            hand=self.dataset.hand[rows].copy(),
            fps=self.fps,
            action_start=self.action_start,
            transform=self.transform,
            scene=str(meta.scene or source.scene),
            T_world_camera=robot_base_matrix() @ np.asarray(T_base_camera, dtype=np.float64),
            arrangement=arrangement,
            distractors=dict(distractors),
        )


def labels_options(data: LabelData, time_limit_factor: float) -> dict[str, Any]:
    """``MotionTransEnv.reset`` options that set the episode's scene up (as replay does)."""
    from motiontrans.evaluate.replay import replay_options

    return replay_options(data, time_limit_factor)


def label_states(data: LabelData, T_now: FloatArray, t: float, embodiment: int = _ROBOT) -> FloatArray:
    """The absolute states (T_A, 15) of the chunk at time ``t``: the normalised label chunk of frame
    ``k = round(t * fps)`` (the last frame past the end) through :meth:`PolicyTransform.actions`,
    anchored at ``T_now`` (the observation's current pose), as ``Policy.act`` decodes a model's."""
    k = min(round(t * data.fps), len(data.chunks) - 1)
    return data.transform.actions(data.chunks[k], T_now, embodiment).states


def check_chunking(data: LabelData, policy_hz: int) -> None:
    if abs(data.fps - policy_hz) > 1e-9:
        raise ConfigError(
            f"labels: the dataset runs at {data.fps} fps, the evaluation's policy at {policy_hz} Hz"
        )
