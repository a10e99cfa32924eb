"""openpi's own client (``openpi-client`` 0.1.2, a test dependency: the Makefile installs it with
``--no-deps``, see docs/deployment.md) against ``serve-policy`` as a user runs it: a subprocess
on a loopback port with a shared token. Metadata, 20 infers whose chunks are the in-process ones
bit for bit, malformed requests that raise on the client and keep the connection, a wrong key
refused, ``/healthz`` behind the token, and our own client on the same server."""

from __future__ import annotations

import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from openpi_client import msgpack_numpy
from openpi_client.websocket_client_policy import WebsocketClientPolicy
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from motiontrans.contract.poses import state_from_pose
from motiontrans.contract.types import Observation
from motiontrans.contract.wire import MAX_MESSAGE_BYTES
from motiontrans.deploy.robot.client import RemotePolicy
from motiontrans.deploy.serve.config import TOKEN_ENV, ServeConfig
from motiontrans.deploy.serve.local import LocalPolicy
from motiontrans.deploy.serve.server import PolicyServer, ServerThread, authorized
from tests.deploy.conftest import observation
from tests.deploy.helpers import ServerProcess

KEY = "openpi-s3cret"
# openpi-client 0.1.2 opens its connection without a context manager, which websockets 17 deprecates.
pytestmark = pytest.mark.filterwarnings("ignore:connect\\(\\) must be used as a context manager")


@pytest.fixture(scope="module")
def server(checkpoint: Path) -> Iterator[ServerProcess]:
    proc = ServerProcess(checkpoint, env={TOKEN_ENV: KEY})
    yield proc
    proc.kill()


@pytest.fixture
def client(server: ServerProcess) -> Iterator[WebsocketClientPolicy]:
    policy = WebsocketClientPolicy(server.url, api_key=KEY)
    yield policy
    policy._ws.close()  # the 0.1.2 client has no close(); its connection is this attribute


def openpi_observation(obs: Observation) -> dict[str, object]:
    """An observation as an openpi runtime sends it: ``observation/`` keys and a ``prompt``."""
    return {
        "observation/image": obs.image,
        "observation/wrist_poses": obs.wrist_poses,
        "observation/hand_joints": obs.hand_joints,
        "prompt": obs.task,
    }


def test_metadata_on_connect(client: WebsocketClientPolicy, local_policy: LocalPolicy) -> None:
    meta = client.get_server_metadata()
    assert meta == {**local_policy.metadata, "max_message_bytes": MAX_MESSAGE_BYTES}
    assert meta["action"]["horizon"] == 16 and len(meta["action"]["state_names"]) == 15


def test_20_infers_give_protocol_v1s_chunks(
    client: WebsocketClientPolicy, server: ServerProcess, local_policy: LocalPolicy
) -> None:
    """The reference is our own client on the same server (a new connection's noise starts from
    seed 0, whichever dialect it speaks); the first chunk is also the in-process one (test_server
    proves the rest of that equality: an in-process call costs seconds on a loaded 2-core box)."""
    results = [client.infer(openpi_observation(observation(step))) for step in range(20)]
    with RemotePolicy(server.url, token=KEY) as ours:
        ours.reset(0)
        reference = [ours.infer(observation(step)).chunk for step in range(20)]
    for result, chunk in zip(results, reference, strict=True):
        assert set(result) == {"actions", "wrist_poses", "hand_joints", "server_timing"}
        assert result["actions"].shape == (16, 15) and result["actions"].dtype == np.float64
        assert np.array_equal(result["actions"], chunk.states)
        assert np.array_equal(result["wrist_poses"], chunk.wrist_poses)
        assert np.array_equal(result["hand_joints"], chunk.hand_joints)
        assert set(result["server_timing"]) == {"decode_ms", "infer_ms", "server_ms"}
    local_policy.reset(0)
    assert np.array_equal(results[0]["actions"], local_policy.infer(observation(0)).chunk.states)
    assert len({r["actions"].tobytes() for r in results}) == 20  # fresh noise and inputs each step


def test_state_and_bare_names_are_the_same_observation(server: ServerProcess) -> None:
    obs = observation(3)
    as_state = {
        "observation/image": obs.image,
        "observation/state": state_from_pose(obs.wrist_poses, obs.hand_joints),
        "prompt": obs.task,
    }
    bare = {
        "image": obs.image,
        "wrist_poses": obs.wrist_poses,
        "hand_joints": obs.hand_joints,
        "task": obs.task,
    }
    chunks = []
    for request in (openpi_observation(obs), as_state, bare):
        policy = WebsocketClientPolicy(server.url, api_key=KEY)  # each from seed 0
        chunks.append(policy.infer(request)["actions"])
        policy._ws.close()
    assert np.array_equal(chunks[0], chunks[1]) and np.array_equal(chunks[0], chunks[2])


@pytest.mark.parametrize(
    "change, message",
    [
        ({"prompt": "fly"}, "request.value: unknown task 'fly'"),
        (
            {"observation/wrist_image": np.zeros((8, 8, 3), np.uint8)},
            "unknown key(s) observation/wrist_image",
        ),
        ({"observation/hand_joints": np.zeros((2, 7))}, "request.shape: hand_joints: expected shape [2, 6]"),
        ({"observation/image": np.array(["not", "pixels"])}, "wire.dtype: array dtype '<U6' is not allowed"),
        ({"task": "place_box"}, "request.field: observation: 'prompt' and 'task' are one field"),
    ],
)
def test_malformed_requests_raise_and_keep_the_connection(
    client: WebsocketClientPolicy, change: dict[str, object], message: str
) -> None:
    request = {**openpi_observation(observation()), **change}
    with pytest.raises(RuntimeError) as info:
        client.infer(request)
    assert str(info.value).startswith("Error in inference server:\n")
    assert message in str(info.value) and str(info.value).count("\n") == 1
    assert client.infer(openpi_observation(observation()))["actions"].shape == (16, 15)


def test_missing_key_raises(client: WebsocketClientPolicy) -> None:
    request = openpi_observation(observation())
    del request["prompt"]
    with pytest.raises(RuntimeError, match=r"request\.field: observation: missing field 'task'"):
        client.infer(request)


def test_an_oversized_request_raises(client: WebsocketClientPolicy) -> None:
    """Over the limit the server decodes nothing, yet answers in openpi's dialect (a text frame)."""
    request = {**openpi_observation(observation()), "pad": np.zeros(MAX_MESSAGE_BYTES, np.uint8)}
    with pytest.raises(RuntimeError, match=r"wire\.too_large: message of \d+ bytes exceeds the limit"):
        client.infer(request)


def test_a_wrong_or_missing_key_is_refused(server: ServerProcess) -> None:
    for key in ("wrong", None, KEY + "x"):
        with pytest.raises(InvalidStatus) as info:
            WebsocketClientPolicy(server.url, api_key=key)
        assert info.value.response.status_code == 401


@pytest.mark.parametrize(
    "sent, ok",
    [
        ("Bearer k3y-é", True),
        ("Api-Key k3y-é", True),
        ("Api-Key k3y-e", False),
        ("api-key k3y-é", False),  # the schemes exactly as the two clients send them
        ("Basic k3y-é", False),
        ("k3y-é", False),
        ("", False),
        ("Bearer k3y-é ", False),
    ],
)
def test_authorized(sent: str, ok: bool) -> None:
    """Header and token compare as text: websockets (both clients' and the server's) carries header
    values as ISO-8859-1 both ways, so a token of those characters arrives as it was given."""
    assert authorized(sent, "k3y-é") is ok


def test_a_non_ascii_token_through_both_clients(local_policy: LocalPolicy) -> None:
    server = PolicyServer(
        local_policy._session.shared, local_policy.metadata, ServeConfig(port=0, token="k3y-é")
    )
    with ServerThread(server) as thread:
        openpi = WebsocketClientPolicy(thread.url, api_key="k3y-é")
        assert openpi.get_server_metadata()["policy_id"] == local_policy.metadata["policy_id"]
        openpi._ws.close()
        with RemotePolicy(thread.url, token="k3y-é") as ours:
            assert ours.metadata["policy_id"] == local_policy.metadata["policy_id"]
        with pytest.raises(InvalidStatus):
            WebsocketClientPolicy(thread.url, api_key="k3y-e")


def _get(url: str, authorization: str | None) -> tuple[int, bytes]:
    request = urllib.request.Request(url)
    if authorization is not None:
        request.add_header("Authorization", authorization)
    try:
        with urllib.request.urlopen(request, timeout=30) as response:
            return response.status, response.read()
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read()


def test_healthz_after_the_token_check(server: ServerProcess) -> None:
    health = server.url.replace("ws://", "http://") + "/healthz"
    assert _get(health, None) == (401, b"missing or wrong policy token\n")
    assert _get(health, "Api-Key wrong") == (401, b"missing or wrong policy token\n")
    assert _get(health, f"Api-Key {KEY}") == (200, b"OK\n")
    assert _get(health, f"Bearer {KEY}") == (200, b"OK\n")
    # Any other path is the websocket endpoint: plain HTTP there is refused (426 Upgrade Required).
    assert _get(server.url.replace("ws://", "http://") + "/", f"Bearer {KEY}")[0] == 426


def test_our_client_on_the_same_server(server: ServerProcess) -> None:
    """Both dialects on one server (our client with Bearer), and on one connection: a v1 request
    after an openpi one gets a v1 reply."""
    with RemotePolicy(server.url, token=KEY) as ours:
        ours.reset(5)
        assert ours.infer(observation()).chunk.states.shape == (16, 15)
    with connect(server.url, additional_headers={"Authorization": f"Bearer {KEY}"}) as ws:
        ws.recv()  # metadata
        ws.send(msgpack_numpy.packb(openpi_observation(observation())))
        flat = msgpack_numpy.unpackb(ws.recv())
        ws.send(msgpack_numpy.packb({"type": "reset", "id": 1, "seed": 0}))
        assert msgpack_numpy.unpackb(ws.recv()) == {"type": "ok", "id": 1}
    assert flat["actions"].shape == (16, 15)


def test_fuzzed_openpi_requests_are_answered(client: WebsocketClientPolicy) -> None:
    """300 openpi requests with one key's value replaced: each a chunk or a raised one-line error,
    never the server's own failure."""
    rng = np.random.default_rng(28)
    leaves: list[object] = [0, -1, 1.5, "", "place_box", b"", None, True, [], {}, np.float32(2.0)]
    raised = 0
    for _ in range(300):
        request = openpi_observation(observation())
        key = str(rng.choice(sorted(request)))
        if rng.random() < 0.5:
            request[key] = leaves[int(rng.integers(len(leaves)))]
        else:
            shape = tuple(int(s) for s in rng.integers(0, 5, int(rng.integers(0, 4))))
            request[key] = np.zeros(shape, dtype=str(rng.choice(["<f8", "|u1", "<f4", "<i4"])))
        try:
            assert client.infer(request)["actions"].shape == (16, 15)
        except RuntimeError as exc:
            raised += 1
            assert "server.internal" not in str(exc) and str(exc).count("\n") == 1, exc
    assert raised >= 250, raised
