"""The openai policy against a fake chat-completions server on loopback: the request it
sends, and normal answers, malformed answers, a timeout, 5xx and 4xx as specified."""

from __future__ import annotations

import base64
import io
import json
import threading
import time
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from llara_data.policy.evaluation import EvalConfig, evaluate
from llara_data.policy.interface import PolicyError, Query
from llara_data.policy.loop import EXECUTED, UNPARSED
from llara_data.policy.openai_client import OpenAIPolicy
from llara_data.policy.plugins import PolicySpec
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.sql import query

VALID = (
    "Step 1: Pick up the <p>red block</p> at <b>(0.500, 0.600)</b>, rotate <r>[30]</r> degrees, "
    "and drop it at <b>(0.300, 0.600)</b>.\nStep 2: and so on"
)
MALFORMED = "Sure! I would pick it up at (0.5, 0.6)."
SLEEP = 1.0  # seconds the server stalls on "sleep": longer than the client's timeout


class FakeServer:
    """Answers each POST by the next behaviour of its script ("ok" once the script is done)."""

    def __init__(self) -> None:
        self.script: list[str] = []
        self.requests: list[tuple[str, dict[str, str], dict]] = []
        fake = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: object) -> None:  # quiet
                pass

            def do_POST(self) -> None:  # noqa: N802 - http.server's name
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                fake.requests.append((self.path, dict(self.headers), body))
                behaviour = fake.script.pop(0) if fake.script else "ok"
                try:
                    if behaviour == "sleep":
                        time.sleep(SLEEP)
                    if behaviour in ("500", "429", "400"):
                        self._send(int(behaviour), {"error": {"message": f"fake {behaviour}"}})
                    elif behaviour == "parts":
                        self._send(200, {"choices": [{"message": {"content": [{"type": "text", "text": VALID}]}}]})
                    else:
                        text = MALFORMED if behaviour == "garbage" else VALID
                        self._send(200, {"choices": [{"message": {"role": "assistant", "content": text}}]})
                except (BrokenPipeError, ConnectionResetError):  # the client gave up on a stalled request
                    pass

            def _send(self, code: int, payload: dict) -> None:
                data = json.dumps(payload).encode()
                self.send_response(code)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                if code == 429:
                    self.send_header("Retry-After", "0")
                self.end_headers()
                self.wfile.write(data)

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/v1"
        self.thread = threading.Thread(target=self.server.serve_forever, args=(0.05,), daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture
def server() -> Iterator[FakeServer]:
    fake = FakeServer()
    yield fake
    fake.close()


def _query() -> Query:
    image = np.zeros((128, 256, 3), np.uint8)
    image[40:60, 100:120] = (255, 0, 0)
    return Query("<task>Put the <p>red block</p> into the <p>bowl</p>.</task>", image, "inbc", "t", "L1", 0, 0)


def _policy(server: FakeServer, **kwargs: object) -> OpenAIPolicy:
    return OpenAIPolicy("llara-7b", server.url, api_key="sk-test", timeout=0.5, backoff=0.01, **kwargs)


def test_the_request_is_chat_completions_with_the_image(server: FakeServer) -> None:
    assert _policy(server).answer(_query()) == VALID
    path, headers, body = server.requests[0]
    assert path == "/v1/chat/completions" and headers["Authorization"] == "Bearer sk-test"
    assert body["model"] == "llara-7b" and body["temperature"] == 0
    (message,) = body["messages"]
    text, image = message["content"]
    assert message["role"] == "user" and text == {"type": "text", "text": _query().text}
    prefix = "data:image/png;base64,"
    assert image["type"] == "image_url" and image["image_url"]["url"].startswith(prefix)
    png = Image.open(io.BytesIO(base64.b64decode(image["image_url"]["url"][len(prefix) :])))
    assert png.format == "PNG" and png.size == (256, 128) and np.array_equal(np.asarray(png), _query().image)


def test_content_parts_are_joined(server: FakeServer) -> None:
    server.script = ["parts"]
    assert _policy(server).answer(_query()) == VALID


def test_a_timeout_a_429_and_a_500_are_retried(server: FakeServer) -> None:
    server.script = ["sleep", "429", "500"]
    assert _policy(server, retries=3).answer(_query()) == VALID
    assert len(server.requests) == 4


def test_a_4xx_is_not_retried(server: FakeServer) -> None:
    server.script = ["400"]
    with pytest.raises(PolicyError, match="HTTP 400 .*fake 400"):
        _policy(server).answer(_query())
    assert len(server.requests) == 1


def test_exhausted_retries_stop_the_run(server: FakeServer) -> None:
    server.script = ["500", "500", "500"]
    with pytest.raises(PolicyError, match="after 3 tries; last: HTTP 500"):
        _policy(server, retries=2).answer(_query())


def test_settings_from_the_environment_and_the_key_kept_out(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_BASE_URL", "http://example.invalid:9/v1/")
    monkeypatch.setenv("OPENAI_API_KEY", "sk-secret")
    monkeypatch.setenv("LLARA_EVAL_MODEL", "my-llara")
    spec = PolicySpec("openai")
    policy = spec.build()
    assert (policy.url, policy.model, policy.api_key) == ("http://example.invalid:9/v1/chat/completions", "my-llara", "sk-secret")
    assert PolicySpec("openai", model="flag-model").build().model == "flag-model"
    recorded = json.dumps(PolicySpec("openai", api_key="sk-flag").settings()) + repr(policy)
    assert "sk-" not in recorded
    monkeypatch.delenv("LLARA_EVAL_MODEL")
    with pytest.raises(ValueError, match="needs a model"):
        spec.build()


def test_an_evaluation_against_the_server_completes(server: FakeServer, tmp_path: Path) -> None:
    # Each episode of visual_manipulation asks 3 times (the fixed answer never solves it).
    server.script = ["ok", "garbage", "sleep", "500", "ok", "ok", "garbage"]
    spec = PolicySpec("openai", model="llara-7b", base_url=server.url, timeout=0.5, retries=2)
    config = EvalConfig(spec, tasks=("visual_manipulation",), partitions=("L1",), episodes=2, warehouse=str(tmp_path), record=0)
    report = evaluate(config)
    assert report.episodes == 2 and report.unparsed_steps == 2
    rows = query(Warehouse.at(tmp_path), "SELECT seed, steps, trace FROM eval_episodes ORDER BY seed")[1]
    outcomes = [[s["outcome"] for s in trace] for _, _, trace in rows]
    assert outcomes == [[EXECUTED, UNPARSED, EXECUTED], [EXECUTED, UNPARSED, EXECUTED]]
    answers = [s["answer"] for _, _, trace in rows for s in trace]
    assert answers == [VALID, MALFORMED, VALID, VALID, MALFORMED, VALID]
    executed = rows[0][2][0]
    assert executed["pick_xy"] == [0.5, 0.6015625] and executed["rotation_deg"] == 30 and executed["error"] is None
    assert rows[0][2][1]["error"].startswith("no action in")
    assert len(server.requests) == 8  # 6 answers, plus the timed-out and the failed request
    assert query(Warehouse.at(tmp_path), "SELECT policy, model FROM eval_runs")[1] == [("openai", "llara-7b")]
