"""``dvc repro`` over the project's dvc.yaml: full build, no-op rerun, adding one session.

The tests share one repo (``reference``) and run in file order: the add-one test comes last.
"""

from __future__ import annotations

import json

import pyarrow.parquet as pq
import pytest

from motiontrans.testing import dagrepo
from tests.dag.conftest import ADDED_SESSION, CALIBRATION_ID, EXPECTED_EPISODES, add_sessions

pytestmark = pytest.mark.slow  # real dvc repro runs: about a minute and a half together

# The aggregate stages of the project's dvc.yaml: shards, report, dataset_view, ...
AGGREGATES = tuple(dagrepo.aggregate_stages(dagrepo.dag_document()))


def bucket_stage(bucket: str, name: str) -> str:
    return f"pipelines/sessions/{bucket}/dvc.yaml:{name}"


FIRST_BUCKET = tuple(bucket_stage("b0000", n) for n in ("calibrate", "ingest", "retarget", "prepare"))


def episode_ids(repo) -> list[str]:
    return pq.read_table(repo / "data/dataset/meta/episodes.parquet").column("session_id").to_pylist()


def test_full_repro_builds_shards_and_report(reference):
    repo, first = reference.repo, reference.first
    # One bucket holds the five sessions: four processes for the per-session stages, in order
    # (calibration before retargeting), then the aggregates.
    assert set(first.stages_run) == {*FIRST_BUCKET, *AGGREGATES}
    assert len(first.stages_run) == len(set(first.stages_run)) == 4 + len(AGGREGATES)
    order = {name: i for i, name in enumerate(first.stages_run)}
    calibrate, ingest, retarget, prepare = FIRST_BUCKET
    assert order[calibrate] < order[retarget] and order[ingest] < order[retarget] < order[prepare]
    assert order[prepare] < order["shards"]
    assert set(first.stages_run[-len(AGGREGATES) :]) == set(AGGREGATES)
    for sid in EXPECTED_EPISODES:
        for root in ("data/ingest", "data/retarget", "data/prepared"):
            assert (repo / root / "b0000" / sid).is_dir(), (root, sid)
    assert {"shards", "report"} <= set(AGGREGATES)

    info = json.loads((repo / "data/dataset/meta/info.json").read_text())
    assert info["totals"]["episodes"] == 4
    assert info["totals"]["human_episodes"] == 2 and info["totals"]["robot_episodes"] == 2
    assert info["totals"]["skipped_sessions"] == 0
    assert sorted(episode_ids(repo)) == list(EXPECTED_EPISODES)
    calibration = json.loads((repo / f"data/calibration/{CALIBRATION_ID}.json").read_text())
    assert calibration["passed"] is True
    document = dagrepo.dag_document()
    for name in AGGREGATES:
        for path in dagrepo.stage_outputs(document["stages"][name]):
            assert (repo / path).exists(), (name, path)
    for name in ("report.md", "sessions.csv", "metrics.json", "wrist_coverage.png", "quality.png"):
        assert (repo / "data/report" / name).is_file(), name
    metrics = json.loads((repo / "data/report/metrics.json").read_text())
    assert metrics["episodes"] == 4
    assert set(reference.dataset) >= {"meta/info.json", "meta/episodes.parquet", "meta/stats.json"}


def test_second_repro_reruns_nothing(reference):
    again = dagrepo.repro(reference.repo, timeout=300)
    assert again.stages_run == ()
    assert "Data and pipelines are up to date." in again.output
    clean, text = dagrepo.status_clean(reference.repo)
    assert clean, text


def test_adding_one_session_reruns_only_its_stages_and_the_aggregates(reference, raw_sessions):
    repo = reference.repo
    add_sessions(repo, raw_sessions, (ADDED_SESSION,))
    result = dagrepo.repro(repo, timeout=300)
    # The new session fills a new bucket; the first bucket does not run again.
    assert result.stages_run[:3] == tuple(bucket_stage("b0001", n) for n in ("ingest", "retarget", "prepare"))
    assert sorted(result.stages_run[3:]) == sorted(AGGREGATES)
    assert sorted(episode_ids(repo)) == sorted((*EXPECTED_EPISODES, ADDED_SESSION))
    clean, text = dagrepo.status_clean(repo)
    assert clean, text
