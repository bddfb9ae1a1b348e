"""Prefect's embedded server, started by the command the moment it knows it needs one.

Left to itself, Prefect starts its temporary server when a flow first calls its API: it
imports its server code into the command's own process (about 3 s of CPU), then starts the
server and waits for it (about 5 s more). Started here instead, before Prefect is imported,
the server boots on another core while the command imports the flows, and the command never
loads the server's code. It is the same server Prefect would start (Prefect's own app under
uvicorn, UI off, on loopback, its database in PREFECT_HOME), reached through PREFECT_API_URL,
and it stops with the command, even one killed outright (Linux: the parent-death signal).
Nothing here imports Prefect.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import importlib.util
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Callable
from pathlib import Path

SERVER_ENV = {"PREFECT_UI_ENABLED": "0", "PREFECT__SERVER_EPHEMERAL": "1", "PREFECT__SERVER_FINAL": "1"}
# What a server that lives only as long as one command does not need (a user's own
# environment wins): registering Prefect's block types at every start (about 1 s of CPU,
# most of it importing the dask integration to hash its blocks), and the triggers service,
# which runs automations on every event; nobody can define one on a server this short-lived
# and without UI.
SERVER_DEFAULTS = {
    "PREFECT_SERVER_REGISTER_BLOCKS_ON_START": "false",
    "PREFECT_SERVER_MEMOIZE_BLOCK_AUTO_REGISTRATION": "false",
    "PREFECT_SERVER_SERVICES_TRIGGERS_ENABLED": "false",
}
PR_SET_PDEATHSIG = 1
POLL_SECONDS = 0.05
STOP_SECONDS = 5
SERVER_NICENESS = 10


class EmbeddedServerError(RuntimeError):
    """The embedded server exited or did not answer in time."""


class EmbeddedServer:
    """One running server process and the port it serves on."""

    def __init__(self, process: subprocess.Popen[bytes], port: int) -> None:
        self.process, self.port = process, port

    @property
    def api_url(self) -> str:
        return f"http://127.0.0.1:{self.port}/api"

    def wait_ready(self, timeout: float) -> None:
        """Return once the server answers its health check, lowered in priority
        (`_lower_priority`); raise if it exits or is slow."""
        deadline = time.monotonic() + timeout
        while True:
            if self.process.poll() is not None:
                code = self.process.returncode
                raise EmbeddedServerError(f"Prefect's embedded server exited with code {code} before it answered")
            try:
                with urllib.request.urlopen(f"{self.api_url}/health", timeout=1) as response:
                    if response.status == 200:
                        self._lower_priority()
                        return
            except (urllib.error.URLError, OSError):
                pass
            if time.monotonic() > deadline:
                raise EmbeddedServerError(f"Prefect's embedded server did not answer within {timeout:.0f} s")
            time.sleep(POLL_SECONDS)

    def _lower_priority(self) -> None:
        """Once booted, the server runs below the run's own processes (every thread of it:
        Linux sets priority per thread). Its work, recording task runs, events and logs,
        is never waited on while the workers are busy, so it takes the cores when they
        idle instead of a share of them from the workers."""
        try:
            threads = [int(t) for t in os.listdir(f"/proc/{self.process.pid}/task")]
        except OSError:
            threads = [self.process.pid]
        for thread in threads:
            with contextlib.suppress(OSError):
                os.setpriority(os.PRIO_PROCESS, thread, max(os.getpriority(os.PRIO_PROCESS, thread), SERVER_NICENESS))

    def stop(self) -> None:
        """Stop the server (idempotent): SIGTERM, then SIGKILL if it lingers."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=STOP_SECONDS)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


_running: list[EmbeddedServer] = []


def start() -> EmbeddedServer:
    """Start the server on a free loopback port and point this process's Prefect at it (it
    must not be imported yet: Prefect reads its settings once)."""
    port = _free_port()
    prefect_dir = Path(importlib.util.find_spec("prefect").origin).parent  # type: ignore[arg-type, union-attr]
    command = [sys.executable, "-m", "uvicorn", "--app-dir", str(prefect_dir.parent), "--factory"]
    command += ["prefect.server.api.server:create_app", "--host", "127.0.0.1", "--port", str(port)]
    command += ["--log-level", "error", "--lifespan", "on"]
    process = subprocess.Popen(command, env={**SERVER_DEFAULTS, **os.environ, **SERVER_ENV}, preexec_fn=_die_with_parent())
    server = EmbeddedServer(process, port)
    _running.append(server)
    atexit.register(server.stop)
    os.environ["PREFECT_API_URL"] = server.api_url
    return server


def stop_all() -> None:
    """Stop every server this process started (a hard stop's clean-up)."""
    for server in _running:
        with contextlib.suppress(Exception):
            server.stop()


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _die_with_parent() -> Callable[[], object] | None:
    """On Linux, a function that makes the child get SIGTERM when this process dies."""
    if not sys.platform.startswith("linux"):
        return None
    prctl = ctypes.CDLL(None, use_errno=True).prctl  # resolved before the fork: nothing to load in the child
    return lambda: prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
