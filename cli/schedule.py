"""The commands that hand the pipeline to a Prefect server to run on a schedule: `serve`
(this process runs it) and `deploy` (a process work pool's workers run it).

Both take the settings of `run`, plus a cron schedule, and need PREFECT_API_URL.
"""

from __future__ import annotations

import argparse
import os
from typing import TYPE_CHECKING

from llara_data.config import RunConfig
from llara_data_cli.common import Command, fail
from llara_data_cli.pipeline import add_run_flags, run_config

if TYPE_CHECKING:
    from prefect.schedules import Schedule


def _add_schedule_flags(scheduled: argparse.ArgumentParser) -> None:
    scheduled.add_argument("--cron", required=True, help='schedule, e.g. "0 3 * * *" for 03:00 every day (UTC unless --timezone)')
    scheduled.add_argument("--timezone", help="IANA time zone of the schedule, e.g. Europe/Paris (default UTC)")
    scheduled.add_argument("--name", default="scheduled", help="deployment name (default scheduled)")
    add_run_flags(scheduled)


def _add_deploy_flags(deploy: argparse.ArgumentParser) -> None:
    deploy.add_argument("--pool", required=True, help="process work pool (created if missing)")
    _add_schedule_flags(deploy)


def _scheduled(command: str, args: argparse.Namespace) -> tuple[Schedule, RunConfig]:
    """The checked schedule and run configuration, once a Prefect server is known to be set."""
    if not os.environ.get("PREFECT_API_URL"):
        fail(f"{command} needs a Prefect server: start one with `prefect server start` and set PREFECT_API_URL")
    from llara_data_flows.serve import check_schedule

    try:
        schedule = check_schedule(args.cron, args.timezone)
    except ValueError as exc:
        fail(str(exc))
    return schedule, run_config(args)


def cmd_serve(args: argparse.Namespace) -> int:
    """Serve the pipeline on a schedule against the Prefect server of PREFECT_API_URL."""
    schedule, config = _scheduled("serve", args)
    from llara_data_flows.serve import serve_pipeline

    serve_pipeline(config, schedule, args.name)
    return 0


def cmd_deploy(args: argparse.Namespace) -> int:
    """Register the pipeline on a process work pool of the Prefect server of PREFECT_API_URL."""
    schedule, config = _scheduled("deploy", args)
    import httpx

    from llara_data_flows.deploy import DeployError, deploy_pipeline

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
    settings = ", ".join(
        f"{k}={','.join(map(str, v)) if isinstance(v, list | tuple) else v}" for k, v in deployed.parameters.items()
    )
    print(f"  parameters  config (run {config.run_id}): {settings or 'the defaults'}")
    print(f"Runs wait in the pool until a worker takes them:  prefect worker start --pool {deployed.pool}")
    print(f"Run one now:  prefect deployment run {deployed.name}")
    return 0


COMMANDS = (
    Command(
        "serve", "serve the pipeline as a scheduled Prefect deployment (needs a Prefect server)", _add_schedule_flags, cmd_serve
    ),
    Command("deploy", "register the pipeline on a Prefect process work pool, run by its workers", _add_deploy_flags, cmd_deploy),
)
