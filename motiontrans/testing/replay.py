"""Human sessions the simulator makes, through the data half, ready for ``evaluate --policy replay``.

:func:`human_replay_inputs` records a small synth campaign of human tasks and runs each session
through calibrate -> ingest -> retarget -> prepare in this process, with the stages' own functions
and the given params (the embedded default's, read from a ``params.yaml``), into one folder:

- ``raw/`` the synth recordings (and their ``.truth.json`` sidecars, which the replay report reads);
- ``calibration/<id>.json``, ``ingest/<id>``, ``retarget/<id>``, ``prepared/<id>``.

The motions do not depend on the frame size (hand and head tracking come from the headset, the
calibration sessions are recorded at 1280x720 whatever the size), so small frames give the replays
of full-size data at a fraction of the rendering; the prepared images are shrunk too (replay never
looks at them). Used by the replay regression test and ``bench/replay_sr.py``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from motiontrans.calibration import CalibrationConfig, calibrate, write_calibration
from motiontrans.config import load_params
from motiontrans.dataset.prepare import PrepareConfig, prepare_session, write_prepared
from motiontrans.evaluate.run import ReplayInputs
from motiontrans.ingest.session import IngestConfig, ingest_session
from motiontrans.retarget.config import RetargetConfig
from motiontrans.sim.synth import SynthConfig, synth
from motiontrans.sim.tasks import TASKS


@dataclass(frozen=True)
class DataHalf:
    """The campaign's synth settings (operators, mounts, noise) and the data half's configs (each
    stage's params section)."""

    synth: SynthConfig = field(default_factory=SynthConfig)
    calibrate: CalibrationConfig = field(default_factory=CalibrationConfig)
    ingest: IngestConfig = field(default_factory=IngestConfig)
    retarget: RetargetConfig = field(default_factory=RetargetConfig)
    prepare: PrepareConfig = field(default_factory=PrepareConfig)

    @classmethod
    def from_params(cls, params: Path) -> DataHalf:
        return cls(
            load_params(params, "synth", SynthConfig),
            load_params(params, "calibrate", CalibrationConfig),
            load_params(params, "ingest", IngestConfig),
            load_params(params, "retarget", RetargetConfig),
            load_params(params, "prepare", PrepareConfig),
        )


@dataclass(frozen=True)
class HumanCampaign:
    """Which human sessions to make: ``episodes`` takes of each task, from synth seed ``seed``."""

    tasks: tuple[str, ...]
    episodes: int = 1
    seed: int = 0
    scene: str = "mixed"  # as the embedded default's synth.scene
    width: int = 64  # the human camera's frames (replay never looks at them)
    height: int = 36
    prepared_image: int = 32  # prepared image side (px)

    def __post_init__(self) -> None:
        robot = [t for t in self.tasks if TASKS.get(t).embodiment != "human"]
        if robot:
            raise ValueError(f"not human tasks (synth records no human take of them): {', '.join(robot)}")

    def synth_config(self, base: SynthConfig) -> SynthConfig:
        """``base`` (the params' synth section) for these tasks, takes, seed and frame size: with the
        embedded default's params and seed 0, its first takes are the embedded default's."""
        return dataclasses.replace(
            base,
            tasks=self.tasks,
            episodes=self.episodes,
            seed=self.seed,
            scene=self.scene,
            width=self.width,
            height=self.height,
            robot_demos={},
        )


def human_replay_inputs(campaign: HumanCampaign, root: Path, data: DataHalf | None = None) -> ReplayInputs:
    """Record ``campaign`` under ``root/raw`` and run it through the data half (see the module
    docstring); the folders ``evaluate --policy replay`` reads."""
    from stages.retarget import run_retarget_batch  # the stage's own batch: one solver for all

    data = data or DataHalf()
    root = Path(root)
    raw = root / "raw"
    synth(campaign.synth_config(data.synth), raw)
    calibration = root / "calibration"
    calibration.mkdir(parents=True, exist_ok=True)
    for recording in sorted(raw.glob("*-c*.mcap")):
        write_calibration(calibration / f"{recording.stem}.json", calibrate(recording, data.calibrate))
    for recording in sorted(raw.glob("*-h*.mcap")):
        ingest_session(recording, root / "ingest" / recording.stem, data.ingest)
    run_retarget_batch(root / "ingest", calibration, root / "retarget", data.retarget)
    side = campaign.prepared_image
    prepare = dataclasses.replace(data.prepare, image_width=side, image_height=side)
    for session in sorted(p.name for p in (root / "ingest").iterdir() if p.is_dir()):
        episode = prepare_session(root / "ingest" / session, root / "retarget" / session, prepare)
        write_prepared(episode, root / "prepared" / session)
    return ReplayInputs(root / "prepared", raw, calibration)
