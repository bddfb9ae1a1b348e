"""The commands that run the pipeline flow now: `run`, `collect`, `import`, `annotate`, `generate`.

Each one is a `run` with some settings fixed; all of them check their input and take the
warehouse's writer lock before Prefect starts, and print the flow's `RunSummary`.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from llara_data.config import CORES, DEFAULT_DATASETS, DEFAULT_WAREHOUSE, RUNNERS, RunConfig, load_file, validate, workers_notice
from llara_data.datasets import registry
from llara_data.episode import PARTITIONS
from llara_data.stages.plan import Plan
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import WarehouseBusy, WarehouseFormatError
from llara_data_cli.common import (
    RUN_FAILED,
    Command,
    Parser,
    checked_config,
    fail,
    prepare_prefect,
    report_failure,
    split_csv,
    start_embedded_server,
    wait_for_prefect,
    warehouse_flag,
)

REJECTS_HINT = 'llara-data sql "SELECT * FROM rejects"'
WAREHOUSE_HELP = f"warehouse directory or fsspec URL (default {DEFAULT_WAREHOUSE})"
WORKERS_HELP = f"worker processes (default: the {CORES} cores)"
DEFAULTS = RunConfig()  # what a flag left out takes, as its help says
GENERATE_AUDIT = 0  # `generate` records no audit unless asked
AUDIT_HELP = f"episodes in the Rerun audit (default {DEFAULTS.audit_episodes}; 0 for none)"


def add_run_flags(run: argparse.ArgumentParser) -> None:
    """The settings of a simulated run (`run`, `collect`, `serve`, `deploy`)."""
    run.add_argument("--config", type=Path, help="TOML or JSON file of settings (flags override it)")
    run.add_argument("--tasks", type=split_csv, help=f"comma-separated task names, or all (default {','.join(DEFAULTS.tasks)})")
    episodes = f"episodes to simulate per task (default {DEFAULTS.episodes_per_task})"
    run.add_argument("--episodes-per-task", type=int, help=episodes)
    run.add_argument("--seed", type=int, help=f"first episode seed and template seed (default {DEFAULTS.seed})")
    run.add_argument("--partition", help=f"{', '.join(PARTITIONS)} (default {DEFAULTS.partition})")
    run.add_argument(
        "--datasets",
        type=split_csv,
        help=registry.datasets_help(),
    )
    run.add_argument("--warehouse", type=warehouse_flag, help=WAREHOUSE_HELP)
    run.add_argument("--workers", type=int, help=WORKERS_HELP)
    runner = f"{' or '.join(RUNNERS)} (default {DEFAULTS.runner}); dask through prefect-dask"
    run.add_argument("--runner", choices=RUNNERS, help=runner)
    run.add_argument("--address", dest="dask_address", help="Dask scheduler address for --runner dask, e.g. tcp://host:8786")
    run.add_argument("--audit", type=int, dest="audit_episodes", help=AUDIT_HELP)
    run.add_argument("--templates", dest="templates_dir", help="directory of template pool files")


def _add_writer_flags(parser: argparse.ArgumentParser) -> None:
    """Flags of every command that writes to a warehouse now (not serve or deploy)."""
    parser.add_argument("--wait", action="store_true", help="wait for another run that holds the warehouse, instead of failing")
    parser.add_argument(
        "--break-lock", action="store_true", help="first remove the writer lock a killed run left on an object store"
    )


def _add_subset_flag(parser: argparse.ArgumentParser) -> None:
    from llara_data.datasets.subsets import SUBSETS

    parser.add_argument(
        "--subset",
        choices=tuple(SUBSETS),
        help="generate the datasets from a seeded subset of the episodes, even over tasks, as the paper's "
        "VIMA-0.8k, 8k and 80k (default: every episode)",
    )


def _add_run_and_writer_flags(parser: argparse.ArgumentParser) -> None:
    add_run_flags(parser)
    _add_writer_flags(parser)


def _add_pipeline_flags(run: argparse.ArgumentParser) -> None:
    add_run_flags(run)
    _add_subset_flag(run)
    _add_writer_flags(run)


def _add_import_flags(imp: argparse.ArgumentParser) -> None:
    imp.add_argument("--warehouse", type=warehouse_flag, help=WAREHOUSE_HELP)
    imp.add_argument("--datasets", type=split_csv, help="comma-separated datasets (default: all that apply)")
    imp.add_argument("--seed", type=int, help=f"template seed (default {DEFAULTS.seed})")
    imp.add_argument("--workers", type=int, help=WORKERS_HELP)
    imp.add_argument("--audit", type=int, dest="audit_episodes", help=AUDIT_HELP)
    imp.add_argument("--templates", dest="templates_dir", help="directory of template pool files")
    _add_writer_flags(imp)


def _add_import_sources(imp: argparse.ArgumentParser) -> None:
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
    lerobot = imp_sub.add_parser("lerobot", help="a LeRobot dataset (v3.0 or v2.1): an export of ours, or another robot's with --mapping")
    lerobot.add_argument("inputs", nargs=1, metavar="DIR", help="the dataset folder (meta/info.json, data/, videos/)")
    lerobot.add_argument("--mapping", help="TOML file: camera, where pick and place come from, instruction, boxes")
    _add_import_flags(lerobot)


def _add_annotate_flags(annotate: argparse.ArgumentParser) -> None:
    annotate.add_argument("--warehouse", type=warehouse_flag, help=WAREHOUSE_HELP)
    annotate.add_argument("--workers", type=int, help=WORKERS_HELP)
    _add_writer_flags(annotate)


def _add_generate_flags(generate: argparse.ArgumentParser) -> None:
    generate.add_argument(
        "--datasets",
        type=split_csv,
        help=f"comma-separated datasets (default: every dataset the warehouse holds, else all {len(DEFAULT_DATASETS)})",
    )
    generate.add_argument("--templates", dest="templates_dir", help="directory of template pool files")
    generate.add_argument("--seed", type=int, help=f"template seed (default {DEFAULTS.seed})")
    generate.add_argument("--warehouse", type=warehouse_flag, help=WAREHOUSE_HELP)
    generate.add_argument("--workers", type=int, help=WORKERS_HELP)
    audit = f"episodes in the Rerun audit (default {GENERATE_AUDIT})"
    generate.add_argument("--audit", type=int, dest="audit_episodes", help=audit)
    _add_subset_flag(generate)
    _add_writer_flags(generate)


def run_config(args: argparse.Namespace) -> RunConfig:
    """The run configuration from the `--config` file and the flags (flags win), checked,
    with a writable warehouse; a mistake is one line and exit 2."""
    return checked_config(lambda: _run_config(args))


def _run_config(args: argparse.Namespace) -> RunConfig:
    from llara_data.datasets.registry import GENERATORS
    from llara_data.tasks import TASKS
    from llara_data.version import code_version

    settings: dict[str, object] = load_file(args.config) if getattr(args, "config", None) else {}
    for name in RunConfig.model_fields:
        value = getattr(args, name, None)
        if value is not None:
            settings[name] = value.root if isinstance(value, Warehouse) else value
    config = validate(RunConfig.from_settings(settings), {name: cls.levels for name, cls in TASKS.items()}, sorted(GENERATORS))
    notice = workers_notice(settings.get("workers"), config)
    if notice:
        print(notice, file=sys.stderr)
    return config.replace(code_version=code_version())


def _break_stale_lock(args: argparse.Namespace, warehouse: Warehouse) -> None:
    """With --break-lock, remove a dead run's lock from the warehouse and say whose it was."""
    if not getattr(args, "break_lock", False):
        return
    from llara_data.warehouse.manifest import break_lock

    try:
        removed = break_lock(warehouse)
    except WarehouseBusy as exc:
        fail(str(exc))
    print(f"  lock      removed the writer lock of {removed}" if removed else "  lock      no lock to break", flush=True)


def cmd_run(args: argparse.Namespace) -> int:
    """Check the input, take the warehouse, then run the flow and print its summary. The
    embedded server (if the run needs one) starts once the warehouse is taken, and boots
    while the flows are imported and the worker processes' forkserver starts."""
    from llara_data.warehouse.manifest import writer_lock

    config = run_config(args)
    plan, warehouse = Plan.of(config), Warehouse(config.warehouse)  # normalised by run_config
    _break_stale_lock(args, warehouse)
    server_line = prepare_prefect()
    with contextlib.ExitStack() as held:
        try:
            held.enter_context(writer_lock(warehouse, wait=getattr(args, "wait", False)))
        except (WarehouseBusy, WarehouseFormatError) as exc:
            fail(str(exc))
        server = start_embedded_server()
        from llara_data_flows.pipeline import RunFailed, run_pipeline

        command = plan.command
        try:
            print(plan.header(), flush=True)
            print(server_line, flush=True)
            wait_for_prefect(server, plan.workers)
            summary = run_pipeline(config)
        except (WarehouseBusy, WarehouseFormatError) as exc:
            fail(str(exc))
        except RunFailed as exc:
            return report_failure(command, exc.__cause__, _left_behind(exc.recorded, exc.committed))
        except Exception as exc:  # Prefect could not start, or an error before the flow ran
            return report_failure(command, exc, _left_behind(recorded=False))
    print()
    print("\n".join(summary.lines()))
    if plan.imports and not summary.usable:
        rejected = f"{summary.rejects} rejected: see `{REJECTS_HINT}`"
        print(f"llara-data: 0 of {summary.inputs} inputs usable; {rejected}", file=sys.stderr)
        return RUN_FAILED
    if summary.samples:
        print('Try:       llara-data sql "SELECT dataset, count(*) AS samples FROM conversations GROUP BY 1"')
    return 0


def _left_behind(recorded: bool, committed: bool = False) -> str:
    """What a failed run left in the warehouse, as the end of its one line."""
    if committed:
        where = "its tables were committed; it stopped in its report or audit"
    else:
        where = "the warehouse keeps its last committed state"
    if recorded:
        where += "; the failure is recorded in runs"
    return f"; {where}"


def cmd_collect(args: argparse.Namespace) -> int:
    """The run without datasets or audit: episodes, their MCAP files and annotations."""
    args.datasets, args.audit_episodes = (), 0
    return cmd_run(args)


def cmd_import(args: argparse.Namespace) -> int:
    """An import is a run whose episodes come from files instead of the simulator."""
    if args.source == "lerobot":
        _lerobot_datasets(args)
    if args.datasets is None:
        args.datasets = registry.import_defaults(args.source)
    return cmd_run(args)


def _lerobot_datasets(args: argparse.Namespace) -> None:
    """Check the mapping file (one line if it is wrong), and choose the datasets the input can
    feed; say which were left out and why."""
    from llara_data.importers.lerobot import capabilities
    from llara_data.importers.lerobot_mapping import MappingError

    try:
        has = capabilities(args.inputs[0], args.mapping)
    except MappingError as exc:
        fail(str(exc))
    if args.datasets is not None:
        return
    args.datasets = registry.import_defaults("lerobot", has)
    missing = registry.left_out("lerobot", has)
    if missing:
        why = "; ".join(f"{', '.join(n for n, lack in missing.items() if lack == needs)} need {' and '.join(needs)}"
                        for needs in dict.fromkeys(missing.values()))  # fmt: skip
        print(f"  datasets  {', '.join(args.datasets)}; left out: {why}", flush=True)


def cmd_annotate(args: argparse.Namespace) -> int:
    """Re-extract every MCAP file's rows; parts whose files and code are unchanged are kept."""
    args.source, args.stage, args.datasets, args.audit_episodes = "warehouse", "annotate", (), 0
    return cmd_run(args)


def cmd_generate(args: argparse.Namespace) -> int:
    """Re-derive datasets and mixtures over what the warehouse holds."""
    from llara_data.warehouse.holdings import annotated_parts, datasets_by_part

    warehouse = args.warehouse or Warehouse.at(DEFAULT_WAREHOUSE)
    if not annotated_parts(warehouse):
        fail(f"no annotated episodes in warehouse {warehouse}; make some with `llara-data run` or `llara-data import`")
    args.source, args.stage = "warehouse", "generate"
    if args.datasets is None:
        args.datasets = tuple(datasets_by_part(warehouse)) or DEFAULT_DATASETS
    if args.audit_episodes is None:
        args.audit_episodes = GENERATE_AUDIT
    return cmd_run(args)


COMMANDS = (
    Command("run", "the whole pipeline: simulate, record, annotate, generate, publish, audit", _add_pipeline_flags, cmd_run),
    Command(
        "collect",
        "simulate and record episodes (kept: the first N the oracle solved), no datasets",
        _add_run_and_writer_flags,
        cmd_collect,
    ),
    Command(
        "import", "import VIMA-Data episodes or COCO-boxed images, then annotate and generate", _add_import_sources, cmd_import
    ),
    Command(
        "annotate", "re-extract boxes and frames from every MCAP file the warehouse holds", _add_annotate_flags, cmd_annotate
    ),
    Command(
        "generate", "re-derive datasets and mixtures over every episode the warehouse holds", _add_generate_flags, cmd_generate
    ),
)
