"""The policy server: one loaded checkpoint behind a websockets endpoint (``motiontrans serve-policy``).

- Binds to loopback unless told otherwise; with a shared token (read from the environment variable
  :data:`TOKEN_ENV` by the command) a client must send ``Authorization: Bearer <token>`` (or
  openpi's ``Api-Key <token>``) or the handshake is refused (HTTP 401) before any message is read.
- ``GET /healthz`` (after the token check) answers 200 ``OK``, as openpi's servers do.
- Speaks protocol v1 and openpi's dialect (:mod:`motiontrans.contract.openpi`) on the same port, per
  request: a map without ``type`` is an openpi infer, answered in openpi's flat layout (arrays as
  openpi's maps) or, when it fails, with a text frame.
- On connect it sends the ``metadata`` message; then each request gets exactly one reply, in order.
  Requests of one connection are served one at a time; inference runs in one worker thread, so the
  requests of several clients queue for the model while the event loop keeps reading and answering
  malformed ones.
- ``image_jpeg`` frames are decoded with OpenCV (:func:`decode_jpeg_rgb`).
- A malformed, oversized (over ``max_message_bytes``) or wrong-shaped request gets an ``error``
  reply and the connection stays open. A frame over ``HARD_LIMIT_FACTOR`` times the limit is
  refused by the websocket layer itself (close code 1009): it cannot be answered without first
  buffering it whole.
- ``stop`` (SIGTERM / SIGINT in the command) closes every connection with code 1001, waits for the
  request in progress and returns.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import hmac
import http
import threading
import time
import urllib.parse
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response

from motiontrans.contract.openpi import (
    chunk_to_openpi,
    error_text,
    is_openpi_request,
    observation_from_openpi,
    sniff_openpi,
)
from motiontrans.contract.protocol import (
    ObservationSpec,
    ProtocolError,
    chunk_to_wire,
    error_reply,
    observation_from_wire,
    request_id,
    request_type,
    reset_seed,
)
from motiontrans.contract.types import ActionChunk, Observation
from motiontrans.contract.wire import HARD_LIMIT_FACTOR, WireError, pack, unpack
from motiontrans.deploy.serve.config import ServeConfig
from motiontrans.deploy.serve.session import PolicySession
from motiontrans.errors import MotionTransError
from motiontrans.policy.policy import Policy


def decode_jpeg_rgb(data: bytes) -> NDArray[np.uint8]:
    """One ``image_jpeg`` frame -> RGB uint8 (H, W, 3) (the contract's ``JpegDecoder``)."""
    buf = np.frombuffer(data, dtype=np.uint8)
    bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR) if len(buf) else None
    if bgr is None:
        raise ProtocolError("request.image", "image_jpeg: bytes do not decode as a JPEG")
    return np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)


HEALTH_PATH = "/healthz"
# The schemes of ``Authorization`` that carry the token: ours, and openpi's client's.
AUTH_SCHEMES = ("Bearer", "Api-Key")


def authorized(header: str, token: str) -> bool:
    """Whether an ``Authorization`` header carries the token, in constant time: every scheme is
    compared, whichever matched (``|``, not ``or``), so the answer's timing says nothing."""
    got = header.encode()
    ok = False
    for scheme in AUTH_SCHEMES:
        ok |= hmac.compare_digest(got, f"{scheme} {token}".encode())
    return ok


@dataclass(frozen=True)
class _Failure:
    """A request that gets an error reply."""

    code: str
    problem: str


class PolicyServer:
    def __init__(self, policy: Policy, metadata: dict[str, Any], config: ServeConfig | None = None) -> None:
        self.policy = policy
        self.config = config or ServeConfig()
        self.metadata = {**metadata, "max_message_bytes": self.config.max_message_bytes}
        self._metadata_bytes = pack(self.metadata, max_bytes=2**31)
        self.spec = ObservationSpec.from_wire(metadata["observation"])
        # One worker: the model serves one request at a time, whoever sent it.
        self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="policy")

    # -- authentication ---------------------------------------------------------------------------
    def _check_request(self, connection: ServerConnection, request: Request) -> Response | None:
        """Before the handshake: the token (401), then the health check (200); None goes on to
        the websocket handshake."""
        token = self.config.token
        if token and not authorized(request.headers.get("Authorization", ""), token):
            return connection.respond(http.HTTPStatus.UNAUTHORIZED, "missing or wrong policy token\n")
        if urllib.parse.urlsplit(request.path).path == HEALTH_PATH:
            return connection.respond(http.HTTPStatus.OK, "OK\n")
        return None

    # -- one request --------------------------------------------------------------------------------
    def _act(
        self, session: PolicySession, parse: Callable[[], Observation], received: float
    ) -> tuple[ActionChunk, dict[str, float]]:
        """Runs in the worker thread: decode, act (the timing covers both, and the receive)."""
        obs = parse()
        decoded = time.perf_counter()
        chunk, infer_ms = session.act(obs)
        return chunk, {
            "decode_ms": (decoded - received) * 1e3,
            "infer_ms": infer_ms,
            "server_ms": (time.perf_counter() - received) * 1e3,
        }

    def _infer(self, session: PolicySession, message: dict[str, Any], received: float) -> dict[str, Any]:
        def parse() -> Observation:
            return observation_from_wire(message.get("observation"), self.spec, decode_jpeg_rgb)

        chunk, timing = self._act(session, parse, received)
        return {"type": "chunk", "id": request_id(message), "chunk": chunk_to_wire(chunk), "timing": timing}

    def _infer_openpi(
        self, session: PolicySession, message: dict[str, Any], received: float
    ) -> dict[str, Any]:
        def parse() -> Observation:
            return observation_from_openpi(message, self.spec, decode_jpeg_rgb)

        chunk, timing = self._act(session, parse, received)
        return chunk_to_openpi(chunk, timing)

    async def _answer(self, session: PolicySession, message: Any, received: float) -> dict[str, Any]:
        loop = asyncio.get_running_loop()
        if is_openpi_request(message):
            return await loop.run_in_executor(self._pool, self._infer_openpi, session, message, received)
        if request_type(message) == "reset":
            session.reset(reset_seed(message))
            return {"type": "ok", "id": request_id(message)}
        return await loop.run_in_executor(self._pool, self._infer, session, message, received)

    async def _reply(self, session: PolicySession, data: str | bytes) -> bytes | str:
        received = time.perf_counter()
        message: Any = None
        openpi = False
        try:
            if isinstance(data, str):
                raise WireError("wire.text", "send binary msgpack frames, not text")
            try:
                message = unpack(data, max_bytes=self.config.max_message_bytes)
            except WireError:
                # Undecodable (over the limit, an array map off the allow-list): still answered in
                # the sender's dialect, which the top-level keys tell without decoding the values.
                openpi = sniff_openpi(data)
                raise
            openpi = is_openpi_request(message)
            reply: dict[str, Any] | _Failure = await self._answer(session, message, received)
        except WireError as exc:
            reply = _Failure(exc.code, exc.problem)
        except (MotionTransError, ValueError) as exc:
            reply = _Failure("policy.input", str(exc))
        except Exception as exc:  # the server outlives any one request; the client learns why
            reply = _Failure("server.internal", f"{type(exc).__name__}: {exc}")
        return self._encode(reply, request_id(message), openpi)

    def _encode(self, reply: dict[str, Any] | _Failure, rid: int | None, openpi: bool) -> bytes | str:
        """A reply in the request's dialect: v1 error maps, or openpi's text frames and array maps."""
        if not isinstance(reply, _Failure):
            try:
                return pack(
                    reply, max_bytes=self.config.max_message_bytes, arrays="openpi" if openpi else "ext"
                )
            except WireError as exc:
                reply = _Failure(exc.code, exc.problem)
        if openpi:
            return error_text(reply.code, reply.problem)
        return pack(error_reply(rid, reply.code, reply.problem))

    async def _handle(self, connection: ServerConnection) -> None:
        session = PolicySession(self.policy)
        with contextlib.suppress(ConnectionClosed):
            await connection.send(self._metadata_bytes)
            async for data in connection:
                await connection.send(await self._reply(session, data))

    # -- lifecycle ------------------------------------------------------------------------------------
    async def run(self, stop: asyncio.Event, on_ready: Callable[[str], None]) -> None:
        """Serve until ``stop`` is set; ``on_ready(url)`` once listening (the bound port)."""
        server: Server
        async with serve(
            self._handle,
            self.config.host,
            self.config.port,
            process_request=self._check_request,
            max_size=HARD_LIMIT_FACTOR * self.config.max_message_bytes,
            compression=None,  # arrays and JPEGs do not deflate; compressing costs latency
        ) as server:
            host, port = server.sockets[0].getsockname()[:2]
            on_ready(f"ws://{_url_host(host)}:{port}")
            await stop.wait()
            server.close(close_connections=True)
            await server.wait_closed()
        self._pool.shutdown(wait=True)


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host else host


class ServerThread:
    """A :class:`PolicyServer` on its own event loop in a background thread (tests, benchmarks,
    an evaluation that serves its own checkpoint on loopback). ``url`` once started."""

    def __init__(self, server: PolicyServer) -> None:
        self.server = server
        self.url = ""
        self._ready = threading.Event()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._main, name="policy-server", daemon=True)

    def _main(self) -> None:
        async def main() -> None:
            self._loop = asyncio.get_running_loop()
            self._stop = asyncio.Event()
            await self.server.run(self._stop, self._on_ready)

        try:
            asyncio.run(main())
        except BaseException as exc:  # reported by start()
            self._error = exc
            self._ready.set()

    def _on_ready(self, url: str) -> None:
        self.url = url
        self._ready.set()

    def start(self, timeout: float = 60.0) -> ServerThread:
        self._thread.start()
        if not self._ready.wait(timeout) or self._error is not None:
            raise RuntimeError(f"policy server did not start: {self._error!r}")
        return self

    def stop(self) -> None:
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join()

    def __enter__(self) -> ServerThread:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
