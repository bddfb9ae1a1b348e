"""`llara-data deploy` as Prefect runs in production: a real server (the session's, see
conftest.py; the pool and deployment names are this file's own) and a real process worker
on loopback; the deployment names the installed module, the server checks its
parameters against the flow's schema, and a run the worker takes completes with its
artifacts and rows."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from prefect_server import CLI, PREFECT, start, stop

from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.sql import query

POOL = "llara-test"

# Run in a subprocess with the server's environment: Prefect's client reads PREFECT_API_URL once.
TRIGGER = """
import json
from prefect.client.orchestration import get_client
from prefect.client.schemas.actions import WorkPoolCreate
from prefect.client.schemas.filters import ArtifactFilter, ArtifactFilterFlowRunId
from prefect.deployments import run_deployment
from llara_data_flows.deploy import DeployError, ensure_process_pool

out = {}
with get_client(sync_client=True) as client:
    deployment = client.read_deployment_by_name("llara-data/nightly")
    out["entrypoint"], out["path"], out["pull_steps"] = deployment.entrypoint, deployment.path, deployment.pull_steps
    out["schedule"] = deployment.schedules[0].schedule.model_dump(mode="json")
    out["parameters"] = deployment.parameters
    out["schema_fields"] = sorted(deployment.parameter_openapi_schema["definitions"]["RunConfig"]["properties"])
    try:
        client.create_flow_run_from_deployment(deployment.id, parameters={"config": {"episodes_per_task": "many"}})
    except Exception as exc:
        out["refused"] = str(exc).splitlines()[0]
    client.create_work_pool(WorkPoolCreate(name="a-docker-pool", type="docker"))
    try:
        ensure_process_pool("a-docker-pool")
    except DeployError as exc:
        out["wrong_pool"] = str(exc)
    run = run_deployment("llara-data/nightly", timeout=300)
    out["state"] = run.state.type.value
    found = client.read_artifacts(artifact_filter=ArtifactFilter(flow_run_id=ArtifactFilterFlowRunId(any_=[run.id])))
    out["artifacts"] = sorted(a.key for a in found if a.key)
print("RESULT", json.dumps(out))
"""


def test_a_process_worker_runs_the_deployed_pipeline(prefect_server_for_commands: dict, tmp_path: Path) -> None:
    server = prefect_server_for_commands
    warehouse, elsewhere, worker_dir = tmp_path / "wh", tmp_path / "elsewhere", tmp_path / "worker"
    elsewhere.mkdir()
    worker_dir.mkdir()
    deployed = subprocess.run(
        [CLI, "deploy", "--pool", POOL, "--cron", "0 3 * * *", "--timezone", "Europe/Paris", "--name", "nightly",
         "--episodes-per-task", "1", "--datasets", "inbc,loc", "--audit", "0", "--warehouse", str(warehouse)],
        env=server, cwd=elsewhere, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert deployed.returncode == 0, deployed.stdout + deployed.stderr
    assert f"{POOL} (process, created)" in deployed.stdout and "0 3 * * * (Europe/Paris)" in deployed.stdout
    assert not (warehouse / "_manifest.json").exists()  # registering runs nothing

    polling = {**server, "PREFECT_WORKER_QUERY_SECONDS": "1"}  # the default 10 s is idle time in a test
    worker = start([PREFECT, "worker", "start", "--pool", POOL], polling, tmp_path / "worker.log", cwd=worker_dir)
    try:
        result = subprocess.run([sys.executable, "-c", TRIGGER], env=server, capture_output=True, text=True, timeout=420)
    finally:
        stop(worker)
    assert "RESULT" in result.stdout, result.stdout + result.stderr + (tmp_path / "worker.log").read_text()[-3000:]
    out = json.loads(result.stdout.split("RESULT", 1)[1])

    assert out["entrypoint"] == "llara_data_flows.pipeline.pipeline" and out["path"] is None and out["pull_steps"] == []
    assert out["schedule"]["cron"] == "0 3 * * *" and out["schedule"]["timezone"] == "Europe/Paris"
    # Parameters by field name, only those the command set; the schema names every field.
    assert out["parameters"] == {"config": {"episodes_per_task": 1, "datasets": ["inbc", "loc"], "audit_episodes": 0,
                                            "warehouse": str(warehouse)}}  # fmt: skip
    assert {"episodes_per_task", "datasets", "warehouse", "tasks", "seed"} <= set(out["schema_fields"])
    assert "episodes_per_task" in out["refused"] and "'many' is not of type 'integer'" in out["refused"]
    assert "a-docker-pool is a docker pool" in out["wrong_pool"]

    assert out["state"] == "COMPLETED", (tmp_path / "worker.log").read_text()[-3000:]
    assert {"llara-data-run", "composition-samples-per-dataset-and-variant"} <= set(out["artifacts"])
    samples = dict(query(Warehouse.at(str(warehouse)), "SELECT dataset, count(*) FROM conversations GROUP BY 1")[1])
    assert set(samples) == {"inbc", "loc"} and all(n > 0 for n in samples.values())
    status, version = query(Warehouse.at(str(warehouse)), "SELECT status, code_version FROM runs")[1][0]
    assert status == "completed" and version.startswith("0.")  # the worker's code names itself
    assert list(worker_dir.iterdir()) == []  # the worker's directory plays no part


def test_deploy_needs_a_server_and_a_valid_schedule(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "PREFECT_API_URL"}
    result = subprocess.run([CLI, "deploy", "--pool", POOL, "--cron", "0 3 * * *"], env=env, capture_output=True, text=True)
    assert result.returncode == 2 and "deploy needs a Prefect server" in result.stderr
    env["PREFECT_API_URL"] = "http://127.0.0.1:9/api"
    bad_flags = (
        (["--cron", "61 * * *"], "invalid cron schedule"),
        (["--cron", "0 3 * * *", "--timezone", "Mars/Base"], "Invalid timezone"),
    )
    for flags, reason in bad_flags:
        bad = subprocess.run([CLI, "deploy", "--pool", POOL, *flags], env=env, capture_output=True, text=True, cwd=tmp_path)
        assert bad.returncode == 2 and reason in bad.stderr and "Traceback" not in bad.stderr, bad.stderr
    unreachable = subprocess.run([CLI, "deploy", "--pool", POOL, "--cron", "0 3 * * *", "--warehouse", str(tmp_path / "wh")],
                                 env=env, capture_output=True, text=True, cwd=tmp_path)  # fmt: skip
    assert unreachable.returncode == 2 and "Prefect server at http://127.0.0.1:9/api" in unreachable.stderr, unreachable.stderr
    assert "Traceback" not in unreachable.stderr and not (tmp_path / "warehouse").exists()
