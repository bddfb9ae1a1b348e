"""Register the pipeline as a deployment on a Prefect process work pool (needs a Prefect server).

This is how Prefect runs in production: the server holds the deployment and its schedule,
and workers (`prefect worker start --pool NAME`) poll the pool and run each flow run in a
subprocess of their own. The deployment names its flow by module,
`llara_data_flows.pipeline.pipeline`, so a worker runs the package installed in its own
environment: nothing is built, pushed or pulled, and the worker's directory does not matter.
Unlike `serve`, the schedule keeps firing after this command exits; runs wait in the pool
until a worker takes them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from prefect.client.orchestration import get_client
from prefect.client.schemas.actions import WorkPoolCreate
from prefect.exceptions import ObjectNotFound
from prefect.schedules import Schedule
from prefect.workers.process import ProcessWorker

from llara_data.config import RunConfig
from llara_data_flows.pipeline import pipeline
from llara_data_flows.serve import DEPLOYMENT, ENTRYPOINT_TYPE, deployment_parameters


class DeployError(ValueError):
    """The work pool cannot take this deployment; the message says why."""


@dataclass(frozen=True)
class Deployed:
    """What `deploy_pipeline` registered."""

    name: str  # "llara-data/<deployment>", as `prefect deployment run` takes it
    deployment_id: str
    pool: str
    pool_created: bool
    entrypoint: str
    parameters: dict[str, Any]  # the fields of `config` it sets


def ensure_process_pool(pool: str) -> bool:
    """Make sure `pool` is a process work pool; True if this call created it."""
    with get_client(sync_client=True) as client:
        try:
            found = client.read_work_pool(pool)
        except ObjectNotFound:
            template = ProcessWorker.get_default_base_job_template()
            client.create_work_pool(WorkPoolCreate(name=pool, type="process", base_job_template=template))
            return True
    if found.type != "process":
        raise DeployError(f"work pool {pool} is a {found.type} pool; deploy needs a process pool (pick another --pool name)")
    return False


def deploy_pipeline(config: RunConfig, schedule: Schedule, pool: str, name: str = DEPLOYMENT) -> Deployed:
    """Register (or update) `llara-data/<name>` on `pool` with `config` as its parameters,
    which the server checks against the flow's parameter schema on every run."""
    created = ensure_process_pool(pool)
    parameters = deployment_parameters(config)
    deployment = pipeline.to_deployment(
        name=name,
        schedule=schedule,
        parameters=parameters,
        work_pool_name=pool,
        entrypoint_type=ENTRYPOINT_TYPE,
        enforce_parameter_schema=True,
        description=f"llara-data run {config.run_id}: {', '.join(config.tasks) or config.source}",
    )
    deployment_id = deployment.apply(work_pool_name=pool)
    entrypoint = str(deployment.entrypoint)
    return Deployed(f"{pipeline.name}/{name}", str(deployment_id), pool, created, entrypoint, parameters["config"])
