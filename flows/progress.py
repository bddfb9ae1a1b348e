"""Stage progress for people and for logs: a live bar on a terminal, plain lines elsewhere.

On a terminal each stage redraws one line (count, rate, time left) and leaves its final
count; when output goes to a file, CI or a scheduler, a stage prints a line at most every
`LINE_EVERY_S` seconds and one when it ends. Every final line also goes to the Prefect run
logger, so the flow run's logs in the UI show the same progress.
"""

from __future__ import annotations

import logging
import sys
import time
from dataclasses import dataclass, field

LINE_EVERY_S = 10.0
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

    def update(self, done: int, total: int | None = None) -> None:
        self.done, self.total = done, total if total is not None else self.total
        now = time.monotonic()
        if sys.stdout.isatty():
            print("\r" + self._text(live=True), end="", flush=True)
        elif now - self.last_line >= LINE_EVERY_S and self.done < self.total:
            self.last_line = now
            self._line(self._text(live=True))

    def finish(self, done: int | None = None, text: str | None = None) -> None:
        """The stage's last line; `text` replaces the count (e.g. "2 episodes (all there are)")."""
        if done is not None:
            self.done = done
        line = f"  {self.name:<9} {text or f'{self.done}/{self.total} {self.unit}'}"
        if sys.stdout.isatty():
            print("\r\x1b[2K", end="")
        self._line(line)

    def _line(self, line: str) -> None:
        print(line, flush=True)
        if self.logger is not None:
            self.logger.info(line.strip())

    def _text(self, live: bool) -> str:
        elapsed = max(time.monotonic() - self.started, 1e-6)
        rate = self.done / elapsed
        left = (self.total - self.done) / rate if rate > 0 else None
        filled = int(BAR_WIDTH * self.done / self.total) if self.total else BAR_WIDTH
        bar = f"[{'#' * filled}{'.' * (BAR_WIDTH - filled)}] " if live else ""
        eta = f", {left:.0f} s left" if left is not None and self.done < self.total else ""
        return f"  {self.name:<9} {bar}{self.done}/{self.total} {self.unit} ({rate:.1f}/s{eta})"
