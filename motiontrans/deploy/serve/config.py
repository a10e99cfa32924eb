"""The policy server's settings, importable without torch: ``serve-policy`` parses its options
with them before it pins torch's kernels and loads the model (``motiontrans.policy.kernels``)."""

from __future__ import annotations

from dataclasses import dataclass

from motiontrans.contract.wire import MAX_MESSAGE_BYTES

TOKEN_ENV = "MOTIONTRANS_POLICY_TOKEN"
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8000


@dataclass(frozen=True)
class ServeConfig:
    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT  # 0: the OS picks a free port (the ready line names it)
    max_message_bytes: int = MAX_MESSAGE_BYTES
    token: str | None = None  # None or "": no authentication

    def __post_init__(self) -> None:
        if not 0 <= self.port <= 65535:
            raise ValueError("port must be in 0..65535")
        if self.max_message_bytes < 1024:
            raise ValueError("max_message_bytes must be at least 1024")
