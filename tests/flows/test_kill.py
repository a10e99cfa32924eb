"""kill -9 the ingestion at a random moment, several times, then let it finish: nothing lost,
nothing stored twice. Random only in *when* it kills; what it asserts is fixed, and every failure
message names the seed and the kill delays. A smoke test: each leftover a kill can leave is also
planted on purpose, deterministically, in tests/flows/test_recovery.py."""

from __future__ import annotations

import contextlib
import json
import os
import random
import signal
import subprocess
import time
from pathlib import Path

import pytest

from motiontrans import store as st
from motiontrans.index import load_index
from tests.flows.helpers import AUTHOR, BIN, drop, dvc, git, make_repo, prefect_env, recordings

# Each round drops new recordings, then kills the run after a random delay counted from "Beginning
# flow run": half the time within the first 0.5 s (the moves: about 0.1 s a file here), else
# within 0.5-3 s (index, dvc add, dvc repro, commit: about 2.5 s here). A round may also finish.
ROUNDS = (
    {"calib.mcap": "calib-0001", "demo-1.mcap": "human-0001", "broken.mcap": "bad"},
    {"demo-2.mcap": "human-0002", "teleop.mcap": "robot-0001", "teleop-again.mcap": "robot-0001"},
    {"demo-3.mcap": "human-0003"},
)
START_TIMEOUT_S = 60
GOOD = ["calib-0001", "human-0001", "human-0002", "human-0003", "robot-0001"]


def _ingest(inbox: Path, repo: Path, env: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
    args = [
        str(BIN / "motiontrans"), "ingest-inbox", "--inbox", str(inbox), "--repo", str(repo),
        "--min-age", "0", "--retry-delay", "0", "--author", AUTHOR,
    ]  # fmt: skip
    with open(log, "wb") as out:
        return subprocess.Popen(args, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)


def _kill_group(process: subprocess.Popen[bytes]) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGKILL)  # kill -9 of the ingestion and whatever it started
    process.wait(30)


def _invariants(
    repo: Path, inbox: Path, dropped: dict[str, bytes], originals: dict[str, Path], note: str
) -> None:
    """What must hold after any kill: every recording is somewhere, none is stored twice or torn."""
    layout = st.StoreLayout.for_repo(repo)
    stored = {p.name[: -len(".mcap")]: p.read_bytes() for p in layout.store.glob("*.mcap")}
    assert set(stored) <= set(GOOD), note
    in_inbox = {p.read_bytes() for p in inbox.glob("*.mcap")}
    quarantined = [p.read_bytes() for p in layout.quarantine.glob("*.mcap")]
    assert len(quarantined) <= 1, note  # the one broken recording, never twice
    contents = set(stored.values()) | in_inbox | set(quarantined)
    for name, data in dropped.items():
        assert data in contents, f"{note}: {name} lost"
    for sid, data in stored.items():  # complete and byte-identical: a torn copy never has a final name
        assert data == originals[sid].read_bytes(), note


def _kill_delay(rng: random.Random) -> float:
    return round(rng.uniform(0.0, 0.5) if rng.random() < 0.5 else rng.uniform(0.5, 3.0), 3)


@pytest.mark.slow
def test_kill_9_at_random_points_then_rerun(tmp_path: Path, prefect_api: str) -> None:
    seed = random.SystemRandom().randrange(2**32)
    rng = random.Random(seed)
    repo = make_repo(tmp_path / "repo")
    originals = recordings(tmp_path / "made")
    inbox = tmp_path / "inbox"
    env = prefect_env(tmp_path / "prefect-home", prefect_api)
    dropped: dict[str, bytes] = {}
    delays: list[float] = []
    for number, batch in enumerate(ROUNDS):
        for name, sid in batch.items():
            dropped[name] = drop(originals[sid], inbox, name).read_bytes()
        log = tmp_path / f"run-{number}.log"
        process = _ingest(inbox, repo, env, log)
        deadline = time.monotonic() + START_TIMEOUT_S
        while b"Beginning flow run" not in log.read_bytes() and process.poll() is None:
            assert time.monotonic() < deadline, f"seed {seed}, kills {delays} s: {log.read_text()}"
            time.sleep(0.02)
        delays.append(_kill_delay(rng))
        time.sleep(delays[-1])
        _kill_group(process)
        _invariants(repo, inbox, dropped, originals, f"seed {seed}, kills {delays} s after the flow began")

    note = f"seed {seed}, kills {delays} s after the flow began"
    final = tmp_path / "final.log"
    process = _ingest(inbox, repo, env, final)
    assert process.wait(180) == 0, f"{note}\n{final.read_text()}"

    layout = st.StoreLayout.for_repo(repo)
    assert sorted(p.name for p in layout.store.iterdir()) == [f"{s}.mcap" for s in GOOD], note  # no temps
    for sid in GOOD:
        assert layout.session_path(sid).read_bytes() == originals[sid].read_bytes(), note
    assert sorted(p.name for p in layout.quarantine.iterdir()) == ["broken.mcap", "broken.reason.json"], note
    assert json.loads((layout.quarantine / "broken.reason.json").read_text())["code"] == "truncated", note
    assert list(inbox.iterdir()) == [], note
    index = load_index(repo / "sessions.yaml")
    assert sorted(index["calibration"]) + sorted(index["episodes"]) == GOOD, note
    assert (repo / "data/shards.txt").read_text().split() == GOOD[1:], note
    assert "up to date" in dvc(repo, "status"), note
    assert not git(repo, "status", "--porcelain", "--", "sessions.yaml", "dvc.lock").strip(), (
        note
    )  # committed
    assert git(repo, "show", "HEAD:sessions.yaml") == (repo / "sessions.yaml").read_text(), note
    assert not layout.pending_path.exists(), note
