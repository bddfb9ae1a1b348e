"""Issue 20 benchmark: peak memory of `llara-data sql` on big results, per output format.

    python -m bench.bench_sql [--rows 1000000] [--formats json,csv,table] [--baseline DIR] [--out FILE]

Each query runs as its own `llara-data sql` process writing to /dev/null, so its peak
resident memory (from `wait4`) is the command's alone. `--baseline DIR` measures another
checkout of the project too (put first on PYTHONPATH), e.g. an older commit unpacked with
`git archive COMMIT | tar -x -C DIR`, for a before/after on the same machine.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.common import write_result
from llara_data.warehouse.attempt import Attempt
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.views import publish_views


def run_sql(warehouse: Path, statement: str, fmt: str, code: Path | None) -> dict[str, float]:
    """Wall time and peak RSS (MiB) of one `llara-data sql` process."""
    env = dict(os.environ)
    if code is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(code), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    command = [sys.executable, "-m", "llara_data_cli", "sql", statement, "--format", fmt, "--warehouse", str(warehouse)]
    start = time.perf_counter()
    with open(os.devnull, "w") as sink:
        process = subprocess.Popen(command, stdout=sink, stderr=subprocess.PIPE, env=env, cwd=warehouse.parent)
        _, status, usage = os.wait4(process.pid, 0)
    seconds = time.perf_counter() - start
    stderr = process.stderr.read().decode() if process.stderr else ""
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"llara-data sql failed: {stderr.strip()}")
    return {"seconds": round(seconds, 2), "peak_rss_mb": round(usage.ru_maxrss / 1024, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=1_000_000)
    parser.add_argument("--formats", default="json,csv,table")
    parser.add_argument("--baseline", type=Path, help="another checkout to measure the same way")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    statement = f"SELECT range AS i, 'row ' || range AS s FROM range({args.rows})"
    checkouts: dict[str, Path | None] = {"this": None}
    if args.baseline is not None:
        checkouts["baseline"] = args.baseline
    results: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as scratch:
        warehouse = Path(scratch) / "wh"
        Attempt.new(Warehouse.at(warehouse)).commit()  # an empty, committed warehouse: the query reads no table
        publish_views(Warehouse.at(warehouse))
        for label, code in checkouts.items():
            results[label] = {
                "code": str(code or Path(__file__).resolve().parent.parent),
                "one_row": run_sql(warehouse, "SELECT 1", "json", code),  # the cost of starting the command
                **{fmt: run_sql(warehouse, statement, fmt, code) for fmt in args.formats.split(",")},
            }
    write_result("bench_sql", {"rows": args.rows, "statement": statement, "results": results}, args.out)


if __name__ == "__main__":
    main()
