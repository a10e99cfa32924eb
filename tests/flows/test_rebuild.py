"""rebuild_parallel: the per-session stages of a DVC pipeline on a local 2-worker Dask cluster."""

from __future__ import annotations

import os
from collections import Counter
from pathlib import Path

import pytest
import yaml

from flows.rebuild import rebuild_parallel
from motiontrans.index import write_index
from motiontrans.store import StoreError
from tests.flows.helpers import PY, dvc, make_repo
from tests.ingest.factories import write_human, write_robot
from tests.recording.factories import write_calibration

pytestmark = pytest.mark.usefixtures("prefect_api")

# Stand-in stages with the project DAG's shape. Each checks that its inputs exist (so running a
# stage before its upstream fails) and logs one file per invocation under runs/.
STAGE_PY = """\
import os, pathlib, sys
name, out, *inputs = sys.argv[1:]
missing = [i for i in inputs if not pathlib.Path(i).exists()]
if missing:
    sys.exit(f"{name}: missing {missing}")
runs = pathlib.Path("runs")
runs.mkdir(exist_ok=True)
(runs / f"{name}.{os.getpid()}").write_text(str(os.getppid()))
if pathlib.Path("fail", name).exists():
    sys.exit(f"{name}: told to fail")
out = pathlib.Path(out)
if name == "shards":
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("".join(p.name + "\\n" for p in sorted(pathlib.Path(inputs[0]).iterdir()) if p.is_dir()))
else:
    out.mkdir(parents=True, exist_ok=True)
    (out / "data.txt").write_text(name + "\\n")
"""


# (stage, foreach over, arguments after the stage's own address, extra deps, out)
PER_SESSION = [
    (
        "calibrate",
        "calibration",
        "out/calibration/${key} ${item.file}",
        ["${item.file}"],
        "out/calibration/${key}",
    ),
    (
        "ingest",
        "episodes",
        "out/ingest/${key} ${item.file} out/sim",
        ["${item.file}", "out/sim"],
        "out/ingest/${key}",
    ),
    (
        "retarget_human",
        "human",
        "out/retarget/${key} out/ingest/${key} out/calibration/${item.calibration}",
        ["out/ingest/${key}", "out/calibration/${item.calibration}"],
        "out/retarget/${key}",
    ),
    (
        "retarget_robot",
        "robot",
        "out/retarget/${key} out/ingest/${key}",
        ["out/ingest/${key}"],
        "out/retarget/${key}",
    ),
    (
        "prepare",
        "episodes",
        "out/prepared/${key} out/retarget/${key}",
        ["out/retarget/${key}"],
        "out/prepared/${key}",
    ),
]


def _dvc_yaml() -> str:
    # Not per-session, but the per-session ingest depends on it (like the simulator's synth).
    stages: dict = {"sim": {"cmd": f"{PY} stage.py sim out/sim", "deps": ["stage.py"], "outs": ["out/sim"]}}
    for name, over, args, deps, out in PER_SESSION:
        cmd = f"{PY} stage.py {name}@${{key}} {args}"
        stages[name] = {
            "foreach": f"${{{over}}}",
            "do": {"cmd": cmd, "deps": ["stage.py", *deps], "outs": [out]},
        }
    stages["shards"] = {
        "cmd": f"{PY} stage.py shards out/dataset/episodes.txt out/prepared",
        "deps": ["stage.py", "out/prepared"],
        "outs": ["out/dataset"],
    }
    return yaml.safe_dump({"vars": ["sessions.yaml"], "stages": stages}, sort_keys=False)


def _runs(repo: Path) -> Counter[str]:
    return Counter(p.name.split(".")[0] for p in (repo / "runs").iterdir())


def _per_session(ids: dict[str, str]) -> set[str]:
    """The per-session stage addresses for sessions {id: kind}."""
    out = set()
    for sid, kind in ids.items():
        if kind == "calibration":
            out.add(f"calibrate@{sid}")
        else:
            out |= {f"ingest@{sid}", f"retarget_{kind}@{sid}", f"prepare@{sid}"}
    return out


@pytest.mark.slow
def test_rebuild_parallel_runs_session_stages_on_dask_then_dvc_for_aggregates(tmp_path: Path) -> None:
    repo = make_repo(tmp_path / "repo", dvc_yaml="")
    (repo / "dvc.yaml").write_text(_dvc_yaml())
    (repo / "stage.py").write_text(STAGE_PY)
    raw = repo / "data/raw/sessions"
    raw.mkdir(parents=True)
    write_calibration(raw / "calib-0001.mcap")
    write_human(raw / "human-0001.mcap", session_id="human-0001")
    write_human(raw / "human-0002.mcap", session_id="human-0002")
    write_robot(raw / "robot-0001.mcap")
    write_index(repo / "data/raw", repo / "sessions.yaml")
    sessions = {
        "calib-0001": "calibration",
        "human-0001": "human",
        "human-0002": "human",
        "robot-0001": "robot",
    }

    result = rebuild_parallel(repo=str(repo), n_workers=2)

    assert set(result["ran"]) == _per_session(sessions) and len(result["ran"]) == 10
    assert 1 <= len(result["workers"]) <= 2 and os.getpid() not in result["workers"]  # on Dask workers
    # Each exactly once: sim first through DVC, the per-session ones on Dask, shards through DVC.
    assert _runs(repo) == Counter({a: 1 for a in _per_session(sessions)} | {"sim": 1, "shards": 1})
    assert (repo / "out/dataset/episodes.txt").read_text().split() == [
        "human-0001",
        "human-0002",
        "robot-0001",
    ]
    lock = yaml.safe_load((repo / "dvc.lock").read_text())["stages"]
    assert set(lock) == _per_session(sessions) | {"sim", "shards"}  # DVC recorded the Dask-run stages
    assert "up to date" in dvc(repo, "status")

    # Two more sessions, one of whose stages fails: the other is done and committed, the
    # failed one's downstream never runs, the aggregate is not rebuilt, and the flow fails.
    write_human(raw / "human-0003.mcap", session_id="human-0003")
    write_human(raw / "human-0004.mcap", session_id="human-0004")
    write_index(repo / "data/raw", repo / "sessions.yaml")
    (repo / "fail").mkdir()
    (repo / "fail/retarget_human@human-0004").write_text("")
    with pytest.raises(
        StoreError,
        match=r"1 stage\(s\) failed \(1 downstream not run\): retarget_human@human-0004: .*told to fail",
    ):
        rebuild_parallel(repo=str(repo), n_workers=2)
    counts = _runs(repo)
    assert counts["retarget_human@human-0004"] == 1 and counts["prepare@human-0004"] == 0
    assert counts["prepare@human-0003"] == 1 and counts["shards"] == 1
    lock = yaml.safe_load((repo / "dvc.lock").read_text())["stages"]
    assert {"ingest@human-0004", "prepare@human-0003"} <= set(lock)
    assert not {"retarget_human@human-0004", "prepare@human-0004"} & set(lock)

    # Fixed: the rerun does only what is left, then the aggregate.
    (repo / "fail/retarget_human@human-0004").unlink()
    again = rebuild_parallel(repo=str(repo), n_workers=2)
    assert set(again["ran"]) == {"retarget_human@human-0004", "prepare@human-0004"}
    counts = _runs(repo)
    assert counts["shards"] == 2 and counts["ingest@human-0004"] == 1 and counts["ingest@human-0001"] == 1
    assert counts["sim"] == 1 and sum(counts.values()) == 1 + 10 + 1 + (3 + 2) + 1 + 2
    assert (repo / "out/dataset/episodes.txt").read_text().split() == [
        "human-0001", "human-0002", "human-0003", "human-0004", "robot-0001"
    ]  # fmt: skip
    assert "up to date" in dvc(repo, "status")
