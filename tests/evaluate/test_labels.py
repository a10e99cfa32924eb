"""``labels``: the dataset's own action chunks through the policy path must succeed (the oracle),
and ``evaluate.scene: mixed`` draws each arrangement's scene like synth's mixed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from motiontrans.dataset.prepare import prepare_session, write_prepared
from motiontrans.dataset.shards import ShardsConfig, build_shards
from motiontrans.errors import ConfigError
from motiontrans.evaluate.labels import LabelDataset, find_label_sources, label_states
from motiontrans.evaluate.policies import POLICIES
from motiontrans.evaluate.run import (
    MIXED_SCENES,
    EvaluateConfig,
    LabelInputs,
    evaluate,
    evaluation_scene,
    jobs,
)
from motiontrans.ingest.session import IngestConfig, ingest_session
from motiontrans.sim.scenes import SCENES
from motiontrans.sim.synth import MIXED_SCENES as SYNTH_MIXED
from motiontrans.sim.synth import SynthConfig, synth
from motiontrans.sim.tasks import TASKS
from stages.retarget import run_retarget
from tests.dataset.conftest import SMALL

# The robot tasks of the demo (params.yaml synth.tasks / evaluate.tasks).
ROBOT_TASKS = ("bread_pad", "bread_platform", "capybara_ppad", "mango_bowl", "press_mouse", "push_cube")


@pytest.fixture(scope="module")
def labels_inputs(tmp_path_factory: pytest.TempPathFactory) -> LabelInputs:
    """One simulated robot session of each robot task, through ingest, retarget, prepare and shards
    (tiny frames: the labels never look at them)."""
    root = tmp_path_factory.mktemp("labels")
    raw = root / "raw"
    synth(SynthConfig(tasks=ROBOT_TASKS, episodes=1, scene="mixed", width=64, height=36), raw)
    prepared = []
    for recording in sorted(raw.glob("*.mcap")):
        sid = recording.stem
        ingest_session(recording, root / "ingest" / sid, IngestConfig())
        run_retarget(root / "ingest" / sid, None, root / "retarget" / sid)
        out = root / "prepared" / sid
        write_prepared(prepare_session(root / "ingest" / sid, root / "retarget" / sid, SMALL), out)
        prepared.append(out)
    build_shards(prepared, root / "dataset", ShardsConfig())
    return LabelInputs(root / "dataset", raw)


def test_labels_is_a_registered_policy() -> None:
    assert "labels" in POLICIES
    assert all(TASKS.get(t).embodiment == "robot" for t in ROBOT_TASKS)


def test_labels_succeed_on_every_robot_task(labels_inputs: LabelInputs, tmp_path: Path) -> None:
    config = EvaluateConfig(
        policy="labels", tasks=ROBOT_TASKS, record=False, workers=1, width=32, height=18, distractors=False
    )
    todo = jobs(config, labels=labels_inputs)
    assert [j.task for j in todo] == sorted(ROBOT_TASKS)
    result = evaluate(config, tmp_path / "labels", labels=labels_inputs)
    outcomes = {r.result.outcome.task: r.result.outcome for r in result.results}
    failed = {t: (o.failure, round(o.score, 3)) for t, o in outcomes.items() if not o.success}
    assert set(outcomes) == set(ROBOT_TASKS)
    assert not failed


def test_labels_decode_back_to_the_recorded_poses(labels_inputs: LabelInputs) -> None:
    """Anchored at the recorded pose of frame k, the chunk is the recorded poses k+1.. (the loader's
    encoding and the policy's decoding are inverse: nothing is lost on the way)."""
    source = find_label_sources(labels_inputs.dataset, labels_inputs.raw, ("press_mouse",))[0]
    data = LabelDataset(source.dataset).load(source)
    k = 5
    states = label_states(data, data.T_camera_wrist[k], k / data.fps)
    np.testing.assert_allclose(states[:3, :3], data.T_camera_wrist[k + 1 : k + 4, :3, 3], atol=1e-5)
    np.testing.assert_allclose(states[:3, 9:], data.hand[k + 1 : k + 4], atol=1e-5)
    assert data.scene in SCENES


def test_recorded_arrangements_roll_the_policy_out_in_the_episodes_own_scenes(
    labels_inputs: LabelInputs, tmp_path: Path
) -> None:
    """``arrangement_source: recorded``: the run's policy (here hold) starts from each recorded
    episode's arrangement, one job per episode, at most ``arrangements`` a task."""
    tasks = ("press_mouse", "push_cube")
    common = dict(tasks=tasks, record=False, workers=1, width=32, height=18, distractors=False)
    config = EvaluateConfig(policy="hold", arrangement_source="recorded", **common)  # type: ignore[arg-type]
    todo = jobs(config, labels=labels_inputs)
    assert [(j.task, j.session_id) for j in todo] == [(t, f"{t}-r0000") for t in tasks]
    result = evaluate(config, tmp_path / "hold", labels=labels_inputs)
    assert [(r.job.session_id, r.result.outcome.success) for r in result.results] == [
        ("press_mouse-r0000", False),
        ("push_cube-r0000", False),
    ]
    assert "in their own recorded scenes" in result.table
    with pytest.raises(ConfigError, match="recorded"):
        jobs(config)
    with pytest.raises(ConfigError, match="scripted"):
        EvaluateConfig(policy="scripted", arrangement_source="recorded")


def test_labels_needs_the_dataset() -> None:
    with pytest.raises(ConfigError, match="labels"):
        jobs(EvaluateConfig(policy="labels", tasks=("press_mouse",)))


def test_mixed_scene_draw_is_deterministic_and_covers_the_scenes() -> None:
    assert MIXED_SCENES == SYNTH_MIXED
    config = EvaluateConfig(scene="mixed", arrangements=20)
    drawn = [evaluation_scene(config, "press_mouse", i) for i in range(20)]
    assert drawn == [evaluation_scene(config, "press_mouse", i) for i in range(20)]
    assert set(drawn) <= set(SCENES.names()) and len(set(drawn)) > 1
    other_set = EvaluateConfig(scene="mixed", seed_set=1)
    assert drawn != [evaluation_scene(other_set, "press_mouse", i) for i in range(20)]
    fixed = EvaluateConfig(scene="wood_desk")
    assert {evaluation_scene(fixed, "press_mouse", i) for i in range(5)} == {"wood_desk"}
    with pytest.raises(ConfigError, match="mixed"):
        EvaluateConfig(scene="moon")
