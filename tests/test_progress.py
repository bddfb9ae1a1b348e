"""Stage progress: a live bar on a terminal, periodic plain lines elsewhere, and the final
line in the run's log."""

from __future__ import annotations

import io
import logging

import pytest

from llara_data_flows import progress
from llara_data_flows.progress import Stage


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_off_a_terminal_a_stage_prints_a_line_now_and_then_and_one_at_the_end(monkeypatch, caplog) -> None:
    out = io.StringIO()
    monkeypatch.setattr("sys.stdout", out)
    clock = iter(float(t) for t in range(0, 1000, 4))  # each call 4 s later
    monkeypatch.setattr(progress.time, "monotonic", lambda: next(clock))
    stage = Stage("collect", "episodes solved", 100, logging.getLogger("llara-test"))
    with caplog.at_level(logging.INFO, logger="llara-test"):
        for done in range(10, 101, 10):
            stage.update(done)
        stage.finish()
    lines = out.getvalue().splitlines()
    assert 2 <= len(lines) <= 5 and "\r" not in out.getvalue()
    assert lines[-1] == "  collect   100/100 episodes solved"
    assert all("/s" in line for line in lines[:-1])  # periodic lines carry the rate
    assert caplog.messages[-1] == "collect   100/100 episodes solved"


def test_on_a_terminal_a_stage_draws_a_live_bar_that_gives_way_to_its_final_line(monkeypatch) -> None:
    out = Terminal()
    monkeypatch.setattr("sys.stdout", out)
    clock = iter(float(t) for t in range(1000))
    monkeypatch.setattr(progress.time, "monotonic", lambda: next(clock))
    stage = Stage("annotate", "episodes", 40)
    stage.update(10)
    stage.update(20)
    text = out.getvalue()
    assert "\n  annotate" not in text and "20/40 episodes" in text and "s left" in text  # one live line, redrawn
    assert "━" in text  # rich's bar
    stage.finish(text="40 episodes")
    assert out.getvalue().endswith("  annotate  40 episodes\n")


def test_work_that_was_ready_when_the_stage_began_shows_no_rate(monkeypatch) -> None:
    """The annotate stage after collect: most shards were annotated as they were collected,
    so they all arrive in the stage's first milliseconds; no 131967.0/s."""
    out = Terminal()
    monkeypatch.setattr("sys.stdout", out)
    now = [100.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: now[0])
    stage = Stage("annotate", "episodes", 40)
    now[0] += 0.0003
    stage.update(39)
    assert "39/40 episodes (starting)" in out.getvalue() and "/s" not in out.getvalue()
    now[0] += 3.0
    stage.update(40)
    assert "40/40 episodes (13.3/s)" in out.getvalue()  # over the stage's time, once it has some


@pytest.mark.parametrize("total", [0, 1])
def test_a_stage_with_nothing_or_one_thing_to_do_still_ends_cleanly(monkeypatch, total: int) -> None:
    out = io.StringIO()
    monkeypatch.setattr("sys.stdout", out)
    Stage("mix", "training mixtures", total).finish(total)
    assert out.getvalue() == f"  mix       {total}/{total} training mixtures\n"
