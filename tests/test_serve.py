"""`llara-data serve` against a real Prefect server on loopback (the session's, see
conftest.py; the deployment's own name keeps it apart): the deployment is served,
names the installed module (not a path relative to where `serve` started), and a run
triggered through Prefect's client completes and leaves its artifacts."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from prefect_server import CLI, start, stop

TRIGGER = """
import time
from prefect.deployments import run_deployment
from prefect.client.orchestration import get_client
from prefect.client.schemas.filters import ArtifactFilter, ArtifactFilterFlowRunId
for attempt in range(120):
    try:
        run = run_deployment("llara-data/served-nightly", timeout=240)
        break
    except Exception:
        time.sleep(1)
print("STATE", run.state.type.value)
with get_client(sync_client=True) as client:
    deployment = client.read_deployment_by_name("llara-data/served-nightly")
    print("ENTRYPOINT", deployment.entrypoint, deployment.path)
    print("TIMEZONE", deployment.schedules[0].schedule.timezone)
    found = client.read_artifacts(artifact_filter=ArtifactFilter(flow_run_id=ArtifactFilterFlowRunId(any_=[run.id])))
    print("KEYS", " ".join(sorted(a.key for a in found if a.key)))
"""


def test_a_served_deployment_runs_on_request_with_its_artifacts(prefect_server_for_commands: dict, tmp_path: Path) -> None:
    server = prefect_server_for_commands
    warehouse, elsewhere = tmp_path / "wh", tmp_path / "elsewhere"
    elsewhere.mkdir()
    serving = start(
        [CLI, "serve", "--cron", "0 3 * * *", "--timezone", "America/New_York", "--name", "served-nightly",
         "--episodes-per-task", "2", "--audit", "1", "--warehouse", str(warehouse)],
        server, tmp_path / "serve.log", cwd=elsewhere,
    )  # fmt: skip
    try:
        result = subprocess.run([sys.executable, "-c", TRIGGER], env=server, capture_output=True, text=True, timeout=400)
    finally:
        stop(serving)
    assert "STATE COMPLETED" in result.stdout, result.stdout + result.stderr + (tmp_path / "serve.log").read_text()[-3000:]
    assert "ENTRYPOINT llara_data_flows.pipeline.pipeline None" in result.stdout
    assert "TIMEZONE America/New_York" in result.stdout
    keys = result.stdout.split("KEYS", 1)[1].split()
    assert {"llara-data-run", "llara-data-audit", "composition-samples-per-dataset-and-variant"} <= set(keys)
    assert (warehouse / "llara.duckdb").is_file() and list((warehouse / "audit").glob("*.rrd"))


def test_serve_needs_a_server_and_a_valid_schedule(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "PREFECT_API_URL"}
    result = subprocess.run([CLI, "serve", "--cron", "0 3 * * *"], env=env, capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 2 and "needs a Prefect server" in result.stderr
    bad = subprocess.run(
        [CLI, "serve", "--cron", "61 * * *"], env={**env, "PREFECT_API_URL": "http://127.0.0.1:9/api"},
        capture_output=True, text=True, cwd=tmp_path,
    )  # fmt: skip
    assert bad.returncode == 2 and "invalid cron schedule" in bad.stderr
    assert not (tmp_path / "warehouse").exists()
