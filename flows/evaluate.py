"""The evaluation flow: one task per task x partition, then one that commits the results,
and the success table as Prefect artifacts. Thin orchestration over `llara_data.policy`;
with several workers, the units run in the run's worker processes (`llara_data.workers`: the
simulator holds the GIL).

A policy that cannot answer at all is the user's to fix, not a crash: its unit returns the
error instead of raising (Prefect would log a traceback), nothing is committed, and
`run_evaluation` raises it as a PolicyError once the flow is over."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime

from prefect import flow, task
from prefect.artifacts import create_markdown_artifact, create_table_artifact
from prefect.cache_policies import NO_CACHE
from prefect.futures import as_completed
from prefect.task_runners import ThreadPoolTaskRunner

from llara_data.policy.evaluation import EvalConfig, EvalReport, finish, run_unit, unit_line
from llara_data.policy.interface import PolicyError
from llara_data.policy.loop import EpisodeResult
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import writer_lock
from llara_data.workers import call, worker_processes


@dataclass(frozen=True)
class Unanswered:
    """A unit whose policy could not answer."""

    message: str


@task(name="evaluate", cache_policy=NO_CACHE, task_run_name="eval-{task_name}-{partition}")
def evaluate_unit(config: EvalConfig, task_name: str, partition: str) -> list[EpisodeResult] | Unanswered:
    try:
        return call(run_unit, config, task_name, partition)
    except PolicyError as exc:
        return Unanswered(str(exc))


@task(name="commit-results", cache_policy=NO_CACHE)
def commit_results(config: EvalConfig, results: list[EpisodeResult], started: datetime) -> EvalReport:
    return finish(config, results, started)


@flow(name="llara-data-eval", log_prints=False)
def evaluation(config: EvalConfig) -> EvalReport | Unanswered:
    """Evaluate a validated configuration; its rows become visible together at the end."""
    started = datetime.now(UTC)
    with writer_lock(Warehouse.at(config.warehouse)), worker_processes(config.workers):
        futures = {evaluate_unit.submit(config, t, p): (t, p) for t, p in config.units()}
        for future in as_completed(list(futures)):
            if not isinstance(unit := future.result(), Unanswered):
                print(unit_line(*futures[future], unit), flush=True)
        units = [future.result() for future in futures]
        failed = [u for u in units if isinstance(u, Unanswered)]
        if failed:
            return failed[0]
        report = commit_results(config, [r for unit in units for r in unit], started)
    rows = [dict(zip(report.table.rows()[0], row, strict=True)) for row in report.table.rows()[1:]]
    create_table_artifact(key="llara-data-eval-success", table=rows, description=f"llara-data eval {report.run_id}")
    create_markdown_artifact(key="llara-data-eval", markdown=report.markdown(), description="llara-data eval")
    return report


def run_evaluation(config: EvalConfig) -> EvalReport:
    """Run the flow (the embedded Prefect server starts itself); PolicyError when the policy
    could not answer."""
    outcome = evaluation.with_options(task_runner=ThreadPoolTaskRunner(max_workers=config.workers))(config)
    if isinstance(outcome, Unanswered):
        raise PolicyError(outcome.message)
    return outcome
