"""The main Prefect flow: a run's plan (`llara_data.stages.plan.Plan`), then its stages in
that order: find the episodes (collect, import, or what the warehouse holds) -> annotate ->
generate (one task per dataset) -> mix, with the audit made beside it -> publish -> report,
then the audit written. Thin orchestration: every task is one library call, each stage
returns a typed result (`llara_data.stages.results`) that the next one takes, the summary is
merged from those results at the end, and results pass between tasks as paths and counts,
never as images.

`llara-data run`, `collect`, `import`, `annotate` and `generate` are all this flow with a
different configuration, so each stage run alone keeps the same per-unit incremental keys
as a whole run. The `publish` step of DESIGN.md's command line is this flow's last task,
not a command of its own: a run's tables become visible when it ends, never half-way.

No `from __future__ import annotations` here: Prefect validates a served run's parameters
against these hints at run time, and needs them as real types.
"""

import re
from datetime import UTC, datetime
from decimal import Decimal
from typing import TypeVar

from prefect import flow, get_run_logger, task
from prefect.artifacts import create_markdown_artifact, create_table_artifact
from prefect.cache_policies import NO_CACHE
from prefect.futures import PrefectFuture, as_completed
from prefect.runtime import flow_run
from prefect.states import Completed, State
from prefect.task_runners import TaskRunner, ThreadPoolTaskRunner

from llara_data.config import RunConfig
from llara_data.importers import ImportSummary
from llara_data.stages.annotate import annotate_unit
from llara_data.stages.audit import AuditRecording, AuditResult, make_audit
from llara_data.stages.collect import AnnotateAs, ShardCollected, collect_shard
from llara_data.stages.generate import generate_unit
from llara_data.stages.imports import ImportUnit, import_unit, plan_imports, write_import_rejects
from llara_data.stages.mix import mix_unit
from llara_data.stages.plan import IMPORT, SIMULATOR, WAREHOUSE, Plan
from llara_data.stages.publish import publish_run
from llara_data.stages.results import Annotated, Found, Generated, Mixed, units_of
from llara_data.stages.summary import COMPLETED, RunSummary
from llara_data.stages.units import Unit, Work
from llara_data.stages.waves import PartAnnotation, Shard, collect_in_waves
from llara_data.warehouse.attempt import Attempt
from llara_data.warehouse.holdings import mcaps_by_part
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import writer_lock
from llara_data.warehouse.report import Section, composition
from llara_data.workers import call, call_apart, worker_processes
from llara_data_flows.progress import Stage

T = TypeVar("T")


class RunFailed(RuntimeError):
    """The run stopped on an error (its `__cause__`); `recorded` says whether its `failed`
    row made it into `runs` (it cannot when the disk is full); `committed` that the error
    came after the run's tables were committed (in its report or audit)."""

    def __init__(self, recorded: bool, committed: bool = False) -> None:
        super().__init__("run failed")
        self.recorded, self.committed = recorded, committed


def _unchanged(result: T, work_done: int) -> T | State:
    """A task's result, in a state named "Unchanged" when it skipped all its work: a re-run
    that did nothing looks different from one that did in the Prefect UI."""
    if work_done:
        return result
    return Completed(name="Unchanged", data=result, message="inputs and code unchanged: kept the last commit's output")


@task(name="collect", cache_policy=NO_CACHE, task_run_name="collect-{shard.key}")
def collect(shard: Shard, attempt: Attempt, config: RunConfig) -> ShardCollected | State:
    collected = call(collect_shard, shard, attempt, AnnotateAs(config.run_id, config.box_convention))
    return _unchanged(collected, sum(a.simulated for a in collected.attempts))


@task(name="import", cache_policy=NO_CACHE, task_run_name="import-{unit.key}")
def import_(unit: ImportUnit, warehouse: Warehouse, run_id: str) -> ImportSummary:
    return call(import_unit, unit, warehouse, run_id)


@task(name="annotate", cache_policy=NO_CACHE, task_run_name="annotate-{part}")
def annotate(mcap_paths: list[str], attempt: Attempt, part: str, config: RunConfig) -> PartAnnotation | State:
    counts, work = call(annotate_unit, mcap_paths, attempt, part, config.run_id, config.box_convention)
    return _unchanged((counts, work), work.done)


@task(name="generate", cache_policy=NO_CACHE, task_run_name="generate-{dataset}")
def generate(dataset: str, attempt: Attempt, keys: dict[str, str], config: RunConfig) -> tuple[int, Work] | State:
    options = {"seed": config.seed, "run_id": config.run_id, "templates_dir": config.templates_dir, "subset": config.subset}
    samples, work = call(generate_unit, dataset, attempt, keys, **options)
    return _unchanged((samples, work), work.done)


@task(name="mix", cache_policy=NO_CACHE, task_run_name="mix")
def mix(attempt: Attempt, config: RunConfig, generated: dict[str, Unit]) -> tuple[dict[str, int], Work] | State:
    counts, work = mix_unit(attempt, config.seed, config.run_id, generated)
    return _unchanged((counts, work), work.done)


@task(name="publish", cache_policy=NO_CACHE, task_run_name="publish-{summary.status}")
def publish(attempt: Attempt, config: RunConfig, started_at: datetime, summary: RunSummary, units: dict[str, Unit]) -> str:
    return publish_run(attempt, config, started_at, datetime.now(UTC), summary, units)


@task(name="report", cache_policy=NO_CACHE, task_run_name="report")
def report(warehouse: Warehouse) -> list[Section]:
    return composition(warehouse)


@task(name="audit", cache_policy=NO_CACHE, task_run_name="audit")
def audit(attempt: Attempt, episode_ids: list[str], config: RunConfig, workers: int) -> AuditRecording:
    out = attempt.warehouse.audit_path(config.run_id)
    options = {"episodes": config.audit_episodes, "seed": config.seed, "out": out, "candidates": episode_ids}
    return call_apart(workers, make_audit, attempt, **options)


def _flow_run_name() -> str:
    """e.g. "run-5e826456213119a7-0931": the command, the run id and the start time, so the
    runs of one configuration stay apart in the UI's list."""
    config = flow_run.parameters.get("config")
    if isinstance(config, dict):  # a served or deployed run gets its parameters as JSON
        config = RunConfig(**config)
    return f"{Plan.of(config).command.replace(' ', '-')}-{config.run_id}-{datetime.now(UTC):%H%M%S}"


@flow(name="llara-data", flow_run_name=_flow_run_name, log_prints=False)
def pipeline(config: RunConfig) -> RunSummary:
    """The whole run for one configuration, in its plan's order; returns the summary the CLI prints.

    The tables become visible together when the run publishes; a run that fails part-way
    publishes only its `runs` row, with status "failed", and raises RunFailed. The worker
    processes end before the mix: the memory they hold is not held while the rest runs.
    """
    plan = Plan.of(config.with_code_version())  # a deployment's run records the code that executes it
    warehouse, started_at = Warehouse.at(plan.config.warehouse), datetime.now(UTC)
    found = annotated = generated = mixed = made = None  # each stage's result, as it comes
    with writer_lock(warehouse):
        attempt = Attempt.new(warehouse)
        try:
            with worker_processes(plan.workers):
                found = find_episodes(plan, attempt)
                annotated = annotate_episodes(plan, attempt, found)
                generated = generate_datasets(plan, attempt, annotated)
            made = start_audit(plan, attempt, found)  # from the attempt's rows, on the core the mix leaves idle
            mixed = mix_datasets(plan, attempt, generated)
            summary = RunSummary.of(plan, warehouse, found, annotated, generated, mixed)
            publish(attempt, plan.config, started_at, summary, units_of(annotated, generated, mixed))
        except Exception as exc:
            if made is not None:
                made.wait()  # its process reads the attempt's files: it ends before they are removed
            done = RunSummary.of(plan, warehouse, found, annotated, generated, mixed)
            raise _failed(attempt, plan, started_at, done) from exc
    try:
        return finish(plan, warehouse, summary, made)
    except Exception as exc:
        raise RunFailed(recorded=False, committed=True) from exc


def find_episodes(plan: Plan, attempt: Attempt) -> Found:
    """The episodes the plan works on: simulated in waves, imported, or the MCAP files the
    warehouse holds (none, for a run that takes the warehouse's annotations as they are)."""
    if plan.episodes == SIMULATOR:
        return _collect(plan, attempt)
    if plan.episodes == IMPORT:
        return _import(plan, attempt)
    return Found(mcaps_by_part(attempt.warehouse)) if plan.episodes == WAREHOUSE else Found()


class _Waves:
    """The collect schedule's runner (`stages.waves.WaveRunner`): each shard a collect task,
    each settled shard an annotate task."""

    def __init__(self, plan: Plan, attempt: Attempt, progress: Stage) -> None:
        self.config, self.attempt, self.stage = plan.config, attempt, progress

    def collect(self, shard: Shard) -> PrefectFuture:
        return collect.submit(shard, self.attempt, self.config)

    def annotate(self, part: str, paths: list[str]) -> PrefectFuture:
        return annotate.submit(paths, self.attempt, part, self.config)

    def first_done(self, running: list[PrefectFuture]) -> PrefectFuture:
        return next(as_completed(running))

    def progress(self, solved: int) -> None:
        self.stage.update(solved)


def _collect(plan: Plan, attempt: Attempt) -> Found:
    """Simulate until each task has its solved episodes, each shard annotated once settled."""
    progress = Stage("collect", "episodes solved", plan.config.episodes_per_task * len(plan.config.tasks), get_run_logger())
    found = collect_in_waves(plan.config, attempt, _Waves(plan, attempt, progress))
    progress.finish()
    return found


def _import(plan: Plan, attempt: Attempt) -> Found:
    """Import every unit; MCAP paths by unit key, rejects written for the attempt."""
    units, rejects = plan_imports(plan.config)
    futures = {import_.submit(unit, attempt.warehouse, plan.config.run_id): unit for unit in units}
    paths: dict[str, list[str]] = {}
    progress = Stage("import", "units", len(units), get_run_logger())
    usable = 0
    for future in as_completed(list(futures)):
        result = future.result()
        paths[futures[future].key] = result.mcap_paths
        rejects += result.rejects
        usable += len(result.mcap_paths) + result.present
        progress.update(len(paths))
    progress.finish(text=f"{usable}/{usable + len(rejects)} inputs usable")
    write_import_rejects(attempt, plan.config, rejects)
    parts = {unit.key: paths[unit.key] for unit in units}
    return Found(parts, inputs=usable + len(rejects), usable=usable, rejects=len(rejects))


def annotate_episodes(plan: Plan, attempt: Attempt, found: Found) -> Annotated:
    """Annotate every part that has MCAP files (those collect annotated are made or under
    way already), or take the warehouse's annotations as they are."""
    if not plan.annotates:
        return Annotated.held(attempt.warehouse)
    parts = {part: paths for part, paths in found.parts.items() if paths}
    if not parts:
        return Annotated({})
    progress = Stage("annotate", "episodes", sum(map(len, parts.values())), get_run_logger())
    made = {
        part: found.annotations[part] if part in found.annotations else annotate.submit(paths, attempt, part, plan.config)
        for part, paths in parts.items()
    }
    keys, episodes, rejects, work, done = {}, 0, 0, Work(), 0
    for part, handle in made.items():
        counts, part_work = handle.result()
        episodes += counts.get("episodes", 0)
        rejects += counts.get("rejects", 0)
        keys[part] = part_work.units[f"annotate/{part}"]["key"]
        work.add(part_work)
        done += len(parts[part])
        progress.update(done)
    progress.finish(episodes)
    return Annotated(keys, episodes, rejects, work)


def generate_datasets(plan: Plan, attempt: Attempt, annotated: Annotated) -> Generated | None:
    """One task per dataset, over the parts the plan says (None when there is nothing to generate)."""
    if not (annotated.keys and plan.datasets):
        return None
    progress = Stage("generate", "datasets", len(plan.datasets), get_run_logger())
    futures = {
        name: generate.submit(name, attempt, keys, plan.config)
        for name, keys in plan.parts_to_generate(attempt.warehouse, annotated.keys).items()
    }
    samples, work = {}, Work()
    for i, (name, future) in enumerate(futures.items(), 1):
        samples[name], dataset_work = future.result()
        work.add(dataset_work)
        progress.update(i)
    progress.finish(len(samples))
    return Generated(samples, work)


def start_audit(plan: Plan, attempt: Attempt, found: Found) -> PrefectFuture[AuditRecording] | None:
    """The run's audit, made from its uncommitted rows in a process of its own, if it has one."""
    ids = found.episode_ids
    return audit.submit(attempt, ids, plan.config, plan.workers) if plan.audit and ids else None


def mix_datasets(plan: Plan, attempt: Attempt, generated: Generated | None) -> Mixed | None:
    """The training mixtures of the generated datasets, when a main one is among them."""
    if generated is None or not plan.mixes:
        return None
    counts, work = mix.submit(attempt, plan.config, generated.work.units).result()
    Stage("mix", "training mixtures", len(counts), get_run_logger()).finish(len(counts))
    return Mixed(counts, work)


def finish(plan: Plan, warehouse: Warehouse, summary: RunSummary, made: PrefectFuture[AuditRecording] | None) -> RunSummary:
    """After the commit: the report's artifacts, the audit written, the run's summary artifact."""
    logger = get_run_logger()
    if summary.status == COMPLETED and summary.samples:
        _report_artifacts(warehouse, plan.config)
    if made is not None:
        summary = summary.audited_by(_audit(made.result(), plan.config, logger))
    create_markdown_artifact(key="llara-data-run", markdown=summary.markdown(), description=f"llara-data {summary.command}")
    logger.info("\n".join(summary.lines()))
    return summary


def _audit(made: AuditRecording, config: RunConfig, logger) -> AuditResult:
    """Write the run's Rerun recording of a sample of its episodes, now that its tables are committed."""
    result = made.write()
    create_markdown_artifact(key="llara-data-audit", markdown=result.markdown(), description="Rerun audit")
    found = len(result.episode_ids)
    text = None if found == config.audit_episodes else f"{found} episode{'s' * (found != 1)} (all there are)"
    Stage("audit", "episodes", config.audit_episodes, logger).finish(found, text)
    return result


def _failed(attempt: Attempt, plan: Plan, started_at: datetime, summary: RunSummary) -> RunFailed:
    """Record the failure in `runs` if the warehouse still takes writes; either way remove
    what the attempt wrote, so nothing of it is left behind."""
    try:
        publish_run(attempt, plan.config, started_at, datetime.now(UTC), summary.failed(), {})
        return RunFailed(recorded=True)
    except Exception:
        attempt.discard()
        return RunFailed(recorded=False)


def _report_artifacts(warehouse: Warehouse, config: RunConfig) -> None:
    """The composition report as table artifacts, numbers kept as numbers."""
    for section in report(warehouse):
        key = "composition-" + re.sub(r"[^a-z0-9]+", "-", section.title).strip("-")
        rows = [{c: _cell(v) for c, v in zip(section.columns, row, strict=True)} for row in section.rows]
        create_table_artifact(key=key, table=rows, description=f"llara-data run {config.run_id}: {section.title}")


def _cell(value: object) -> object:
    """A table-artifact cell: numbers as JSON numbers, text with markdown's `*` escaped (the
    UI renders cells as markdown, where `inbc+A*` would lose its star)."""
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, int | float):
        return value
    if isinstance(value, Decimal):  # DuckDB's averages and ratios
        return float(value)
    return str(value).replace("*", "\\*")


def task_runner(config: RunConfig) -> TaskRunner:
    """Locally, `workers` threads, whose tasks hand their work to as many processes
    (`llara_data.workers`); or a Dask cluster (the one at `dask_address`, else a local one of
    `workers` single-threaded processes)."""
    if config.runner == "dask":
        from prefect_dask import DaskTaskRunner

        if config.dask_address:
            return DaskTaskRunner(address=config.dask_address)
        return DaskTaskRunner(cluster_kwargs={"n_workers": config.workers, "threads_per_worker": 1, "processes": True})
    return ThreadPoolTaskRunner(max_workers=config.workers)


def run_pipeline(config: RunConfig) -> RunSummary:
    """Run the flow on the configured task runner (the embedded server starts itself)."""
    return pipeline.with_options(task_runner=task_runner(config))(config)
