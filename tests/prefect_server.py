"""A real Prefect server on loopback for the tests that serve or deploy the pipeline, and
the helpers to start and stop what they run beside it (workers, `llara-data serve`)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

CLI = Path(sys.executable).with_name("llara-data")
PREFECT = Path(sys.executable).with_name("prefect")
SERVER_START_SECONDS = 180  # a fresh database's migrations, on a loaded two-core machine


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_http(url: str, seconds: float, process: subprocess.Popen | None = None) -> None:
    """Until `url` answers 200; TimeoutError after `seconds`, RuntimeError if `process` exits first."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if process is not None and process.poll() is not None:
            raise RuntimeError(f"{process.args[0]} exited with {process.returncode} before {url} answered")
        try:
            with urllib.request.urlopen(url, timeout=2) as response:
                if response.status == 200:
                    return
        except OSError:
            time.sleep(0.3)
    raise TimeoutError(f"{url} did not answer in {seconds} s")


def start(args: list[str | Path], env: dict[str, str], log: Path, cwd: Path | None = None) -> subprocess.Popen:
    """A background process in its own session (so `stop` ends its children too), output to `log`."""
    handle: IO[str] = open(log, "w")
    try:
        return subprocess.Popen(args, env=env, cwd=cwd, stdout=handle, stderr=subprocess.STDOUT, start_new_session=True)
    finally:
        handle.close()  # the child holds its own copy


def stop(process: subprocess.Popen) -> None:
    """SIGTERM to the process group, SIGKILL if it has not exited in 30 s."""
    try:
        os.killpg(process.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    try:
        process.wait(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait(timeout=10)


@contextmanager
def prefect_server(home: Path) -> Iterator[dict[str, str]]:
    """`prefect server start` on a free loopback port with its own PREFECT_HOME (no UI);
    yields the environment that points Prefect clients, workers and `llara-data` at it."""
    port = free_port()
    env = {**os.environ, "PREFECT_HOME": str(home), "PREFECT_SERVER_ANALYTICS_ENABLED": "false"}
    home.mkdir(parents=True, exist_ok=True)
    process = start([PREFECT, "server", "start", "--host", "127.0.0.1", "--port", str(port), "--no-ui"], env, home / "server.log")
    try:
        wait_http(f"http://127.0.0.1:{port}/api/health", SERVER_START_SECONDS, process)
        yield {**env, "PREFECT_API_URL": f"http://127.0.0.1:{port}/api"}
    finally:
        stop(process)
