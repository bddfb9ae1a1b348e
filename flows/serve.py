"""Serve the pipeline as a Prefect deployment on a cron schedule (needs a Prefect server).

The runner executes each scheduled or manually triggered run in a subprocess that imports
`llara_data_flows.pipeline`, so this module only builds the deployment and blocks serving it.
The deployment names its flow by that module (`llara_data_flows.pipeline.pipeline`), not by
a file path relative to where `serve` started, so it means the installed package wherever
its runs are executed.
"""

from __future__ import annotations

from typing import Any

from prefect.client.schemas.schedules import CronSchedule
from prefect.schedules import Cron, Schedule
from prefect.types.entrypoint import EntrypointType
from pydantic import ValidationError

from llara_data.config import RunConfig
from llara_data_flows.pipeline import pipeline

DEPLOYMENT = "scheduled"
ENTRYPOINT_TYPE = EntrypointType.MODULE_PATH  # the installed module, importable by any process of this environment


def check_schedule(cron: str, timezone: str | None = None) -> Schedule:
    """The cron schedule (UTC unless `timezone`, an IANA name), or ValueError with Prefect's own reason in one line."""
    try:
        CronSchedule(cron=cron, timezone=timezone)
    except ValidationError as exc:
        reason = exc.errors()[0]["msg"].removeprefix("Value error, ")
        raise ValueError(f"invalid cron schedule: {reason}") from None
    return Cron(cron, timezone=timezone)


def deployment_parameters(config: RunConfig) -> dict[str, Any]:
    """The deployment's one parameter, `config`: the fields that differ from `RunConfig`'s
    defaults, by name, which Prefect's schema of `RunConfig` validates (a default, such as
    the number of workers, is taken where the run executes). The code version is left out:
    a run records the code that executes it, not the code that registered the deployment."""
    defaults = RunConfig().model_dump(mode="json")
    return {"config": {k: v for k, v in config.model_dump(mode="json").items() if k != "code_version" and v != defaults[k]}}


def serve_pipeline(config: RunConfig, schedule: Schedule, name: str = DEPLOYMENT) -> None:
    """Register `llara-data/<name>` with `config` as its parameters and serve it until stopped:
    its schedule fires only while this process runs."""
    pipeline.serve(
        name=name,
        schedule=schedule,
        parameters=deployment_parameters(config),
        entrypoint_type=ENTRYPOINT_TYPE,
        print_starting_message=True,
    )
