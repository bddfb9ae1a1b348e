"""Where things live inside a warehouse (the on-disk contract), at a local path or a URL."""

from __future__ import annotations

import os
import tempfile
import uuid
from pathlib import Path

from llara_data import storage

MCAP_DIR = "mcap"
AUDIT_DIR = "audit"


def mcap_path(warehouse: str | Path, task: str, episode_id: str) -> str:
    """One MCAP file per episode, grouped by task."""
    return storage.join(storage.location(warehouse), MCAP_DIR, task, f"{episode_id}.mcap")


def audit_path(warehouse: str | Path, run_id: str) -> str:
    """One Rerun recording per run."""
    return storage.join(storage.location(warehouse), AUDIT_DIR, f"{run_id}.rrd")


def check_writable(warehouse: str | Path) -> None:
    """Fail early, before any work, if the warehouse cannot be created or written.

    Raises OSError with the operating system's (or the store's) reason, or ValueError for
    a URL no installed filesystem serves; removes the directories or probe it made.
    """
    root = storage.location(warehouse)
    if storage.is_remote(root):
        probe = storage.join(root, f".probe-{uuid.uuid4().hex}")
        storage.write_bytes(probe, b"")
        storage.remove(probe)
        return
    local = Path(root)
    if local.exists() and not local.is_dir():
        raise NotADirectoryError(f"{local} exists and is not a directory")
    missing = []
    for parent in [local, *local.parents]:
        if parent.exists():
            break
        missing.append(parent)
    try:
        local.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=local)
        os.close(fd)
        os.unlink(probe)
    except OSError:
        for directory in missing:
            if directory.exists():
                directory.rmdir()
        raise
