"""A warehouse on a real S3 API: moto's standalone server on loopback, reached through s3fs
exactly as a user's AWS, MinIO or R2 bucket would be (FSSPEC_S3_ENDPOINT_URL and AWS_*
variables). The CLI runs, queries, reports, exports, audits and re-runs `s3://bucket/wh`;
the writer lock is one conditional put, so of many writers started at once exactly one
proceeds, and a dead run's lock names its owner and age and gives way to --break-lock."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
import uuid
from datetime import UTC, datetime, timedelta
from pathlib import Path

import fsspec
import pytest
from prefect_server import CLI, free_port, start, stop, wait_http

from llara_data import storage
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import LOCK, WarehouseBusy, break_lock, writer_lock

pytestmark = pytest.mark.usefixtures("prefect_server")  # end to end: commands run flows

MOTO = Path(sys.executable).with_name("moto_server")
CREDENTIALS = {
    "AWS_ACCESS_KEY_ID": "testing",
    "AWS_SECRET_ACCESS_KEY": "testing",
    "AWS_DEFAULT_REGION": "us-east-1",
    "AWS_CONFIG_FILE": os.devnull,  # nothing from the user's own AWS setup
    "AWS_SHARED_CREDENTIALS_FILE": os.devnull,
    "AWS_EC2_METADATA_DISABLED": "true",
}
SMALL = ["--episodes-per-task", "1", "--datasets", "inbc,loc"]


@pytest.fixture(scope="module")
def s3(tmp_path_factory: pytest.TempPathFactory):
    """moto's S3 server on a free loopback port; yields the environment that points s3fs at it."""
    port = free_port()
    log = tmp_path_factory.mktemp("moto") / "moto.log"
    server = start([MOTO, "-H", "127.0.0.1", "-p", str(port)], {**os.environ, **CREDENTIALS}, log)
    try:
        wait_http(f"http://127.0.0.1:{port}/moto-api/", 60, server)
        yield {**os.environ, **CREDENTIALS, "FSSPEC_S3_ENDPOINT_URL": f"http://127.0.0.1:{port}"}
    finally:
        stop(server)


@pytest.fixture
def bucket(s3: dict, monkeypatch: pytest.MonkeyPatch) -> str:
    """A fresh bucket; this process's fsspec reaches it too (subprocesses read the environment)."""
    for key, value in CREDENTIALS.items():
        monkeypatch.setenv(key, value)
    # No listings cache: the CLI's subprocesses change the bucket between this process's looks.
    monkeypatch.setitem(fsspec.config.conf, "s3", {"endpoint_url": s3["FSSPEC_S3_ENDPOINT_URL"], "use_listings_cache": False})
    name = f"llara-{uuid.uuid4().hex[:8]}"
    fsspec.filesystem("s3").mkdir(name)
    return name


def _cli(env: dict, *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([CLI, *args], env=env, cwd=cwd, capture_output=True, text=True, timeout=600)


def _plant_lock(url: str, pid: int, minutes_ago: int) -> None:
    since = f"{datetime.now(UTC) - timedelta(minutes=minutes_ago):%Y-%m-%dT%H:%M:%SZ}"
    document = {"host": socket.gethostname(), "pid": pid, "since": since, "token": "planted"}
    storage.write_bytes(storage.join(url, LOCK), json.dumps(document).encode())


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_the_pipeline_on_s3(s3: dict, bucket: str, tmp_path: Path) -> None:
    url = f"s3://{bucket}/wh"
    first = _cli(s3, "run", *SMALL, "--audit", "0", "--warehouse", url, cwd=tmp_path)
    assert first.returncode == 0, first.stdout + first.stderr
    assert f"Warehouse: {url}" in first.stdout and list(tmp_path.iterdir()) == []  # nothing local
    stored = {storage.relative(loc, storage.location(url)).split("/")[0] for loc in storage.find(url)}
    assert {"_manifest.json", "llara.duckdb", "conversations", "mcap"} <= stored and LOCK not in stored

    # The readers, side by side (none of them writes the warehouse).
    out = tmp_path / "out"
    readers = {
        "sql": ["sql", "SELECT dataset, count(*) AS n FROM conversations GROUP BY 1 ORDER BY 1", "--format", "json"],
        "report": ["report", "--format", "markdown"],
        "export": ["export", "llava", "--dataset", "inbc", "--out", str(out / "llava")],
        "audit": ["audit", "--episodes", "1", "--out", str(out / "audit.rrd")],
    }
    running = {name: subprocess.Popen([CLI, *args, "--warehouse", url], env=s3, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True) for name, args in readers.items()}  # fmt: skip
    done = {name: (p.communicate(timeout=300), p.returncode) for name, p in running.items()}
    assert all(code == 0 for _, code in done.values()), done
    counts = {row["dataset"]: row["n"] for row in json.loads(done["sql"][0][0])}
    assert set(counts) == {"inbc", "loc"} and all(n > 0 for n in counts.values())
    assert "samples per dataset and variant" in done["report"][0][0].lower()
    exported = json.loads((out / "llava" / "llava.json").read_text())
    assert len(exported) == counts["inbc"] and all((out / "llava" / "images" / r["image"]).is_file() for r in exported)
    assert (out / "audit.rrd").stat().st_size > 0 and "Episodes:  1:" in done["audit"][0][0]

    # Two writers started at once over a dead run's lock, one of them with --break-lock: that
    # one removes the lock and says whose it was; exactly one proceeds (an incremental re-run
    # that finds nothing to do), the other is refused in one line that names the holder.
    dead = _dead_pid()
    _plant_lock(url, dead, minutes_ago=12)
    flags = (["--break-lock"], [])
    writers = [
        start([CLI, "run", *SMALL, "--audit", "0", "--warehouse", url, *flags[i]],
              {**s3, "PREFECT_HOME": str(tmp_path / f"prefect-{i}")}, tmp_path / f"writer-{i}.log")
        for i in range(2)
    ]  # fmt: skip
    try:
        codes = [w.wait(timeout=600) for w in writers]
    finally:
        for w in writers:
            stop(w)
    logs = [(tmp_path / f"writer-{i}.log").read_text() for i in range(2)]
    assert f"removed the writer lock of pid {dead} on " in logs[0] and "(12 min ago; that process has exited)" in logs[0], logs
    assert sorted(codes) == [0, 2], logs
    loser = codes.index(2)
    refused = logs[loser].strip().splitlines()[1 if loser == 0 else 0 :]  # after writer 0's "removed the lock" line
    assert len(refused) == 1 and f"warehouse {url} is in use by pid" in refused[0], logs
    assert "Work:      nothing changed" in logs[codes.index(0)], logs
    assert not storage.exists(storage.join(url, LOCK))


def test_of_many_writers_at_once_exactly_one_takes_the_lock(s3: dict, bucket: str, tmp_path: Path) -> None:
    """Rounds of simultaneous attempts (a check-then-write lock lets two through in about half
    of them, measured); in every round exactly one wins and holds it while the others try."""
    url, contenders, rounds = f"s3://{bucket}/wh", 4, 5
    racer = """
import sys, time
from pathlib import Path
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import WarehouseBusy, writer_lock
url, me, n, rounds, flags = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), Path(sys.argv[5])
def wait_for(pattern, count):
    deadline = time.monotonic() + 120
    while len(list(flags.glob(pattern))) < count and time.monotonic() < deadline:
        time.sleep(0.005)
for r in range(rounds):
    (flags / f"ready-{r}-{me}").touch()
    wait_for(f"go-{r}", 1)
    try:
        with writer_lock(Warehouse.at(f"{url}/{r}")):
            print("GOT", flush=True)
            (flags / f"tried-{r}-{me}").touch()
            wait_for(f"tried-{r}-*", n)  # hold it until every contender has tried
    except WarehouseBusy as exc:
        print("BUSY", exc, flush=True)
        (flags / f"tried-{r}-{me}").touch()
"""
    racers = [
        subprocess.Popen([sys.executable, "-c", racer, url, str(i), str(contenders), str(rounds), str(tmp_path)], env=s3,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for i in range(contenders)
    ]  # fmt: skip
    try:
        for r in range(rounds):
            deadline = time.monotonic() + 120
            while len(list(tmp_path.glob(f"ready-{r}-*"))) < contenders and time.monotonic() < deadline:
                time.sleep(0.005)
            (tmp_path / f"go-{r}").touch()
        outputs = [r.communicate(timeout=180)[0].splitlines() for r in racers]
    finally:
        for r in racers:
            r.kill()
    by_round = list(zip(*outputs, strict=True))
    assert len(by_round) == rounds, outputs
    for r, lines in enumerate(by_round):
        assert sum(line == "GOT" for line in lines) == 1, (r, lines)
        assert sum(line.startswith(f"BUSY warehouse {url}/{r} is in use by pid") for line in lines) == contenders - 1, lines
        assert not storage.exists(storage.join(f"{url}/{r}", LOCK))  # released by the one that held it


def test_a_stale_lock_names_its_owner_and_age_and_a_live_one_is_not_broken(s3: dict, bucket: str) -> None:
    url = f"s3://{bucket}/wh"
    assert storage.exclusive_create_is_atomic(url)
    dead = _dead_pid()
    _plant_lock(url, dead, minutes_ago=90)
    stale = rf"in use by pid {dead} on .* \(90 min ago; that process has exited\); .*--break-lock"
    with pytest.raises(WarehouseBusy, match=stale), writer_lock(Warehouse.at(url)):
        pass
    assert f"pid {dead}" in (break_lock(Warehouse.at(url)) or "") and not storage.exists(storage.join(url, LOCK))
    assert break_lock(Warehouse.at(url)) is None  # nothing left to break
    with writer_lock(Warehouse.at(url)):  # held by this live process: --break-lock refuses to take it away
        lock = json.loads(storage.read_text(storage.join(url, LOCK)))
        assert lock["pid"] == os.getpid() and lock["host"] == socket.gethostname()
        refused = _cli(s3, "collect", "--episodes-per-task", "1", "--warehouse", url, "--break-lock")
        assert refused.returncode == 2 and "which is still running; not breaking it" in refused.stderr, refused.stderr
        assert len(refused.stderr.strip().splitlines()) == 1
    assert not storage.exists(storage.join(url, LOCK))


def test_a_lock_released_between_a_refused_create_and_the_look_is_taken(bucket: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The race CI once met: a writer's create failed on a dead run's lock, and the other writer's
    --break-lock removed it before the first could read whose it was. That writer tries again
    (and here wins) instead of refusing with no holder to name."""
    url = f"s3://{bucket}/wh"
    _plant_lock(url, _dead_pid(), minutes_ago=12)
    real, broken = storage.create_exclusive, []

    def create_then_broken(loc: str, data: bytes) -> bool:
        created = real(loc, data)
        if not created and not broken:
            broken.append(break_lock(Warehouse.at(url)))  # the other writer, just after our create failed
        return created

    monkeypatch.setattr(storage, "create_exclusive", create_then_broken)
    with writer_lock(Warehouse.at(url)):
        assert json.loads(storage.read_text(storage.join(url, LOCK)))["pid"] == os.getpid()
    assert len(broken) == 1 and "that process has exited" in broken[0]
    assert not storage.exists(storage.join(url, LOCK))


def test_a_filesystem_without_atomic_create_says_its_lock_is_check_then_write(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture, tmp_path: Path
) -> None:
    url = f"memory://llara-{uuid.uuid4().hex[:8]}/wh"
    assert storage.exclusive_create_is_atomic(url) and storage.exclusive_create_is_atomic("/a/local/path")
    monkeypatch.setattr(storage, "_ATOMIC_CREATE", set())  # as for gs:// or az://
    assert not storage.exclusive_create_is_atomic(url)
    with caplog.at_level("WARNING", logger="llara_data.warehouse.manifest"), writer_lock(Warehouse.at(url)):
        pass
    assert "check-then-write" in caplog.text and "may both proceed" in caplog.text
    assert storage.create_exclusive(url + "/x", b"1") and not storage.create_exclusive(url + "/x", b"2")
    assert storage.read_bytes(url + "/x") == b"1"
    local = str(tmp_path / "d" / "x")  # O_EXCL
    assert storage.create_exclusive(local, b"1") and not storage.create_exclusive(local, b"2")
    assert Path(local).read_bytes() == b"1"
