"""MP4 video through PyAV, as LeRobot writes and reads its camera streams.

PyAV ships in the `lerobot` extra (`pip install 'llara-data[lerobot]'`); it is imported
only when a video is written or read, so the rest of the package works without it.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from llara_data.lerobot.layout import CRF, GOP, PIX_FMT, VIDEO_CODEC

MISSING = "video needs PyAV, which is not installed: pip install 'llara-data[lerobot]'"


class VideoError(ValueError):
    """A video that cannot be written or read; the message says why, in one line."""


def _av() -> Any:
    try:
        import av
    except ImportError:
        raise VideoError(MISSING) from None
    return av


class VideoWriter:
    """One camera's stream: frames appended one after another, `fps` per second, the
    episodes of a file back to back (LeRobot v3.0 keeps many episodes in one file)."""

    def __init__(self, path: Path, fps: int, width: int, height: int) -> None:
        av = _av()
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path, self.frames = path, 0
        self.container = av.open(str(path), mode="w", format="mp4")
        self.stream = self.container.add_stream(VIDEO_CODEC, rate=fps)
        self.stream.width, self.stream.height, self.stream.pix_fmt = width, height, PIX_FMT
        self.stream.time_base = Fraction(1, fps)
        self.stream.options = {"g": str(GOP), "crf": str(CRF), "preset": "veryfast", "threads": "1"}
        self.stream.codec_context.options = {"x264-params": "log-level=none"}

    def add(self, rgb: np.ndarray) -> None:
        frame = _av().VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
        frame.pts = self.frames
        self.container.mux(self.stream.encode(frame))
        self.frames += 1

    def close(self) -> int:
        """Flush and close the file; returns its size in bytes."""
        self.container.mux(self.stream.encode(None))
        self.container.close()
        return self.path.stat().st_size


def video_info(width: int, height: int, fps: int) -> dict[str, Any]:
    """The `info` LeRobot records with a video feature."""
    return {
        "video.height": height,
        "video.width": width,
        "video.codec": "h264",
        "video.pix_fmt": PIX_FMT,
        "video.is_depth_map": False,
        "video.fps": fps,
        "video.channels": 3,
        "has_audio": False,
    }


class VideoReader:
    """Frames of one video file, by timestamp (seconds), decoded to RGB arrays."""

    def __init__(self, path: Path) -> None:
        av = _av()
        try:
            self.container = av.open(str(path))
            self.stream = self.container.streams.video[0]
        except (OSError, av.FFmpegError, IndexError) as exc:
            raise VideoError(f"{path.name}: not a readable video ({type(exc).__name__})") from None
        self.path = path

    def frames(self, start: float, count: int, fps: float) -> list[np.ndarray]:
        """`count` frames from `start` seconds on, at `fps` (each the decoded frame nearest
        its timestamp, within half a frame)."""
        av = _av()
        wanted = [start + i / fps for i in range(count)]
        found: list[np.ndarray | None] = [None] * count
        try:
            self.container.seek(max(0, int(start / self.stream.time_base)), stream=self.stream, backward=True)
            for frame in self.container.decode(self.stream):
                if frame.time is None:
                    continue
                i = round((frame.time - start) * fps)
                if 0 <= i < count and abs(frame.time - wanted[i]) < 0.5 / fps:
                    found[i] = frame.to_ndarray(format="rgb24")
                if frame.time >= wanted[-1] - 0.5 / fps and all(f is not None for f in found):
                    break
        except av.FFmpegError as exc:
            raise VideoError(f"{self.path.name}: cannot decode ({type(exc).__name__}: {exc})") from None
        missing = [round(wanted[i], 4) for i, f in enumerate(found) if f is None]
        if missing:
            raise VideoError(f"{self.path.name}: no frame at {missing[:3]} s")
        return [f for f in found if f is not None]

    def close(self) -> None:
        self.container.close()
