"""Issue 17 benchmark: a whole build over the 13 training tasks, end to end with the real
command line, against its floor, the simulation alone of the same seeds.

    python -m bench.bench_build [--episodes-per-task 100] [--workers 2] [--out FILE]
    python -m bench.bench_build --episodes-per-task 400 --scaling-from 100 --no-floor
    python -m bench.bench_build --import-vima DIR [--copies 30] [--workers 1]

1. `llara-data run --tasks all --episodes-per-task N --workers W` runs in a subprocess with
   a fresh warehouse and a fresh PREFECT_HOME, timed from the command's start to its exit
   (after it printed its summary). Meanwhile the memory of its process tree is sampled:
   the peak of the summed proportional set size (PSS, so pages shared by forked workers
   count once) and of the summed RSS.
2. The stage table comes from Prefect's own task runs, read from the run's database in
   PREFECT_HOME: per stage (collect, annotate, generate, ...) the wall-clock span from its
   first task's start to its last task's end, the summed task time, seconds per episode and
   the share of the end-to-end time; "outside the flow" is what the command spent before
   and after the flow run (interpreter, server start and stop). A simulated shard is
   annotated inside its collect task, so a fresh build's table has no annotate row: its
   cost is in collect's. PREFECT_HOME is first
   prepared by a one-episode run (not timed): Prefect builds its database on first use, a
   one-time cost of a new machine, not of a build.
3. The floor: `simulate_episode` for exactly the seeds the run simulated (the warehouse's
   `episodes` table), on W processes, nothing recorded. The oracle's outcomes are checked
   against the run's rows. Reported: end-to-end / simulation-only, and the non-simulation
   work (end-to-end minus simulation-only) as a fraction of simulation-only.

With `--scaling-from N`, a build of N episodes per task runs first (no floor), and
`scaling` compares the two: the rate at the large size over the rate at the small one, the
same for peak memory, and the straight line through the two end-to-end times, whose slope
is the marginal cost of an episode and whose intercept what every run costs whatever its
size (starting, Prefect's server, the closing stages).

With `--import-vima DIR` (VIMA-Data task folders, e.g. the shared sample) the command is
`llara-data import vima` instead, over `--copies` copies of every episode (each copy its
own source path, so its own episode), with the same stage table and no floor.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from datetime import datetime
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from bench.common import write_result

STAGES = ("collect", "import", "annotate", "generate", "mix", "publish", "report", "audit")


def _tree(pid: int) -> list[int]:
    """`pid` and all its descendants, from /proc (children files list direct children)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        try:
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as f:
                    todo += [int(c) for c in f.read().split()]
        except OSError:
            continue
    return out


def _memory_kib(pid: int) -> tuple[int, int, int]:
    """One process's (PSS, anonymous PSS, RSS) in KiB, from /proc/PID/smaps_rollup: the
    anonymous part is its heap and stacks, what grows when a process keeps more objects."""
    pss = anon = rss = 0
    with open(f"/proc/{pid}/smaps_rollup") as f:
        for line in f:
            if line.startswith("Pss:"):
                pss = int(line.split()[1])
            elif line.startswith("Pss_Anon:"):
                anon = int(line.split()[1])
            elif line.startswith("Rss:"):
                rss = int(line.split()[1])
    return pss, anon, rss


def _cpu_ticks(pid: int) -> int:
    """User plus system time of one process so far, in clock ticks (/proc/PID/stat)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])


def _argv(pid: int) -> list[str]:
    with open(f"/proc/{pid}/cmdline", "rb") as f:
        return [a.decode(errors="replace") for a in f.read().split(b"\0") if a]


def _process_name(pid: int) -> str:
    """A short role for a process of the run: the module or script it runs."""
    argv = _argv(pid)
    text = " ".join(argv[1:])
    for role in ("forkserver", "resource_tracker", "uvicorn", "prefect", "llara_data_cli"):
        if role in text:
            return role
    return (argv[-1] if argv else "?")[:40]


def _roles(root: int, tree: list[int], names: dict[int, str], parents: dict[int, int]) -> dict[int, str]:
    """Each process's role by command line and parent: "cli" (the command itself), "prefect
    server", "forkserver", "worker-1", "worker-2", ... (the forkserver's children, numbered in
    the order they were first seen; pool workers share the forkserver's command line)."""
    roles: dict[int, str] = {}
    workers = sorted(p for p in names if names.get(parents.get(p, -1)) == "forkserver")
    for p in tree:
        name = names.get(p, "?")
        if p == root:
            roles[p] = "cli"
        elif p in workers:
            roles[p] = f"worker-{workers.index(p) + 1}"
        elif name in ("uvicorn", "prefect"):
            roles[p] = "prefect server"
        else:
            roles[p] = name
    return roles


def _parent(pid: int) -> int:
    with open(f"/proc/{pid}/stat") as f:
        return int(f.read().rsplit(")", 1)[1].split()[1])


class MemorySampler(threading.Thread):
    """Samples the process tree until stopped: the peaks of its summed memory, each process
    role's own peak (which process grows), a timeline of PSS by role, and each process's CPU
    time as last seen (so the sum misses at most an interval per process)."""

    TIMELINE_POINTS = 40  # the timeline kept in the result, spread evenly over the run

    def __init__(self, pid: int, interval: float = 0.25) -> None:
        super().__init__(daemon=True)
        self.pid, self.interval = pid, interval
        self.peak_pss = self.peak_rss = self.max_processes = 0
        self.cpu_ticks: dict[int, int] = {}
        self.names: dict[int, str] = {}
        self.parents: dict[int, int] = {}
        self.peak_by_role: dict[str, dict[str, int]] = {}
        self.timeline: list[tuple[float, dict[str, int]]] = []  # (wall-clock time, KiB by role)
        self._start = time.time()
        self._done = threading.Event()

    def run(self) -> None:
        while not self._done.wait(self.interval):
            tree = _tree(self.pid)
            self.max_processes = max(self.max_processes, len(tree))
            for p in tree:
                try:
                    self.cpu_ticks[p] = _cpu_ticks(p)
                    if self.names.get(p, "?") in ("?", "llara_data_cli"):  # a child seen before its exec: look again
                        self.names[p], self.parents[p] = _process_name(p), _parent(p)
                except (OSError, IndexError, ValueError):
                    continue
            roles = _roles(self.pid, tree, self.names, self.parents)
            pss_total = rss_total = 0
            sample: dict[str, int] = {}
            for p in tree:
                try:
                    pss, anon, rss = _memory_kib(p)
                except OSError:
                    continue
                pss_total, rss_total = pss_total + pss, rss_total + rss
                role = roles.get(p, "?")
                sample[role] = sample.get(role, 0) + pss
                peak = self.peak_by_role.setdefault(role, {"pss": 0, "pss_anon": 0, "rss": 0})
                for key, value in (("pss", pss), ("pss_anon", anon), ("rss", rss)):
                    peak[key] = max(peak[key], value)
            self.peak_pss, self.peak_rss = max(self.peak_pss, pss_total), max(self.peak_rss, rss_total)
            self.timeline.append((time.time(), sample))

    def cpu_by_role(self) -> dict[str, float]:
        """CPU seconds summed by process role (its command line, shortened)."""
        roles: dict[str, float] = {}
        for p, ticks in self.cpu_ticks.items():
            role = self.names.get(p, "?")
            roles[role] = roles.get(role, 0.0) + ticks / os.sysconf("SC_CLK_TCK")
        return {k: round(v, 1) for k, v in sorted(roles.items(), key=lambda kv: -kv[1])}

    def peaks_mib(self) -> dict[str, dict[str, float]]:
        """Per role, the peak of its own PSS, anonymous PSS and RSS (each at its own moment)."""
        return {
            role: {k: round(v / 1024, 1) for k, v in peak.items()}
            for role, peak in sorted(self.peak_by_role.items(), key=lambda kv: -kv[1]["pss"])
        }

    def timeline_mib(self) -> list[dict[str, float]]:
        """About TIMELINE_POINTS samples spread over the run: seconds since start, PSS by role."""
        step = max(1, len(self.timeline) // self.TIMELINE_POINTS)
        points = self.timeline[::step]
        if self.timeline and points[-1] is not self.timeline[-1]:
            points.append(self.timeline[-1])
        return [
            {"s": round(t - self._start, 1), **{r: round(v / 1024, 1) for r, v in sorted(sample.items())}} for t, sample in points
        ]

    def peaks_between(self, start: float, end: float) -> dict[str, float]:
        """Between two wall-clock times (e.g. a stage's span): the peak of the summed PSS and
        each role's peak PSS, in MiB."""
        window = [sample for t, sample in self.timeline if start <= t <= end]
        peaks = {"summed": max((sum(sample.values()) for sample in window), default=0)}
        for sample in window:
            for role, kib in sample.items():
                peaks[role] = max(peaks.get(role, 0), kib)
        return {role: round(kib / 1024, 1) for role, kib in peaks.items()}

    def stop(self) -> None:
        self._done.set()
        self.join()


def run_cli(args: list[str], prefect_home: Path) -> dict[str, Any]:
    """The command in a subprocess: wall seconds, exit code, output tail, memory peaks."""
    # a busy machine can take longer than Prefect's default 20 s to start the embedded server
    env = {"PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS": "120", **os.environ, "PREFECT_HOME": str(prefect_home)}
    start = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-m", "llara_data_cli", *args], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    sampler = MemorySampler(proc.pid)
    sampler.start()
    output, _ = proc.communicate()
    seconds = time.perf_counter() - start
    sampler.stop()
    if proc.returncode != 0:
        raise RuntimeError(f"llara-data {' '.join(args)} exited {proc.returncode}:\n{output[-3000:]}")
    return {
        "seconds": seconds,
        "output_tail": output.splitlines()[-20:],
        "cpu_seconds": sum(sampler.cpu_ticks.values()) / os.sysconf("SC_CLK_TCK"),
        "cpu_seconds_by_role": sampler.cpu_by_role(),
        "peak_pss_mib_summed": round(sampler.peak_pss / 1024, 1),
        "peak_rss_mib_summed": round(sampler.peak_rss / 1024, 1),
        "peak_mib_by_role": sampler.peaks_mib(),
        "pss_mib_timeline": sampler.timeline_mib(),
        "max_processes": sampler.max_processes,
        "sampler": sampler,
    }


def _time(text: str) -> float:
    return datetime.fromisoformat(text).timestamp()


def prefect_timings(prefect_home: Path) -> tuple[dict[str, dict[str, float]], tuple[float, float]]:
    """Per stage: span (first start to last end), summed task seconds and task count; and
    the flow run's own start and end (wall-clock). Read from the run's Prefect database."""
    db = sqlite3.connect(f"file:{prefect_home / 'prefect.db'}?mode=ro", uri=True)
    try:
        flows = db.execute(
            "SELECT id, start_time, end_time FROM flow_run WHERE end_time IS NOT NULL ORDER BY start_time DESC LIMIT 1"
        ).fetchall()
        if not flows:
            raise RuntimeError(f"no finished flow run in {prefect_home}")
        tasks = db.execute(
            "SELECT name, start_time, end_time FROM task_run"
            " WHERE flow_run_id = ? AND start_time IS NOT NULL AND end_time IS NOT NULL",
            (flows[0][0],),
        ).fetchall()
    finally:
        db.close()
    stages: dict[str, dict[str, float]] = {}
    for name, started, ended in tasks:
        stage = name.split("-")[0]
        s, e = _time(started), _time(ended)
        entry = stages.setdefault(stage, {"first_start": s, "last_end": e, "task_seconds": 0.0, "tasks": 0})
        entry["first_start"], entry["last_end"] = min(entry["first_start"], s), max(entry["last_end"], e)
        entry["task_seconds"] += e - s
        entry["tasks"] += 1
    return stages, (_time(flows[0][1]), _time(flows[0][2]))


def _simulate(job: tuple[str, int, str]) -> tuple[str, int, bool, float]:
    from llara_data.tasks.episode_loop import simulate_episode

    start = time.process_time()
    episode = simulate_episode(job[0], job[1], job[2])
    return job[0], job[1], bool(episode.success), time.process_time() - start


def simulation_floor(jobs: list[tuple[str, int, str]], workers: int) -> tuple[float, dict[tuple[str, int], bool], float]:
    """Wall seconds to simulate `jobs` on `workers` fresh processes (started before the clock),
    the oracle's outcomes, and the summed CPU seconds of the simulations."""
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("forkserver")) as pool:
        list(pool.map(_simulate, [jobs[0]] * workers))  # start and warm every worker: imports, caches
        start = time.perf_counter()
        results = list(pool.map(_simulate, jobs, chunksize=8))
        seconds = time.perf_counter() - start
    return seconds, {(t, s): ok for t, s, ok, _ in results}, sum(r[3] for r in results)


def stage_table(
    stages: dict[str, dict[str, float]], episodes: int, total: float, flow_start: float
) -> dict[str, dict[str, float]]:
    """Per stage: its span, share and per-episode cost, and when it ran (seconds from the flow
    run's start), which shows the stages that overlap and the gaps between them; and its
    tasks' own time per episode, which a span hides where stages overlap (annotate runs
    while collect does)."""
    table = {}
    for name in [s for s in STAGES if s in stages] + sorted(set(stages) - set(STAGES)):
        entry = stages[name]
        span = entry["last_end"] - entry["first_start"]
        table[name] = {
            "seconds": round(span, 2),
            "ms_per_episode": round(1000 * span / episodes, 2),
            "share": round(span / total, 3),
            "task_seconds_summed": round(entry["task_seconds"], 2),
            "task_ms_per_episode": round(1000 * entry["task_seconds"] / episodes, 2),
            "tasks": int(entry["tasks"]),
            "from_s": round(entry["first_start"] - flow_start, 2),
            "to_s": round(entry["last_end"] - flow_start, 2),
        }
    return table


def verify(warehouse: Path, mcap_files: int = 3) -> dict[str, Any]:
    """Outside the timing: the run's answers re-derived (`llara-data check`), and a few of
    its MCAP files through `rerun mcap check` (the rerun CLI next to this Python)."""
    check = subprocess.run(
        [sys.executable, "-m", "llara_data_cli", "check", "--warehouse", str(warehouse)], capture_output=True, text=True
    )
    rerun = Path(sys.executable).parent / "rerun"
    files = sorted((warehouse / "mcap").rglob("*.mcap"))
    checked = {}
    for path in files[:: max(1, len(files) // mcap_files)][:mcap_files]:  # spread over the tasks
        run = subprocess.run([str(rerun), "mcap", "check", str(path)], capture_output=True, text=True)
        checked[path.name] = run.returncode
    return {
        "llara_data_check_exit": check.returncode,
        "llara_data_check_last_line": check.stdout.strip().splitlines()[-1:],
        "rerun_mcap_check_exit": checked,
    }


def copy_vima(source: Path, root: Path, copies: int) -> list[str]:
    """Task folders under `root` holding `copies` copies of each episode folder of `source`."""
    for task in sorted(p for p in source.iterdir() if p.is_dir()):
        for episode in sorted(p for p in task.iterdir() if p.is_dir()):
            for k in range(copies):
                shutil.copytree(episode, root / task.name / f"{episode.name}{k:04d}")
    return [str(p) for p in sorted(root.iterdir())]


def build(args: argparse.Namespace, episodes_per_task: int) -> dict[str, Any]:
    """One timed build (or import) in a fresh warehouse and PREFECT_HOME, with its floor
    unless --no-floor: the result's JSON fields."""
    from llara_data.warehouse.layout import Warehouse
    from llara_data.warehouse.sql import query

    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="llara-bench-build-") as tmp:
        warehouse, prefect_home = Path(tmp) / "warehouse", Path(tmp) / "prefect"
        prefect_home.mkdir()
        if args.import_vima:
            inputs = copy_vima(args.import_vima, Path(tmp) / "vima", args.copies)
            cli_args = ["import", "vima", *inputs]
        else:
            cli_args = ["run", "--tasks", args.tasks, "--episodes-per-task", str(episodes_per_task)]
        cli_args += ["--workers", str(args.workers), "--warehouse", str(warehouse)]
        warm = ["run", "--tasks", "visual_manipulation", "--episodes-per-task", "1", "--audit", "0", "--datasets", "inbc"]
        run_cli([*warm, "--workers", "1", "--warehouse", str(Path(tmp) / "warm-up")], prefect_home)
        run = run_cli(cli_args, prefect_home)
        load_after_run = os.getloadavg()
        stages, (flow_start, flow_end) = prefect_timings(prefect_home)
        flow_seconds = flow_end - flow_start
        sampler = run.pop("sampler")
        windows = {"before the flow": (0.0, flow_start)}
        windows |= {name: (stage["first_start"], stage["last_end"]) for name, stage in stages.items()}
        windows["after the flow"] = (flow_end, float("inf"))
        _, rows = query(Warehouse.at(str(warehouse)), "SELECT task, seed, partition, success FROM episodes ORDER BY task, seed")
        mcap_bytes = sum(p.stat().st_size for p in (warehouse / "mcap").rglob("*.mcap"))
        episodes = len(rows)
        total = run["seconds"]
        result: dict[str, Any] = {
            "command": "llara-data "
            + " ".join(
                cli_args[:-2] if not args.import_vima else ["import", "vima", f"<{len(inputs)} task folders>", *cli_args[-4:-2]]
            )
            + " --warehouse TMP",
            "imported_from": str(args.import_vima) if args.import_vima else None,
            "workers": args.workers,
            "cores_available": len(os.sched_getaffinity(0)),
            "load_average_before": [round(x, 2) for x in load_before],
            "load_average_after_run": [round(x, 2) for x in load_after_run],
            "episodes_simulated": episodes,
            "episodes_solved": sum(bool(r[3]) for r in rows),
            "end_to_end_seconds": round(total, 2),
            "episodes_per_s": round(episodes / total, 2),
            "cpu_seconds_of_the_process_tree": round(run["cpu_seconds"], 2),
            # forkserver: the worker processes (forked from it, they share its command line)
            "cpu_seconds_by_role": run["cpu_seconds_by_role"],
            "flow_seconds": round(flow_seconds, 2),
            "outside_flow_seconds": round(total - flow_seconds, 2),
            "stages": stage_table(stages, episodes, total, flow_start),
            "mcap_kb_per_episode": round(mcap_bytes / episodes / 1000, 1),
            "peak_pss_mib_summed": run["peak_pss_mib_summed"],
            "peak_rss_mib_summed": run["peak_rss_mib_summed"],
            # each role's own peak (the summed peak is one moment; these may be different ones)
            "peak_mib_by_role": run["peak_mib_by_role"],
            # while each stage ran (stages overlap: collect and annotate): which one holds the peak
            "peak_pss_mib_by_stage": {name: sampler.peaks_between(*span) for name, span in windows.items()},
            "pss_mib_timeline": run["pss_mib_timeline"],
            "max_processes": run["max_processes"],
            "summary_tail": run["output_tail"],
        }
        if args.verify:
            result["verify"] = verify(warehouse)
        if not args.no_floor and not args.import_vima:
            jobs = [(task, int(seed), partition) for task, seed, partition, _ in rows]
            floor, outcomes, cpu = simulation_floor(jobs, args.workers)
            differ = [(t, s) for t, s, _, ok in rows if outcomes[(t, int(s))] != bool(ok)]
            result["simulation_only"] = {
                "seconds": round(floor, 2),
                "ms_per_episode_wall": round(1000 * floor / episodes, 2),
                "ms_per_episode_cpu": round(1000 * cpu / episodes, 2),
                "outcomes_differ_from_run": len(differ),
                "load_average_after": [round(x, 2) for x in os.getloadavg()],
            }
            result["end_to_end_over_simulation_only"] = round(total / floor, 3)
            result["non_simulation_over_simulation_only"] = round((total - floor) / floor, 3)
    return result


def scaling(small: dict[str, Any], large: dict[str, Any]) -> dict[str, Any]:
    """How a build scales from the small size to the large one, both measured in this run:
    the ratios of rate and peak memory, and the straight line through the two end-to-end
    times (the per-episode cost is its slope, the cost of a run whatever its size its
    intercept)."""
    n1, n2 = small["episodes_simulated"], large["episodes_simulated"]
    t1, t2 = small["end_to_end_seconds"], large["end_to_end_seconds"]
    slope = (t2 - t1) / (n2 - n1)
    return {
        "episodes": [n1, n2],
        "episodes_per_s": [small["episodes_per_s"], large["episodes_per_s"]],
        "rate_ratio": round(large["episodes_per_s"] / small["episodes_per_s"], 3),
        "peak_pss_mib_summed": [small["peak_pss_mib_summed"], large["peak_pss_mib_summed"]],
        "peak_pss_ratio": round(large["peak_pss_mib_summed"] / small["peak_pss_mib_summed"], 3),
        "marginal_ms_per_episode": round(1000 * slope, 2),
        "seconds_whatever_the_size": round(t1 - n1 * slope, 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes-per-task", type=int, default=100)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--tasks", default="all")
    parser.add_argument("--no-floor", action="store_true", help="skip the simulation-only measurement")
    parser.add_argument("--import-vima", type=Path, help="VIMA-Data folder: benchmark `llara-data import vima` instead")
    parser.add_argument("--copies", type=int, default=30, help="with --import-vima: copies of each episode")
    parser.add_argument("--verify", action="store_true", help="after timing: `llara-data check` and `rerun mcap check`")
    parser.add_argument(
        "--scaling-from", type=int, metavar="N", help="first build N episodes per task (no floor) and compare the two sizes"
    )
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    if args.scaling_from is not None and (args.import_vima or args.scaling_from == args.episodes_per_task):
        parser.error("--scaling-from needs a simulated build of another size")
    small = None
    if args.scaling_from is not None:
        small = build(argparse.Namespace(**{**vars(args), "no_floor": True, "verify": False}), args.scaling_from)
    result = build(args, args.episodes_per_task)
    if small is not None:
        result["scaling"] = scaling(small, result)
        result["smaller_build"] = {key: value for key, value in small.items() if key != "pss_mib_timeline"}
    name = f"build_{args.tasks.replace(',', '_')}_{args.episodes_per_task}x{args.workers}w"
    if args.import_vima:
        name = f"build_import_vima_{args.copies}copies_{args.workers}w"
    write_result(name, result, args.out)


if __name__ == "__main__":
    main()
