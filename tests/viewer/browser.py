"""A headless Chromium tab kept open on a page, driven over the DevTools protocol.

Unlike a one-shot ``chromium --screenshot``, the page stays loaded: a test can change the
view and take the next screenshot of the *same* page, which is how a teacher's browser sees
a switch to the next query (no reload).  The websocket client is tornado's (a meshcat
dependency), so nothing is installed for it.
"""

from __future__ import annotations

import asyncio
import base64
import contextlib
import io
import itertools
import json
import subprocess
import time
import urllib.request
from pathlib import Path

import numpy as np
from PIL import Image
from tornado.websocket import websocket_connect

START_TIMEOUT = 30.0
# How the viewer tests start Chromium: headless with software WebGL (swiftshader; the
# --use-gl=swiftshader spelling renders a blank page), and no calls to the network.
HEADLESS_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)


class HeadlessPage:
    def __init__(self, chromium: str, url: str, profile: Path, size: tuple[int, int]) -> None:
        profile.mkdir(parents=True, exist_ok=True)
        self.process = subprocess.Popen(
            [
                chromium,
                *HEADLESS_FLAGS,
                f"--user-data-dir={profile}",
                f"--window-size={size[0]},{size[1]}",
                "--remote-debugging-port=0",
                "--remote-allow-origins=*",
                url,
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        self._ids = itertools.count(1)
        self._loop = asyncio.new_event_loop()
        try:
            port = self._debugging_port(profile / "DevToolsActivePort")
            address = self._page_socket(port)

            async def connect():
                return await websocket_connect(address, max_message_size=256 * 1024 * 1024)

            self._socket = self._loop.run_until_complete(connect())
        except BaseException:
            self.close()
            raise

    def _debugging_port(self, port_file: Path) -> int:
        deadline = time.monotonic() + START_TIMEOUT
        while time.monotonic() < deadline:
            if port_file.is_file():
                lines = port_file.read_text().split()
                if lines:
                    return int(lines[0])
            if self.process.poll() is not None:
                raise RuntimeError(f"chromium exited with code {self.process.returncode}")
            time.sleep(0.05)
        raise TimeoutError("chromium did not open its debugging port")

    @staticmethod
    def _page_socket(port: int) -> str:
        deadline = time.monotonic() + START_TIMEOUT
        while time.monotonic() < deadline:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=5) as answer:
                pages = [t for t in json.load(answer) if t.get("type") == "page"]
            if pages:
                return pages[0]["webSocketDebuggerUrl"]
            time.sleep(0.05)
        raise TimeoutError("chromium opened no page")

    def call(self, method: str, timeout: float = 30.0, **params: object) -> dict:
        """One DevTools command and its result."""
        return self._loop.run_until_complete(asyncio.wait_for(self._call(method, params), timeout))

    async def _call(self, method: str, params: dict) -> dict:
        request_id = next(self._ids)
        await self._socket.write_message(
            json.dumps({"id": request_id, "method": method, "params": params})
        )
        while True:
            message = await self._socket.read_message()
            if message is None:
                raise ConnectionError("the DevTools connection closed")
            data = json.loads(message)
            if data.get("id") == request_id:
                if "error" in data:
                    raise RuntimeError(f"{method}: {data['error']}")
                return data["result"]

    def evaluate(self, expression: str, await_promise: bool = False) -> object:
        result = self.call(
            "Runtime.evaluate",
            expression=expression,
            returnByValue=True,
            awaitPromise=await_promise,
        )
        return result["result"].get("value")

    def wait_for(self, expression: str, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        while not self.evaluate(expression):
            if time.monotonic() > deadline:
                raise TimeoutError(f"the page never got to: {expression}")
            time.sleep(0.05)

    def messages_received(self) -> int:
        """Drawing commands the meshcat page has received over its websocket."""
        return int(self.evaluate("window.viewer ? viewer.num_messages_received : -1"))

    def wait_until_drawn(self, messages: int, timeout: float = 20.0) -> None:
        """Until the page has received ``messages`` commands and drawn a frame after them.

        The count is polled over DevTools (a wait chained on animation frames inside the
        page measured several frames slower in headless Chromium), then one frame is
        awaited: meshcat's own frame callback, which renders, runs before ours.
        """
        deadline = time.monotonic() + timeout
        while self.messages_received() < messages:
            if time.monotonic() > deadline:
                raise TimeoutError(f"the page received fewer than {messages} commands")
            time.sleep(0.002)
        self.evaluate(
            "new Promise(done => requestAnimationFrame(() => done(true)))", await_promise=True
        )

    def screenshot(self, keep: Path | None = None) -> np.ndarray:
        data = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        if keep is not None:
            keep.write_bytes(data)
        return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)

    def close(self) -> None:
        """End the DevTools connection and the browser (always the browser, whatever fails)."""
        try:
            socket = getattr(self, "_socket", None)
            if socket is not None:
                # Inside our loop: outside it, tornado looks for a current loop, which other
                # tests may have unset.
                async def close_socket() -> None:
                    socket.close()

                with contextlib.suppress(Exception):
                    self._loop.run_until_complete(close_socket())
            self._loop.close()
        finally:
            if self.process.poll() is None:
                self.process.terminate()
                try:
                    self.process.wait(10)
                except subprocess.TimeoutExpired:
                    self.process.kill()
                    self.process.wait()
