"""The web HMI (docs/hmi.md): one page, a WebSocket of live scan data, ``/metrics``, and the operator buttons.

Runs with aiohttp on the daemon's asyncio loop (the RTDE loop). Each WebSocket client gets the
cell's layout once, then one frame per ``1 / rate_hz`` s built from the last published images;
the journal's tail is sent when it changed. The Reset and Stop buttons exist only with
``control``: they need the operator token and write the operator bits through
``ControllerState.apply``, the path an RTDE client's input package takes, with source ``hmi``.
"""

from __future__ import annotations

import asyncio
import json
from importlib import resources
from typing import Any

from aiohttp import WSMsgType, web

from plc_runtime.ops.metrics import MetricsExporter
from plc_runtime.ops.operator_token import OperatorToken
from plc_runtime.ops.published import Published, layout, snapshot
from plc_runtime.rtde import registers

DEFAULT_RATE_HZ = 20.0
RESET_PULSE_S = 0.1  # as plc-runtime reset: FALSE, TRUE held 0.1 s, FALSE
COMMANDS = ("reset", "stop", "stop_release")


def _json(value: Any) -> str:
    return json.dumps(value, separators=(",", ":"), allow_nan=False)


async def operator_command(published: Published, name: str) -> None:
    """Reset (a rising edge) or the stop request, written as an RTDE input package is; source ``hmi``."""
    controller = published.controller
    assert controller is not None
    if name == "reset":
        for level, hold_s in ((False, 0.0), (True, RESET_PULSE_S), (False, 0.0)):
            controller.apply([registers.IN_RESET], [level], source="hmi")
            await asyncio.sleep(hold_s)
    else:
        controller.apply([registers.IN_STOP_REQUEST], [name == "stop"], source="hmi")


class HmiServer:
    """The HMI's HTTP server: ``/`` the page, ``/ws`` live data, ``/metrics``, ``/api/...``."""

    def __init__(
        self,
        published: Published,
        host: str,
        port: int,
        token: OperatorToken | None = None,
        rate_hz: float = DEFAULT_RATE_HZ,
    ):
        self.published = published
        self.host = host
        self.port = port
        self.token = token  # None: read-only, no buttons
        self.period_s = 1.0 / rate_hz
        self.metrics = MetricsExporter(published)
        self.clients: set[web.WebSocketResponse] = set()
        self.commands_refused = 0
        self._runner: web.AppRunner | None = None
        self._layout = layout(published.cfg)
        self._page = resources.files("plc_runtime.ops").joinpath("hmi.html").read_text(encoding="utf-8")

    def app(self) -> web.Application:
        app = web.Application()
        app.router.add_get("/", self._index)
        app.router.add_get("/ws", self._websocket)
        app.router.add_get("/metrics", self._metrics)
        app.router.add_get("/api/snapshot", self._snapshot)
        app.router.add_post("/api/command", self._command)
        return app

    async def start(self) -> None:
        self._runner = web.AppRunner(self.app(), access_log=None, handle_signals=False)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.host, self.port)
        await site.start()
        if self.port == 0:  # any free port: the one the kernel gave
            self.port = self._runner.addresses[0][1]

    async def close(self) -> None:
        for ws in list(self.clients):
            await ws.close()
        if self._runner is not None:
            await self._runner.cleanup()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    async def _index(self, request: web.Request) -> web.Response:
        control = "true" if self.token is not None else "false"
        page = self._page.replace("__CONTROL__", control)
        return web.Response(text=page, content_type="text/html", headers={"Cache-Control": "no-store"})

    async def _metrics(self, request: web.Request) -> web.Response:
        body, content_type = self.metrics.render()
        return web.Response(body=body, headers={"Content-Type": content_type})

    async def _snapshot(self, request: web.Request) -> web.Response:
        return web.Response(text=_json(snapshot(self.published)), content_type="application/json")

    def _frame(self, journal_seen: int) -> tuple[str | None, int]:
        data = snapshot(self.published)
        if data is None:
            return None, journal_seen
        lines = self.published.journal_lines()
        if lines != journal_seen:
            data["journal"] = [_json(event) for event in self.published.journal_tail()]
        data["image_age_s"] = min(self.published.image_age_s(), 1e9)
        data["type"] = "scan"
        return _json(data), lines

    async def _websocket(self, request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=10.0)
        await ws.prepare(request)
        self.clients.add(ws)
        receiver = asyncio.create_task(self._receive(ws))
        try:
            await ws.send_str(_json({"type": "layout", **self._layout, "control": self.token is not None}))
            journal_seen = -1
            loop = asyncio.get_running_loop()
            next_s = loop.time()
            while not ws.closed:
                frame, journal_seen = self._frame(journal_seen)
                if frame is not None:
                    await ws.send_str(frame)
                next_s += self.period_s
                delay_s = next_s - loop.time()
                if delay_s < 0:  # a slow client or a busy loop: no burst to catch up
                    next_s, delay_s = loop.time(), 0.0
                await asyncio.sleep(delay_s)
        except (ConnectionResetError, asyncio.CancelledError):
            pass
        finally:
            receiver.cancel()
            self.clients.discard(ws)
        return ws

    async def _receive(self, ws: web.WebSocketResponse) -> None:
        async for message in ws:  # the page sends nothing that matters; drain pings and close frames
            if message.type == WSMsgType.ERROR:
                break

    async def _command(self, request: web.Request) -> web.Response:
        if self.token is None:
            return web.json_response(
                {"error": "read-only HMI: start the daemon with --hmi-control for the buttons"}, status=403
            )
        try:
            body = await request.json()
        except (json.JSONDecodeError, UnicodeDecodeError):
            return web.json_response(
                {"error": 'the body must be JSON: {"command": ..., "token": ...}'}, status=400
            )
        name = body.get("command") if isinstance(body, dict) else None
        presented = request.headers.get("Authorization", "").removeprefix("Bearer ")
        if not presented and isinstance(body, dict):
            presented = str(body.get("token", ""))
        if name not in COMMANDS:
            return web.json_response({"error": f"command must be one of {', '.join(COMMANDS)}"}, status=400)
        if not self.token.check(presented):
            self.commands_refused += 1
            return web.json_response(
                {"error": f"operator token does not match the one in {self.token.path}"}, status=403
            )
        await operator_command(self.published, name)
        latest = self.published.output()
        return web.json_response({"command": name, "source": "hmi", "scan": latest.scan if latest else None})
