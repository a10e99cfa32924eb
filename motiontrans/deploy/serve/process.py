"""``motiontrans serve-policy`` as a child process on an OS-chosen loopback port: what an evaluation
that serves its own checkpoint starts (``evaluate.transport: server`` with no URL), so its rollouts
cross the real socket, protocol and server.

The child prints ``listening on ws://HOST:PORT ...`` once it accepts connections (``--port 0``:
the OS picks the port); :class:`PolicyServerProcess` waits for that line and stops the child with
SIGTERM (the server's clean shutdown).
"""

from __future__ import annotations

import os
import queue
import re
import subprocess
import sys
import threading
from pathlib import Path

from motiontrans.errors import MotionTransError
from motiontrans.policy.kernels import child_kernel_environment

READY_TIMEOUT_S = 180.0  # imports torch and loads a checkpoint, on a loaded machine
STOP_TIMEOUT_S = 60.0
_READY = re.compile(r"listening on (ws://\S+)")


class PolicyServerError(MotionTransError):
    """The policy server child did not start (its output says why)."""


# The child runs this command module through the CLI; named as a module so that the code-dependency
# closure (motiontrans.codedeps) of an evaluation stage includes it.
SERVER_COMMAND_MODULE = "commands.serve_policy"


def _command_name(module: str) -> str:
    return module.rsplit(".", 1)[1].replace("_", "-")


class PolicyServerProcess:
    def __init__(self, model: Path | str, *, host: str = "127.0.0.1", threads: int = 1) -> None:
        # torch on one thread (``--threads``): the same numbers as an in-process policy on one thread.
        self.command = [
            sys.executable,
            "-m",
            "commands.cli",
            _command_name(SERVER_COMMAND_MODULE),
            "--model",
            str(model),
            "--host",
            host,
            "--port",
            "0",
            "--threads",
            str(threads),
        ]
        self.url = ""
        self.output: list[str] = []
        self._proc: subprocess.Popen[str] | None = None
        self._lines: queue.Queue[str | None] = queue.Queue()

    def start(self, timeout: float = READY_TIMEOUT_S) -> PolicyServerProcess:
        # The child runs this process's torch kernels (pinned or not), so that its chunks are the
        # in-process ones bit for bit.
        env = {**os.environ, **child_kernel_environment()}
        self._proc = subprocess.Popen(
            self.command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        threading.Thread(target=self._pump, name="serve-policy-output", daemon=True).start()
        while True:
            try:
                line = self._lines.get(timeout=timeout)
            except queue.Empty:
                self.stop()
                raise PolicyServerError(
                    f"serve-policy printed no ready line in {timeout:.0f} s: {self.tail()}"
                ) from None
            if line is None:
                self.stop()
                raise PolicyServerError(f"serve-policy exited before it was ready: {self.tail()}")
            found = _READY.match(line)
            if found:
                self.url = found.group(1)
                return self

    def _pump(self) -> None:
        assert self._proc is not None and self._proc.stdout is not None
        for line in self._proc.stdout:
            self.output.append(line)
            self._lines.put(line)
        self._lines.put(None)

    def tail(self, lines: int = 20) -> str:
        return "".join(self.output[-lines:]).strip() or "(no output)"

    def stop(self) -> int | None:
        """SIGTERM, then wait (kill if it does not stop); the exit status."""
        proc, self._proc = self._proc, None
        if proc is None:
            return None
        if proc.poll() is None:
            proc.terminate()
            try:
                return proc.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
        return proc.wait()

    def __enter__(self) -> PolicyServerProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
