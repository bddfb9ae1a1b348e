"""Issue 9 benchmark: VIMA-Data import (restricted unpickling, JPEG decoding, MCAP writing)
in episodes per second on a pool of 2 processes, from folders and from a zip read in place.

The inputs are synthetic episodes in VIMA-Data's layout (`tests/synthetic_episodes.py`),
1 to 3 steps each like most VIMA tasks, written before the clock starts.

    python -m bench.bench_import [--episodes 200] [--workers 2] [--out FILE]
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import tempfile
import time
import zipfile
from pathlib import Path
from typing import Any

from bench.common import write_result
from llara_data.importers import ImportSummary, VimaSource, find_vima_episodes, import_vima_sources
from tests.synthetic_episodes import write_synthetic_episode

CHUNK = 10  # episodes per task sent to a worker


def _write_dataset(root: Path, n: int) -> Path:
    for i in range(n):
        write_synthetic_episode(root / "rearrange" / f"{i:06d}", seed=i, n_steps=1 + i % 3)
    return root


def _zip(root: Path, path: Path) -> Path:
    with zipfile.ZipFile(path, "w") as archive:
        for file in sorted(root.rglob("*")):
            if file.is_file():
                archive.write(file, f"vima/{file.relative_to(root)}")
    return path


def _timed_import(paths: list[Path], warehouse: Path, workers: int) -> dict[str, Any]:
    """Find, then import in chunks on `workers` processes; wall-clock rates of the whole."""
    start = time.perf_counter()
    sources, rejects = find_vima_episodes(paths)
    chunks: list[list[VimaSource]] = [sources[i : i + CHUNK] for i in range(0, len(sources), CHUNK)]
    summary = ImportSummary()
    with multiprocessing.get_context("fork").Pool(workers) as pool:
        for part in pool.starmap(import_vima_sources, [(chunk, warehouse, "bench") for chunk in chunks]):
            summary.extend(part)
    seconds = time.perf_counter() - start
    if rejects or summary.rejects:
        raise RuntimeError(f"benchmark inputs were rejected: {rejects or summary.rejects}")
    mcap_bytes = sum(Path(p).stat().st_size for p in summary.mcap_paths)
    return {
        "episodes": len(summary.mcap_paths),
        "seconds": round(seconds, 2),
        "episodes_per_s": round(len(summary.mcap_paths) / seconds, 1),
        "mcap_bytes_per_episode": round(mcap_bytes / len(summary.mcap_paths)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        root = _write_dataset(Path(tmp) / "vima", args.episodes)
        archive = _zip(root, Path(tmp) / "vima.zip")
        one = _timed_import([root], Path(tmp) / "wh-1", 1)
        folders = _timed_import([root], Path(tmp) / "wh-folders", args.workers)
        from_zip = _timed_import([archive], Path(tmp) / "wh-zip", args.workers)
    write_result(
        "import",
        {
            "workers": args.workers,
            "cores_available": len(os.sched_getaffinity(0)),
            "load_average_1min_before": round(load_before, 2),
            "steps_per_episode": "1 to 3 (mean 2)",
            "folders": folders,
            "zip": from_zip,
            "folders_one_worker": one,
            "speedup_with_workers": round(folders["episodes_per_s"] / one["episodes_per_s"], 2),
            "note": "wall clock, including finding the episodes; each episode: 3 pickles, 2 views x (T+1) JPEGs, "
            "one MCAP file (fsynced); other load on the machine lowers the numbers, see load_average_1min_before",
        },
        args.out,
    )


if __name__ == "__main__":
    main()
