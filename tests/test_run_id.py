"""Run ids: derived from what decides the rows, and stable. Every row carries its run's id,
so an id may not change for a configuration whose rows do not: not with the number of
workers, and not when a dataset is added that the configuration did not ask for."""

from __future__ import annotations

from dataclasses import replace

import pytest

from llara_data.config import RunConfig
from llara_data.datasets import registry
from tests.conftest import registered_dataset
from tests.test_toy_dataset import SPEC as TOY_SPEC

# Computed by the code of f8c9f05 (main before datasets declared their mixtures and dialects).
PINNED = {
    "b714651806ec676d": RunConfig(),  # the README's default run
    "a552234a2c662632": RunConfig(tasks=("all",), episodes_per_task=3),
    "f4660ec43c9f420d": RunConfig(datasets=("inbc", "loc")),
    "b677773a1ae0c11f": RunConfig(datasets=()),  # collect
    "e6eb169b46503d36": RunConfig(datasets=("inbc:no-history", "rt2:d")),
    "8ecc5ace504ca730": RunConfig(subset="8k", seed=3),
    "b570b28d5b10edc5": RunConfig(source="warehouse", stage="generate", tasks=()),
}


def _imports() -> dict[str, RunConfig]:
    """Import configurations with their source's default datasets, as the command line makes them."""
    return {
        "c1e2c9b1b6f6ca49": RunConfig(source="vima", tasks=(), inputs=("/data/vima",), datasets=registry.import_defaults("vima")),
        "2a0e592797c91204": RunConfig(
            source="coco", tasks=(), inputs=("/data/coco.json",), images="/data/img", datasets=registry.import_defaults("coco")
        ),
    }


@pytest.mark.parametrize(("run_id", "config"), [*PINNED.items(), *_imports().items()])
def test_run_ids_are_those_the_rows_already_carry(run_id: str, config: RunConfig) -> None:
    assert config.run_id == run_id


def test_the_run_id_ignores_where_and_how_fast_a_run_goes() -> None:
    config = RunConfig()
    for how in ({"workers": 1}, {"workers": 16}, {"warehouse": "s3://b/w"}, {"runner": "dask"}, {"audit_episodes": 0}):
        assert config.replace(**how).run_id == config.run_id, how
    assert config.replace(seed=1).run_id != config.run_id


def test_a_dataset_that_joins_the_defaults_leaves_the_ids_of_configurations_that_did_not_ask_for_it() -> None:
    joins = replace(TOY_SPEC, sources=("sim", "vima"))  # a new default dataset of simulated and VIMA runs
    with registered_dataset(joins):
        defaults = registry.import_defaults("sim")
        assert joins.name in defaults and joins.name in registry.import_defaults("vima")
        assert RunConfig(datasets=defaults).run_id == "b714651806ec676d"
        assert RunConfig().replace(datasets=defaults, tasks=("all",), episodes_per_task=3).run_id == "a552234a2c662632"
        for run_id, config in _imports().items():
            assert config.run_id == run_id
        assert RunConfig(datasets=("inbc", "loc")).run_id == "f4660ec43c9f420d"
        asked = RunConfig(datasets=("inbc", "loc", joins.name))
        assert asked.run_id != "f4660ec43c9f420d"  # asked for: its rows differ, and so does its id
