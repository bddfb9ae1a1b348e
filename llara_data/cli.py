"""`llara-data`: the command line of DESIGN.md.

A user's mistake (bad flag, unknown task, unwritable warehouse, refused SQL) prints one
line on stderr and exits 2; nothing is written before the input has been checked.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
from dataclasses import fields, replace
from pathlib import Path
from typing import NoReturn

from llara_data import storage
from llara_data.audit.cli import add_audit_arguments, cmd_audit
from llara_data.config import CORES, DEFAULT_WAREHOUSE, ConfigError, RunConfig, load_file, validate, workers_notice
from llara_data.policy.cli import add_eval_arguments, cmd_eval
from llara_data.warehouse.manifest import WarehouseBusy, WarehouseFormatError
from llara_data.warehouse.sql import FORMATS, SqlError, render, statement_text, stream, write_result

USAGE_ERROR = 2
RUN_FAILED = 1
TERMINATED = 128 + signal.SIGTERM
INTERRUPTED = 128 + signal.SIGINT
IMPORT_DATASETS = {
    "vima": ("inbc", "dinbc", "dinbc_l", "loc", "det", "act", "fut", "spa", "temp", "rt2", "rt2_image"),
    "coco": ("loc", "det", "coco_rotation", "coco_put_on_top"),
    "mcap": ("inbc", "dinbc", "dinbc_l", "loc", "det", "act", "fut", "spa", "temp", "rt2", "rt2_image"),
}
REJECTS_HINT = 'llara-data sql "SELECT * FROM rejects"'

# Quiet, offline defaults for Prefect; a user's own settings win. Run logs still reach the
# Prefect API (the UI shows a run's progress and summary); the console shows only ours.
PREFECT_DEFAULTS = {
    "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
    "PREFECT_LOGGING_LEVEL": "INFO",
    "PREFECT_LOGGING_HANDLERS_CONSOLE_LEVEL": "CRITICAL",
    "PREFECT_SERVER_LOGGING_LEVEL": "CRITICAL",
    "PREFECT_LOGGING_LOG_PRINTS": "false",
}
# Prefect's first start on a machine creates and migrates its SQLite database, which on two
# busy cores outlasts its own 20 s start-up timeout; later starts take a few seconds.
STARTUP_TIMEOUT = ("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "240")


class Parser(argparse.ArgumentParser):
    """argparse, with its errors on one line."""

    def error(self, message: str) -> NoReturn:
        print(f"llara-data: error: {message} (see {self.prog} --help)", file=sys.stderr)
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


def _interrupt(signum: int, frame: object) -> NoReturn:
    """Ctrl-C. The terminal sends SIGINT to the whole process group, so Prefect's embedded
    server and the worker processes are stopping already and the flow cannot unwind through
    them: stop at once instead. Nothing is committed (a run commits only at its end); the
    lock dies with the process (an object store's lock object is deleted here), and the next
    run removes the files this one left."""
    print("llara-data: interrupted; the warehouse keeps its last committed state", file=sys.stderr, flush=True)
    try:
        _stop_children()
    finally:
        os._exit(INTERRUPTED)


def _stop_children() -> None:
    """Best effort, for a hard stop: delete held lock objects, stop the run's worker
    processes and Prefect's embedded server."""
    from llara_data.warehouse.manifest import held_remote_locks

    for lock in held_remote_locks():
        with contextlib.suppress(Exception):
            storage.remove(lock)
    workers = sys.modules.get("llara_data_flows.workers")
    with contextlib.suppress(Exception):
        if workers is not None:
            workers.stop_now()
    server_class = getattr(sys.modules.get("prefect.server.api.server"), "SubprocessASGIServer", None)
    for instance in list(getattr(server_class, "_instances", {}).values()):
        process = getattr(instance, "server_process", None)
        with contextlib.suppress(Exception):
            if process is not None and process.poll() is None:
                process.terminate()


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


def _add_writer_flags(parser: argparse.ArgumentParser) -> None:
    """Flags of every command that writes to a warehouse now (not serve or deploy)."""
    parser.add_argument("--wait", action="store_true", help="wait for another run that holds the warehouse, instead of failing")
    add_break_lock_flag(parser)


def _add_import_flags(imp: argparse.ArgumentParser) -> None:
    imp.add_argument("--warehouse", type=str, help=f"warehouse directory or fsspec URL (default {DEFAULT_WAREHOUSE})")
    imp.add_argument("--datasets", type=_csv, help="comma-separated datasets (default: all that apply)")
    imp.add_argument("--seed", type=int, help="template seed (default 0)")
    imp.add_argument("--workers", type=int, help=f"worker processes (default: the {CORES} cores)")
    imp.add_argument("--audit", type=int, dest="audit_episodes", help="episodes in the Rerun audit (default 3; 0 for none)")
    imp.add_argument("--templates", dest="templates_dir", help="directory of template pool files")
    _add_writer_flags(imp)


def add_break_lock_flag(writer: argparse.ArgumentParser) -> None:
    """`--break-lock` for a command that writes a warehouse; the command calls `break_stale_lock`."""
    writer.add_argument(
        "--break-lock", action="store_true", help="first remove the writer lock a killed run left on an object store"
    )


def break_stale_lock(args: argparse.Namespace, warehouse: str) -> None:
    """With --break-lock, remove a dead run's lock from the warehouse and say whose it was."""
    if not getattr(args, "break_lock", False):
        return
    from llara_data.warehouse.manifest import break_lock

    try:
        removed = break_lock(warehouse)
    except WarehouseBusy as exc:
        fail(str(exc))
    print(f"  lock      removed the writer lock of {removed}" if removed else "  lock      no lock to break", flush=True)


def _add_schedule_flags(scheduled: argparse.ArgumentParser) -> None:
    scheduled.add_argument("--cron", required=True, help='schedule, e.g. "0 3 * * *" for 03:00 every day (UTC unless --timezone)')
    scheduled.add_argument("--timezone", help="IANA time zone of the schedule, e.g. Europe/Paris (default UTC)")
    scheduled.add_argument("--name", default="scheduled", help="deployment name (default scheduled)")


def build_parser() -> Parser:
    """All subcommands and their flags."""
    parser = Parser(prog="llara-data", description="Robot trajectories to LLaRA instruction-tuning data.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    run = sub.add_parser("run", help="the whole pipeline: simulate, record, annotate, generate, publish, audit")
    _add_run_flags(run)
    _add_writer_flags(run)
    collect = sub.add_parser("collect", help="simulate and record episodes (kept: the first N the oracle solved), no datasets")
    _add_run_flags(collect)
    _add_writer_flags(collect)
    imp = sub.add_parser("import", help="import VIMA-Data episodes or COCO-boxed images, then annotate and generate")
    imp_sub = imp.add_subparsers(dest="source", required=True, parser_class=Parser)
    vima = imp_sub.add_parser("vima", help="VIMA-Data episode folders, task folders or the dataset zip (read in place)")
    vima.add_argument("inputs", nargs="+", help="episode or task folders, or zip files")
    _add_import_flags(vima)
    coco = imp_sub.add_parser("coco", help="images with COCO-format boxes, e.g. a detector's output")
    coco.add_argument("inputs", nargs=1, metavar="ANNOTATIONS.json", help="COCO annotations file")
    coco.add_argument("--images", required=True, help="folder the annotations' file_name entries are relative to")
    _add_import_flags(coco)
    mcap = imp_sub.add_parser("mcap", help="MCAP episode files with llara-data's topics (another warehouse's, or your own)")
    mcap.add_argument("inputs", nargs="+", metavar="FILE|DIR", help="MCAP files, or folders searched for *.mcap")
    _add_import_flags(mcap)
    annotate = sub.add_parser("annotate", help="re-extract boxes and frames from every MCAP file the warehouse holds")
    annotate.add_argument("--warehouse", type=str, help=f"warehouse directory or fsspec URL (default {DEFAULT_WAREHOUSE})")
    annotate.add_argument("--workers", type=int, help=f"worker processes (default: the {CORES} cores)")
    _add_writer_flags(annotate)
    generate = sub.add_parser("generate", help="re-derive datasets and mixtures over every episode the warehouse holds")
    generate.add_argument(
        "--datasets", type=_csv, help="comma-separated datasets (default: every dataset the warehouse holds, else all eleven)"
    )
    generate.add_argument("--templates", dest="templates_dir", help="directory of template pool files")
    generate.add_argument("--seed", type=int, help="template seed (default 0)")
    generate.add_argument("--warehouse", type=str, help=f"warehouse directory or fsspec URL (default {DEFAULT_WAREHOUSE})")
    generate.add_argument("--workers", type=int, help=f"worker processes (default: the {CORES} cores)")
    generate.add_argument("--audit", type=int, dest="audit_episodes", help="episodes in the Rerun audit (default 0)")
    _add_writer_flags(generate)
    serve = sub.add_parser("serve", help="serve the pipeline as a scheduled Prefect deployment (needs a Prefect server)")
    _add_schedule_flags(serve)
    _add_run_flags(serve)
    deploy = sub.add_parser("deploy", help="register the pipeline on a Prefect process work pool, run by its workers")
    deploy.add_argument("--pool", required=True, help="process work pool (created if missing)")
    _add_schedule_flags(deploy)
    _add_run_flags(deploy)
    report = sub.add_parser("report", help="the composition report: episodes, samples, templates, lengths, objects")
    report.add_argument("--warehouse", type=str, default=DEFAULT_WAREHOUSE)
    report.add_argument("--format", choices=("table", "markdown"), default="table")
    report.add_argument("--html", type=Path, metavar="FILE", help="write the report as one self-contained page of charts")
    export = sub.add_parser("export", help="export a dataset to a trainer's format")
    export_sub = export.add_subparsers(dest="target", required=True, parser_class=Parser)
    llava = export_sub.add_parser("llava", help="LLaVA training JSON plus an images folder")
    llava.add_argument("--dataset", required=True, help="e.g. inbc")
    llava.add_argument("--aux-config", help="a training mixture's auxiliary configuration: A, B, C, D, A* or D*")
    llava.add_argument("--out", type=Path, required=True, help="directory to create")
    llava.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    llava.add_argument("--warehouse", type=str, default=DEFAULT_WAREHOUSE)
    hf = export_sub.add_parser("hf", help="Hugging Face datasets Parquet in chat format (images + messages), for TRL")
    hf.add_argument("--dataset", required=True, help="e.g. inbc")
    hf.add_argument("--aux-config", help="a training mixture's auxiliary configuration: A, B, C, D, A* or D*")
    hf.add_argument("--out", type=Path, required=True, help="directory to create")
    hf.add_argument("--validation", type=float, default=0.1, help="fraction of episodes held out (default 0.1)")
    hf.add_argument("--seed", type=int, default=0, help="seed of the train/validation split (default 0)")
    hf.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    hf.add_argument("--warehouse", type=str, default=DEFAULT_WAREHOUSE)
    add_audit_arguments(sub.add_parser("audit", help="a Rerun recording of chosen episodes and their conversations"))
    add_eval_arguments(sub.add_parser("eval", help="score a policy in the simulator: success per task and partition (L1-L4)"))
    check = sub.add_parser("check", help="re-derive every answer from the boxes and actions tables; list mismatches")
    check.add_argument("--warehouse", type=str, default=DEFAULT_WAREHOUSE)
    sql = sub.add_parser("sql", help="a read-only SQL query over the warehouse")
    sql.add_argument(
        "statement", nargs="?", help='e.g. "SELECT dataset, count(*) FROM conversations GROUP BY 1"; - reads stdin'
    )
    sql.add_argument("--file", type=Path, help="read the query from this file instead")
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
    notice = workers_notice(settings.get("workers"), config)
    if notice:
        print(notice, file=sys.stderr)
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


def prepare_prefect() -> str:
    """Set our Prefect defaults (a user's own environment wins) before Prefect is imported;
    returns the line to print about the server the run will use."""
    for key, value in PREFECT_DEFAULTS.items():
        os.environ.setdefault(key, value)
    if not _prefect_profile_sets(STARTUP_TIMEOUT[0]):
        os.environ.setdefault(*STARTUP_TIMEOUT)
    api = os.environ.get("PREFECT_API_URL") or _prefect_profile_sets("PREFECT_API_URL")
    if api:
        return f"  prefect   using the Prefect server at {api}"
    home = Path(os.environ.get("PREFECT_HOME") or Path.home() / ".prefect")
    if not (home / "prefect.db").exists():
        return "  prefect   starting the embedded server (first start on this machine: it prepares its database, about a minute)"
    return "  prefect   starting the embedded server (a few seconds)"


def _prefect_profile_sets(key: str) -> str | None:
    """The value the user's active Prefect profile gives `key`, if any (read without
    importing Prefect, whose settings are fixed once it is imported)."""
    import tomllib

    home = Path(os.environ.get("PREFECT_HOME") or Path.home() / ".prefect")
    try:
        profiles = tomllib.loads((home / "profiles.toml").read_text())
    except (OSError, tomllib.TOMLDecodeError):
        return None
    active = os.environ.get("PREFECT_PROFILE") or profiles.get("active", "ephemeral")
    value = profiles.get("profiles", {}).get(active, {}).get(key)
    return str(value) if value not in (None, "") else None


def _header(config: RunConfig, command: str) -> str:
    if config.source == "sim":
        what = f"{', '.join(config.tasks)} x {config.episodes_per_task} episodes"
    elif config.source == "warehouse":
        what = f"{', '.join(config.datasets)}" if config.stage == "generate" else "every MCAP file it holds"
    else:
        what = f"{len(config.inputs)} input{'s' * (len(config.inputs) != 1)}"
    return f"llara-data {command} {config.run_id}: {what}"


def cmd_run(args: argparse.Namespace) -> int:
    """Check the input, take the warehouse, then run the flow and print its summary."""
    from llara_data.warehouse.manifest import writer_lock

    config = _checked_config(args)
    break_stale_lock(args, config.warehouse)
    server_line = prepare_prefect()
    from llara_data_flows.pipeline import RunFailed, command_of, run_pipeline

    command = command_of(config)
    try:
        with writer_lock(config.warehouse, wait=getattr(args, "wait", False)):
            print(_header(config, command), flush=True)
            print(server_line, flush=True)
            summary = run_pipeline(config)
    except (WarehouseBusy, WarehouseFormatError) as exc:
        fail(str(exc))
    except RunFailed as exc:
        return _report_failure(command, exc.__cause__, exc.recorded, exc.committed)
    except Exception as exc:  # Prefect could not start, or an error before the flow ran
        return _report_failure(command, exc, recorded=False)
    print()
    print("\n".join(summary.lines()))
    if config.source not in ("sim", "warehouse") and not summary.usable:
        rejected = f"{summary.rejects} rejected: see `{REJECTS_HINT}`"
        print(f"llara-data: 0 of {summary.inputs} inputs usable; {rejected}", file=sys.stderr)
        return RUN_FAILED
    if summary.samples:
        print('Try:       llara-data sql "SELECT dataset, count(*) AS samples FROM conversations GROUP BY 1"')
    return 0


def _report_failure(command: str, exc: BaseException | None, recorded: bool, committed: bool = False) -> int:
    """One line for a run that stopped on an error; the traceback only with LLARA_DEBUG."""
    if os.environ.get("LLARA_DEBUG") and exc is not None:
        raise exc
    if committed:
        where = "its tables were committed; it stopped in its report or audit"
    else:
        where = "the warehouse keeps its last committed state"
    if recorded:
        where += "; the failure is recorded in runs"
    print(f"llara-data: {command} failed: {_describe(exc)}; {where}", file=sys.stderr)
    return RUN_FAILED


def _describe(exc: BaseException | None) -> str:
    """An error as one line: a write error names what failed and where."""
    if exc is None:
        return "unknown error"
    if isinstance(exc, OSError) and exc.errno is not None:
        where = f" writing {exc.filename}" if exc.filename else ""
        return f"{(exc.strerror or str(exc)).lower()}{where}"
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return text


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


def cmd_annotate(args: argparse.Namespace) -> int:
    """Re-extract every MCAP file's rows; parts whose files and code are unchanged are kept."""
    args.source, args.stage, args.datasets, args.audit_episodes = "warehouse", "annotate", (), 0
    return cmd_run(args)


def cmd_generate(args: argparse.Namespace) -> int:
    """Re-derive datasets and mixtures over what the warehouse holds."""
    from llara_data.config import DEFAULT_DATASETS
    from llara_data.warehouse.holdings import annotated_parts, datasets_by_part

    warehouse = args.warehouse or DEFAULT_WAREHOUSE
    if not annotated_parts(warehouse):
        fail(f"no annotated episodes in warehouse {warehouse}; make some with `llara-data run` or `llara-data import`")
    args.source, args.stage = "warehouse", "generate"
    if args.datasets is None:
        args.datasets = tuple(datasets_by_part(warehouse)) or DEFAULT_DATASETS
    if args.audit_episodes is None:
        args.audit_episodes = 0
    return cmd_run(args)


def _prefect_server_or_fail(command: str) -> None:
    if not os.environ.get("PREFECT_API_URL"):
        fail(f"{command} needs a Prefect server: start one with `prefect server start` and set PREFECT_API_URL")


def cmd_serve(args: argparse.Namespace) -> int:
    """Serve the pipeline on a schedule against the Prefect server of PREFECT_API_URL."""
    _prefect_server_or_fail("serve")
    from llara_data_flows.serve import check_schedule, serve_pipeline

    try:
        schedule = check_schedule(args.cron, args.timezone)
    except ValueError as exc:
        fail(str(exc))
    config = _checked_config(args)
    serve_pipeline(config, schedule, args.name)
    return 0


def cmd_deploy(args: argparse.Namespace) -> int:
    """Register the pipeline on a process work pool of the Prefect server of PREFECT_API_URL."""
    _prefect_server_or_fail("deploy")
    import httpx

    from llara_data_flows.deploy import DeployError, deploy_pipeline
    from llara_data_flows.serve import check_schedule

    try:
        schedule = check_schedule(args.cron, args.timezone)
    except ValueError as exc:
        fail(str(exc))
    config = _checked_config(args)
    try:
        deployed = deploy_pipeline(config, schedule, args.pool, args.name)
    except DeployError as exc:
        fail(str(exc))
    except httpx.HTTPError as exc:
        fail(f"the Prefect server at {os.environ['PREFECT_API_URL']} refused or did not answer: {str(exc).splitlines()[0]}")
    pool = f"{deployed.pool} (process, {'created' if deployed.pool_created else 'existing'})"
    print(f"deployed {deployed.name} ({deployed.deployment_id})")
    print(f"  pool        {pool}")
    print(f"  schedule    {args.cron} ({args.timezone or 'UTC'})")
    print(f"  entrypoint  {deployed.entrypoint} (the installed package)")
    settings = ", ".join(f"{k}={','.join(map(str, v)) if isinstance(v, tuple) else v}" for k, v in deployed.parameters.items())
    print(f"  parameters  config (run {config.run_id}): {settings or 'the defaults'}")
    print(f"Runs wait in the pool until a worker takes them:  prefect worker start --pool {deployed.pool}")
    print(f"Run one now:  prefect deployment run {deployed.name}")
    return 0


def cmd_sql(args: argparse.Namespace) -> int:
    """Print the query's result, or refuse it in one line."""
    try:
        with stream(args.warehouse, statement_text(args.statement, args.file)) as (columns, batches):
            write_result(columns, batches, args.format, sys.stdout)
    except SqlError as exc:
        sys.stdout.flush()
        fail(str(exc))
    except BrokenPipeError:  # the reader (`| head`) has gone: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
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

    if args.html is not None:
        return _report_html(args.warehouse, args.html)
    try:
        sections = composition(args.warehouse)
    except SqlError as exc:
        fail(str(exc))
    if args.format == "markdown":
        print(to_markdown(sections))
    else:
        print("\n\n".join(f"{s.title}\n{render(s.columns, s.rows, 'table')}" for s in sections))
    return 0


def _report_html(warehouse: str, out: Path) -> int:
    try:
        from llara_data.warehouse.report_html import write_html
    except ImportError:
        fail("report --html draws with Plotly, which is not installed: pip install 'llara-data[html]'")
    if out.is_dir() or not out.parent.is_dir():
        fail(f"--html {out}: name a file in an existing directory")
    try:
        write_html(warehouse, out)
    except SqlError as exc:
        fail(str(exc))
    except OSError as exc:
        fail(f"cannot write {out}: {exc.strerror or exc}")
    print(f"Report:    {out} ({out.stat().st_size // 1024} KiB, self-contained: open it in any browser, offline)")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """Export one dataset (or training mixture) and say where it went."""
    from llara_data.export.llava import ExportError, export_llava

    if args.target == "hf":
        return _export_hf(args)
    try:
        summary = export_llava(args.warehouse, args.dataset, args.out, args.aux_config, args.overwrite)
    except ExportError as exc:
        fail(str(exc))
    except OSError as exc:
        fail(f"cannot write {args.out}: {exc.strerror or exc}")
    print(f"{summary.samples} samples and {summary.images} images in {summary.out}")
    print(f"train with: --data_path {summary.out / 'llava.json'} --image_folder {summary.out / 'images'}")
    return 0


def _export_hf(args: argparse.Namespace) -> int:
    from llara_data.export.hf import ExportError, export_hf

    try:
        summary = export_hf(
            args.warehouse, args.dataset, args.out, args.aux_config,
            validation=args.validation, seed=args.seed, overwrite=args.overwrite,
        )  # fmt: skip
    except ExportError as exc:
        fail(str(exc))
    except OSError as exc:
        fail(f"cannot write {args.out}: {exc.strerror or exc}")
    s, e = summary.samples, summary.episodes
    print(f"{s['train']} train samples ({e['train']} episodes) and {s['validation']} validation samples "
          f"({e['validation']} episodes) in {len(summary.files)} Parquet shard(s) in {summary.out}")  # fmt: skip
    print(f'load with: datasets.load_dataset("{summary.out}")   (card: {summary.out / "README.md"})')
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `llara-data` console script."""
    args = build_parser().parse_args(argv)
    signal.signal(signal.SIGTERM, _terminate)
    signal.signal(signal.SIGINT, _interrupt)
    commands = {
        "run": cmd_run,
        "collect": cmd_collect,
        "import": cmd_import,
        "annotate": cmd_annotate,
        "generate": cmd_generate,
        "serve": cmd_serve,
        "deploy": cmd_deploy,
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
        _follow_a_move(args.warehouse)
    return commands[args.command](args)


def _follow_a_move(warehouse: str) -> None:
    """A warehouse copied or moved gets its `llara.duckdb` rebuilt for where it now is, so
    a plain DuckDB client opening it reads this copy's files."""
    from llara_data.warehouse.views import refresh_if_moved

    try:
        refresh_if_moved(warehouse)
    except (OSError, ValueError):
        pass  # unreadable or not ours to write: the command itself says what is wrong


if __name__ == "__main__":
    raise SystemExit(main())
