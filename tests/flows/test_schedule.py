"""The scheduled ingestion for real: `prefect server start`, `motiontrans serve-ingest` every 5 s.

Everything runs on 127.0.0.1 with its own PREFECT_HOME; all processes are stopped at the end.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import time
import urllib.request
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from motiontrans.index import load_index
from tests.flows.helpers import AUTHOR, BIN, drop, git, make_repo, prefect_env, recordings

SERVER_START_S = 120
INGEST_WAIT_S = 240


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(process: subprocess.Popen[bytes]) -> None:
    """Stop a process and everything it started (its own session/process group)."""
    if process.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGTERM)
        with contextlib.suppress(subprocess.TimeoutExpired):
            process.wait(15)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGKILL)  # stragglers of the group (flow-run subprocesses)
    process.wait(15)


@contextlib.contextmanager
def _process(args: list[str], env: dict[str, str], log: Path) -> Iterator[subprocess.Popen[bytes]]:
    with open(log, "wb") as out:
        process = subprocess.Popen(
            args, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )
        try:
            yield process
        finally:
            _stop(process)


def _wait(what: str, check: Callable[[], bool], timeout_s: float, logs: list[Path], alive: list) -> None:
    """Poll ``check`` until true; fail with the logs when time runs out or a process died."""
    deadline = time.monotonic() + timeout_s
    dead: list = []
    while time.monotonic() < deadline and not dead:
        if check():
            return
        dead = [p.args[:2] for p in alive if p.poll() is not None]
        time.sleep(0.5)
    tails = "\n".join(f"--- {log.name}\n" + log.read_text(errors="replace")[-3000:] for log in logs)
    pytest.fail(f"{what}: not reached in {timeout_s} s (exited: {dead})\n{tails}")


def _api(url: str, path: str, body: dict | None = None) -> object:
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(url + path, data=data, headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(request, timeout=10) as response:
        return json.loads(response.read())


@pytest.mark.slow
def test_serve_ingest_on_a_schedule(tmp_path: Path) -> None:
    port = _free_port()
    api = f"http://127.0.0.1:{port}/api"
    home = tmp_path / "prefect-home"
    env = prefect_env(home, None)
    server_env = {
        **env,
        "PREFECT_SERVER_SERVICES_SCHEDULER_LOOP_SECONDS": "1",  # schedule the new deployment promptly
        "PREFECT_SERVER_UI_ENABLED": "false",
    }
    repo = make_repo(tmp_path / "repo")
    made = recordings(tmp_path / "made")
    inbox = tmp_path / "inbox"
    inbox.mkdir()
    logs = [tmp_path / "server.log", tmp_path / "serve.log"]

    server_cmd = [
        str(BIN / "prefect"),
        "server",
        "start",
        "--host",
        "127.0.0.1",
        "--port",
        str(port),
        "--no-ui",
    ]
    with _process(server_cmd, server_env, logs[0]) as server:

        def healthy() -> bool:
            try:
                return _api(api, "/health") is True
            except OSError:
                return False

        _wait("server health", healthy, SERVER_START_S, logs[:1], [server])
        serve_env = {**env, "PREFECT_API_URL": api, "PREFECT_RUNNER_POLL_FREQUENCY": "1"}
        serve_cmd = [
            str(BIN / "motiontrans"), "serve-ingest", "--inbox", str(inbox), "--interval", "5",
            "--repo", str(repo), "--min-age", "0", "--retry-delay", "1", "--author", AUTHOR,
        ]  # fmt: skip
        with _process(serve_cmd, serve_env, logs[1]) as serving:
            drop(made["robot-0001"], inbox, "teleop.mcap")
            drop(made["bad"], inbox, "broken.mcap")
            quarantine = repo / "data/quarantine"

            def ingested() -> bool:
                shards = repo / "data/shards.txt"
                return (
                    (quarantine / "broken.reason.json").exists()
                    and shards.exists()
                    and shards.read_text() == "robot-0001\n"
                    and git(repo, "log", "-1", "--format=%an <%ae>").strip() == AUTHOR
                )

            _wait("ingestion by the scheduled flow", ingested, INGEST_WAIT_S, logs, [server, serving])

            assert (repo / "data/raw/sessions/robot-0001.mcap").read_bytes() == made[
                "robot-0001"
            ].read_bytes()
            assert sorted(load_index(repo / "sessions.yaml")["episodes"]) == ["robot-0001"]
            reason = json.loads((quarantine / "broken.reason.json").read_text())
            assert reason["code"] == "truncated" and reason["source"] == str(inbox / "broken.mcap")
            assert (quarantine / "broken.mcap").read_bytes() == made["bad"].read_bytes()
            assert sorted(p.name for p in inbox.iterdir()) == []
            # It was the served deployment's runs that did it.
            [deployment] = _api(api, "/deployments/filter", {})
            assert deployment["name"] == "scheduled-ingest" and deployment["parameters"]["inbox"] == str(
                inbox
            )

            def a_run_completed() -> bool:
                runs = _api(api, "/flow_runs/filter", {})
                return any(
                    r["deployment_id"] == deployment["id"] and r["state_type"] == "COMPLETED" for r in runs
                )

            _wait("a completed scheduled run", a_run_completed, 60, logs, [server, serving])
