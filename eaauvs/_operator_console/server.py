"""The console process: a web page on 127.0.0.1, one WebSocket per page, fed live from Zenoh or from a recording.

Server to page, JSON frames:

- ``hello`` once: the mode (``live`` or ``replay``), who signs (``signer``, ``role``), whether this console
  can command and, if not, why (``why_not``: no keys, a viewer, a replay);
- ``frame`` as soon as telemetry, truth, an event, a decision, the safety state or the authority arrives
  (at most one every :data:`MIN_FRAME_GAP_S`), and at least at :data:`FRAME_HZ`: the link (the Zenoh
  session, its peers; or the replay's play head) and, per vehicle, what changed since the page's last
  frame: the latest telemetry, truth, representations, health, decision, safety state, authority, chart
  and camera frame, and the new plot samples, events, reached waypoints and command replies. ``age_s`` is the time since anything last arrived from the vehicle;
- ``answer``: the vehicle's (or the console's own) answer to one of this page's commands, by its id;
- ``reset``: a replay jumped back; the page clears its histories (the next frame refills them).

Page to server:

- ``{"type": "command", "id", "vehicle", "command", "body"}``: the server builds the command's model,
  signs it with the operator's key and puts it on ``eaauvs/<vehicle>/operator/<command>``;
- ``{"type": "replay", "action": "play" | "pause" | "speed" | "seek", "value"}`` in replay.

The WebSocket takes only pages served by this console (their ``Origin``): another web site open in the
operator's browser cannot command the vehicle through it.
"""

from __future__ import annotations

import asyncio
import json
import logging
import signal
import sys
import time
import webbrowser
from dataclasses import dataclass, field
from itertools import count
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web

from .._errors import ConsoleError, EaauvsError
from .._keys import check_name
from .._messages import Message
from .live import CommandAuth, Link, load_auth
from .replay import Replay
from .state import QUIET_COMMANDS, Cursor, VehicleState, vehicle_of

__all__ = ["ConsoleOptions", "Console", "serve", "ConsoleError", "FRAME_HZ", "MIN_FRAME_GAP_S", "STATIC"]

log = logging.getLogger("eaauvs.console")

FRAME_HZ = 10.0  # Hz, the frames' least rate (the link's state, the replay's play head, representations)
MIN_FRAME_GAP_S = 0.01  # s between two frames at least, however fast messages arrive
#: what sends a frame at once rather than at the next 1 / FRAME_HZ: what an operator watches move, or must see now
PUSHED = frozenset({"telemetry", "truth", "event", "decision", "safety", "authority", "chart"})
STATIC = Path(__file__).parent / "static"
HOST = "127.0.0.1"
MAX_PAGE_MESSAGE = 64 * 1024


@dataclass
class ConsoleOptions:
    connect: list[str] = field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    vehicles: list[str] = field(default_factory=list)
    port: int = 8470
    keys: Path | None = None
    role: str = "operator"
    name: str | None = None
    replay: Path | None = None
    browser: bool = True


@dataclass
class _Page:
    id: int
    ws: web.WebSocketResponse
    cursors: dict[str, Cursor] = field(default_factory=dict)


class Console:
    """The vehicles' states, the pages, and the source that feeds them (a :class:`Link` or a :class:`Replay`)."""

    def __init__(self, options: ConsoleOptions) -> None:
        self.options = options
        for v in options.vehicles:
            try:
                check_name(v, "vehicle name")
            except EaauvsError as exc:
                raise ConsoleError(str(exc)) from None
        self.auth: CommandAuth = load_auth(options.keys, options.role, options.name, options.replay is not None)
        self.replay: Replay | None = Replay(options.replay) if options.replay is not None else None
        self.link: Link | None = None
        if self.replay is None:
            self.link = Link(options.connect, options.keys, options.role, options.vehicles, self.auth,
                             self._deliver, self._answer)
        self.states: dict[str, VehicleState] = {}
        for v in options.vehicles or (self.replay.vehicles if self.replay else []):
            self._state(v)
        self.pages: dict[int, _Page] = {}
        self._wake = asyncio.Event()  # something arrived that the pages should show at once
        self._ids = count(1)
        self.port = options.port

    # -- states ------------------------------------------------------------------------------------

    def _now(self) -> float:
        return self.replay.position_s if self.replay is not None else time.monotonic()

    def _state(self, vehicle: str) -> VehicleState:
        s = self.states.get(vehicle)
        if s is None:
            s = self.states[vehicle] = VehicleState(vehicle, self._now)
            if self.link is not None:
                self.link.present(vehicle)
        return s

    def _deliver(self, what: str, key: str, msg: Message, at: float | None = None) -> None:
        vehicle = vehicle_of(key)
        if not vehicle or (self.options.vehicles and vehicle not in self.options.vehicles):
            return
        self._state(vehicle).ingest(what, key, msg, at)
        if what in PUSHED:
            self._wake.set()

    def _answer(self, vehicle: str, answer: dict[str, Any]) -> None:
        request = answer.get("request") or {}
        if answer.get("origin") == "console" and answer.get("command") not in QUIET_COMMANDS:
            # the console's own (not sent, or no answer in time): into the command log
            self._state(vehicle).add_reply({k: v for k, v in answer.items() if k != "request"})
        page = self.pages.get(request.get("page")) if isinstance(request, dict) else None
        if page is not None:
            self._send(page, {"type": "answer", "vehicle": vehicle, "id": request.get("id"), **{
                k: v for k, v in answer.items() if k != "request"}})

    def _reset(self) -> None:
        for v in list(self.states):
            self.states[v] = VehicleState(v, self._now)
        for page in self.pages.values():
            page.cursors.clear()
            self._send(page, {"type": "reset"})

    def _replay_feed(self, what: str, key: str, msg: Message, at: float) -> None:
        self._deliver(what, key, msg, at)

    # -- frames ------------------------------------------------------------------------------------

    def hello(self) -> dict[str, Any]:
        return {"type": "hello", "mode": "replay" if self.replay is not None else "live",
                "signer": self.auth.name, "role": self.auth.role, "can_command": self.auth.signer is not None,
                "why_not": self.auth.why_not, "vehicles": sorted(self.states),
                "endpoints": [] if self.replay is not None else self.options.connect,
                "replay": self.replay.status() if self.replay is not None else None, "frame_hz": FRAME_HZ}

    def frame(self, page: _Page) -> dict[str, Any]:
        vehicles = {}
        for name, state in self.states.items():
            cursor = page.cursors.setdefault(name, Cursor())
            vehicles[name] = state.delta(cursor)
        out: dict[str, Any] = {"type": "frame", "vehicles": vehicles}
        if self.replay is not None:
            out["replay"] = self.replay.status()
        if self.link is not None:
            out["link"] = self.link.link_status()
        return out

    def _send(self, page: _Page, msg: dict[str, Any]) -> None:
        if page.ws.closed:
            return
        try:
            task = asyncio.get_running_loop().create_task(page.ws.send_str(json.dumps(msg, separators=(",", ":"))))
        except RuntimeError:
            return
        self._sends.add(task)
        task.add_done_callback(self._sends.discard)

    async def _frames(self) -> None:
        """Sends each page a frame when something in :data:`PUSHED` arrives, at most every
        :data:`MIN_FRAME_GAP_S`, and otherwise every 1 / :data:`FRAME_HZ` s."""
        dt = 1.0 / FRAME_HZ
        last = last_sent = time.monotonic()
        while True:
            try:
                await asyncio.wait_for(self._wake.wait(), max(0.0, dt - (time.monotonic() - last_sent)))
            except TimeoutError:
                pass
            gap = MIN_FRAME_GAP_S - (time.monotonic() - last_sent)
            if gap > 0:
                await asyncio.sleep(gap)
            now = time.monotonic()
            if self.replay is not None:
                self.replay.advance(now - last, self._replay_feed)
            last = now
            self._wake.clear()  # what the replay fed, and what came before, goes in this frame
            for page in list(self.pages.values()):
                if page.ws.closed:
                    continue
                try:
                    await page.ws.send_str(json.dumps(self.frame(page), separators=(",", ":")))
                except (ConnectionError, RuntimeError):
                    pass
            last_sent = time.monotonic()

    # -- the web side ------------------------------------------------------------------------------

    def app(self) -> web.Application:
        app = web.Application(client_max_size=MAX_PAGE_MESSAGE)
        app.router.add_get("/", self._index)
        app.router.add_get("/ws", self._ws)
        app.router.add_get("/favicon.ico", self._favicon)
        app.router.add_static("/static/", STATIC, show_index=False)
        app.on_response_prepare.append(self._headers)
        return app

    async def _headers(self, request: web.Request, response: web.StreamResponse) -> None:
        response.headers["Cache-Control"] = "no-store"
        response.headers["X-Content-Type-Options"] = "nosniff"
        response.headers["Content-Security-Policy"] = (
            "default-src 'self'; img-src 'self' data:; connect-src 'self'; style-src 'self'; script-src 'self'")

    async def _index(self, request: web.Request) -> web.FileResponse:
        return web.FileResponse(STATIC / "index.html")

    async def _favicon(self, request: web.Request) -> web.FileResponse:
        return web.FileResponse(STATIC / "favicon.svg")

    def _origin_ok(self, request: web.Request) -> bool:
        origin = request.headers.get("Origin")
        if origin is None:
            return True  # not a browser (a browser always sends it on a WebSocket)
        return origin in (f"http://{HOST}:{self.port}", f"http://localhost:{self.port}")

    async def _ws(self, request: web.Request) -> web.StreamResponse:
        if not self._origin_ok(request):
            return web.Response(status=403, text="this console takes WebSockets only from its own page")
        ws = web.WebSocketResponse(heartbeat=5.0, max_msg_size=MAX_PAGE_MESSAGE)
        await ws.prepare(request)
        page = _Page(next(self._ids), ws)
        self.pages[page.id] = page
        try:
            await ws.send_str(json.dumps(self.hello()))
            await ws.send_str(json.dumps(self.frame(page), separators=(",", ":")))
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    continue
                try:
                    data = json.loads(msg.data)
                except ValueError:
                    continue
                if isinstance(data, dict):
                    self._on_page(page, data)
        finally:
            self.pages.pop(page.id, None)
        return ws

    def _on_page(self, page: _Page, data: dict[str, Any]) -> None:
        kind = data.get("type")
        if kind == "command":
            vehicle, command = str(data.get("vehicle", "")), str(data.get("command", ""))
            body = data.get("body") if isinstance(data.get("body"), dict) else {}
            request = {"page": page.id, "id": data.get("id")}
            if self.link is None or vehicle not in self.states:
                why = self.auth.why_not or f"no vehicle {vehicle!r}"
                reply = {"command": command, "accepted": False, "reason": f"not sent: {why}", "origin": "console"}
                self._send(page, {"type": "answer", "vehicle": vehicle, "id": data.get("id"), **reply})
                return
            local = self.link.command(vehicle, command, body, request)
            if local is not None:
                self._answer(vehicle, local)
        elif kind == "replay" and self.replay is not None:
            action, value = data.get("action"), data.get("value")
            if action == "play":
                if self.replay.position_s >= self.replay.duration_s:
                    self.replay.seek(0.0, self._reset, self._replay_feed)
                self.replay.playing = True
            elif action == "pause":
                self.replay.playing = False
            elif action == "speed" and isinstance(value, (int, float)):
                self.replay.set_speed(value)
            elif action == "seek" and isinstance(value, (int, float)):
                self.replay.seek(value, self._reset, self._replay_feed)

    async def run(self) -> None:
        self._sends: set[asyncio.Task[Any]] = set()
        runner = web.AppRunner(self.app(), handle_signals=False, access_log=None)
        await runner.setup()
        site = web.TCPSite(runner, HOST, self.options.port)
        try:
            await site.start()
        except OSError as exc:
            await runner.cleanup()
            raise ConsoleError(f"cannot serve on {HOST}:{self.options.port}: {exc.strerror or exc}; "
                               "give another --port (0 picks a free one)") from None
        server = getattr(site, "_server", None)
        sockets = getattr(server, "sockets", None) or []
        if sockets:
            self.port = sockets[0].getsockname()[1]
        url = f"http://{HOST}:{self.port}/"
        source = f"replay of {self.options.replay}" if self.replay is not None else \
            f"live from {', '.join(self.options.connect)}"
        print(f"eaauvs console: {url} ({source}; {'commands as ' + self.auth.name if self.auth.signer else 'watching only: ' + self.auth.why_not})",
              file=sys.stderr, flush=True)
        if self.options.browser:
            webbrowser.open(url)
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                loop.add_signal_handler(sig, stop.set)
            except (NotImplementedError, RuntimeError):
                pass
        try:
            async with asyncio.TaskGroup() as tg:
                tasks = [tg.create_task(self._frames())]
                if self.link is not None:
                    tasks.append(tg.create_task(self.link.run()))
                await stop.wait()
                for t in tasks:
                    t.cancel()
        finally:
            for page in list(self.pages.values()):
                await page.ws.close()
            await runner.cleanup()
            if self.link is not None:
                self.link.close()


def serve(options: ConsoleOptions) -> int:
    """Run the console until SIGINT or SIGTERM; the exit code."""
    from .._event_loop import run

    console = Console(options)
    run(console.run())
    return 0
