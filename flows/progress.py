"""Stage progress for people and for logs: a live bar on a terminal, plain lines elsewhere.

On a terminal each stage shows one live line, drawn by `rich` (name, bar, count, rate,
time left), which gives way to its final count; when output goes to a file, CI or a
scheduler, a stage prints a plain line at most every `LINE_EVERY_S` seconds and one when
it ends. Every final line also goes to the Prefect run logger, so the flow run's logs in
the UI show the same progress.

A rate is shown once a stage has run `RATE_AFTER_S`: work that was ready when the stage
began (the shards the collect stage annotated as it went) arrives all at once, and a
count over a few milliseconds is no rate.
"""

from __future__ import annotations

import logging
import sys
import time
from dataclasses import dataclass, field

from rich.console import Console
from rich.progress import BarColumn, Progress, TaskID, TextColumn

LINE_EVERY_S = 10.0
RATE_AFTER_S = 1.0
BAR_WIDTH = 24


@dataclass
class Stage:
    """One stage's progress: `update` as work finishes, `finish` once at the end."""

    name: str
    unit: str
    total: int
    logger: logging.Logger | logging.LoggerAdapter | None = None
    started: float = field(default_factory=lambda: time.monotonic())
    last_line: float = field(default_factory=lambda: time.monotonic())
    done: int = 0
    _live: Progress | None = field(default=None, init=False, repr=False)
    _task: TaskID | None = field(default=None, init=False, repr=False)

    def update(self, done: int, total: int | None = None) -> None:
        self.done, self.total = done, total if total is not None else self.total
        now = time.monotonic()
        if sys.stdout.isatty():
            self._draw()
        elif now - self.last_line >= LINE_EVERY_S and self.done < self.total:
            self.last_line = now
            self._line(f"  {self.name:<9} {self._count()} ({self._rate()})")

    def finish(self, done: int | None = None, text: str | None = None) -> None:
        """The stage's last line; `text` replaces the count (e.g. "2 episodes (all there are)")."""
        if done is not None:
            self.done = done
        if self._live is not None:
            self._live.stop()  # transient: the live line goes, the final line takes its place
            self._live = None
        self._line(f"  {self.name:<9} {text or self._count()}")

    def _draw(self) -> None:
        text, total = f"{self._count()} ({self._rate()})", max(self.total, 1)
        if self._live is None:
            columns = (TextColumn(f"  {self.name:<9}"), BarColumn(bar_width=BAR_WIDTH), TextColumn("{task.description}"))
            self._live = Progress(*columns, console=Console(file=sys.stdout), transient=True, auto_refresh=False)
            self._task = self._live.add_task(text, total=total, completed=self.done)
            self._live.start()
        assert self._task is not None
        self._live.update(self._task, completed=self.done, total=total, description=text)
        self._live.refresh()

    def _line(self, line: str) -> None:
        print(line, flush=True)
        if self.logger is not None:
            self.logger.info(line.strip())

    def _count(self) -> str:
        return f"{self.done}/{self.total} {self.unit}"

    def _rate(self) -> str:
        """e.g. "3.2/s, 12 s left"; "starting" until the stage has run RATE_AFTER_S."""
        elapsed = time.monotonic() - self.started
        if elapsed < RATE_AFTER_S:
            return "starting"
        rate = self.done / elapsed
        left = f", {(self.total - self.done) / rate:.0f} s left" if rate > 0 and self.done < self.total else ""
        return f"{rate:.1f}/s{left}"
