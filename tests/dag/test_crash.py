"""Reliability: ``dvc repro`` killed with SIGKILL (its whole process group) at random points, then
recovered and rerun to completion, gives the same dataset as an uninterrupted run."""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import time

import pyarrow.parquet as pq
import pytest

from motiontrans.recovery import ATOMIC_LEFTOVER, recover
from motiontrans.testing import dagrepo
from tests.dag.conftest import EXPECTED_EPISODES, make_repo

pytestmark = pytest.mark.slow  # real dvc repro runs: about a minute and a half together

SEED = 20250611
KILLS = 2  # kill, recover and restart this many times before letting a run finish


def test_killed_repro_recovers_to_identical_dataset(tmp_path, raw_sessions, reference):
    repo = make_repo(tmp_path / "repo", raw_sessions)
    rng = random.Random(SEED)
    recovered: list[str] = []
    for _ in range(KILLS):
        # A random point within the expected duration of a full run (measured on the reference).
        delay = rng.uniform(0.05, 0.95) * reference.seconds
        proc = dagrepo.start_repro(repo)
        time.sleep(delay)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
        proc.stdout.close()
        recovered += recover(repo)
    final = dagrepo.repro(repo, timeout=600)
    assert final.returncode == 0, final.output
    clean, text = dagrepo.status_clean(repo)
    assert clean, text

    assert dagrepo.tree_digest(repo / "data/dataset") == reference.dataset, recovered
    ids = pq.read_table(repo / "data/dataset/meta/episodes.parquet").column("session_id").to_pylist()
    assert sorted(ids) == list(EXPECTED_EPISODES)  # none lost, none twice
    # No temporary output survives into the final state.
    assert not [p for p in (repo / "data").rglob(".*") if ATOMIC_LEFTOVER.match(p.name)]


def _dead_pid() -> int:
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def test_recover_repairs_what_dvc_does_not(tmp_path, raw_sessions, reference):
    """The crash leftovers DVC does not handle itself, made on purpose in a finished repo."""
    repo = tmp_path / "repo"
    shutil.copytree(reference.repo, repo, symlinks=True)
    dagrepo.dvc(repo, "config", "--local", "core.site_cache_dir", str(repo / ".dvc-site-cache"))
    dagrepo.commit(repo, "the state to come back to")
    assert dagrepo.status_clean(repo)[0]
    # 1. A complete temporary episode (stage killed just before its rename) inside data/prepared:
    #    the shards stage's dependency changes; shards skips the leftover (the session counts once).
    bucket = repo / "data/prepared/b0000"
    shutil.copytree(bucket / "human-0001", bucket / ".human-0001.k9x2.tmp")
    (repo / "data/.report.k9x2.tmp").mkdir()
    clean, text = dagrepo.status_clean(repo)
    assert not clean and "shards" in text
    rebuilt = tmp_path / "shards"
    dagrepo.run(repo, "motiontrans", "shards", "--prepared", "data/prepared", "--out", str(rebuilt))
    assert (rebuilt / "data/frames.parquet").read_bytes() == (
        repo / "data/dataset/data/frames.parquet"
    ).read_bytes()
    # 2. dvc.lock cut short by a kill while DVC rewrote it; 3. an rwlock file cut short.
    lock = (repo / "dvc.lock").read_text()
    (repo / "dvc.lock").write_text(lock[: len(lock) // 3] + "\n  bad: [")
    (repo / ".dvc/tmp").mkdir(exist_ok=True)
    (repo / ".dvc/tmp/rwlock").write_text('{"write": {"data/x": {"pid"')
    actions = recover(repo)
    assert actions == [
        "removed leftover temporary data/.report.k9x2.tmp",
        "removed leftover temporary data/prepared/b0000/.human-0001.k9x2.tmp",
        "removed .dvc/tmp/rwlock (not JSON; torn by a killed DVC process)",
        "dvc.lock did not parse (cut by a killed DVC process): restored the committed one",
    ]
    assert (repo / "dvc.lock").read_text() == lock
    assert dagrepo.status_clean(repo)[0]
    assert recover(repo) == []


def test_dvc_drops_rwlock_entries_of_killed_processes(tmp_path, reference):
    """DVC's rwlock names its holders by pid; a dead holder is removed by DVC itself."""
    repo = tmp_path / "repo"
    shutil.copytree(reference.repo, repo, symlinks=True)
    dagrepo.dvc(repo, "config", "--local", "core.site_cache_dir", str(repo / ".dvc-site-cache"))
    before = dagrepo.tree_digest(repo / "data/dataset")
    (repo / ".dvc/tmp").mkdir(exist_ok=True)
    holder = {"pid": _dead_pid(), "cmd": "dvc repro"}
    target = str((repo / "data/dataset").resolve())
    (repo / ".dvc/tmp/rwlock").write_text(json.dumps({"write": {target: holder}}))
    result = dagrepo.repro(repo, "shards", extra=("--force", "--single-item"), timeout=300)
    assert result.stages_run == ("shards",)
    assert "had been killed. Auto removed it from the lock file" in result.output
    assert dagrepo.tree_digest(repo / "data/dataset") == before
