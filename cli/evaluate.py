"""`llara-data eval`: score a policy in the simulator, per task and partition, as the paper does.

    llara-data eval [--policy oracle-text|openai|MODULE:ATTR] [--tasks a,b|all] [--partition L1,L2,L3|all]
                    [--episodes-per-task N] [--seed S] [--dataset inbc|dinbc|rt2|rt2_image]
                    [--describe names|oracle-boxes|MODULE:ATTR] [--drop-prob P] [--random-on-parse-failure]
                    [--action-prompt [random|INDEX]] [--templates DIR] [--base-url URL] [--model NAME]
                    [--api-key KEY] [--timeout S] [--retries N] [--max-tokens N] [--warehouse DIR]
                    [--out FILE.rrd] [--record N] [--workers N]

The openai policy reads what is not given as flags from the environment: OPENAI_BASE_URL
(default http://127.0.0.1:8000/v1), OPENAI_API_KEY (none by default; prefer it to --api-key,
which other users of the machine can see) and LLARA_EVAL_MODEL. Evaluation seeds are
1,000,000,000 + S + i, never the seeds training data is simulated from.

`add_eval_arguments(subparser)` declares the flags and `cmd_eval(args)` runs it. A user's
mistake prints one line on stderr and exits 2; a policy that cannot answer at all (server
down, wrong model) prints one line and exits 1.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from llara_data.config import CORES, DEFAULT_WAREHOUSE
from llara_data_cli.common import (
    RUN_FAILED,
    Command,
    checked_config,
    fail,
    prepare_prefect,
    report_failure,
    split_csv,
    start_embedded_server,
    wait_for_prefect,
    warehouse_flag,
)

if TYPE_CHECKING:  # imported when run, not when the parser is built: `llara-data --help` stays quick
    from llara_data.policy.evaluation import EvalConfig

ORACLE_BOXES = "oracle-boxes"
EVAL_PARTITIONS = ("L1", "L2", "L3")  # the partitions an evaluation covers unless told


def add_eval_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Declare the eval flags on `parser` (the `eval` subparser) and return it."""
    from llara_data.datasets.registry import eval_datasets
    from llara_data.policy.openai_client import DEFAULT_BASE_URL, DEFAULT_MAX_TOKENS, DEFAULT_RETRIES, DEFAULT_TIMEOUT

    parser.description = (
        "Evaluate a policy in closed loop: each step it gets the training query of the live state and the "
        "front image, its first action is executed; prints the success table per task and partition and "
        "commits eval_runs and eval_episodes to the warehouse, with a Rerun recording."
    )
    add = parser.add_argument
    add("--policy", default="oracle-text", metavar="NAME",
        help="oracle-text (default; the oracle's action through text), openai, or module:attr of your own")  # fmt: skip
    add("--tasks", type=split_csv, default=("all",), metavar="A,B", help="comma-separated tasks, or all (default)")
    add("--partition", dest="partitions", type=split_csv, default=EVAL_PARTITIONS, metavar="L1,L2",
        help=f"comma-separated partitions L1..L4, or all (default {','.join(EVAL_PARTITIONS)})")  # fmt: skip
    add("--episodes-per-task", "--episodes", dest="episodes", type=int, default=20, metavar="N",
        help="episodes per task and partition (default %(default)s; --episodes is the same flag)")  # fmt: skip
    add("--seed", type=int, default=0, metavar="S",
        help="first evaluation seed, offset by 1e9 from training seeds (default %(default)s)")  # fmt: skip
    add("--dataset", default="inbc", choices=eval_datasets(), help="query format (default %(default)s)")
    add("--describe", metavar="HOW",
        help="reference images by names (inbc, rt2), oracle-boxes (dinbc's default), or a detector module:attr")  # fmt: skip
    add("--drop-prob", type=float, default=0.0, metavar="P", help="ignore each action with probability P (default %(default)s)")
    add("--random-on-parse-failure", action="store_true", help="execute a random action when an answer does not parse")
    add("--action-prompt", nargs="?", const="random", metavar="random|INDEX",
        help="add an action prompt from the action_prompt pool: seeded random (no value) or fixed")  # fmt: skip
    add("--templates", dest="templates_dir", metavar="DIR", help="template pools the training data was made with")
    add("--base-url", metavar="URL", help=f"openai: endpoint base (default $OPENAI_BASE_URL or {DEFAULT_BASE_URL})")
    add("--model", metavar="NAME", help="openai: model name (default $LLARA_EVAL_MODEL)")
    add("--api-key", metavar="KEY", help="openai: bearer key (default $OPENAI_API_KEY)")
    add("--timeout", type=float, default=DEFAULT_TIMEOUT, metavar="S",
        help=f"openai: seconds per request (default {DEFAULT_TIMEOUT:g})")  # fmt: skip
    add("--retries", type=int, default=DEFAULT_RETRIES, metavar="N",
        help=f"openai: retries of a timeout, connection error, 429 or 5xx (default {DEFAULT_RETRIES})")  # fmt: skip
    add("--max-tokens", type=int, default=DEFAULT_MAX_TOKENS, metavar="N",
        help=f"openai: longest answer in tokens (default {DEFAULT_MAX_TOKENS})")  # fmt: skip
    add("--warehouse", type=warehouse_flag, default=DEFAULT_WAREHOUSE, metavar="DIR",
        help=f"warehouse directory (default {DEFAULT_WAREHOUSE})")  # fmt: skip
    add("--out", type=Path, metavar="FILE.rrd", help="the recording (default <warehouse>/audit/eval-<run_id>.rrd)")
    add("--record", type=int, default=3, metavar="N",
        help="episodes per task and partition in the recording (default %(default)s; 0 none)")  # fmt: skip
    add("--workers", type=int, default=CORES, metavar="N", help=f"worker processes, one unit each (default {CORES}: the cores)")
    return parser


def _config(args: argparse.Namespace) -> EvalConfig:
    from llara_data.policy.evaluation import EvalConfig
    from llara_data.policy.plugins import PolicySpec

    if args.timeout <= 0:
        fail(f"--timeout must be more than 0, got {args.timeout:g}")
    if args.retries < 0:
        fail(f"--retries must be 0 or more, got {args.retries}")
    if args.max_tokens < 1:
        fail(f"--max-tokens must be 1 or more, got {args.max_tokens}")
    if args.out is not None and args.out.is_dir():
        fail(f"--out {args.out} is a directory; name an .rrd file")
    describe, detector = None, None
    if args.describe == ORACLE_BOXES:
        describe = "boxes"
    elif args.describe is not None and ":" in args.describe:
        describe, detector = "boxes", args.describe
    elif args.describe is not None:
        describe = args.describe
        if describe != "names":
            fail(f"--describe takes names, {ORACLE_BOXES} or a detector module:attr, got {describe!r}")
    policy = PolicySpec(args.policy, args.model, args.base_url, args.api_key, args.timeout, args.retries, args.max_tokens)
    return EvalConfig(
        policy=policy,
        tasks=args.tasks,
        partitions=args.partitions,
        episodes=args.episodes,
        seed=args.seed,
        dataset=args.dataset,
        describe=describe,
        detector=detector,
        drop_prob=args.drop_prob,
        random_on_parse_failure=args.random_on_parse_failure,
        action_prompt=args.action_prompt,
        templates_dir=args.templates_dir,
        warehouse=args.warehouse.root,
        out=None if args.out is None else str(args.out),
        record=args.record,
        workers=args.workers,
    )


def cmd_eval(args: argparse.Namespace) -> int:
    """Check the flags, run the evaluation flow, print the success table and where it went."""
    from llara_data.policy.evaluation import validate
    from llara_data.policy.interface import PolicyError
    from llara_data.policy.loop import eval_seeds
    from llara_data.warehouse.manifest import WarehouseBusy

    if os.getcwd() not in sys.path:  # --policy/--describe module:attr from where the user stands
        sys.path.insert(0, os.getcwd())
    config = checked_config(lambda: validate(_config(args)))
    server_line = prepare_prefect()
    server = start_embedded_server()  # boots while the flow is imported and the workers' forkserver starts
    from llara_data_flows.evaluate import run_evaluation

    seeds = eval_seeds(config.seed, config.episodes)
    units = config.units()
    print(
        f"llara-data eval {config.policy.name} ({config.dataset}, {config.describe_name()}): "
        f"{len(units)} task x partition, {config.episodes} episodes each (seeds {seeds[0]}..{seeds[-1]})",
        flush=True,
    )
    print(server_line, flush=True)
    try:
        wait_for_prefect(server, config.workers)
        report = run_evaluation(config)
    except WarehouseBusy as exc:
        fail(str(exc))
    except PolicyError as exc:
        print(f"llara-data: eval failed: the policy cannot answer: {exc} (nothing was committed)", file=sys.stderr)
        return RUN_FAILED
    except Exception as exc:
        return report_failure("eval", exc, " (nothing was committed; LLARA_DEBUG=1 shows the traceback)")
    print()
    print(report.table.text())
    print()
    print(f"Episodes:  {report.episodes} ({report.solved} solved), unparsed answers: {report.unparsed_steps}")
    print(f"Warehouse: {report.warehouse} (eval_runs, eval_episodes; run_id {report.run_id})")
    if report.recording:
        print(f"Recording: {report.recording}   (open it: rerun {report.recording})")
    print(
        'Try:       llara-data sql "SELECT task, partition, avg(success::INT) AS rate FROM eval_episodes '
        f"WHERE run_id = '{report.run_id}' GROUP BY ALL ORDER BY ALL\""
    )
    return 0


EVAL = Command("eval", "score a policy in the simulator: success per task and partition (L1-L4)", add_eval_arguments, cmd_eval)
