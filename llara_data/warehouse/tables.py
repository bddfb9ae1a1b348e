"""The warehouse tables: their Arrow schemas and hive partition columns (the contract).

Column names follow DESIGN.md; a table's Parquet files live under `<warehouse>/<table>/`.
"""

from __future__ import annotations

import json

import pyarrow as pa

IMAGE = pa.struct([("bytes", pa.binary()), ("path", pa.string())])  # Hugging Face Image layout
XY = pa.list_(pa.float64(), 2)
XYZ = pa.list_(pa.float64(), 3)

SCHEMAS: dict[str, pa.Schema] = {
    "runs": pa.schema(
        [
            ("run_id", pa.string()),
            ("started_at", pa.timestamp("us", tz="UTC")),
            ("finished_at", pa.timestamp("us", tz="UTC")),
            ("config_json", pa.string()),
            ("code_version", pa.string()),
            ("status", pa.string()),
            ("counts_json", pa.string()),
        ]
    ),
    "episodes": pa.schema(
        [
            ("episode_id", pa.string()),
            ("source", pa.string()),
            ("source_path", pa.string()),
            ("task", pa.string()),
            ("partition", pa.string()),
            ("seed", pa.int64()),
            ("prompt", pa.string()),
            ("n_steps", pa.int32()),
            ("success", pa.bool_()),
            ("end_effector", pa.string()),
            ("mcap_path", pa.string()),
            ("image_format", pa.string()),  # the trajectory frames' encoding: png, or jpeg as imported
        ]
    ),
    "objects": pa.schema(
        [
            ("episode_id", pa.string()),
            ("object_id", pa.int32()),
            ("name", pa.string()),
            ("shape", pa.string()),
            ("texture", pa.string()),
            ("role", pa.string()),
        ]
    ),
    "prompt_assets": pa.schema(
        [
            ("episode_id", pa.string()),
            ("name", pa.string()),  # the placeholder, e.g. "dragged_obj"
            ("kind", pa.string()),  # "object" or "scene"
            ("object_ids", pa.list_(pa.int32())),
        ]
    ),
    "frames": pa.schema(
        [
            ("episode_id", pa.string()),
            ("frame", pa.string()),
            ("view", pa.string()),
            ("width", pa.int32()),
            ("height", pa.int32()),
            ("image", IMAGE),
            ("hidden_object_ids", pa.list_(pa.int32())),  # objects of the image with no pixel in it
        ]
    ),
    "boxes": pa.schema(
        [
            ("episode_id", pa.string()),
            ("frame", pa.string()),
            ("view", pa.string()),
            ("object_id", pa.int32()),
            ("name", pa.string()),
            ("x1", pa.int32()),
            ("y1", pa.int32()),
            ("x2", pa.int32()),
            ("y2", pa.int32()),
            ("cx", pa.float64()),
            ("cy", pa.float64()),
            ("w", pa.float64()),
            ("h", pa.float64()),
        ]
    ),
    "actions": pa.schema(
        [
            ("episode_id", pa.string()),
            ("step", pa.int32()),
            ("primitive", pa.string()),
            ("pick_pos", XYZ),
            ("place_pos", XYZ),
            ("rotation_deg", pa.int32()),
            ("pick_xy", XY),
            ("place_xy", XY),
            ("moved_object_id", pa.int32()),
            ("moved_object_from", pa.string()),  # "simulator" or "masks"
        ]
    ),
    "conversations": pa.schema(
        [
            ("sample_id", pa.string()),
            ("dataset", pa.string()),
            ("variant", pa.string()),
            ("episode_id", pa.string()),
            ("task", pa.string()),
            ("step", pa.int32()),
            ("frame", pa.string()),
            ("images", pa.list_(pa.string())),
            ("human", pa.string()),
            ("gpt", pa.string()),
            ("template_id", pa.int32()),
            ("run_id", pa.string()),
            ("action_tokens", pa.list_(pa.int32())),  # RT-2 style token ids, five per step
        ]
    ),
    "mixtures": pa.schema(
        [
            ("config", pa.string()),  # e.g. "inbc+A", "dinbc+D*"
            ("sample_id", pa.string()),
            ("dataset", pa.string()),
            ("run_id", pa.string()),
        ]
    ),
    "rejects": pa.schema(
        [
            ("source_path", pa.string()),
            ("stage", pa.string()),
            ("reason", pa.string()),
            ("run_id", pa.string()),
        ]
    ),
    # Closed-loop evaluation (`llara-data eval`, llara_data.policy): one row per evaluation run.
    "eval_runs": pa.schema(
        [
            ("run_id", pa.string()),
            ("started_at", pa.timestamp("us", tz="UTC")),
            ("finished_at", pa.timestamp("us", tz="UTC")),
            ("policy", pa.string()),  # oracle-text, openai or module:attr
            ("model", pa.string()),  # the openai policy's model
            ("dataset", pa.string()),  # query format: inbc, dinbc, rt2, rt2_image
            ("described_by", pa.string()),  # reference images by names, oracle-boxes or a detector
            ("tasks", pa.list_(pa.string())),
            ("partitions", pa.list_(pa.string())),
            ("episodes", pa.int32()),  # per task and partition
            ("seed", pa.int64()),  # --seed; simulator seeds are EVAL_SEED_OFFSET + seed + i
            ("drop_prob", pa.float64()),
            ("random_on_parse_failure", pa.bool_()),
            ("action_prompt", pa.string()),
            ("n_episodes", pa.int32()),
            ("n_success", pa.int32()),
            ("results_json", pa.string()),  # success rates per task and partition, level averages
            ("recording", pa.string()),  # the Rerun recording's path
            ("config_json", pa.string()),
            ("code_version", pa.string()),
        ]
    ),
    # One row per evaluated episode, with every query and answer in `trace`.
    "eval_episodes": pa.schema(
        [
            ("run_id", pa.string()),
            ("episode_id", pa.string()),  # as a simulated episode of this task, partition and seed
            ("task", pa.string()),
            ("partition", pa.string()),
            ("seed", pa.int64()),
            ("success", pa.bool_()),
            ("failure", pa.string()),  # the task's reason, when it failed for good
            ("steps", pa.int32()),  # policy steps taken
            ("max_steps", pa.int32()),
            ("n_unparsed", pa.int32()),
            ("n_random", pa.int32()),
            ("n_dropped", pa.int32()),
            ("seconds", pa.float64()),
            (
                "trace",
                pa.list_(
                    pa.struct(
                        [
                            ("step", pa.int32()),
                            ("query", pa.string()),
                            ("answer", pa.string()),  # verbatim
                            ("outcome", pa.string()),  # executed, dropped, unparsed or random
                            ("error", pa.string()),
                            ("primitive", pa.string()),
                            ("pick_pos", XYZ),
                            ("place_pos", XYZ),
                            ("rotation_deg", pa.int32()),
                            ("pick_xy", XY),
                            ("place_xy", XY),
                            ("moved_object_id", pa.int32()),
                            ("action_prompt_id", pa.int32()),
                            ("seconds", pa.float64()),
                        ]
                    )
                ),
            ),
        ]
    ),
}

# Hive partition columns: directories a query on them prunes.
PARTITIONS: dict[str, tuple[str, ...]] = {
    "episodes": ("task",),
    "conversations": ("dataset",),
}


def _hf_feature(dtype: pa.DataType, name: str) -> dict:
    """One column as a Hugging Face `datasets` feature (its JSON form)."""
    if name == "image" and dtype == IMAGE:
        return {"_type": "Image"}
    if pa.types.is_list(dtype) or pa.types.is_fixed_size_list(dtype):
        return {"feature": _hf_feature(dtype.value_type, ""), "_type": "List"}
    if pa.types.is_struct(dtype):
        return {f.name: _hf_feature(f.type, f.name) for f in dtype}
    names = {pa.string(): "string", pa.binary(): "binary", pa.bool_(): "bool", pa.float64(): "float64"}
    names |= {pa.int32(): "int32", pa.int64(): "int64"}
    return {"dtype": names.get(dtype, str(dtype)), "_type": "Value"}


def with_hf_features(schema: pa.Schema) -> pa.Schema:
    """The schema with the metadata `datasets.load_dataset("parquet", ...)` reads its
    features from, so image structs load as Image features (bytes and path)."""
    features = {f.name: _hf_feature(f.type, f.name) for f in schema}
    return schema.with_metadata({b"huggingface": json.dumps({"info": {"features": features}}).encode()})
