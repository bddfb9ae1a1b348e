"""`llara-data audit`: write a Rerun recording of chosen episodes, and optionally open it.

    llara-data audit [--episodes N] [--episode ID ...] [--seed S] [--dataset NAME ...]
                     [--warehouse DIR] [--out FILE] [--spawn | --serve [--web-port P]
                     [--grpc-port P] [--bind ADDR]]

`add_audit_arguments(subparser)` declares the flags and `cmd_audit(args)` runs it. A user's
mistake prints one line on stderr and exits 2, like every other command.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from llara_data import storage
from llara_data.audit import DEFAULT_EPISODES
from llara_data.audit.viewer import DEFAULT_BIND, DEFAULT_GRPC_PORT, DEFAULT_WEB_PORT
from llara_data.config import DEFAULT_WAREHOUSE
from llara_data_cli.common import Command, fail, split_csv, warehouse_flag


def _port(text: str) -> int:
    value = int(text)
    if not 0 < value < 65536:
        raise argparse.ArgumentTypeError(f"not a port number: {text}")
    return value


def add_audit_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Declare the audit flags on `parser` (the `audit` subparser) and return it."""
    parser.description = (
        "Write a Rerun recording (.rrd) of warehouse episodes with their images, masks, boxes, "
        "actions and conversations; open it with --spawn or --serve, or later with `rerun FILE`."
    )
    parser.add_argument(
        "--episodes", type=int, metavar="N",
        help=f"sample N episodes, seeded and spread over tasks and partitions (default {DEFAULT_EPISODES}, 0 with --episode)",
    )  # fmt: skip
    parser.add_argument(
        "--episode", dest="episode_ids", action="extend", type=split_csv, default=[], metavar="ID",
        help="audit this episode (its id, or a unique prefix of 4+ characters); repeatable or comma-separated",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="the sampling seed (default %(default)s)")
    parser.add_argument(
        "--dataset", dest="datasets", action="extend", type=split_csv, metavar="NAME",
        help="only this dataset's conversations (default all); repeatable or comma-separated",
    )  # fmt: skip
    parser.add_argument(
        "--warehouse",
        type=warehouse_flag,
        default=DEFAULT_WAREHOUSE,
        metavar="DIR",
        help=f"warehouse directory or fsspec URL (default {DEFAULT_WAREHOUSE})",
    )
    parser.add_argument("--out", type=Path, metavar="FILE", help="the .rrd to write (default <warehouse>/audit/<name>.rrd)")
    view = parser.add_mutually_exclusive_group()
    view.add_argument("--spawn", action="store_true", help="then open it in the native Rerun viewer")
    view.add_argument("--serve", action="store_true", help="then serve it to a web browser until Ctrl-C")
    parser.add_argument(
        "--web-port",
        type=_port,
        default=DEFAULT_WEB_PORT,
        metavar="PORT",
        help=f"--serve: web page port (default {DEFAULT_WEB_PORT})",
    )
    parser.add_argument(
        "--grpc-port",
        type=_port,
        default=DEFAULT_GRPC_PORT,
        metavar="PORT",
        help=f"--spawn, --serve: the port the recording streams through (default {DEFAULT_GRPC_PORT})",
    )
    parser.add_argument(
        "--bind",
        default=DEFAULT_BIND,
        metavar="ADDR",
        help=f"--serve: address to listen on (default {DEFAULT_BIND}; 0.0.0.0 for all)",
    )
    return parser


def cmd_audit(args: argparse.Namespace) -> int:
    """Check the flags, write the recording, print where it is, then open it if asked."""
    from llara_data.stages.audit import audit_warehouse

    if args.episodes is not None and args.episodes < 0:
        fail(f"--episodes must be 0 or more, got {args.episodes}")
    if args.episodes == 0 and not args.episode_ids:
        fail("nothing to audit: give --episodes N (N > 0) or --episode ID")
    if args.out is not None and args.out.suffix != ".rrd":
        fail(f"--out must name an .rrd file, got {args.out}")
    if args.out is not None and args.out.is_dir():
        fail(f"--out {args.out} is a directory; name an .rrd file")
    try:
        result = audit_warehouse(
            args.warehouse,
            episodes=args.episodes,
            episode_ids=args.episode_ids,
            datasets=args.datasets,
            seed=args.seed,
            out=args.out,
        )
    except ValueError as exc:  # includes McapEpisodeError: a broken episode file
        fail(str(exc))
    except OSError as exc:
        fail(f"cannot write the recording: {exc.strerror or exc} ({exc.filename or args.out})")
    path = result.path
    samples = ", ".join(f"{k} {v}" for k, v in result.samples.items()) or "none"
    print(f"Audit:     {path}")
    count = len(result.episodes)
    found = f"{count} episode{'s' * (count != 1)} (all there are)" if result.all_there_are else str(count)
    print(f"Episodes:  {found}: {', '.join(result.episode_ids)}")
    print(f"Samples:   {samples}")
    if (args.spawn or args.serve) and storage.is_remote(path):
        fail(f"the recording is at {path}; to open it here, write it locally with --out FILE.rrd")
    if args.spawn:
        return _spawn(path, args.grpc_port)
    if args.serve:
        return _serve(args, path)
    print(f"Open it:   rerun {path}")
    return 0


def _spawn(path: str, port: int) -> int:
    from llara_data.audit.viewer import spawn_viewer

    try:
        spawn_viewer(path, port)
    except (RuntimeError, OSError) as exc:
        fail(f"cannot start the Rerun viewer: {exc}")
    print(f"Viewer:    the recording is in the Rerun viewer on port {port}")
    return 0


def _serve(args: argparse.Namespace, path: str) -> int:
    import rerun as rr

    from llara_data.audit.viewer import serve_web_viewer

    try:
        stream, url = serve_web_viewer(path, web_port=args.web_port, grpc_port=args.grpc_port, bind=args.bind)
    except (RuntimeError, OSError) as exc:
        fail(str(exc))
    print(f"Serving:   {url}   (Ctrl-C stops)", flush=True)
    try:
        rr.script_teardown(args)  # Rerun's own wait of a serving script: until Ctrl-C
    finally:
        stream.disconnect()
    return 0


AUDIT = Command("audit", "a Rerun recording of chosen episodes and their conversations", add_audit_arguments, cmd_audit)
