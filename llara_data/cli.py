"""`llara-data`: the command line of DESIGN.md.

A user's mistake (bad flag, unknown task, unwritable warehouse, refused SQL) prints one
line on stderr and exits 2; nothing is written before the input has been checked.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from dataclasses import fields, replace
from pathlib import Path
from typing import NoReturn

from llara_data import storage
from llara_data.audit.cli import add_audit_arguments, cmd_audit
from llara_data.config import CORES, DEFAULT_WAREHOUSE, ConfigError, RunConfig, load_file, validate
from llara_data.policy.cli import add_eval_arguments, cmd_eval
from llara_data.warehouse.manifest import WarehouseBusy
from llara_data.warehouse.sql import FORMATS, SqlError, query, render

USAGE_ERROR = 2
TERMINATED = 128 + signal.SIGTERM
IMPORT_DATASETS = {
    "vima": ("inbc", "dinbc", "dinbc_l", "loc", "det", "act", "fut", "spa", "temp", "rt2", "rt2_image"),
    "coco": ("loc", "det", "coco_rotation", "coco_put_on_top"),
}

# Quiet, offline defaults for Prefect's embedded server; a user's own settings win.
PREFECT_DEFAULTS = {
    "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
    "PREFECT_LOGGING_LEVEL": "ERROR",
    "PREFECT_SERVER_LOGGING_LEVEL": "CRITICAL",
    "PREFECT_LOGGING_LOG_PRINTS": "false",
}


class Parser(argparse.ArgumentParser):
    """argparse, with its errors on one line."""

    def error(self, message: str) -> NoReturn:
        print(f"llara-data: error: {message} (see llara-data {self.prog.split()[-1]} --help)", file=sys.stderr)
        raise SystemExit(USAGE_ERROR)


def fail(message: str) -> NoReturn:
    """One line on stderr, exit code 2."""
    print(f"llara-data: error: {message}", file=sys.stderr)
    raise SystemExit(USAGE_ERROR)


def _terminate(signum: int, frame: object) -> NoReturn:
    """SIGTERM (a scheduler's stop) unwinds like an error: the run commits nothing, its worker
    processes and Prefect's embedded server are shut down, and the exit code says why."""
    print("llara-data: stopped by SIGTERM; the warehouse keeps its last committed state", file=sys.stderr)
    raise SystemExit(TERMINATED)


def _csv(text: str) -> tuple[str, ...]:
    return tuple(t.strip() for t in text.split(",") if t.strip())


def _add_run_flags(run: argparse.ArgumentParser) -> None:
    run.add_argument("--config", type=Path, help="TOML or JSON file of settings (flags override it)")
    run.add_argument("--tasks", type=_csv, help="comma-separated task names, or all (default visual_manipulation)")
    run.add_argument("--episodes-per-task", type=int, help="episodes to simulate per task (default 4)")
    run.add_argument("--seed", type=int, help="first episode seed and template seed (default 0)")
    run.add_argument("--partition", help="L1 (default), L2, L3 or L4")
    run.add_argument(
        "--datasets",
        type=_csv,
        help="comma-separated datasets (default all eleven: inbc, dinbc, dinbc_l, loc, det, act, fut, spa, temp, rt2, "
        "rt2_image); dataset:variant for the ablations, e.g. inbc:no-history, inbc:single-step, rt2:d",
    )
    run.add_argument("--warehouse", type=str, help=f"warehouse directory or fsspec URL (default {DEFAULT_WAREHOUSE})")
    run.add_argument("--workers", type=int, help=f"worker processes (default: the {CORES} cores)")
    run.add_argument("--runner", choices=("local", "dask"), help="local (default) or dask, through prefect-dask")
    run.add_argument("--address", dest="dask_address", help="Dask scheduler address for --runner dask, e.g. tcp://host:8786")
    run.add_argument("--audit", type=int, dest="audit_episodes", help="episodes in the Rerun audit (default 3; 0 for none)")
    run.add_argument("--templates", dest="templates_dir", help="directory of template pool files")


def _add_import_flags(imp: argparse.ArgumentParser) -> None:
    imp.add_argument("--warehouse", type=str, help=f"warehouse directory or fsspec URL (default {DEFAULT_WAREHOUSE})")
    imp.add_argument("--datasets", type=_csv, help="comma-separated datasets (default: all that apply)")
    imp.add_argument("--seed", type=int, help="template seed (default 0)")
    imp.add_argument("--workers", type=int, help=f"worker processes (default: the {CORES} cores)")
    imp.add_argument("--audit", type=int, dest="audit_episodes", help="episodes in the Rerun audit (default 3; 0 for none)")
    imp.add_argument("--templates", dest="templates_dir", help="directory of template pool files")


def build_parser() -> Parser:
    """All subcommands and their flags."""
    parser = Parser(prog="llara-data", description="Robot trajectories to LLaRA instruction-tuning data.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    run = sub.add_parser("run", help="the whole pipeline: simulate, record, annotate, generate, publish, audit")
    _add_run_flags(run)
    collect = sub.add_parser("collect", help="simulate and record episodes (kept: the first N the oracle solved), no datasets")
    _add_run_flags(collect)
    imp = sub.add_parser("import", help="import VIMA-Data episodes or COCO-boxed images, then annotate and generate")
    imp_sub = imp.add_subparsers(dest="source", required=True, parser_class=Parser)
    vima = imp_sub.add_parser("vima", help="VIMA-Data episode folders, task folders or the dataset zip (read in place)")
    vima.add_argument("inputs", nargs="+", help="episode or task folders, or zip files")
    _add_import_flags(vima)
    coco = imp_sub.add_parser("coco", help="images with COCO-format boxes, e.g. a detector's output")
    coco.add_argument("inputs", nargs=1, metavar="ANNOTATIONS.json", help="COCO annotations file")
    coco.add_argument("--images", required=True, help="folder the annotations' file_name entries are relative to")
    _add_import_flags(coco)
    serve = sub.add_parser("serve", help="serve the pipeline as a scheduled Prefect deployment (needs a Prefect server)")
    serve.add_argument("--cron", required=True, help='schedule, e.g. "0 3 * * *" for 03:00 every day')
    serve.add_argument("--name", default="scheduled", help="deployment name (default scheduled)")
    _add_run_flags(serve)
    report = sub.add_parser("report", help="the composition report: episodes, samples, templates, lengths, objects")
    report.add_argument("--warehouse", type=str, default=DEFAULT_WAREHOUSE)
    report.add_argument("--format", choices=("table", "markdown"), default="table")
    export = sub.add_parser("export", help="export a dataset to a trainer's format")
    export_sub = export.add_subparsers(dest="target", required=True, parser_class=Parser)
    llava = export_sub.add_parser("llava", help="LLaVA training JSON plus an images folder")
    llava.add_argument("--dataset", required=True, help="e.g. inbc")
    llava.add_argument("--aux-config", help="a training mixture's auxiliary configuration: A, B, C, D, A* or D*")
    llava.add_argument("--out", type=Path, required=True, help="directory to create")
    llava.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    llava.add_argument("--warehouse", type=str, default=DEFAULT_WAREHOUSE)
    add_audit_arguments(sub.add_parser("audit", help="a Rerun recording of chosen episodes and their conversations"))
    add_eval_arguments(sub.add_parser("eval", help="score a policy in the simulator: success per task and partition (L1-L4)"))
    check = sub.add_parser("check", help="re-derive every answer from the boxes and actions tables; list mismatches")
    check.add_argument("--warehouse", type=str, default=DEFAULT_WAREHOUSE)
    sql = sub.add_parser("sql", help="a read-only SQL query over the warehouse")
    sql.add_argument("statement", help='e.g. "SELECT dataset, count(*) FROM conversations GROUP BY 1"')
    sql.add_argument("--warehouse", type=str, default=DEFAULT_WAREHOUSE)
    sql.add_argument("--format", choices=FORMATS, default="table")
    return parser


def _run_config(args: argparse.Namespace) -> RunConfig:
    from llara_data.datasets.registry import GENERATORS
    from llara_data.tasks import TASKS
    from llara_data.version import code_version

    settings: dict[str, object] = load_file(args.config) if getattr(args, "config", None) else {}
    for f in fields(RunConfig):
        value = getattr(args, f.name, None)
        if value is not None:
            settings[f.name] = str(value) if isinstance(value, Path) else value
    try:
        config = RunConfig(**settings)  # type: ignore[arg-type]
    except TypeError as exc:
        raise ConfigError(f"bad configuration: {exc}") from None
    config = validate(config, {name: cls.levels for name, cls in TASKS.items()}, sorted(GENERATORS))
    return replace(config, code_version=code_version())


def _checked_config(args: argparse.Namespace) -> RunConfig:
    """The run configuration from flags and file, checked, with a writable warehouse."""
    from llara_data.warehouse.layout import check_writable

    try:
        config = _run_config(args)
    except ConfigError as exc:
        fail(str(exc))
    warehouse = config.warehouse
    try:
        check_writable(warehouse)
        warehouse = storage.location(warehouse)
    except (OSError, ValueError) as exc:
        fail(f"warehouse {warehouse} is not writable: {getattr(exc, 'strerror', None) or exc}")
    return replace(config, warehouse=warehouse)


def cmd_run(args: argparse.Namespace) -> int:
    """Check the input, then run the flow and print its summary."""
    config = _checked_config(args)
    for key, value in PREFECT_DEFAULTS.items():
        os.environ.setdefault(key, value)
    from flows.pipeline import run_pipeline

    print(f"llara-data run {config.run_id}: {', '.join(config.tasks)} x {config.episodes_per_task} episodes", flush=True)
    print("  prefect   starting the embedded server (a few seconds)", flush=True)
    try:
        summary = run_pipeline(config)
    except WarehouseBusy as exc:
        fail(str(exc))
    except Exception as exc:
        if os.environ.get("LLARA_DEBUG"):
            raise
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"llara-data: run failed: {detail} (recorded in runs; LLARA_DEBUG=1 shows the traceback)", file=sys.stderr)
        return 1
    print(_summary_text(summary))
    return 0


def _summary_text(summary: dict) -> str:
    lines = ["", "Samples per dataset:"]
    lines += [f"  {name:<10} {count}" for name, count in summary["samples"].items()]
    lines.append(f"Episodes: {summary['episodes']}   rejects: {summary['rejects']}")
    work = summary["work"]
    lines.append(
        f"Work:      {work['simulated']} episodes simulated, {work['annotated']} shards annotated, "
        f"{work['generated']} dataset shards generated, {work['skipped']} units unchanged and skipped"
    )
    lines.append(f"Warehouse: {summary['warehouse']}")
    if summary["recording"]:
        lines.append(f"Audit:     {summary['recording']}   (open it: rerun {summary['recording']})")
    lines.append('Try:       llara-data sql "SELECT dataset, count(*) AS samples FROM conversations GROUP BY 1"')
    return "\n".join(lines)


def cmd_collect(args: argparse.Namespace) -> int:
    """The run without datasets or audit: episodes, their MCAP files and annotations."""
    args.datasets, args.audit_episodes = (), 0
    return cmd_run(args)


def cmd_import(args: argparse.Namespace) -> int:
    """An import is a run whose episodes come from files instead of the simulator."""
    from llara_data.datasets.registry import GENERATORS

    if args.datasets is None:
        wanted = IMPORT_DATASETS[args.source]
        args.datasets = tuple(d for d in wanted if d in GENERATORS)
    return cmd_run(args)


def cmd_serve(args: argparse.Namespace) -> int:
    """Serve the pipeline on a schedule against the Prefect server of PREFECT_API_URL."""
    if not os.environ.get("PREFECT_API_URL"):
        fail("serve needs a Prefect server: start one with `prefect server start` and set PREFECT_API_URL")
    from flows.serve import check_cron, serve_pipeline

    try:
        cron = check_cron(args.cron)
    except ValueError as exc:
        fail(str(exc))
    config = _checked_config(args)
    serve_pipeline(config, cron, args.name)
    return 0


def cmd_sql(args: argparse.Namespace) -> int:
    """Print the query's result, or refuse it in one line."""
    try:
        columns, rows = query(args.warehouse, args.statement)
    except SqlError as exc:
        fail(str(exc))
    print(render(columns, rows, args.format))
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    """Exit 0 when every stored answer agrees with the tables, 1 (listing them) when not."""
    from llara_data.datasets.check import check_warehouse
    from llara_data.warehouse.manifest import current_files

    if not current_files(args.warehouse, "conversations"):
        fail(f"no conversations in warehouse {args.warehouse}; run `llara-data run` first")
    mismatches = check_warehouse(args.warehouse)
    for m in mismatches:
        print(f"{m.dataset} {m.sample_id} (episode {m.episode_id}, frame {m.frame}): {m.problem}")
    print(f"{len(mismatches)} mismatch{'es' if len(mismatches) != 1 else ''}")
    return 1 if mismatches else 0


def cmd_report(args: argparse.Namespace) -> int:
    """Print the composition report of the warehouse."""
    from llara_data.warehouse.report import composition, to_markdown

    try:
        sections = composition(args.warehouse)
    except SqlError as exc:
        fail(str(exc))
    if args.format == "markdown":
        print(to_markdown(sections))
    else:
        print("\n\n".join(f"{s.title}\n{render(s.columns, s.rows, 'table')}" for s in sections))
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """Export one dataset (or training mixture) and say where it went."""
    from llara_data.export.llava import ExportError, export_llava

    try:
        summary = export_llava(args.warehouse, args.dataset, args.out, args.aux_config, args.overwrite)
    except ExportError as exc:
        fail(str(exc))
    except OSError as exc:
        fail(f"cannot write {args.out}: {exc.strerror or exc}")
    print(f"{summary.samples} samples and {summary.images} images in {summary.out}")
    print(f"train with: --data_path {summary.out / 'llava.json'} --image_folder {summary.out / 'images'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `llara-data` console script."""
    args = build_parser().parse_args(argv)
    signal.signal(signal.SIGTERM, _terminate)
    commands = {
        "run": cmd_run,
        "collect": cmd_collect,
        "import": cmd_import,
        "serve": cmd_serve,
        "audit": cmd_audit,
        "sql": cmd_sql,
        "check": cmd_check,
        "eval": cmd_eval,
        "report": cmd_report,
        "export": cmd_export,
    }
    if getattr(args, "warehouse", None) is not None:  # a path or URL, checked before any command runs
        try:
            args.warehouse = storage.location(args.warehouse)
        except ValueError as exc:
            fail(str(exc))
    return commands[args.command](args)


if __name__ == "__main__":
    raise SystemExit(main())
