"""`RunConfig` is one pydantic schema for the command line, files and Prefect's parameters,
and its run id is the one every configuration had before it was: the run id is in every
row's `run_id` and in the units' keys, so a configuration that changed it would redo its
work and write its rows anew. The ids below were computed by the dataclass `RunConfig` of
commit f8c9f05 (and its `validate`), from the same settings."""

from __future__ import annotations

import json

import pytest

from llara_data.config import DEFAULT_DATASETS, ConfigError, RunConfig, validate
from llara_data.datasets.registry import GENERATORS
from llara_data.tasks import TASKS

KNOWN_TASKS = {name: cls.levels for name, cls in TASKS.items()}
RUN_IDS = [
    ({}, "b714651806ec676d"),
    ({"tasks": ("all",), "episodes_per_task": 3}, "11b7c42057511421"),
    ({"seed": 5}, "2c805a732e6a1824"),
    ({"subset": "8k"}, "5191e78e076e69c1"),
    ({"subset": "0.8k", "seed": 2}, "5f9a6405a7ea0ef0"),
    ({"partition": "L4", "tasks": ("all",)}, "beef166bfafaa9f5"),
    ({"datasets": ("inbc", "loc", "inbc:no-history", "rt2:d")}, "7d676390f0c5e217"),
    ({"workers": 1, "audit_episodes": 0, "warehouse": "/elsewhere"}, "b714651806ec676d"),  # how, not what
    ({"tasks": "rotate, rotate, visual_manipulation"}, "122c1dfdf711feb8"),
    ({"tasks": ("rotate",), "datasets": (), "audit_episodes": 0}, "d7613ce2537877bf"),
    ({"tasks": ("rotate",), "subset": "80k", "box_convention": "exact", "seed": 1}, "db5e62f750ed9c13"),
    ({"source": "warehouse", "stage": "annotate", "datasets": (), "audit_episodes": 0}, "6b7e906e6f6705f4"),
    ({"source": "warehouse", "stage": "generate", "datasets": ("inbc", "loc"), "audit_episodes": 0}, "61e70e6d5620f760"),
]


@pytest.mark.parametrize(("settings", "run_id"), RUN_IDS)
def test_every_configuration_keeps_its_run_id(settings: dict, run_id: str) -> None:
    config = validate(RunConfig.from_settings(settings), KNOWN_TASKS, sorted(GENERATORS))
    assert config.run_id == run_id
    assert config.with_code_version().run_id == run_id  # the code version is how, not what


def test_a_served_runs_json_parameters_make_the_same_configuration() -> None:
    """Prefect hands a deployment's run its parameters as JSON: lists, no tuples."""
    config = RunConfig(tasks=("rotate",), datasets=("inbc", "loc"), episodes_per_task=2, seed=3)
    again = RunConfig.model_validate(json.loads(json.dumps(config.model_dump(mode="json"))))
    assert again == config and again.run_id == config.run_id and again.datasets == ("inbc", "loc")
    assert json.loads(config.to_json())["datasets"] == ["inbc", "loc"]


def test_the_schema_names_every_field_and_its_choices() -> None:
    schema = RunConfig.model_json_schema()
    assert set(schema["properties"]) == set(RunConfig.model_fields) and schema["additionalProperties"] is False
    assert schema["properties"]["episodes_per_task"]["type"] == "integer"
    assert schema["properties"]["partition"]["enum"] == ["L1", "L2", "L3", "L4"]
    assert schema["properties"]["datasets"]["default"] == list(DEFAULT_DATASETS)


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"episodes_per_task": 0}, "episodes-per-task must be a positive integer, got 0"),
        ({"audit_episodes": -1}, "audit must be a non-negative integer, got -1"),
        ({"seed": "7"}, "seed must be an integer, got '7'"),
        ({"workers": True}, "workers must be an integer, got True"),
        ({"templates_dir": 3}, "templates must be a string (or unset), got 3"),
        ({"partition": "L9"}, "unknown partition 'L9'; use one of L1, L2, L3, L4"),
        ({"runner": "ray"}, "unknown runner 'ray'; use one of local, dask"),
        ({"box_convention": "loose"}, "unknown box convention 'loose'; use one of llara, exact"),
        ({"subset": "5k"}, "unknown subset '5k'; use one of 0.8k, 8k, 80k"),
        ({"colour": "red"}, "unknown setting colour"),
    ],
)
def test_a_setting_that_does_not_fit_is_one_line_naming_its_flag(settings: dict, message: str) -> None:
    with pytest.raises(ConfigError) as refused:
        RunConfig.from_settings(settings)
    assert str(refused.value).startswith(message) and "\n" not in str(refused.value)


def test_what_the_schema_cannot_check_validate_does() -> None:
    for settings, message in [
        ({"tasks": ("no_such_task",)}, "unknown task 'no_such_task'"),
        ({"datasets": ("nope",)}, "unknown dataset 'nope'"),
        ({"source": "warehouse"}, "stage 'all' does not go with source 'warehouse'"),
        ({"dask_address": "tcp://x:1"}, "--address is for --runner dask"),
        ({"source": "vima"}, "nothing to import"),
    ]:
        with pytest.raises(ConfigError, match=message):
            validate(RunConfig.from_settings(settings), KNOWN_TASKS, sorted(GENERATORS))
