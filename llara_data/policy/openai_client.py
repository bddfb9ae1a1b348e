"""The `openai` policy: any OpenAI-compatible chat-completions endpoint with image input
(vLLM, SGLang, Ollama, a hosted API) serving a fine-tuned VLM.

One request per step, as the paper's evaluation starts a new conversation at each step:
POST {base_url}/chat/completions with the query text and the front image as a PNG data
URL, temperature 0 (greedy, as the paper decodes), sent with `httpx`.

Timeouts, connection errors, 429 and 5xx are retried with exponential backoff (a 429's or
503's Retry-After is honoured, within a cap); any other 4xx is the user's to fix (a wrong
model name, a missing key) and stops the run at once, as do exhausted retries: a server
that cannot answer would otherwise score as a policy that fails every step.
"""

from __future__ import annotations

import base64
import os
import time
from typing import Any

import httpx

from llara_data.policy.interface import PolicyError, Query

BASE_URL_ENV = "OPENAI_BASE_URL"
API_KEY_ENV = "OPENAI_API_KEY"
MODEL_ENV = "LLARA_EVAL_MODEL"
DEFAULT_BASE_URL = "http://127.0.0.1:8000/v1"  # vLLM's `vllm serve` default
DEFAULT_TIMEOUT = 60.0
DEFAULT_RETRIES = 3
DEFAULT_MAX_TOKENS = 512  # a plan of every remaining step fits with room to spare
MAX_WAIT = 30.0  # seconds: the longest single wait before a retry


class OpenAIPolicy:
    """Asks a chat-completions endpoint; the answer is the first choice's message text."""

    def __init__(
        self,
        model: str,
        base_url: str = DEFAULT_BASE_URL,
        api_key: str | None = None,
        timeout: float = DEFAULT_TIMEOUT,
        retries: int = DEFAULT_RETRIES,
        max_tokens: int = DEFAULT_MAX_TOKENS,
        backoff: float = 0.5,
    ) -> None:
        self.model = model
        self.url = base_url.rstrip("/") + "/chat/completions"
        self.api_key = api_key
        self.timeout = timeout
        self.retries = retries
        self.max_tokens = max_tokens
        self.backoff = backoff

    def __repr__(self) -> str:  # never shows the key
        return f"OpenAIPolicy(model={self.model!r}, url={self.url!r})"

    def request_body(self, query: Query) -> dict[str, Any]:
        """The chat-completions request for one query: text first, then the image."""
        image = "data:image/png;base64," + base64.b64encode(query.png).decode("ascii")
        content = [{"type": "text", "text": query.text}, {"type": "image_url", "image_url": {"url": image}}]
        return {
            "model": self.model,
            "messages": [{"role": "user", "content": content}],
            "temperature": 0,
            "max_tokens": self.max_tokens,
        }

    def answer(self, query: Query) -> str:
        """The model's text for one query; PolicyError when the endpoint cannot give one."""
        return message_text(self.post(self.request_body(query)), self.url)

    def post(self, body: dict[str, Any]) -> Any:
        """POST `body` as JSON and return the decoded response, retrying what may pass."""
        headers = {"Accept": "application/json"}
        if self.api_key:
            headers["Authorization"] = f"Bearer {self.api_key}"
        last = ""
        with httpx.Client(timeout=self.timeout, headers=headers) as client:
            for attempt in range(self.retries + 1):
                wait = min(MAX_WAIT, self.backoff * 2**attempt)
                try:
                    response = client.post(self.url, json=body)
                except httpx.TransportError as exc:  # timeouts, refused or broken connections
                    last = f"{type(exc).__name__}: {exc}"
                else:
                    if not response.is_error:
                        try:
                            return response.json()
                        except ValueError:
                            start = response.content[:80]
                            raise PolicyError(f"{self.url} answered with something other than JSON: {start!r}") from None
                    detail = response.text[:300].strip() or response.reason_phrase
                    if response.status_code != 429 and response.status_code < 500:
                        raise PolicyError(f"HTTP {response.status_code} from {self.url}: {detail}")
                    last = f"HTTP {response.status_code} {detail}"
                    wait = max(wait, _retry_after(response.headers.get("Retry-After")))
                if attempt < self.retries:
                    time.sleep(wait)
        raise PolicyError(f"no answer from {self.url} after {self.retries + 1} tries; last: {last}")


def _retry_after(value: str | None) -> float:
    """A Retry-After header in seconds (its date form is ignored), within MAX_WAIT."""
    try:
        return min(MAX_WAIT, max(0.0, float(value or 0)))
    except ValueError:
        return 0.0


def message_text(response: Any, url: str) -> str:
    """The first choice's message content; a list of content parts is joined by its text."""
    try:
        content = response["choices"][0]["message"].get("content")
    except (KeyError, IndexError, TypeError, AttributeError):
        raise PolicyError(f"{url} did not answer as chat completions do (no choices[0].message)") from None
    if isinstance(content, list):
        return "".join(part.get("text", "") for part in content if isinstance(part, dict))
    return content if isinstance(content, str) else ""


def from_environment(
    model: str | None = None,
    base_url: str | None = None,
    api_key: str | None = None,
    timeout: float = DEFAULT_TIMEOUT,
    retries: int = DEFAULT_RETRIES,
    max_tokens: int = DEFAULT_MAX_TOKENS,
) -> OpenAIPolicy:
    """A policy from the arguments given, the rest from LLARA_EVAL_MODEL, OPENAI_BASE_URL and
    OPENAI_API_KEY; ValueError when no model is named anywhere."""
    model = model or os.environ.get(MODEL_ENV)
    if not model:
        raise ValueError(f"the openai policy needs a model: give --model or set {MODEL_ENV}")
    return OpenAIPolicy(
        model,
        base_url or os.environ.get(BASE_URL_ENV) or DEFAULT_BASE_URL,
        api_key or os.environ.get(API_KEY_ENV),
        timeout,
        retries,
        max_tokens,
    )
