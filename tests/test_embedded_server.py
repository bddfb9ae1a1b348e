"""The embedded Prefect server as the command starts it, and the forkserver it starts while
that server boots."""

from __future__ import annotations

import multiprocessing.forkserver
import os
from pathlib import Path

import pytest

from llara_data import workers
from llara_data.processes import is_running
from llara_data_cli import embedded_server


def _environment(pid: int) -> dict[str, str]:
    pairs = (item.split(b"=", 1) for item in Path(f"/proc/{pid}/environ").read_bytes().split(b"\0") if b"=" in item)
    return {key.decode(): value.decode() for key, value in pairs}


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads thread priorities from Linux /proc")
def test_once_it_answers_the_server_runs_below_the_run_and_a_users_settings_win(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PREFECT_API_URL", "unset")  # start() points this process at its server; undone after
    monkeypatch.setenv("PREFECT_SERVER_SERVICES_TRIGGERS_ENABLED", "true")  # this user wants automations
    server = embedded_server.start()
    try:
        server.wait_ready(240)
        threads = [int(t.name) for t in Path(f"/proc/{server.process.pid}/task").iterdir()]
        assert len(threads) > 1  # uvicorn's loop and its database threads: each has its own priority
        assert all(os.getpriority(os.PRIO_PROCESS, t) >= embedded_server.SERVER_NICENESS for t in threads)
        assert os.getpriority(os.PRIO_PROCESS, 0) < embedded_server.SERVER_NICENESS  # the command itself is not lowered
        environment = _environment(server.process.pid)
        assert environment["PREFECT_SERVER_REGISTER_BLOCKS_ON_START"] == "false"
        assert environment["PREFECT_SERVER_SERVICES_TRIGGERS_ENABLED"] == "true"
        assert os.environ["PREFECT_API_URL"] == server.api_url
    finally:
        server.stop()
    assert server.process.poll() is not None


def test_the_workers_fork_from_the_forkserver_started_before_the_run() -> None:
    workers.start_forkserver(2)
    forkserver = multiprocessing.forkserver._forkserver._forkserver_pid
    assert forkserver is not None
    with workers.worker_processes(2):
        parents = {workers.call(os.getppid) for _ in range(4)}
    assert parents == {forkserver}  # the same process, its imports already done: no second forkserver
    assert multiprocessing.forkserver._forkserver._forkserver_pid == forkserver


def test_one_worker_starts_no_forkserver(monkeypatch: pytest.MonkeyPatch) -> None:
    started = []
    monkeypatch.setattr(multiprocessing.forkserver, "ensure_running", lambda: started.append(True))
    workers.start_forkserver(1)
    assert not started


def test_work_apart_runs_in_a_process_of_its_own_that_ends_with_the_call() -> None:
    """The audit beside the mix: forked for the call from the run's forkserver, gone after it
    (its memory with it); in the task's own thread when the run has one worker."""
    workers.start_forkserver(2)
    forkserver = multiprocessing.forkserver._forkserver._forkserver_pid
    assert workers.call_apart(2, os.getppid) == forkserver
    pid = workers.call_apart(2, os.getpid)
    assert pid != os.getpid() and not is_running(pid)
    assert workers.call_apart(1, os.getpid) == os.getpid()
