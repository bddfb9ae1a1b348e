"""The main Prefect flow: collect -> annotate -> generate (one task per dataset) -> publish
-> audit. Thin orchestration: every task is one library call, and results pass between
tasks as paths and counts, never as images.

No `from __future__ import annotations` here: Prefect validates a served run's parameters
against these hints at run time, and needs them as real types.
"""

import re
from datetime import UTC, datetime
from typing import Any

from prefect import flow, task
from prefect.artifacts import create_markdown_artifact, create_table_artifact
from prefect.cache_policies import NO_CACHE
from prefect.futures import as_completed
from prefect.task_runners import TaskRunner, ThreadPoolTaskRunner

from flows.workers import call, worker_processes
from llara_data import storage
from llara_data.config import RunConfig, Shard
from llara_data.datasets.registry import MAIN_DATASETS
from llara_data.importers import ImportSummary
from llara_data.stages.annotate import annotate_unit
from llara_data.stages.audit import AuditResult, audit_warehouse
from llara_data.stages.collect import Attempt, Collection, collect_shard
from llara_data.stages.generate import generate_unit
from llara_data.stages.imports import ImportUnit, import_unit, plan_imports
from llara_data.stages.mix import mix_unit
from llara_data.stages.publish import COMPLETED, FAILED, publish_run
from llara_data.stages.units import Unit, Work
from llara_data.warehouse.layout import audit_path
from llara_data.warehouse.manifest import new_attempt, writer_lock
from llara_data.warehouse.parquet import write_rows
from llara_data.warehouse.report import Section, composition


@task(name="collect", cache_policy=NO_CACHE, task_run_name="collect-{shard.key}")
def collect(shard: Shard, warehouse: str) -> list[Attempt]:
    return call(collect_shard, shard, warehouse)


@task(name="import", cache_policy=NO_CACHE, task_run_name="import-{unit.key}")
def import_(unit: ImportUnit, warehouse: str, run_id: str) -> ImportSummary:
    return call(import_unit, unit, warehouse, run_id)


@task(name="annotate", cache_policy=NO_CACHE, task_run_name="annotate-{part}")
def annotate(mcap_paths: list[str], warehouse: str, part: str, config: RunConfig, attempt: str) -> tuple[dict[str, int], Work]:
    return call(annotate_unit, mcap_paths, warehouse, part, config.run_id, config.box_convention, attempt, config.code_version)


@task(name="generate", cache_policy=NO_CACHE, task_run_name="generate-{dataset}")
def generate(dataset: str, warehouse: str, keys: dict[str, str], config: RunConfig, attempt: str) -> tuple[int, Work]:
    return call(
        generate_unit, dataset, warehouse, keys, config.seed, config.run_id, config.templates_dir, attempt, config.code_version
    )


@task(name="mix", cache_policy=NO_CACHE)
def mix(warehouse: str, config: RunConfig, attempt: str, generated: dict[str, Unit]) -> tuple[dict[str, int], Work]:
    return mix_unit(warehouse, config.seed, config.run_id, attempt, config.code_version, generated)


@task(name="publish", cache_policy=NO_CACHE)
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


@task(name="report", cache_policy=NO_CACHE)
def report(warehouse: str) -> list[Section]:
    return composition(warehouse)


@task(name="audit", cache_policy=NO_CACHE)
def audit(warehouse: str, episode_ids: list[str], n: int, seed: int, out: str) -> AuditResult:
    return audit_warehouse(warehouse, episodes=n, seed=seed, out=out, candidates=episode_ids)


def _progress(stage: str, done: int, total: int, unit: str) -> None:
    print(f"  {stage:<9} {done}/{total} {unit}", flush=True)


@flow(name="llara-data", log_prints=False)
def pipeline(config: RunConfig) -> dict[str, Any]:
    """The whole run for one configuration; returns the summary the CLI prints.

    The run's tables become visible together when it publishes; a run that fails part-way
    publishes only its `runs` row, with status "failed".
    """
    started_at = datetime.now(UTC)
    warehouse = storage.location(config.warehouse)
    attempt = new_attempt()
    counts: dict[str, int] = {}
    work = Work()
    with writer_lock(warehouse), worker_processes(config.workers if config.runner == "local" else 1):
        try:
            episode_ids, samples = _produce(config, warehouse, attempt, counts, work)
        except Exception:
            publish(warehouse, config, attempt, started_at, FAILED, counts, {})
            raise
        publish(warehouse, config, attempt, started_at, COMPLETED, counts, work.units)
    for section in report(warehouse):
        key = "composition-" + re.sub(r"[^a-z0-9]+", "-", section.title).strip("-")
        rows = [dict(zip(section.columns, map(str, row), strict=True)) for row in section.rows]
        create_table_artifact(key=key, table=rows, description=f"llara-data run {config.run_id}: {section.title}")
    recording, audited = None, []
    if config.audit_episodes:
        result = audit(warehouse, episode_ids, config.audit_episodes, config.seed, audit_path(warehouse, config.run_id))
        recording, audited = result.path, result.episode_ids
        create_markdown_artifact(key="llara-data-audit", markdown=result.markdown(), description="Rerun audit")
        _progress("audit", len(audited), config.audit_episodes, "episodes")
    summary = {
        "run_id": config.run_id,
        "warehouse": warehouse,
        "episodes": counts.get("episodes", 0),
        "rejects": counts.get("rejects", 0) + counts.get("import_rejects", 0),
        "samples": samples,
        "recording": recording,
        "audited": audited,
        "work": {
            "simulated": counts.get("simulated", 0),
            "annotated": counts.get("annotate_done", 0),
            "generated": counts.get("generate_done", 0),
            "mixed": counts.get("mix_done", 0),
            "skipped": work.skipped,
        },
    }
    create_markdown_artifact(key="llara-data-run", markdown=_summary_markdown(summary), description="llara-data run")
    return summary


def _produce(
    config: RunConfig, warehouse: str, attempt: str, counts: dict[str, int], work: Work
) -> tuple[list[str], dict[str, int]]:
    """collect (or import) -> annotate -> generate -> mix, writing the attempt's files and
    skipping units whose inputs are unchanged; `counts` and `work` fill in as stages
    finish. Returns the run's episode ids and the samples per dataset."""
    units = _collect(config, warehouse, counts) if config.source == "sim" else _import(config, warehouse, attempt, counts)
    annotated = {p: annotate.submit(paths, warehouse, p, config, attempt) for p, paths in units.items()}
    keys = {}
    for part, future in annotated.items():
        part_counts, part_work = future.result()
        for table, n in part_counts.items():
            counts[table] = counts.get(table, 0) + n
        keys[part] = part_work.units[f"annotate/{part}"]["key"]
        counts["annotate_done"] = counts.get("annotate_done", 0) + part_work.done
        work.add(part_work)
    _progress("annotate", counts.get("episodes", 0), sum(map(len, units.values())), "episodes")
    generated = {name: generate.submit(name, warehouse, keys, config, attempt) for name in config.datasets}
    samples, generate_work = {}, Work()
    for name, future in generated.items():
        samples[name], dataset_work = future.result()
        generate_work.add(dataset_work)
    counts.update({f"samples_{name}": n for name, n in samples.items()})
    counts["generate_done"] = generate_work.done
    work.add(generate_work)
    _progress("generate", len(samples), len(config.datasets), "datasets")
    if any(name in MAIN_DATASETS for name in config.datasets):
        mixed, mix_work = mix(warehouse, config, attempt, generate_work.units)
        counts["mixture_rows"], counts["mix_done"] = sum(mixed.values()), mix_work.done
        work.add(mix_work)
        _progress("mix", len(mixed), len(mixed), "training mixtures")
    return [storage.basename(p).removesuffix(".mcap") for p in sum(units.values(), [])], samples


def _collect(config: RunConfig, warehouse: str, counts: dict[str, int]) -> dict[str, list[str]]:
    """Simulate in waves until each task has its solved episodes; MCAP paths by shard key."""
    collection = Collection.start(config)
    wanted = config.episodes_per_task * len(config.tasks)
    while wave := collection.next_wave():
        futures = [collect.submit(shard, warehouse) for shard in wave]
        for future in as_completed(futures):
            collection.add(future.result())
            solved = sum(a.success for task in config.tasks for a in collection.kept(task))
            _progress("collect", solved, wanted, "episodes solved")
    counts["simulated"] = sum(a.simulated for tried in collection.attempts.values() for a in tried.values())
    return {shard.key: paths for shard, paths in collection.shards()}


def _import(config: RunConfig, warehouse: str, attempt: str, counts: dict[str, int]) -> dict[str, list[str]]:
    """Import every unit; MCAP paths by unit key, rejects written for the attempt."""
    units, rejects = plan_imports(config)
    futures = {import_.submit(unit, warehouse, config.run_id): unit for unit in units}
    paths: dict[str, list[str]] = {}
    for future in as_completed(list(futures)):
        summary = future.result()
        paths[futures[future].key] = summary.mcap_paths
        rejects += summary.rejects
        _progress("import", sum(map(len, paths.values())), sum(len(u.vima) for u in units) or 1, "inputs")
    write_rows(warehouse, "rejects", rejects, "import", attempt)
    counts["import_rejects"] = len(rejects)
    return {unit.key: paths[unit.key] for unit in units}


def _summary_markdown(summary: dict[str, Any]) -> str:
    lines = [f"# llara-data run `{summary['run_id']}`", "", "| dataset | samples |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in summary["samples"].items()]
    lines += ["", f"Warehouse: `{summary['warehouse']}`", f"Audit recording: `{summary['recording']}`"]
    return "\n".join(lines)


def task_runner(config: RunConfig) -> TaskRunner:
    """Locally, `workers` threads, whose tasks hand their work to as many processes
    (`flows.workers`); or a Dask cluster (the one at `dask_address`, else a local one of
    `workers` single-threaded processes)."""
    if config.runner == "dask":
        from prefect_dask import DaskTaskRunner

        if config.dask_address:
            return DaskTaskRunner(address=config.dask_address)
        return DaskTaskRunner(cluster_kwargs={"n_workers": config.workers, "threads_per_worker": 1, "processes": True})
    return ThreadPoolTaskRunner(max_workers=config.workers)


def run_pipeline(config: RunConfig) -> dict[str, Any]:
    """Run the flow on the configured task runner (the embedded server starts itself)."""
    return pipeline.with_options(task_runner=task_runner(config))(config)
