"""The main Prefect flow: collect (or import, or what the warehouse holds) -> annotate ->
generate (one task per dataset) -> mix, with the audit made beside it -> publish -> report,
then the audit written. Thin orchestration: every task is one library call, and results
pass between tasks as paths and counts, never as images.

`llara-data run`, `collect`, `import`, `annotate` and `generate` are all this flow with a
different configuration (`RunConfig.source` and `.stage`), so each stage run alone keeps the
same per-unit incremental keys as a whole run. The `publish` step of DESIGN.md's command
line is this flow's last task, not a command of its own: a run's tables become visible when
it ends, never half-way.

No `from __future__ import annotations` here: Prefect validates a served run's parameters
against these hints at run time, and needs them as real types.
"""

import re
from dataclasses import replace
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

from llara_data import storage
from llara_data.config import RunConfig, Shard
from llara_data.datasets.registry import MAIN_DATASETS
from llara_data.importers import ImportSummary
from llara_data.stages.annotate import annotate_unit, discard_annotated
from llara_data.stages.audit import AuditRecording, make_audit
from llara_data.stages.collect import AnnotateAs, Collected, Collection, collect_shard
from llara_data.stages.generate import generate_unit
from llara_data.stages.imports import ImportUnit, import_unit, plan_imports, write_import_rejects
from llara_data.stages.mix import mix_unit
from llara_data.stages.publish import COMPLETED, FAILED, REJECTED, discard_attempt, publish_run
from llara_data.stages.summary import RunSummary
from llara_data.stages.units import Unit, Work
from llara_data.version import code_version
from llara_data.warehouse.holdings import annotated_parts, datasets_by_part, mcaps_by_part
from llara_data.warehouse.layout import audit_path
from llara_data.warehouse.manifest import new_attempt, writer_lock
from llara_data.warehouse.report import Section, composition
from llara_data_flows.progress import Stage
from llara_data_flows.workers import call, call_apart, worker_processes

T = TypeVar("T")
Annotated = tuple[dict[str, int], Work]  # a shard's annotation: rows per table, and its unit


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
def collect(shard: Shard, warehouse: str, config: RunConfig, attempt: str) -> Collected | State:
    collected = call(collect_shard, shard, warehouse, AnnotateAs(config.run_id, config.box_convention, attempt))
    return _unchanged(collected, sum(a.simulated for a in collected.attempts))


@task(name="import", cache_policy=NO_CACHE, task_run_name="import-{unit.key}")
def import_(unit: ImportUnit, warehouse: str, run_id: str) -> ImportSummary:
    return call(import_unit, unit, warehouse, run_id)


@task(name="annotate", cache_policy=NO_CACHE, task_run_name="annotate-{part}")
def annotate(mcap_paths: list[str], warehouse: str, part: str, config: RunConfig, attempt: str) -> Annotated | State:
    counts, work = call(annotate_unit, mcap_paths, warehouse, part, config.run_id, config.box_convention, attempt)
    return _unchanged((counts, work), work.done)


@task(name="generate", cache_policy=NO_CACHE, task_run_name="generate-{dataset}")
def generate(dataset: str, warehouse: str, keys: dict[str, str], config: RunConfig, attempt: str) -> tuple[int, Work] | State:
    samples, work = call(
        generate_unit, dataset, warehouse, keys, config.seed, config.run_id, config.templates_dir, attempt, config.subset
    )
    return _unchanged((samples, work), work.done)


@task(name="mix", cache_policy=NO_CACHE, task_run_name="mix")
def mix(warehouse: str, config: RunConfig, attempt: str, generated: dict[str, Unit]) -> tuple[dict[str, int], Work] | State:
    counts, work = mix_unit(warehouse, config.seed, config.run_id, attempt, generated)
    return _unchanged((counts, work), work.done)


@task(name="publish", cache_policy=NO_CACHE, task_run_name="publish-{status}")
def publish(
    warehouse: str,
    config: RunConfig,
    attempt: str,
    started_at: datetime,
    status: str,
    counts: dict[str, int],
    units: dict[str, Unit],
) -> str:
    return publish_run(warehouse, config, attempt, started_at, datetime.now(UTC), status, counts, units)


@task(name="report", cache_policy=NO_CACHE, task_run_name="report")
def report(warehouse: str) -> list[Section]:
    return composition(warehouse)


@task(name="audit", cache_policy=NO_CACHE, task_run_name="audit")
def audit(warehouse: str, episode_ids: list[str], config: RunConfig, attempt: str, workers: int) -> AuditRecording:
    out = audit_path(warehouse, config.run_id)
    options = {"episodes": config.audit_episodes, "seed": config.seed, "out": out, "candidates": episode_ids}
    return call_apart(workers, make_audit, warehouse, attempt=attempt, **options)


def command_of(config: RunConfig) -> str:
    """The command a configuration is: what the summary header and the artifacts name."""
    if config.source == "warehouse":
        return config.stage
    if config.source != "sim":
        return f"import {config.source}"
    return "run" if config.datasets else "collect"


def _flow_run_name() -> str:
    """e.g. "run-5e826456213119a7-0931": the command, the run id and the start time, so the
    runs of one configuration stay apart in the UI's list."""
    config = flow_run.parameters.get("config")
    if isinstance(config, dict):  # a served or deployed run gets its parameters as JSON
        config = RunConfig(**config)
    return f"{command_of(config).replace(' ', '-')}-{config.run_id}-{datetime.now(UTC):%H%M%S}"


@flow(name="llara-data", flow_run_name=_flow_run_name, log_prints=False)
def pipeline(config: RunConfig) -> RunSummary:
    """The whole run for one configuration; returns the summary the CLI prints.

    The run's tables become visible together when it publishes; a run that fails part-way
    publishes only its `runs` row, with status "failed", and raises RunFailed. An import
    with no usable input commits its rejects and a `runs` row with status "rejected".
    """
    logger = get_run_logger()
    if not config.code_version:  # a deployment's run (its parameters leave it out): the code that executes it
        config = replace(config, code_version=code_version())
    started_at = datetime.now(UTC)
    warehouse = storage.location(config.warehouse)
    summary = RunSummary(command=command_of(config), run_id=config.run_id, warehouse=warehouse)
    attempt = new_attempt()
    work = Work()
    made: PrefectFuture[AuditRecording] | None = None
    with writer_lock(warehouse):
        try:
            episode_ids, generated = _produce(config, warehouse, attempt, summary, work, logger)
            if config.audit_episodes and episode_ids:  # from the attempt's rows, on the core the mix leaves idle
                made = audit.submit(warehouse, episode_ids, config, attempt, _workers(config))
            if generated is not None:
                _mix(generated, config, warehouse, attempt, summary, work, logger)
            summary.skipped = work.skipped
            empty_import = config.source not in ("sim", "warehouse") and not summary.usable
            summary.status = REJECTED if empty_import else COMPLETED
            publish(warehouse, config, attempt, started_at, summary.status, _counts(summary), work.units)
        except Exception as exc:
            if made is not None:
                made.wait()  # its process reads the attempt's files: it ends before they are removed
            raise _failed(warehouse, config, attempt, started_at, summary) from exc
    try:
        if summary.status == COMPLETED and summary.samples:
            _report_artifacts(warehouse, config)
        if made is not None:
            _audit(made.result(), config, summary, logger)
    except Exception as exc:
        raise RunFailed(recorded=False, committed=True) from exc
    create_markdown_artifact(key="llara-data-run", markdown=summary.markdown(), description=f"llara-data {summary.command}")
    logger.info("\n".join(summary.lines()))
    return summary


def _workers(config: RunConfig) -> int:
    """The worker processes the run's stages use (one where a Dask cluster runs them)."""
    return config.workers if config.runner == "local" else 1


def _audit(made: AuditRecording, config: RunConfig, summary: RunSummary, logger) -> None:
    """Write the run's Rerun recording of a sample of its episodes, now that its tables are committed."""
    result = made.write()
    summary.recording, summary.audited = result.path, result.episode_ids
    create_markdown_artifact(key="llara-data-audit", markdown=result.markdown(), description="Rerun audit")
    found = len(summary.audited)
    text = None if found == config.audit_episodes else f"{found} episode{'s' * (found != 1)} (all there are)"
    Stage("audit", "episodes", config.audit_episodes, logger).finish(found, text)


def _failed(warehouse: str, config: RunConfig, attempt: str, started_at: datetime, summary: RunSummary) -> RunFailed:
    """Record the failure in `runs` if the warehouse still takes writes; either way remove
    what the attempt wrote, so nothing of it is left behind."""
    summary.status = FAILED
    try:
        publish_run(warehouse, config, attempt, started_at, datetime.now(UTC), FAILED, _counts(summary), {})
        return RunFailed(recorded=True)
    except Exception:
        discard_attempt(warehouse, attempt)
        return RunFailed(recorded=False)


def _counts(summary: RunSummary) -> dict[str, int]:
    """The run's counts as `runs.counts_json` keeps them."""
    counts = {
        "episodes": summary.episodes,
        "rejects": summary.rejects,
        "inputs": summary.inputs,
        "usable": summary.usable,
        "simulated": summary.simulated,
        "annotate_done": summary.annotated,
        "generate_done": summary.generated,
        "mix_done": summary.mixed,
        "skipped": summary.skipped,
        "mixture_rows": summary.mixtures,
    }
    return counts | {f"samples_{name}": n for name, n in summary.samples.items()}


def _produce(
    config: RunConfig, warehouse: str, attempt: str, summary: RunSummary, work: Work, logger
) -> tuple[list[str], Work | None]:
    """collect (or import, or the warehouse's parts) -> annotate -> generate, writing the
    attempt's files and skipping units whose inputs are unchanged. Returns the episode ids
    the run worked on (what its audit samples from), and the generate work when the run
    makes a training mixture of it.

    The worker processes live only as long as the stages that use them: they end before the
    mix, so the memory they hold from generating is not held while the mix, publish, report
    and audit run."""
    submitted: dict[str, Annotated | PrefectFuture[Annotated]] = {}
    generated = None
    with worker_processes(_workers(config)):
        if config.source == "sim":
            units, submitted = _collect(config, warehouse, attempt, summary, logger)
        elif config.source == "warehouse":
            units = mcaps_by_part(warehouse) if config.stage == "annotate" else {}
        else:
            units = _import(config, warehouse, attempt, summary, logger)
        if config.stage == "generate":
            keys = annotated_parts(warehouse)
            summary.episodes = sum(len(paths) for part, paths in mcaps_by_part(warehouse).items() if part in keys)
        else:
            keys = _annotate(units, config, warehouse, attempt, summary, work, logger, submitted)
        if keys and config.datasets:
            generated = _generate(keys, config, warehouse, attempt, summary, work, logger)
    mixes = generated is not None and any(name.split(":")[0] in MAIN_DATASETS for name in config.datasets)
    return [storage.basename(p).removesuffix(".mcap") for p in sum(units.values(), [])], generated if mixes else None


def _mix(generated: Work, config: RunConfig, warehouse: str, attempt: str, summary: RunSummary, work: Work, logger) -> None:
    """The training mixtures of the generated datasets."""
    mixed, mix_work = mix.submit(warehouse, config, attempt, generated.units).result()
    summary.mixtures, summary.mixed = sum(mixed.values()), mix_work.done
    work.add(mix_work)
    Stage("mix", "training mixtures", len(mixed), logger).finish(len(mixed))


def _annotate(
    units: dict[str, list[str]],
    config: RunConfig,
    warehouse: str,
    attempt: str,
    summary: RunSummary,
    work: Work,
    logger,
    submitted: dict[str, Annotated | PrefectFuture[Annotated]] | None = None,
) -> dict[str, str]:
    """Annotate every part that has MCAP files (those in `submitted` are made or under way
    already); part -> its annotate key."""
    parts = {part: paths for part, paths in units.items() if paths}
    if not parts:
        return {}
    progress = Stage("annotate", "episodes", sum(map(len, parts.values())), logger)
    submitted = submitted or {}
    futures = {
        part: submitted[part] if part in submitted else annotate.submit(paths, warehouse, part, config, attempt)
        for part, paths in parts.items()
    }
    keys, done = {}, 0
    for part, made in futures.items():
        counts, part_work = made.result() if isinstance(made, PrefectFuture) else made
        summary.episodes += counts.get("episodes", 0)
        summary.rejects += counts.get("rejects", 0)
        keys[part] = part_work.units[f"annotate/{part}"]["key"]
        summary.annotated += part_work.done
        work.add(part_work)
        done += len(parts[part])
        progress.update(done)
    progress.finish(summary.episodes)
    return keys


def _generate(
    keys: dict[str, str], config: RunConfig, warehouse: str, attempt: str, summary: RunSummary, work: Work, logger
) -> Work:
    """One task per dataset. Over a warehouse alone (`generate`), a dataset the warehouse
    already holds is redone over the parts it was made from, a new one over every part."""
    held = datasets_by_part(warehouse) if config.stage == "generate" else {}
    progress = Stage("generate", "datasets", len(config.datasets), logger)
    futures = {}
    for name in config.datasets:
        parts = held.get(name)
        wanted = {p: k for p, k in keys.items() if parts is None or p in parts}
        futures[name] = generate.submit(name, warehouse, wanted, config, attempt)
    generated = Work()
    for i, (name, future) in enumerate(futures.items(), 1):
        summary.samples[name], dataset_work = future.result()
        generated.add(dataset_work)
        progress.update(i)
    summary.generated = generated.done
    work.add(generated)
    progress.finish(len(summary.samples))
    return generated


def _collect(
    config: RunConfig, warehouse: str, attempt: str, summary: RunSummary, logger
) -> tuple[dict[str, list[str]], dict[str, Annotated | PrefectFuture[Annotated]]]:
    """Simulate in waves until each task has its solved episodes; MCAP paths by shard key,
    and each shard's annotation, made or under way: a shard is annotated as soon as its kept
    seeds are settled (`Collection.settled`), while later shards are still simulated.

    The collect task annotates what it simulates as it goes (`Collected.annotated`). That
    annotation stands when it covers the shard's settled seeds; otherwise (the shard got
    more seeds in a later wave, or nothing was simulated) it is discarded and an annotate
    task reads the shard's files.

    A wave's shards are handed out one per worker at a time, not all at once: tasks start
    in the order they are submitted, so an annotation waits behind at most one shard per
    worker rather than behind the whole wave."""
    collection = Collection.start(config)
    wanted = config.episodes_per_task * len(config.tasks)
    progress = Stage("collect", "episodes solved", wanted, logger)
    early: dict[str, tuple[list[str], Annotated]] = {}  # shard key -> the paths a collect task annotated
    submitted: dict[str, tuple[list[str], Annotated | PrefectFuture[Annotated]]] = {}
    running: dict[PrefectFuture[Collected], Shard] = {}
    try:
        while wave := collection.next_wave():
            queued = list(wave)
            while queued or running:
                while queued and len(running) < max(config.workers, 1):
                    shard = queued.pop(0)
                    running[collect.submit(shard, warehouse, config, attempt)] = shard
                future = next(as_completed(list(running)))
                done = running.pop(future)
                collected = future.result()
                collection.add(collected.attempts)
                progress.update(sum(a.success for task in config.tasks for a in collection.kept(task)))
                if collected.annotated is not None:
                    early[done.key] = [a.path for a in collected.attempts], collected.annotated
                for shard, paths in collection.settled(done.task):
                    if shard.key not in submitted:
                        submitted[shard.key] = paths, _annotation(shard.key, paths, early, warehouse, config, attempt)
    except BaseException:
        # the failed run discards its files: none may still be written after
        for made in [*running, *(made for _, made in submitted.values())]:
            if isinstance(made, PrefectFuture):
                made.wait()
        raise
    progress.finish()
    summary.simulated = sum(a.simulated for tried in collection.attempts.values() for a in tried.values())
    units = {shard.key: paths for shard, paths in collection.shards()}
    for key, (paths, _) in submitted.items():
        if units.get(key) != paths:  # settled means final: anything else is a bug, not a retry
            raise RuntimeError(f"shard {key} changed after it was annotated")
    return units, {key: made for key, (_, made) in submitted.items()}


def _annotation(
    part: str, paths: list[str], early: dict[str, tuple[list[str], Annotated]], warehouse: str, config: RunConfig, attempt: str
) -> Annotated | PrefectFuture[Annotated]:
    """A settled shard's annotation: the one its collect task made, if that covers exactly
    the shard's kept seeds, else an annotate task over its files."""
    made = early.pop(part, None)
    if made is not None and made[0] == paths:
        return made[1]
    if made is not None:
        discard_annotated(warehouse, part, attempt)
    return annotate.submit(paths, warehouse, part, config, attempt)


def _import(config: RunConfig, warehouse: str, attempt: str, summary: RunSummary, logger) -> dict[str, list[str]]:
    """Import every unit; MCAP paths by unit key, rejects written for the attempt."""
    units, rejects = plan_imports(config)
    futures = {import_.submit(unit, warehouse, config.run_id): unit for unit in units}
    paths: dict[str, list[str]] = {}
    progress = Stage("import", "units", len(units), logger)
    usable = 0
    for future in as_completed(list(futures)):
        result = future.result()
        paths[futures[future].key] = result.mcap_paths
        rejects += result.rejects
        usable += len(result.mcap_paths) + result.present
        progress.update(len(paths))
    summary.usable, summary.rejects = usable, len(rejects)
    summary.inputs = usable + len(rejects)
    progress.finish(text=f"{usable}/{summary.inputs} inputs usable")
    write_import_rejects(warehouse, config, rejects, attempt)
    return {unit.key: paths[unit.key] for unit in units}


def _report_artifacts(warehouse: str, config: RunConfig) -> None:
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
    (`llara_data_flows.workers`); or a Dask cluster (the one at `dask_address`, else a local one of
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
