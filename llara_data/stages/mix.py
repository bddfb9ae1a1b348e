"""Mix: the training mixtures (main dataset + auxiliary configuration) over every current
conversation, redone only when some dataset's shard was."""

from __future__ import annotations

from llara_data.datasets.mixtures import write_mixtures
from llara_data.stages.units import Unit, Work, content_key, mix_code
from llara_data.warehouse.attempt import Tables
from llara_data.warehouse.manifest import load_units

NAME = "mix"


def mix_unit(into: Tables, seed: int, run_id: str, generated: dict[str, Unit]) -> tuple[dict[str, int], Work]:
    """Rows per mixture, written into a run's attempt; skipped when the mixing code and the
    dataset units it is built on are unchanged."""
    previous = load_units(into.warehouse)
    after = {k: u for k, u in previous.items() if k.startswith("generate/")} | generated
    code = mix_code()
    key = content_key(NAME, code, seed, *sorted((k, u["key"]) for k, u in after.items()))
    before = previous.get(NAME)
    if before is not None and before["key"] == key:
        return before["counts"], Work(skipped=1, units={NAME: before})
    counts = write_mixtures(into, seed, run_id)
    return counts, Work(done=1, units={NAME: {"key": key, "code": code, "counts": counts}})
