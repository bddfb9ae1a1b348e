"""Shared fixtures: a small synthetic episode built by hand, independent of the simulator."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from llara_data.datasets.spec import DatasetSpec
from llara_data.episode import IMAGE_HEIGHT, IMAGE_WIDTH, Action, Episode, ObjectInfo, Observation, PromptAsset, View
from llara_data.text.coordinates import table_to_front_pixel
from llara_data.warehouse.attempt import Tables
from llara_data_cli.common import PREFECT_DEFAULTS

# Before any test module imports Prefect: a private PREFECT_HOME and the quiet offline defaults.
os.environ["PREFECT_HOME"] = tempfile.mkdtemp(prefix="llara-prefect-home-")
atexit.register(shutil.rmtree, os.environ["PREFECT_HOME"], ignore_errors=True)
for _key, _value in PREFECT_DEFAULTS.items():
    os.environ.setdefault(_key, _value)

BLOCK, BOWL, OTHER = 5, 6, 7


# What a test that did not ask for a Prefect server talks to: a closed loopback port, so a
# flow it starts by mistake (in a subprocess) fails at once, naming the fixture to ask for,
# instead of starting an embedded server of its own for ten seconds.
NO_SERVER_URL = "http://127.0.0.1:9/api-ask-for-the-prefect_server-fixture"


@pytest.fixture(scope="session")
def prefect_server_for_commands(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, str]]:
    """One real Prefect server for every `llara-data` command the end-to-end tests run in a
    subprocess (they inherit PREFECT_API_URL): an embedded server of their own would cost
    each command about ten seconds to start and stop. Started the first time a test asks
    for it (`prefect_server`, `harness`), so a session of unit tests starts none. The
    embedded path keeps its own tests, which drop the variable (`test_packaging`, the
    console's default run in `test_cli`). Yields the environment for processes that talk
    to it (`serve`, `deploy`, a worker)."""
    from prefect_server import prefect_server

    with prefect_server(tmp_path_factory.mktemp("prefect-server")) as env:
        os.environ["PREFECT_API_URL"] = env["PREFECT_API_URL"]
        try:
            yield {**os.environ}
        finally:
            os.environ.pop("PREFECT_API_URL", None)


@pytest.fixture
def prefect_server(prefect_server_for_commands: dict[str, str], monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """What an end-to-end test asks for (`pytestmark = pytest.mark.usefixtures("prefect_server")`):
    the session's server, named by PREFECT_API_URL for the commands it runs."""
    monkeypatch.setenv("PREFECT_API_URL", prefect_server_for_commands["PREFECT_API_URL"])
    return prefect_server_for_commands


@pytest.fixture(autouse=True)
def _no_prefect_server_unless_asked(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
    """Unit tests run without a Prefect server: one that did not ask for it sees NO_SERVER_URL."""
    if not {"prefect_server", "prefect_server_for_commands", "harness"} & set(request.fixturenames):
        monkeypatch.setenv("PREFECT_API_URL", NO_SERVER_URL)


@pytest.fixture(scope="module")
def harness(prefect_server_for_commands: dict[str, str]) -> Iterator[None]:
    """Flows run in this process (`run_pipeline`) against the session's server, as Prefect's
    `prefect_test_harness` points them at a server of its own: the same settings, without
    starting and migrating a server per module. Per module, so tests outside keep their
    own settings (Prefect reads PREFECT_API_URL once, at import)."""
    import prefect.context
    from prefect.events.worker import EventsWorker
    from prefect.logging.handlers import APILogWorker
    from prefect.settings import PREFECT_API_URL, temporary_settings

    url = prefect_server_for_commands["PREFECT_API_URL"]
    with (
        temporary_settings(updates={PREFECT_API_URL: url}),
        prefect.context._temporary_global_settings_context(prefect.context.get_settings_context()),
    ):
        yield
        try:  # send what is queued while the settings still name the server, as the harness does
            APILogWorker.instance().drain()
        except RuntimeError:  # never started
            pass
        EventsWorker.drain_all()


SHARED = Path(__file__).resolve().parents[1].parent / "shared"  # `../shared` beside the clone
SHARED_PROPERTY = "shared_data"


def shared_path(name: str) -> Path:
    """`../shared/<name>` beside the repository, where CI keeps real data (the VIMA-Data
    sample). Missing: the test fails when `CI` is set (CI must run it), else it skips."""
    path = SHARED / name
    if not path.exists():
        message = f"real data {path} is not present"
        if os.environ.get("CI"):
            pytest.fail(f"{message}, and CI is set: CI must run the tests on real data", pytrace=False)
        pytest.skip(message)
    return path


@pytest.fixture
def shared_data(request: pytest.FixtureRequest) -> Callable[[str], Path]:
    """`shared_path`, with the test noted so the run's summary names every real-data test."""

    def locate(name: str) -> Path:
        request.node.user_properties.append((SHARED_PROPERTY, name))
        return shared_path(name)

    return locate


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    """One line per test on real data from ../shared and how it ended, so a CI log shows
    that they ran (a plain run prints only dots)."""
    seen: dict[str, str] = {}
    for reports in terminalreporter.stats.values():
        for report in reports:
            props = dict(getattr(report, "user_properties", ()))
            if SHARED_PROPERTY in props and (report.when == "call" or report.outcome != "passed"):
                seen[report.nodeid] = f"{report.outcome} ({props[SHARED_PROPERTY]})"
    if seen:
        terminalreporter.section("tests on real data in ../shared")
        for nodeid, outcome in sorted(seen.items()):
            terminalreporter.write_line(f"{nodeid} {outcome}")


def _view(rects: dict[int, tuple[int, int, int, int]], seed: int) -> View:
    """A random RGB frame whose mask holds filled rectangles (x1, y1, x2 inclusive, y2 inclusive)."""
    rng = np.random.default_rng(seed)
    segm = np.zeros((IMAGE_HEIGHT, IMAGE_WIDTH), np.uint8)
    segm[33:124, 3:254] = 1
    for object_id, (x1, y1, x2, y2) in rects.items():
        segm[y1 : y2 + 1, x1 : x2 + 1] = object_id
    rgb = rng.integers(0, 255, (IMAGE_HEIGHT, IMAGE_WIDTH, 3), dtype=np.uint8)
    return View(rgb=rgb, segm=segm)


def _around(x: float, y: float, half: int) -> tuple[int, int, int, int]:
    px, py = table_to_front_pixel(x, y)
    return px - half, py - half, px + half, py + half


def make_episode(seed: int = 0) -> Episode:
    """A two-step episode: the block goes into the bowl, then the other block next to it."""
    block0, bowl, other0, other1 = (0.4, -0.2), (0.6, 0.2), (0.5, -0.3), (0.6, 0.0)
    frames = [
        {BLOCK: _around(*block0, 10), BOWL: _around(*bowl, 20), OTHER: _around(*other0, 8)},
        {BOWL: _around(*bowl, 20), BLOCK: _around(*bowl, 10), OTHER: _around(*other0, 8)},
        {BOWL: _around(*bowl, 20), BLOCK: _around(*bowl, 10), OTHER: _around(*other1, 8)},
    ]
    observations = [
        Observation(views={"front": _view(r, seed + i), "top": _view(r, seed + 10 + i)}) for i, r in enumerate(frames)
    ]
    identity = (0.0, 0.0, 0.0, 1.0)
    quarter = (0.0, 0.0, float(np.sin(np.pi / 4)), float(np.cos(np.pi / 4)))  # +90 deg yaw
    actions = [
        Action(0, "pick_place", (*block0, 0.03), identity, (*bowl, 0.05), identity, BLOCK),
        Action(1, "pick_place", (*other0, 0.03), identity, (*other1, 0.05), quarter, None),
    ]
    assets = {
        "dragged_obj": PromptAsset("dragged_obj", "object", {"front": _view({BLOCK: (100, 50, 130, 80)}, 99)}, [BLOCK]),
        "base_obj": PromptAsset("base_obj", "object", {"front": _view({BOWL: (90, 40, 150, 90)}, 98)}, [BOWL]),
    }
    objects = [
        ObjectInfo(BLOCK, "red block", "block", "red", "dragged"),
        ObjectInfo(BOWL, "wooden bowl", "bowl", "wooden", "base"),
        ObjectInfo(OTHER, "red block", "block", "red", "distractor"),
    ]
    return Episode(
        source="sim",
        task="visual_manipulation",
        partition="L1",
        seed=seed,
        prompt="Put the {dragged_obj} into the {base_obj}.",
        objects=objects,
        prompt_assets=assets,
        observations=observations,
        actions=actions,
        success=True,
    )


@pytest.fixture
def episode() -> Episode:
    return make_episode()


@contextmanager
def registered_dataset(spec: DatasetSpec) -> Iterator[DatasetSpec]:
    """`registry.register(spec)` for the duration: a test's dataset, as a plugin would add it,
    gone again afterwards (the registry keeps no way to remove one: nothing else needs it)."""
    from llara_data.datasets import registry

    specs, generators = dict(registry._SPECS), dict(registry.GENERATORS)
    registry.register(spec)
    try:
        yield spec
    finally:
        registry._SPECS.clear()
        registry._SPECS.update(specs)
        registry.GENERATORS.clear()
        registry.GENERATORS.update(generators)


def annotate_files(mcap_paths: list[str], into: Tables, part: str, run_id: str, convention: str = "llara") -> dict[str, int]:
    """The rows the annotate stage writes for one part from its MCAP files (unreadable ones
    become `rejects` rows), without its unit key; rows per table, written into a warehouse
    or an attempt."""
    from llara_data.stages.annotate import PartRows

    rows = PartRows(into, run_id, convention)
    for path in mcap_paths:
        rows.add_file(path)
    return rows.write(part)


def table_index(table: pa.Table) -> Callable[[str], pa.Table]:
    """A `mixtures.Index` over a table of conversations (sample_id, dataset, variant), e.g. a
    DuckDB or pyarrow scan, where `mixtures.warehouse_index` reads the warehouse's files."""
    import pyarrow.compute as pc

    return lambda dataset: table.filter(pc.equal(table["dataset"], dataset)).select(["sample_id", "variant"])
