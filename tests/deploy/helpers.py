"""``serve-policy`` as a subprocess: started on an OS-chosen port, ready when it says so."""

from __future__ import annotations

import os
import queue
import re
import subprocess
import sys
import threading
from pathlib import Path

from motiontrans.policy.kernels import child_kernel_environment

ROOT = Path(__file__).resolve().parents[2]
READY_TIMEOUT_S = 120.0  # generous: imports torch on a loaded 2-core machine; never a timing assertion


class ServerProcess:
    def __init__(self, model: Path, *, env: dict[str, str] | None = None) -> None:
        cmd = [sys.executable, "-m", "commands.cli", "serve-policy", "--model", str(model), "--port", "0"]
        # The server runs the test process's torch kernels (serve-policy pins them otherwise).
        full_env = {**os.environ, "PYTHONPATH": str(ROOT), **child_kernel_environment(), **(env or {})}
        self.proc = subprocess.Popen(
            cmd, cwd=ROOT, env=full_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        self.lines: queue.Queue[str | None] = queue.Queue()
        self.output: list[str] = []
        threading.Thread(target=self._pump, daemon=True).start()
        self.url = self._wait_ready()

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.output.append(line)
            self.lines.put(line)
        self.lines.put(None)

    def _wait_ready(self) -> str:
        while True:
            try:
                line = self.lines.get(timeout=READY_TIMEOUT_S)
            except queue.Empty:
                self.kill()
                raise RuntimeError("serve-policy printed no ready line: " + "".join(self.output)) from None
            if line is None:
                raise RuntimeError("serve-policy exited before it was ready: " + "".join(self.output))
            found = re.match(r"listening on (ws://\S+)", line)
            if found:
                return found.group(1)

    def wait(self, timeout: float = 60.0) -> int:
        return self.proc.wait(timeout=timeout)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
