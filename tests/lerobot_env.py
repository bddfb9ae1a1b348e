"""The separate environment holding LeRobot's own packages, whose pins conflict with ours
(torch < 2.11, rerun-sdk < 0.27, huggingface-hub < 0.36, datasets < 5): built with pip the
first time a test asks for it, kept under the user's cache keyed by its requirements (so a
later session reuses it), and reached only through `tests/lerobot_side.py` in a subprocess.

torch comes as the CPU build this machine's pip finds for `torch==2.13.0` (never a CUDA
build); torchcodec, which LeRobot decodes videos with, loads the FFmpeg libraries that the
PyAV wheel bundles, through symbolic links under their plain names on LD_LIBRARY_PATH.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
import venv
from dataclasses import dataclass
from pathlib import Path

from llara_data.ids import stable_id

# LeRobot's dataset code (standalone, no torch pin), its validator, and a torch without CUDA
REQUIREMENTS = ("torch==2.13.0", "torchvision==0.28.0", "torchcodec==0.13.0", "lerobot-dataset==0.4.4", "lerobot-doctor==0.2.0")
# the visualiser lives in the full `lerobot` package, whose other pins we skip (--no-deps)
VISUALISER = ("lerobot==0.4.4", "rerun-sdk==0.26.2", "accelerate==1.10.1")
FFMPEG = re.compile(r"lib(avutil|avcodec|avformat|avdevice|avfilter|swscale|swresample)-[0-9a-f]+\.so\.(\d+)")
SIDE = Path(__file__).with_name("lerobot_side.py")


@dataclass(frozen=True)
class LeRobotEnv:
    """A built environment: its python, and how long building it took (0 when reused)."""

    root: Path
    build_seconds: float

    @property
    def python(self) -> Path:
        return self.root / "bin" / "python"

    def environ(self) -> dict[str, str]:
        libs = [str(self.root / "ffmpeg-libs"), *map(str, self.root.glob("lib/python*/site-packages/av.libs"))]
        return {**os.environ, "LD_LIBRARY_PATH": ":".join(libs), "HF_HUB_OFFLINE": "1", "PYTHONWARNINGS": "ignore"}

    def side(self, *args: str, timeout: float = 300) -> dict:
        """Run one command of `lerobot_side.py`; its JSON result."""
        done = subprocess.run([str(self.python), str(SIDE), *args], capture_output=True, text=True, env=self.environ(), timeout=timeout)
        for line in done.stdout.splitlines():
            if line.startswith("LEROBOT-SIDE "):
                return json.loads(line.removeprefix("LEROBOT-SIDE "))
        raise AssertionError(f"lerobot_side {args[0]} failed ({done.returncode}):\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}")

    def run(self, program: str, *args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
        """A console script of the environment (e.g. lerobot-doctor)."""
        return subprocess.run([str(self.root / "bin" / program), *args], capture_output=True, text=True, env=self.environ(), timeout=timeout)


def _link_ffmpeg(root: Path) -> None:
    links = root / "ffmpeg-libs"
    links.mkdir(exist_ok=True)
    for lib in root.glob("lib/python*/site-packages/av.libs/*"):
        match = FFMPEG.match(lib.name)
        if match:
            target = links / f"lib{match.group(1)}.so.{match.group(2)}"
            target.unlink(missing_ok=True)
            target.symlink_to(lib)


def cache_root() -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "llara-data" / f"lerobot-env-{stable_id(sys.version_info[:2], *REQUIREMENTS, *VISUALISER, length=12)}"


def lerobot_env() -> LeRobotEnv:
    """The environment, built (with pip, from the package index) unless a whole one is cached."""
    root = cache_root()
    if (root / "complete").is_file():
        return LeRobotEnv(root, 0.0)
    shutil.rmtree(root, ignore_errors=True)  # a build cut short has no `complete` marker
    started = time.monotonic()
    venv.create(root, with_pip=True)
    pip = [str(root / "bin" / "python"), "-m", "pip", "install", "-q", "--disable-pip-version-check"]
    for command in ([*pip, *REQUIREMENTS], [*pip, "--no-deps", *VISUALISER], [*pip, "safetensors", "psutil", "pyyaml"]):
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"building the LeRobot environment failed: {' '.join(command[5:])}\n{done.stderr[-3000:]}")
    _link_ffmpeg(root)
    seconds = time.monotonic() - started
    (root / "complete").write_text(json.dumps({"build_seconds": round(seconds, 1), "requirements": [*REQUIREMENTS, *VISUALISER]}))
    return LeRobotEnv(root, seconds)
