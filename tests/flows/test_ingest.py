"""The ingestion flow, run in-process against a temporary Prefect server."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import fsspec
import pytest
import yaml

from flows.ingest import ingest_inbox
from motiontrans import store as st
from motiontrans.index import load_index
from tests.flows.helpers import AUTHOR, EMPTY_INDEX, drop, dvc, git, make_repo, recordings
from tests.ingest.factories import write_robot

pytestmark = pytest.mark.usefixtures("prefect_api")

GOOD = ["calib-0001", "human-0001", "human-0002", "human-0003", "robot-0001"]


def _ids(summary: dict, outcome: str) -> list[str]:
    return sorted(a["session_id"] for a in summary[outcome])


def _run(inbox: Path | str, repo: Path, **kwargs: object) -> dict:
    options = {"min_age_s": 0.0, "author": AUTHOR, "retry_delay_s": 0.0, **kwargs}
    return ingest_inbox(inbox=str(inbox), repo=str(repo), **options)


@pytest.mark.slow
def test_ingest_stores_quarantines_rebuilds_and_versions(tmp_path: Path) -> None:
    remote = tmp_path / "dvc-remote"
    repo = make_repo(tmp_path / "repo", remote=remote)
    originals = recordings(tmp_path / "made")
    inbox = tmp_path / "inbox"
    for path in originals.values():
        drop(path, inbox)
    first_commit = git(repo, "rev-parse", "HEAD").strip()

    summary = _run(inbox, repo)

    assert _ids(summary, "added") == GOOD
    assert [(a["name"], a["code"]) for a in summary["quarantined"]] == [("broken.mcap", "truncated")]
    assert summary["present"] == summary["conflict"] == summary["deferred"] == summary["failed"] == []
    assert list(inbox.iterdir()) == []
    store = repo / "data/raw/sessions"
    assert sorted(p.name for p in store.iterdir()) == [f"{s}.mcap" for s in GOOD]
    for sid in GOOD:
        assert (store / f"{sid}.mcap").read_bytes() == originals[sid].read_bytes()
    quarantine = repo / "data/quarantine"
    assert sorted(p.name for p in quarantine.iterdir()) == ["broken.mcap", "broken.reason.json"]
    reason = yaml.safe_load((quarantine / "broken.reason.json").read_text())
    assert reason["code"] == "truncated" and reason["session_id"] == "human-0009"
    assert (quarantine / "broken.mcap").read_bytes() == originals["bad"].read_bytes()

    index = load_index(repo / "sessions.yaml")
    assert sorted(index["calibration"]) == ["calib-0001"]
    assert sorted(index["episodes"]) == GOOD[1:]
    assert index["human"]["human-0002"] == {
        "file": "data/raw/sessions/human-0002.mcap",
        "calibration": "calib-0001",
        "bucket": "b0000",
    }
    assert (repo / "data/shards.txt").read_text().split() == GOOD[1:]  # the rebuild ran
    assert "up to date" in dvc(repo, "status")

    # One versioned state: only the index, dvc.lock and the raw store's DVC pointer, by our author.
    assert summary["commit"] == git(repo, "rev-parse", "HEAD").strip() != first_commit
    assert git(repo, "log", "-1", "--format=%an <%ae>").strip() == AUTHOR
    committed = git(repo, "show", "--name-only", "--format=", "HEAD").split()
    assert sorted(committed) == ["data/raw/.gitignore", "data/raw/sessions.dvc", "dvc.lock", "sessions.yaml"]
    assert summary["pushed"] == "storage" and any(p.is_file() for p in remote.rglob("*"))

    # Nothing new: no rebuild, no commit.
    again = _run(inbox, repo)
    assert again["rebuilt"] is False and again["commit"] is None
    assert git(repo, "rev-parse", "HEAD").strip() == summary["commit"]

    # The same recording again (another name): a no-op that empties the inbox, no new version.
    drop(originals["robot-0001"], inbox, "teleop-copy.mcap")
    same = _run(inbox, repo)
    assert _ids(same, "present") == ["robot-0001"] and same["commit"] is None
    assert list(inbox.iterdir()) == []

    # Another recording claiming a stored id: an error; the stored session is untouched.
    impostor = write_robot(tmp_path / "impostor.mcap", n=7)
    drop(impostor, inbox)
    with pytest.raises(st.StoreError, match=r"conflict with the store: impostor\.mcap"):
        _run(inbox, repo)
    assert (store / "robot-0001.mcap").read_bytes() == originals["robot-0001"].read_bytes()
    assert yaml.safe_load((quarantine / "impostor.reason.json").read_text())["code"] == "session_conflict"
    assert (quarantine / "impostor.mcap").read_bytes() == impostor.read_bytes()
    assert list(inbox.iterdir()) == [] and git(repo, "rev-parse", "HEAD").strip() == summary["commit"]


def test_human_waits_for_its_calibration_in_an_fsspec_inbox(tmp_path: Path) -> None:
    repo = tmp_path / "plain"  # not a git/DVC repo: store and index only
    repo.mkdir()
    made = recordings(tmp_path / "made")
    memory = fsspec.filesystem("memory")
    memory.pipe("/lab-inbox/demo-1.mcap", made["human-0001"].read_bytes())
    try:
        waiting = _run("memory://lab-inbox", repo, rebuild_command="")
        assert _ids(waiting, "deferred") == ["human-0001"] and waiting["added"] == []
        assert memory.exists("/lab-inbox/demo-1.mcap")  # stays until its calibration arrives
        assert not (repo / "sessions.yaml").exists() or load_index(repo / "sessions.yaml")["human"] == {}

        memory.pipe("/lab-inbox/zz-calib.mcap", made["calib-0001"].read_bytes())  # sorts after the human
        both = _run("memory://lab-inbox", repo, rebuild_command="")
        assert [a["session_id"] for a in both["added"]] == ["calib-0001", "human-0001"]  # calibration first
        assert both["commit"] is None and both["rebuilt"] is False
        assert memory.find("/lab-inbox") == []
        assert sorted(load_index(repo / "sessions.yaml")["episodes"]) == ["human-0001"]
    finally:
        with contextlib.suppress(FileNotFoundError):
            memory.rm("/lab-inbox", recursive=True)


def test_rerun_finishes_what_a_crash_left(tmp_path: Path) -> None:
    """The states a kill can leave (see motiontrans/store.py), built by hand, then one rerun."""
    repo = make_repo(tmp_path / "repo")
    made = recordings(tmp_path / "made")
    layout = st.StoreLayout.for_repo(repo)
    inbox = tmp_path / "inbox"
    # Killed after the link into the store but before the inbox copy was deleted; the index,
    # rebuild and commit never happened.
    drop(made["robot-0001"], inbox)
    layout.store.mkdir(parents=True)
    layout.session_path("robot-0001").write_bytes(made["robot-0001"].read_bytes())
    st.mark_pending(layout)
    # Killed in the middle of copying the next file, and of quarantining another.
    drop(made["calib-0001"], inbox)
    (layout.store / ".incoming-abc123.tmp").write_bytes(made["calib-0001"].read_bytes()[:100])
    layout.quarantine.mkdir(parents=True)
    (layout.quarantine / ".broken.mcap.xyz.tmp").write_bytes(b"partial")
    assert (repo / "sessions.yaml").read_text() == EMPTY_INDEX

    summary = _run(inbox, repo)

    assert _ids(summary, "present") == ["robot-0001"] and _ids(summary, "added") == ["calib-0001"]
    assert sorted(p.name for p in layout.store.iterdir()) == ["calib-0001.mcap", "robot-0001.mcap"]
    assert list(layout.quarantine.iterdir()) == [] and list(inbox.iterdir()) == []
    assert summary["index"]["added"] == ["calib-0001", "robot-0001"]
    assert (repo / "data/shards.txt").read_text() == "robot-0001\n"
    assert summary["commit"] and not st.is_pending(layout)


def test_transient_rebuild_failure_is_retried_and_a_held_lock_skips(tmp_path: Path) -> None:
    repo = tmp_path / "plain"
    repo.mkdir()
    flaky = tmp_path / "flaky.py"
    flaky.write_text(
        "import pathlib, sys\n"
        f"log = pathlib.Path({str(tmp_path / 'attempts')!r})\n"
        "log.write_text(log.read_text() + 'x' if log.exists() else 'x')\n"
        "sys.exit(0 if len(log.read_text()) >= 2 else 75)\n"
    )
    inbox = tmp_path / "inbox"
    drop(write_robot(tmp_path / "r.mcap"), inbox)
    layout = st.StoreLayout.for_repo(repo)
    with st.ingest_lock(layout):
        busy = _run(inbox, repo, lock_timeout_s=0.1)
    assert "another ingestion holds" in busy["skipped"] and len(list(inbox.iterdir())) == 1

    summary = _run(inbox, repo, rebuild_command=f"{sys.executable} {flaky}")
    assert summary["rebuilt"] is True and (tmp_path / "attempts").read_text() == "xx"  # failed once, retried
    assert _ids(summary, "added") == ["robot-0001"]
