"""Whether a process lives: what a worker watching its run and a writer lock naming its
holder both need to know."""

from __future__ import annotations

import os


def is_running(pid: int) -> bool:
    """True while a process with this id exists (also one of another user's)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
