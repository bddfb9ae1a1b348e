"""Issue 8 benchmark: seconds to audit 20 episodes (read the warehouse and the MCAP files,
log everything, write the .rrd), and the recording's size.

    python -m bench.bench_audit [--episodes 20] [--repeats 3] [--warehouse DIR] [--out FILE]

Without --warehouse it first makes one in a temporary directory with
`llara-data run --episodes-per-task N --audit 0` (not timed); with it, it audits that one.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.common import peak_rss_mb, write_result
from llara_data.stages.audit import audit_warehouse
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import read_table


def make_warehouse(root: Path, episodes: int) -> Path:
    """A warehouse of `episodes` simulated episodes per task, made by the real command."""
    warehouse = root / "warehouse"
    env = {**os.environ, "PREFECT_HOME": str(root / "prefect-home")}
    command = [
        sys.executable, "-c", "from llara_data_cli import main; raise SystemExit(main())",
        "run", "--episodes-per-task", str(episodes), "--audit", "0", "--warehouse", str(warehouse),
    ]  # fmt: skip
    subprocess.run(command, cwd=root, env=env, check=True, stdout=subprocess.DEVNULL, timeout=1800)
    return warehouse


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--warehouse", type=Path, help="audit this warehouse instead of making one")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-audit-") as tmp:
        root = Path(tmp)
        start = time.perf_counter()
        warehouse = args.warehouse or make_warehouse(root, args.episodes)
        make_s = time.perf_counter() - start
        available = read_table(Warehouse.at(warehouse), "episodes").num_rows
        times = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            result = audit_warehouse(Warehouse.at(warehouse), episodes=args.episodes, seed=0, out=root / "audit.rrd")
            times.append(time.perf_counter() - start)
        steps = sum(e["n_steps"] + 1 for e in result.episodes)  # observations logged
        size = result.path.stat().st_size
    seconds = statistics.median(times)
    write_result(
        "audit",
        {
            "episodes_audited": len(result.episodes),
            "episodes_in_warehouse": available,
            "observations_logged": steps,
            "samples_logged": result.samples,
            "repeats": args.repeats,
            "seconds": round(seconds, 3),
            "seconds_all_repeats": [round(t, 3) for t in times],
            "seconds_per_episode": round(seconds / max(1, len(result.episodes)), 4),
            "rrd_bytes": size,
            "rrd_bytes_per_episode": round(size / max(1, len(result.episodes))),
            "peak_rss_mb": round(peak_rss_mb(), 1),
            "warehouse_made_in_s": None if args.warehouse else round(make_s, 1),
        },
        args.out,
    )


if __name__ == "__main__":
    main()
