"""`export lerobot` speed and memory: episodes per second on one core (13 tasks x 50
episodes), and peak memory at two sizes in one run, to show it flat in the number of
episodes. Each export runs in a fresh process (its own peak RSS); the warehouse is
simulated once, untimed.

    .venv/bin/python -m bench.bench_export_lerobot [--episodes-per-task 50] [--small 10] [--images]
"""

from __future__ import annotations

import argparse
import json

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.common import machine, write_result

TASKS = (
    "follow_order", "manipulate_old_neighbor", "novel_adj", "novel_noun", "pick_in_order_then_restore", "rearrange",
    "rearrange_then_restore", "rotate", "same_shape", "scene_understanding", "sweep_without_exceeding", "twist", "visual_manipulation",
)  # fmt: skip


def _export(warehouse: Path, out: Path, images: bool) -> dict:
    code = (
        "import json, resource, sys, time\n"
        "from pathlib import Path\n"
        "from llara_data.export.lerobot import export_lerobot\n"
        "from llara_data.warehouse.layout import Warehouse\n"
        "t = time.perf_counter()\n"
        f"s = export_lerobot(Warehouse.at({str(warehouse)!r}), Path({str(out)!r}), video={not images})\n"
        "cpu = resource.getrusage(resource.RUSAGE_SELF)\n"
        "print(json.dumps({'seconds': time.perf_counter() - t, 'cpu_seconds': cpu.ru_utime + cpu.ru_stime,"
        " 'episodes': sum(s.episodes.values()), 'frames': s.frames, 'peak_rss_mb': cpu.ru_maxrss / 1024}))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes-per-task", type=int, default=50)
    parser.add_argument("--small", type=int, default=10, help="episodes per task of the smaller size")
    parser.add_argument("--images", action="store_true", help="images in the data files instead of videos")
    args = parser.parse_args()
    from tests.lerobot_warehouse import build_warehouse

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        results = {}
        for label, n in (("small", args.small), ("large", args.episodes_per_task)):
            started = time.perf_counter()
            build_warehouse(root / label, TASKS, range(n), datasets=())
            built = time.perf_counter() - started
            run = _export(root / label, root / f"{label}-out", args.images)
            run["episodes_per_second_per_core"] = run["episodes"] / run["cpu_seconds"]
            run["episodes_per_second_wall"] = run["episodes"] / run["seconds"]
            run["simulated_in_seconds"] = built
            run["bytes"] = sum(p.stat().st_size for p in (root / f"{label}-out").rglob("*") if p.is_file())
            results[label] = run
        small, large = results["small"], results["large"]
        result = {
            "tasks": len(TASKS),
            "video": not args.images,
            "runs": results,
            "peak_rss_ratio_large_to_small": large["peak_rss_mb"] / small["peak_rss_mb"],
            "episodes_ratio_large_to_small": large["episodes"] / small["episodes"],
            "machine": machine(),
            "load_1min": __import__("os").getloadavg()[0],
        }
    print(json.dumps(result, indent=1))
    write_result("export_lerobot" + ("_images" if args.images else ""), result)


if __name__ == "__main__":
    main()
