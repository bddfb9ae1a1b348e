"""The commands that read a warehouse without running the pipeline: `report`, `export`,
`check` and `sql`; and `migrate`, which upgrades an older one's layout in place. None of
them starts Prefect; `export` writes only its own --out folder.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from llara_data.config import DEFAULT_WAREHOUSE
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.sql import FORMATS, SqlError, render, statement_text, stream, write_result
from llara_data_cli.common import Command, Parser, describe, fail, warehouse_flag

AUX_CONFIG_HELP = "a training mixture's auxiliary configuration: A, B, C, D, A* or D*"


def _add_report_flags(report: argparse.ArgumentParser) -> None:
    report.add_argument("--warehouse", type=warehouse_flag, default=DEFAULT_WAREHOUSE)
    report.add_argument("--format", choices=("table", "markdown"), default="table")
    report.add_argument("--html", type=Path, metavar="FILE", help="write the report as one self-contained page of charts")


def _add_export_targets(export: argparse.ArgumentParser) -> None:
    export_sub = export.add_subparsers(dest="target", required=True, parser_class=Parser)
    llava = export_sub.add_parser("llava", help="LLaVA training JSON plus an images folder")
    llava.add_argument("--dataset", required=True, help="e.g. inbc")
    llava.add_argument("--aux-config", help=AUX_CONFIG_HELP)
    llava.add_argument("--out", type=Path, required=True, help="directory to create")
    llava.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    llava.add_argument("--warehouse", type=warehouse_flag, default=DEFAULT_WAREHOUSE)
    hf = export_sub.add_parser("hf", help="Hugging Face datasets Parquet in chat format (images + messages), for TRL")
    hf.add_argument("--dataset", required=True, help="e.g. inbc")
    hf.add_argument("--aux-config", help=AUX_CONFIG_HELP)
    hf.add_argument("--out", type=Path, required=True, help="directory to create")
    hf.add_argument("--validation", type=float, default=0.1, help="fraction of episodes held out (default 0.1)")
    hf.add_argument("--seed", type=int, default=0, help="seed of the train/validation split (default 0)")
    hf.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    hf.add_argument("--warehouse", type=warehouse_flag, default=DEFAULT_WAREHOUSE)
    lerobot = export_sub.add_parser("lerobot", help="the episodes as a LeRobot dataset (v3.0: Parquet, MP4 videos, meta/)")
    lerobot.add_argument("--out", type=Path, required=True, help="directory to create")
    lerobot.add_argument("--images", action="store_true", help="store the frames as images in the data files, not as MP4 videos")
    lerobot.add_argument("--validation", type=float, default=0.1, help="fraction of episodes held out (default 0.1)")
    lerobot.add_argument("--seed", type=int, default=0, help="seed of the train/validation split (default 0)")
    lerobot.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    lerobot.add_argument("--warehouse", type=warehouse_flag, default=DEFAULT_WAREHOUSE)


def _add_check_flags(check: argparse.ArgumentParser) -> None:
    check.add_argument("--warehouse", type=warehouse_flag, default=DEFAULT_WAREHOUSE)


def _add_sql_flags(sql: argparse.ArgumentParser) -> None:
    sql.add_argument("statement", nargs="?", help='e.g. "SELECT dataset, count(*) FROM conversations GROUP BY 1"; - reads stdin')
    sql.add_argument("--file", type=Path, help="read the query from this file instead")
    sql.add_argument("--warehouse", type=warehouse_flag, default=DEFAULT_WAREHOUSE)
    sql.add_argument("--format", choices=FORMATS, default="table")


def _add_migrate_flags(migrate: argparse.ArgumentParser) -> None:
    migrate.add_argument("--warehouse", type=warehouse_flag, default=DEFAULT_WAREHOUSE)
    migrate.add_argument("--wait", action="store_true", help="wait for a run that holds the warehouse, instead of failing")


def cmd_migrate(args: argparse.Namespace) -> int:
    """Upgrade the warehouse to this llara-data's layout format, in one line."""
    from llara_data.warehouse.manifest import WarehouseBusy, WarehouseFormatError
    from llara_data.warehouse.migrate import NotAWarehouse, migrate

    try:
        migrated = migrate(args.warehouse, wait=args.wait)
    except (NotAWarehouse, WarehouseBusy, WarehouseFormatError, OSError) as exc:  # a full disk names the file
        fail(describe(exc))
    print(f"llara-data: {migrated.line()}")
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


def _report_html(warehouse: Warehouse, out: Path) -> int:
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
    if args.target == "lerobot":
        return _export_lerobot(args)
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


def _export_lerobot(args: argparse.Namespace) -> int:
    from llara_data.export.lerobot import ExportError, export_lerobot

    try:
        summary = export_lerobot(
            args.warehouse, args.out, video=not args.images, validation=args.validation, seed=args.seed, overwrite=args.overwrite
        )
    except ExportError as exc:
        fail(str(exc))
    except OSError as exc:
        fail(f"cannot write {args.out}: {exc.strerror or exc}")
    e = summary.episodes
    frames = "MP4 videos" if summary.video else "images in the data files"
    print(f"{e['train']} train and {e['validation']} validation episodes, {summary.frames} frames, {summary.tasks} tasks "
          f"({frames}) in {summary.out}")  # fmt: skip
    for why, n in summary.left_out.items():
        print(f"left out {n} episode(s): {why}")
    print(f'load with: LeRobotDataset("<repo_id>", root="{summary.out}")   (card: {summary.out / "README.md"})')
    return 0


REPORT = Command(
    "report", "the composition report: episodes, samples, templates, lengths, objects", _add_report_flags, cmd_report
)
EXPORT = Command("export", "export a dataset to a trainer's format", _add_export_targets, cmd_export)
CHECK = Command("check", "re-derive every answer from the boxes and actions tables; list mismatches", _add_check_flags, cmd_check)
SQL = Command("sql", "a read-only SQL query over the warehouse", _add_sql_flags, cmd_sql)
MIGRATE = Command("migrate", "upgrade a warehouse of an older layout format in place", _add_migrate_flags, cmd_migrate)
