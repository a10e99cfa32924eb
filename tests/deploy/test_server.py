"""``serve-policy`` as a user runs it: a subprocess on a free loopback port. Metadata on connect,
the same chunks as the in-process path, error replies that keep the connection (fuzz), several
clients, a shared token, and a clean exit on SIGTERM."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from pathlib import Path

import msgpack
import numpy as np
import pytest
from websockets.exceptions import ConnectionClosedOK, InvalidStatus
from websockets.sync.client import connect

from motiontrans.contract.protocol import PROTOCOL_VERSION, observation_to_wire
from motiontrans.contract.wire import MAX_MESSAGE_BYTES, pack, unpack
from motiontrans.deploy.robot.client import PolicyServerError, RemotePolicy
from motiontrans.deploy.robot.loop import ControlLoop
from motiontrans.deploy.robot.robot import ManualClock
from motiontrans.deploy.serve.config import TOKEN_ENV, ServeConfig
from motiontrans.deploy.serve.local import LocalPolicy
from motiontrans.deploy.serve.server import PolicyServer, ServerThread
from tests.deploy.conftest import observation
from tests.deploy.fakes import FakeRobot
from tests.deploy.helpers import ServerProcess


class Servers:
    """The module's one server process, restarted only if a test took it away (SIGTERM test)."""

    def __init__(self, checkpoint: Path) -> None:
        self.checkpoint = checkpoint
        self.current: ServerProcess | None = None

    def get(self) -> ServerProcess:
        if self.current is None:
            self.current = ServerProcess(self.checkpoint)
        return self.current

    def take(self) -> ServerProcess:
        proc, self.current = self.get(), None
        return proc


@pytest.fixture(scope="module")
def servers(checkpoint: Path) -> Iterator[Servers]:
    pool = Servers(checkpoint)
    yield pool
    if pool.current is not None:
        pool.current.kill()


@pytest.fixture
def server(servers: Servers) -> ServerProcess:
    return servers.get()


def _same_chunk(a: object, b: object) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("states", "wrist_poses", "hand_joints"))


def test_metadata_on_connect(server: ServerProcess, local_policy: LocalPolicy) -> None:
    with RemotePolicy(server.url) as client:
        meta = client.metadata
    assert meta["type"] == "metadata" and meta["protocol"] == PROTOCOL_VERSION
    assert meta["policy_id"] == local_policy.metadata["policy_id"]
    assert meta["policy_id"].startswith("sha256:")
    assert meta["tasks"] == ["pick_cup", "place_box"]
    assert meta["action"]["horizon"] == 16 and meta["action"]["start"] == 1
    assert meta["observation"]["wrist_poses"]["shape"] == [2, 4, 4]
    assert meta["max_message_bytes"] == MAX_MESSAGE_BYTES


def test_served_chunks_equal_the_in_process_ones(server: ServerProcess, local_policy: LocalPolicy) -> None:
    with RemotePolicy(server.url) as client:
        for seed in (3,):
            client.reset(seed)
            local_policy.reset(seed)
            for step in range(2):
                remote = client.infer(observation(step))
                local = local_policy.infer(observation(step))
                assert _same_chunk(remote.chunk, local.chunk)
                assert {"decode_ms", "infer_ms", "server_ms", "round_trip_ms"} <= set(remote.timing)


def test_several_clients_each_get_their_own_sequence(
    server: ServerProcess, local_policy: LocalPolicy
) -> None:
    clients = [RemotePolicy(server.url) for _ in range(2)]
    try:
        for seed, client in enumerate(clients):
            client.reset(seed)
        got: dict[int, list] = {seed: [] for seed in range(2)}
        for step in range(2):  # interleaved: each client's noise stream is its own
            for seed, client in enumerate(clients):
                got[seed].append(client.infer(observation(step)).chunk)
    finally:
        for client in clients:
            client.close()
    for seed in range(2):
        local_policy.reset(seed)
        for step in range(2):
            assert _same_chunk(got[seed][step], local_policy.infer(observation(step)).chunk)


def test_a_rollout_through_the_server_equals_the_in_process_one(
    server: ServerProcess, local_policy: LocalPolicy
) -> None:
    """The same loop, robot and seed: served and in-process give the same commands, bit for bit."""
    runs = []
    for link in (RemotePolicy(server.url), local_policy):
        clock = ManualClock()
        robot = FakeRobot(clock)
        log = ControlLoop(robot, link, clock).run("place_box", seed=11, ticks=20)
        assert [e.tick for e in log.of_kind("plan")] == [0, 16]
        runs.append(np.stack([np.concatenate([c.wrist_pose.ravel(), c.hand_joints]) for c in robot.commands]))
        if isinstance(link, RemotePolicy):
            link.close()
    assert runs[0].shape == (20, 22)
    assert np.array_equal(runs[0], runs[1])


def _error(ws, data: bytes | str) -> dict:
    ws.send(data)
    reply = unpack(ws.recv())
    assert reply["type"] == "error", reply
    assert "\n" not in reply["message"]
    return reply


def test_bad_requests_get_error_replies_and_keep_the_connection(server: ServerProcess) -> None:
    obs = observation_to_wire(observation())
    wrong = {**obs, "wrist_poses": np.zeros((3, 4, 4))}
    with connect(server.url, compression=None, max_size=None) as ws:
        unpack(ws.recv())  # metadata
        assert _error(ws, "hello")["code"] == "wire.text"
        assert _error(ws, b"\xc1")["code"] == "wire.malformed"
        assert _error(ws, pack({"type": "infer", "id": 1, "observation": wrong}))["code"] == "request.shape"
        reply = _error(ws, pack({"type": "infer", "id": 2, "observation": {**obs, "task": "fly"}}))
        assert (reply["code"], reply["id"]) == ("request.value", 2)
        assert _error(ws, pack({"type": "dance", "id": 3}))["code"] == "request.type"
        assert _error(ws, pack({"type": "reset"}))["code"] == "request.field"
        oversized = pack({"type": "infer", "id": 4, "pad": b"\x00" * MAX_MESSAGE_BYTES}, max_bytes=2**31)
        assert _error(ws, oversized)["code"] == "wire.too_large"
        ws.send(pack({"type": "infer", "id": 5, "observation": obs}))
        reply = unpack(ws.recv())
        assert reply["type"] == "chunk" and reply["id"] == 5
        assert reply["chunk"]["states"].shape == (16, 15)


def _fuzz_messages(rng: np.random.Generator, n: int) -> Iterator[bytes | str]:
    valid = pack({"type": "infer", "id": 1, "observation": observation_to_wire(observation())})
    leaves = [0, -1, 2**64 - 1, 1.5, float("nan"), "", "infer", b"", None, True, [], {}]
    for i in range(n):
        kind = i % 5
        if kind == 0:  # random bytes
            yield rng.bytes(int(rng.integers(0, 200)))
        elif kind == 1:  # the valid request, bytes flipped or cut
            data = bytearray(valid)
            for pos in rng.integers(0, len(data), int(rng.integers(1, 6))):
                data[pos] = int(rng.integers(0, 256))
            yield bytes(data[: int(rng.integers(1, len(data) + 1))]) if rng.random() < 0.3 else bytes(data)
        elif kind == 2:  # well-formed msgpack with random structure
            msg = {"type": str(rng.choice(["infer", "reset", "x"])), "id": int(rng.integers(-5, 5))}
            for key in rng.choice(["observation", "seed", "image", "task", "pad"], int(rng.integers(0, 3))):
                msg[str(key)] = leaves[int(rng.integers(len(leaves)))]
            yield msgpack.packb(msg, use_bin_type=True)
        elif kind == 3:  # valid request with one observation field replaced
            obs = observation_to_wire(observation())
            key = str(rng.choice(sorted(obs)))
            obs[key] = (
                leaves[int(rng.integers(len(leaves)))]
                if rng.random() < 0.5
                else np.zeros(
                    tuple(int(s) for s in rng.integers(0, 5, int(rng.integers(0, 4)))),
                    dtype=rng.choice(["<f8", "|u1"]),
                )
            )
            yield pack({"type": "infer", "id": i, "observation": obs})
        else:  # text frames
            yield "".join(chr(int(c)) for c in rng.integers(32, 0x2FF, int(rng.integers(0, 30))))


def test_fuzz_1000_random_messages(server: ServerProcess) -> None:
    rng = np.random.default_rng(1234)
    kinds: dict[str, int] = {}
    with connect(server.url, compression=None, max_size=None) as ws:
        unpack(ws.recv())
        for data in _fuzz_messages(rng, 1000):
            ws.send(data)
            reply = unpack(ws.recv())
            assert reply["type"] in ("error", "chunk", "ok")
            kinds[reply["type"]] = kinds.get(reply["type"], 0) + 1
            if reply["type"] == "error":
                assert reply["code"] != "server.internal", reply
    assert sum(kinds.values()) == 1000 and kinds["error"] >= 600, kinds
    with RemotePolicy(server.url) as client:  # still serving
        assert client.infer(observation()).chunk.states.shape == (16, 15)


def test_shared_token(local_policy: LocalPolicy, monkeypatch: pytest.MonkeyPatch) -> None:
    policy = local_policy._session.shared
    server = PolicyServer(policy, local_policy.metadata, ServeConfig(port=0, token="s3cret"))
    with ServerThread(server) as thread:
        for token in (None, "wrong"):
            with pytest.raises(InvalidStatus) as info:
                RemotePolicy(thread.url, token=token)
            assert info.value.response.status_code == 401
        with RemotePolicy(thread.url, token="s3cret") as client:
            assert client.infer(observation()).chunk.states.shape == (16, 15)
    assert TOKEN_ENV == "MOTIONTRANS_POLICY_TOKEN"


def test_client_raises_on_error_replies(server: ServerProcess) -> None:
    with RemotePolicy(server.url) as client:
        bad = observation(task="fly")
        with pytest.raises(PolicyServerError, match=r"request\.value: unknown task"):
            client.infer(bad)
        assert client.infer(observation()).chunk.states.shape == (16, 15)


def test_sigterm_closes_connections_and_exits_cleanly(servers: Servers) -> None:
    proc = servers.take()  # the module's server (last test of the file: no restart needed)
    try:
        with connect(proc.url, compression=None) as ws:
            unpack(ws.recv())
            proc.proc.send_signal(signal.SIGTERM)
            with pytest.raises(ConnectionClosedOK) as info:
                ws.recv(timeout=60)
            assert info.value.rcvd is not None and info.value.rcvd.code == 1001
        assert proc.wait() == 0
        assert proc.output[-1].strip() == "stopped"
    finally:
        proc.kill()
