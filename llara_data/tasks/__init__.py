"""VIMA-style tasks by name: every module in this package that defines `TASK`, a `Task`
subclass, is registered, so adding a task is adding one module. `episode_loop` runs an
episode of one (it looks tasks up here, so discovery leaves it out)."""

from __future__ import annotations

import importlib
import pkgutil

from llara_data.tasks.base import PARTITIONS, Task, TaskState

_NOT_TASKS = {"base", "episode_loop"}


def _discover() -> dict[str, type[Task]]:
    found: dict[str, type[Task]] = {}
    for module in sorted(m.name for m in pkgutil.iter_modules(__path__)):
        if module in _NOT_TASKS or module.startswith("_"):
            continue
        cls = getattr(importlib.import_module(f"{__name__}.{module}"), "TASK", None)
        if cls is not None:
            found[cls.name] = cls
    return found


TASKS: dict[str, type[Task]] = _discover()


def make_task(name: str) -> Task:
    """A fresh task instance; a ValueError lists the known names."""
    try:
        return TASKS[name]()
    except KeyError:
        known = ", ".join(sorted(TASKS))
        raise ValueError(f"unknown task {name!r}; known tasks: {known}") from None


__all__ = ["PARTITIONS", "TASKS", "Task", "TaskState", "make_task"]
