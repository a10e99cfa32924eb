"""``motiontrans serve-policy --model DIR [--host 127.0.0.1] [--port 8000]``: serve a checkpoint.

Prints one line ``listening on ws://HOST:PORT ...`` once it accepts connections (``--port 0``: the
OS picks a free port and the line names it), then serves until SIGTERM or Ctrl-C, which close every
connection (code 1001) and exit 0 after ``stopped``. A shared token, when the environment variable
``MOTIONTRANS_POLICY_TOKEN`` is set and not empty, must come as ``Authorization: Bearer <token>``
(or openpi's ``Api-Key <token>``). The protocol: :mod:`motiontrans.contract.protocol`, and openpi's
dialect of it (:mod:`motiontrans.contract.openpi`); the robot side: ``docs/deployment.md``.

torch's CPU kernels are pinned and its thread count set (``motiontrans.policy.kernels.torch_runtime``)
before the model loads, as in the train and evaluate stages: a served policy gives the evaluation's
chunks bit for bit. This module imports nothing that loads torch before that.
"""

from __future__ import annotations

import asyncio
import os
import signal
from pathlib import Path
from typing import Annotated

import typer

from motiontrans.contract.wire import MAX_MESSAGE_BYTES
from motiontrans.deploy.serve.config import DEFAULT_HOST, DEFAULT_PORT, TOKEN_ENV, ServeConfig
from motiontrans.policy.kernels import torch_runtime


def serve_policy(
    model: Annotated[Path, typer.Option("--model", help="Checkpoint folder (the train stage's output).")],
    host: Annotated[
        str, typer.Option("--host", help="Interface to bind; loopback unless the robot is elsewhere.")
    ] = DEFAULT_HOST,
    port: Annotated[int, typer.Option("--port", help="TCP port; 0 lets the OS pick one.")] = DEFAULT_PORT,
    max_message_bytes: Annotated[
        int, typer.Option("--max-message-bytes", help="Larger requests get an error reply.")
    ] = MAX_MESSAGE_BYTES,
    threads: Annotated[
        int, typer.Option("--threads", help="torch CPU threads (1: the same numbers as training's runs).")
    ] = 1,
) -> None:
    """Serve a trained policy over websockets (msgpack, one observation in, one chunk out)."""
    try:
        config = ServeConfig(
            host=host, port=port, max_message_bytes=max_message_bytes, token=os.environ.get(TOKEN_ENV) or None
        )
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    if threads < 1:
        raise typer.BadParameter("must be at least 1", param_hint="--threads")
    torch_runtime(threads)  # before the policy modules below import torch

    from motiontrans.deploy.serve.server import PolicyServer
    from motiontrans.deploy.serve.session import metadata_message, policy_id, read_card
    from motiontrans.errors import MotionTransError
    from motiontrans.policy.policy import Policy

    try:
        policy = Policy.from_checkpoint(model)
        meta = metadata_message(
            policy,
            policy_id=policy_id(model),
            model_card=read_card(model),
            max_message_bytes=max_message_bytes,
        )
    except (MotionTransError, OSError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(code=2) from None
    server = PolicyServer(policy, meta, config)

    def ready(url: str) -> None:
        auth = "token required" if config.token else "no token"
        typer.echo(f"listening on {url} (policy {meta['policy_id']}, {len(meta['tasks'])} tasks, {auth})")

    async def main() -> None:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for signum in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(signum, stop.set)
        await server.run(stop, ready)

    try:
        asyncio.run(main())
    except OSError as exc:  # the port is taken, the host does not exist, ...
        typer.echo(f"error: cannot listen on {host}:{port}: {exc}", err=True)
        raise typer.Exit(code=2) from None
    typer.echo("stopped")


def register(app: typer.Typer) -> None:
    app.command("serve-policy")(serve_policy)
