"""`llara-data`: the command line of DESIGN.md, one module per command group.

    pipeline   run, collect, import, annotate, generate (the flow, now)
    schedule   serve, deploy (the flow, on a Prefect server's schedule)
    warehouse  report, export, check, sql (read what a warehouse holds), migrate (upgrade its layout)
    audit      audit (a Rerun recording of chosen episodes)
    evaluate   eval (a policy, scored in the simulator)
    common     exit codes, one-line errors, Prefect's environment, stop signals

A user's mistake (bad flag, unknown task, unwritable warehouse, refused SQL) prints one
line on stderr and exits 2; nothing is written before the input has been checked. This
package (`cli/` in the repository) is the top layer, above the library and its flows:
nothing imports it, and it imports Prefect (and the flows) only inside the commands that
run them, so `llara-data --help` stays quick.
"""

from __future__ import annotations

import gc

from llara_data.warehouse.layout import Warehouse
from llara_data_cli import pipeline, schedule, warehouse
from llara_data_cli.audit import AUDIT
from llara_data_cli.common import Command, Parser, handle_stop_signals
from llara_data_cli.evaluate import EVAL

# In the order `llara-data --help` lists them.
COMMANDS: tuple[Command, ...] = (
    *pipeline.COMMANDS,
    *schedule.COMMANDS,
    warehouse.REPORT,
    warehouse.EXPORT,
    AUDIT,
    EVAL,
    warehouse.CHECK,
    warehouse.SQL,
    warehouse.MIGRATE,
)


def build_parser() -> Parser:
    """All subcommands and their flags."""
    parser = Parser(prog="llara-data", description="Robot trajectories to LLaRA instruction-tuning data.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS:
        command.add_flags(sub.add_parser(command.name, help=command.help))
    return parser


def main(argv: list[str] | None = None) -> int:
    """One command, its exit code returned (what tests call in-process)."""
    args = build_parser().parse_args(argv)
    handle_stop_signals()
    if isinstance(getattr(args, "warehouse", None), Warehouse):  # `--warehouse` (`common.warehouse_flag`)
        _follow_a_move(args.warehouse)
    run = next(command.run for command in COMMANDS if command.name == args.command)
    return run(args)


def console() -> int:
    """The `llara-data` console script and `python -m llara_data_cli`: `main`, then an exit
    that does not wait for the garbage collector. A run leaves millions of objects behind
    (Prefect's, pyarrow's, pandas'), and the interpreter's last collections at exit would
    walk them all, about 0.4 s after a run has printed its summary; frozen first, they are
    skipped. Exit handlers and stream flushes run as usual, and objects still free by
    reference count; only reference cycles are left to the operating system."""
    code = main()
    gc.freeze()
    return code


def _follow_a_move(warehouse: Warehouse) -> None:
    """A warehouse copied or moved gets its `llara.duckdb` rebuilt for where it now is, so
    a plain DuckDB client opening it reads this copy's files."""
    from llara_data.warehouse.views import refresh_if_moved

    try:
        refresh_if_moved(warehouse)
    except (OSError, ValueError):
        pass  # unreadable or not ours to write: the command itself says what is wrong
