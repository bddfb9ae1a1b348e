"""Screenshot a page of the Prefect UI with headless Chromium, driven over the DevTools protocol.

Why not `chromium --screenshot`: the run page is a JS app whose log list is longer than any
window, and the interesting part (stage progress, the summary, the task states) is below the
fold or behind a tab. Driving Chromium lets us click the tab and scroll after the app has
loaded, then take one ordinary screenshot of the window. Nothing on the page is altered.

    .venv/bin/python docs/prefect-ui-shot.py URL OUT.png [--wait-for TEXT] [--tab LABEL] [--scroll-to TEXT]
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import itertools
import json
import shutil
import subprocess
import tempfile
import time
import urllib.request

import websockets

PORT = 9333


async def _drive(ws_url: str, args: argparse.Namespace) -> bytes:
    counter = itertools.count(1)
    async with websockets.connect(ws_url, max_size=64 * 2**20) as ws:

        async def call(method: str, **params: object) -> dict:
            msg_id = next(counter)
            await ws.send(json.dumps({"id": msg_id, "method": method, "params": params}))
            while True:
                reply = json.loads(await ws.recv())
                if reply.get("id") == msg_id:
                    if "error" in reply:
                        raise RuntimeError(f"{method}: {reply['error']}")
                    return reply.get("result", {})

        async def js(expr: str) -> object:
            result = await call("Runtime.evaluate", expression=expr, returnByValue=True, awaitPromise=True)
            return result.get("result", {}).get("value")

        async def wait_for(expr: str, what: str, seconds: float = 60) -> None:
            deadline = time.monotonic() + seconds
            while not await js(expr):
                if time.monotonic() > deadline:
                    raise SystemExit(f"gave up waiting for {what}")
                await asyncio.sleep(0.5)

        await call("Emulation.setDeviceMetricsOverride", width=args.width, height=args.height,
                   deviceScaleFactor=1, mobile=False)
        await call("Page.enable")
        await call("Page.navigate", url=args.url)
        await wait_for(f"document.body && document.body.innerText.includes({json.dumps(args.wait_for)})",
                       f"text {args.wait_for!r} on the page")
        if args.tab:
            tab = json.dumps(args.tab)
            find_tab = f"[...document.querySelectorAll('body *')].filter(e => e.innerText && e.innerText.trim() === {tab}).pop()"
            await wait_for(f"!!{find_tab}", f"tab {args.tab}")
            await js(f"{find_tab}.click()")
        if args.scroll_to:
            needle = json.dumps(args.scroll_to)
            find = (f"[...document.querySelectorAll('body *')].filter(e => e.children.length === 0"
                    f" && e.textContent.includes({needle}))[0]")
            await wait_for(f"!!{find}", f"text {args.scroll_to!r}")
            await js(f"{find}.scrollIntoView({{block: 'start'}}); window.scrollBy(0, -60)")  # clear the sticky date bar
        await asyncio.sleep(args.settle)
        shot = await call("Page.captureScreenshot", format="png")
        return base64.b64decode(shot["data"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("url")
    parser.add_argument("out")
    parser.add_argument("--wait-for", default="Task runs", help="text that shows the app has loaded its data")
    parser.add_argument("--tab", help="click the tab with this label first (e.g. 'Task Runs')")
    parser.add_argument("--scroll-to", help="scroll so the first element with this text is at the top")
    parser.add_argument("--width", type=int, default=1600)
    parser.add_argument("--height", type=int, default=1000)
    parser.add_argument("--settle", type=float, default=3.0, help="seconds to let the page draw before the shot")
    args = parser.parse_args()

    profile = tempfile.mkdtemp(prefix="prefect-ui-shot-")
    browser = subprocess.Popen(
        ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={profile}",
         f"--remote-debugging-port={PORT}", "--remote-debugging-address=127.0.0.1", "about:blank"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{PORT}/json/list") as reply:
                    pages = [t for t in json.load(reply) if t["type"] == "page"]
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise SystemExit("chromium did not open its DevTools port")
                time.sleep(0.3)
        png = asyncio.run(_drive(pages[0]["webSocketDebuggerUrl"], args))
        with open(args.out, "wb") as f:
            f.write(png)
        print(f"{args.out}: {len(png) // 1024} KiB")
    finally:
        browser.terminate()
        browser.wait(timeout=10)
        shutil.rmtree(profile, ignore_errors=True)


if __name__ == "__main__":
    main()
