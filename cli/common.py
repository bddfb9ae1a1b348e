"""What every `llara-data` command shares: exit codes, one-line errors, flag parsing helpers,
Prefect's environment, the stop signals, and the check of a configuration and its warehouse.

A user's mistake prints one line on stderr and exits 2 (`fail`); a run that stops on an
error prints one line and exits 1 (`report_failure`); nothing here imports Prefect.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn, TypeVar

from llara_data import storage, workers
from llara_data.config import ConfigError, RunConfig
from llara_data.warehouse.layout import Warehouse
from llara_data_cli import embedded_server
from llara_data_cli.embedded_server import EmbeddedServer

if TYPE_CHECKING:
    from llara_data.policy.evaluation import EvalConfig

USAGE_ERROR = 2
RUN_FAILED = 1
TERMINATED = 128 + signal.SIGTERM
INTERRUPTED = 128 + signal.SIGINT

# Quiet, offline defaults for Prefect; a user's own settings win. Run logs still reach the
# Prefect API (the UI shows a run's progress and summary); the console shows only ours.
PREFECT_DEFAULTS = {
    "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
    "DO_NOT_TRACK": "1",  # Prefect's client: in a terminal it would greet a new user with a telemetry notice, then send events
    "PREFECT_LOGGING_LEVEL": "INFO",
    "PREFECT_LOGGING_HANDLERS_CONSOLE_LEVEL": "CRITICAL",
    "PREFECT_SERVER_LOGGING_LEVEL": "CRITICAL",
    "PREFECT_LOGGING_LOG_PRINTS": "false",
}
# Prefect's first start on a machine creates and migrates its SQLite database, which on two
# busy cores outlasts its own 20 s start-up timeout; later starts take a few seconds.
STARTUP_TIMEOUT = ("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "240")

Config = TypeVar("Config", RunConfig, "EvalConfig")


@dataclass(frozen=True)
class Command:
    """One subcommand: its name and line in `llara-data --help`, its flags, what it runs."""

    name: str
    help: str
    add_flags: Callable[[argparse.ArgumentParser], object]
    run: Callable[[argparse.Namespace], int]


class Parser(argparse.ArgumentParser):
    """argparse, with its errors on one line."""

    def error(self, message: str) -> NoReturn:
        print(f"llara-data: error: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(USAGE_ERROR)


def fail(message: str) -> NoReturn:
    """One line on stderr, exit code 2."""
    print(f"llara-data: error: {message}", file=sys.stderr)
    raise SystemExit(USAGE_ERROR)


def split_csv(text: str) -> tuple[str, ...]:
    """A comma-separated flag value as its non-empty, stripped names."""
    return tuple(t.strip() for t in text.split(",") if t.strip())


def warehouse_flag(where: str) -> Warehouse:
    """`--warehouse`: a path or fsspec URL, normalised once, here at the command line's edge."""
    try:
        return Warehouse.at(where)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def writable(where: str) -> Warehouse:
    """The warehouse at `where`, once it is known writable; else one line and exit 2."""
    try:
        warehouse = Warehouse.at(where)
        warehouse.check_writable()
        return warehouse
    except (OSError, ValueError) as exc:
        fail(f"warehouse {where} is not writable: {getattr(exc, 'strerror', None) or exc}")


def checked_config(build: Callable[[], Config]) -> Config:
    """The configuration `build` makes from flags and file, checked, with a writable
    warehouse: a ConfigError or an unwritable warehouse is one line and exit 2."""
    try:
        config = build()
    except ConfigError as exc:
        fail(str(exc))
    root = writable(config.warehouse).root
    return config.replace(warehouse=root) if isinstance(config, RunConfig) else replace(config, warehouse=root)


def describe(exc: BaseException | None) -> str:
    """An error as one line: a write error names what failed and where."""
    if exc is None:
        return "unknown error"
    if isinstance(exc, OSError) and exc.errno is not None:
        where = f" writing {exc.filename}" if exc.filename else ""
        return f"{(exc.strerror or str(exc)).lower()}{where}"
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


def report_failure(command: str, exc: BaseException | None, after: str) -> int:
    """One line for a command that stopped on an error, `after` saying what it left; the
    traceback instead with LLARA_DEBUG."""
    if os.environ.get("LLARA_DEBUG") and exc is not None:
        raise exc
    print(f"llara-data: {command} failed: {describe(exc)}{after}", file=sys.stderr)
    return RUN_FAILED


def prepare_prefect() -> str:
    """Set our Prefect defaults (a user's own environment wins) before Prefect is imported;
    returns the line to print about the server the run will use."""
    for key, value in PREFECT_DEFAULTS.items():
        os.environ.setdefault(key, value)
    if not _prefect_profile_sets(STARTUP_TIMEOUT[0]):
        os.environ.setdefault(*STARTUP_TIMEOUT)
    api = os.environ.get("PREFECT_API_URL") or _prefect_profile_sets("PREFECT_API_URL")
    if api:
        return f"  prefect   using the Prefect server at {api}"
    home = Path(os.environ.get("PREFECT_HOME") or Path.home() / ".prefect")
    if not (home / "prefect.db").exists():
        return "  prefect   starting the embedded server (first start on this machine: it prepares its database, about a minute)"
    return "  prefect   starting the embedded server (a few seconds)"


def start_embedded_server() -> EmbeddedServer | None:
    """Start Prefect's embedded server now, unless a server is configured: it boots while the
    command imports the flows (`embedded_server`). Call after `prepare_prefect`."""
    if os.environ.get("PREFECT_API_URL") or _prefect_profile_sets("PREFECT_API_URL"):
        return None
    return embedded_server.start()


# What this process imports while the server boots rather than later, when the run waits
# on it: its first Parquet read (the mix) imports pyarrow.dataset, and pandas with it (about
# 0.3 s), and Prefect, starting the flow, encodes its parameters with FastAPI's encoder,
# importing FastAPI (about 0.12 s).
IMPORT_WHILE_WAITING = ("pyarrow.dataset", "fastapi.encoders")


def wait_for_prefect(server: EmbeddedServer | None, count: int) -> None:
    """Start the forkserver of a run's `workers` (`llara_data.workers`), then wait
    until the embedded server (if this command started one) answers: the forkserver's
    imports fill the core the server's boot leaves idle."""
    workers.start_forkserver(count)
    for module in IMPORT_WHILE_WAITING:
        with contextlib.suppress(ImportError):  # only ahead of time: whoever needs it imports it then
            importlib.import_module(module)
    if server is not None:
        key, default = STARTUP_TIMEOUT
        server.wait_ready(float(os.environ.get(key) or _prefect_profile_sets(key) or default))


def _prefect_profile_sets(key: str) -> str | None:
    """The value the user's active Prefect profile gives `key`, if any (read without
    importing Prefect, whose settings are fixed once it is imported)."""
    import tomllib

    home = Path(os.environ.get("PREFECT_HOME") or Path.home() / ".prefect")
    try:
        profiles = tomllib.loads((home / "profiles.toml").read_text())
    except (OSError, tomllib.TOMLDecodeError):
        return None
    active = os.environ.get("PREFECT_PROFILE") or profiles.get("active", "ephemeral")
    value = profiles.get("profiles", {}).get(active, {}).get(key)
    return str(value) if value not in (None, "") else None


def handle_stop_signals() -> None:
    """SIGTERM unwinds like an error; Ctrl-C stops at once (see the two handlers)."""
    signal.signal(signal.SIGTERM, _terminate)
    signal.signal(signal.SIGINT, _interrupt)


def _terminate(signum: int, frame: object) -> NoReturn:
    """SIGTERM (a scheduler's stop) unwinds like an error: the run commits nothing, its worker
    processes and Prefect's embedded server are shut down, and the exit code says why."""
    print("llara-data: stopped by SIGTERM; the warehouse keeps its last committed state", file=sys.stderr)
    raise SystemExit(TERMINATED)


def _interrupt(signum: int, frame: object) -> NoReturn:
    """Ctrl-C. The terminal sends SIGINT to the whole process group, so Prefect's embedded
    server and the worker processes are stopping already and the flow cannot unwind through
    them: stop at once instead. Nothing is committed (a run commits only at its end); the
    lock dies with the process (an object store's lock object is deleted here), and the next
    run removes the files this one left."""
    print("llara-data: interrupted; the warehouse keeps its last committed state", file=sys.stderr, flush=True)
    try:
        _stop_children()
    finally:
        os._exit(INTERRUPTED)


def _stop_children() -> None:
    """Best effort, for a hard stop: delete held lock objects, stop the run's worker
    processes and Prefect's embedded server."""
    from llara_data.warehouse.manifest import held_remote_locks

    for lock in held_remote_locks():
        with contextlib.suppress(Exception):
            storage.remove(lock)
    with contextlib.suppress(Exception):
        workers.stop_now()
    embedded_server.stop_all()
    server_class = getattr(sys.modules.get("prefect.server.api.server"), "SubprocessASGIServer", None)
    for instance in list(getattr(server_class, "_instances", {}).values()):
        process = getattr(instance, "server_process", None)
        with contextlib.suppress(Exception):
            if process is not None and process.poll() is None:
                process.terminate()
