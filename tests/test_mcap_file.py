"""Our MCAP writer (`record.mcap_file`) writes exactly the bytes of the mcap library's
writer, for every kind of episode file we make, and those files pass `rerun mcap check`."""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import zstandard
from mcap.reader import SeekingReader
from mcap.writer import CompressionType, Writer

from llara_data.episode import Episode
from llara_data.record import mcap_file, read_episode
from llara_data.record.mcap_writer import _write
from llara_data.tasks.episode_loop import simulate_episode
from tests.test_record import assert_episodes_equal, make_episode

RERUN = Path(sys.executable).parent / "rerun"


@pytest.fixture(autouse=True)
def _library_at_our_level(monkeypatch: pytest.MonkeyPatch) -> None:
    """The library's writer compresses at zstd's default level; ours at `ZSTD_LEVEL`."""
    monkeypatch.setattr(
        zstandard, "compress", lambda data, level=mcap_file.ZSTD_LEVEL: zstandard.ZstdCompressor(level=level).compress(data)
    )


def _library(stream: io.BytesIO) -> Writer:
    return Writer(stream, compression=CompressionType.ZSTD)


def _both(episode: Episode, recorded: dict[str, str]) -> tuple[bytes, bytes]:
    ours, theirs = io.BytesIO(), io.BytesIO()
    _write(episode, ours, recorded)
    _write(episode, theirs, recorded, _library)
    return ours.getvalue(), theirs.getvalue()


@pytest.mark.parametrize("recorded", [{}, {"key": "abc", "code": "123"}])
def test_same_bytes_as_the_mcap_library(recorded: dict[str, str]) -> None:
    for episode in (make_episode(1), make_episode(3, seed=1), simulate_episode("rotate", 0)):
        ours, theirs = _both(episode, recorded)
        assert ours == theirs


def test_same_bytes_across_chunks(monkeypatch: pytest.MonkeyPatch) -> None:
    """Noise images overflow a small chunk size: several chunks, channels met in each."""
    monkeypatch.setattr(mcap_file, "CHUNK_SIZE", 64 * 1024)
    episode = make_episode(4, seed=2)
    ours, theirs = io.BytesIO(), io.BytesIO()
    _write(episode, ours, {"key": "x"})
    _write(episode, theirs, {"key": "x"}, lambda s: Writer(s, chunk_size=64 * 1024, compression=CompressionType.ZSTD))
    assert ours.getvalue() == theirs.getvalue() and ours.getvalue().count(b"zstd") > 4


@pytest.mark.skipif(not RERUN.exists(), reason="rerun CLI not installed next to this Python")
def test_simulated_episode_passes_rerun_check(tmp_path: Path) -> None:
    episode = simulate_episode("visual_manipulation", 3)
    path = tmp_path / "e.mcap"
    with open(path, "wb") as out:
        _write(episode, out, {"key": "k"})
    assert_episodes_equal(episode, read_episode(path))
    check = subprocess.run([str(RERUN), "mcap", "check", str(path)], capture_output=True, text=True, timeout=120)
    assert check.returncode == 0, check.stdout + check.stderr
    kept = read_episode(path, keep_encoded=True).observations[-1].views["top"].rgb
    assert np.array_equal(kept, episode.observations[-1].views["top"].rgb)


def _library_messages(data: bytes) -> list[tuple]:
    return list(SeekingReader(io.BytesIO(data), validate_crcs=True).iter_messages(log_time_order=False))


def test_fast_reading_gives_what_the_library_gives(monkeypatch: pytest.MonkeyPatch) -> None:
    one = io.BytesIO()
    _write(make_episode(2), one, {"key": "k"})
    monkeypatch.setattr(mcap_file, "CHUNK_SIZE", 64 * 1024)
    several = io.BytesIO()
    _write(make_episode(3, seed=4), several, {})
    for data in (one.getvalue(), several.getvalue()):
        fast = mcap_file.read_messages(data)
        assert fast is not None and fast == _library_messages(data)


def test_fast_reading_leaves_other_files_to_the_library(tmp_path: Path) -> None:
    good = io.BytesIO()
    _write(make_episode(1), good, {})
    data = good.getvalue()
    middle = len(data) // 2
    flipped = data[:middle] + bytes(b ^ 0xFF for b in data[middle : middle + 16]) + data[middle + 16 :]
    assert mcap_file.read_messages(flipped) is None  # the chunk CRC fails
    summary = data[:-40] + bytes([data[-40] ^ 1]) + data[-39:]
    assert mcap_file.read_messages(summary) is None  # the summary CRC fails
    assert mcap_file.read_messages(data[: len(data) - 100] + data[-8:]) is None
    unchunked = io.BytesIO()
    _write(make_episode(1), unchunked, {}, lambda s: Writer(s, use_chunking=False))
    assert mcap_file.read_messages(unchunked.getvalue()) is None  # messages outside chunks
    (tmp_path / "unchunked.mcap").write_bytes(unchunked.getvalue())
    assert_episodes_equal(make_episode(1), read_episode(tmp_path / "unchunked.mcap"))
