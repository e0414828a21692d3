"""The monitor process: the page, its event stream and the operator's actions.

Paths:

================= ====== ===========================================================================
``/``             GET    the page (``static/index.html``)
``/static/...``   GET    the page's script and style, uPlot (shipped in the package: no CDN)
``/events``       GET    Server-Sent Events: ``state`` (the whole picture, first), then ``rows`` (20 per
                         second while rows arrive), ``status``, ``trial``, ``event``, ``meta``
``/api/state``    GET    the whole picture as JSON (what ``state`` carries)
``/api/window``   GET    replay: ``?t=END&span=S`` the rows of a time window
``/api/action``   POST   ``{"action": "stop"|"abort"|"hold"|"release", "token": "..."}``
``/api/health``   GET    the monitor's own counters (HTTP rejections, clients, frames dropped)
================= ====== ===========================================================================

Viewing needs nothing; an action needs the run's token (403 without it, counted). The monitor
forwards an accepted action to the real-time process, which checks the token again, applies it,
and answers; the page shows the answer. Each page's stream has a bounded queue
(:data:`CLIENT_QUEUE` frames): a page that cannot keep up loses frames (counted), and one that
stalls a write for 2 s is disconnected; the real-time process never waits for any of it.
"""

from __future__ import annotations

import asyncio
import itertools
import logging
from importlib import resources

from ..base.jsonfile import compact
from . import wire
from .http import HttpError, HttpServer, Request, Response
from .replay import Replay
from .state import MonitorState
from .token import same_token

log = logging.getLogger("rthshil.monitor")

TICK_S = 0.05
CLIENT_QUEUE = 100  # frames (5 s) a page may fall behind before it loses them
ACK_TIMEOUT_S = 2.0
STATIC = {"/": ("index.html", "text/html; charset=utf-8"),
          "/static/monitor.js": ("monitor.js", "text/javascript; charset=utf-8"),
          "/static/monitor.css": ("monitor.css", "text/css; charset=utf-8"),
          "/static/uPlot.iife.min.js": ("vendor/uplot/uPlot.iife.min.js", "text/javascript; charset=utf-8"),
          "/static/uPlot.min.css": ("vendor/uplot/uPlot.min.css", "text/css; charset=utf-8"),
          "/static/uPlot.LICENSE": ("vendor/uplot/LICENSE", "text/plain; charset=utf-8")}


def _sse(name: str, doc: object) -> bytes:
    return f"event: {name}\ndata: {compact(doc)}\n\n".encode()


class _Client:
    def __init__(self) -> None:
        self.queue: asyncio.Queue[bytes | None] = asyncio.Queue(CLIENT_QUEUE)
        self.dropped = 0


class _FeedProtocol(asyncio.DatagramProtocol):
    def __init__(self, app: "MonitorApp"):
        self.app = app

    def datagram_received(self, data: bytes, addr) -> None:
        self.app.feed_datagram(data)

    def error_received(self, exc: Exception) -> None:
        pass  # ICMP port unreachable: the real-time process has gone; its "end" (or not) says the rest


class MonitorApp:
    """The monitor: ``live`` (fed by a real-time process at ``server`` over UDP) or ``replay``."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8080, token: str | None = None,
                 server: tuple[str, int] | None = None, replay: Replay | None = None):
        self.http = HttpServer(host, port)
        self.token = token
        self.server_addr = server
        self.replay = replay
        self.state = replay.state if replay is not None else MonitorState("live")
        self.clients: set[_Client] = set()
        self.frames_dropped = 0
        self.frames_sent = 0
        self.encode_errors = 0
        self.transport: asyncio.DatagramTransport | None = None
        self.feed_port: int | None = None
        self._acks: dict[int, asyncio.Future] = {}
        self._requests = itertools.count(1)
        self._seq = 0
        self._tick_task: asyncio.Task | None = None
        self.ended = asyncio.Event()
        h = self.http
        for path in STATIC:
            h.route("GET", path, self._static)
        h.route("GET", "/events", self._events)
        h.route("GET", "/api/state", self._state)
        h.route("GET", "/api/window", self._window)
        h.route("GET", "/api/health", self._health)
        h.route("POST", "/api/action", self._action)

    async def start(self) -> int:
        """Listen (HTTP) and, live, open the feed socket; returns the HTTP port."""
        if self.replay is None and self.server_addr is not None:
            loop = asyncio.get_running_loop()
            self.transport, _ = await loop.create_datagram_endpoint(
                lambda: _FeedProtocol(self), local_addr=("127.0.0.1", 0), remote_addr=self.server_addr)
            self.feed_port = self.transport.get_extra_info("sockname")[1]
        port = await self.http.start()
        self._tick_task = asyncio.create_task(self._tick())
        return port

    async def close(self) -> None:
        if self._tick_task is not None:
            self._tick_task.cancel()
        for c in list(self.clients):
            try:
                c.queue.put_nowait(None)
            except asyncio.QueueFull:
                pass
        await self.http.close()
        if self.transport is not None:
            self.transport.close()

    # -- the feed -------------------------------------------------------------------------------
    def feed_datagram(self, data: bytes) -> None:
        msg = self.state.datagram(data)
        if msg is None:
            return
        if msg.kind == wire.ACK:
            fut = self._acks.pop(msg.body["request"], None)  # type: ignore[index]
            if fut is not None and not fut.done():
                fut.set_result(msg.body)
        elif msg.kind == wire.EVENT and msg.body[0] == "end":  # type: ignore[index]
            self.ended.set()

    async def _tick(self) -> None:
        while True:
            await asyncio.sleep(TICK_S)
            updates = self.state.take_updates()
            if updates and self.clients:
                try:
                    frame = b"".join(_sse(name, doc) for name, doc in updates)
                except ValueError as exc:  # a value JSON cannot carry: this tick's frame is lost, not the stream
                    self.encode_errors += 1
                    log.error("monitor frame not encoded: %r", exc)
                    continue
                self._broadcast(frame)

    def _broadcast(self, frame: bytes) -> None:
        for c in list(self.clients):
            try:
                c.queue.put_nowait(frame)
                self.frames_sent += 1
            except asyncio.QueueFull:
                c.dropped += 1
                self.frames_dropped += 1

    # -- handlers ---------------------------------------------------------------------------------
    async def _static(self, req: Request) -> Response:
        name, ctype = STATIC[req.path]
        body = resources.files("rthshil.monitor").joinpath("static", name).read_bytes()
        return Response(200, body, ctype, {"Cache-Control": "no-cache"})

    def _picture(self) -> dict:
        doc = self.replay.snapshot() if self.replay is not None else self.state.snapshot()
        doc["actions"] = {"enabled": self.replay is None and self.token is not None, "names": list(wire.ACTIONS)}
        return doc

    async def _state(self, req: Request) -> Response:
        return Response.json(self._picture())

    async def _health(self, req: Request) -> Response:
        return Response.json(self.health())

    def health(self) -> dict:
        return {"mode": self.state.mode, "clients": len(self.clients), "frames_sent": self.frames_sent,
                "frames_dropped": self.frames_dropped, "encode_errors": self.encode_errors, "http_rejected": dict(self.http.rejected),
                "http_served": self.http.served, "feed": dict(self.state.feed), "ended": self.state.ended}

    async def _window(self, req: Request) -> Response:
        if self.replay is None:
            raise HttpError(404, "not_found", "windows are for a replay")
        try:
            t, span = float(req.arg("t", "nan")), float(req.arg("span", "10"))  # type: ignore[arg-type]
            return Response.json(self.replay.window(t, min(span, 600.0)))
        except ValueError:
            raise HttpError(400, "bad_query", "t and span must be numbers, span positive") from None

    async def _events(self, req: Request) -> Response:
        client = _Client()
        client.queue.put_nowait(_sse("state", self._picture()))
        self.clients.add(client)
        return Response(200, b"", "text/event-stream", {"Cache-Control": "no-store"}, stream=self._stream(client))

    async def _stream(self, client: _Client):
        try:
            yield b"retry: 1000\n\n"
            while True:
                try:
                    frame = await asyncio.wait_for(client.queue.get(), 15.0)
                except asyncio.TimeoutError:
                    yield b": keep-alive\n\n"
                    continue
                if frame is None:
                    return
                yield frame
        finally:
            self.clients.discard(client)

    async def _action(self, req: Request) -> Response:
        doc = req.json()
        name, token = doc.get("action"), doc.get("token")
        if name not in wire.ACTIONS:
            raise HttpError(400, "bad_action", f"action must be one of {', '.join(wire.ACTIONS)}")
        if self.replay is not None or self.transport is None:
            raise HttpError(409, "no_robot", "a replay has no robot to act on")
        if self.token is None or not isinstance(token, str) or not same_token(token, self.token):
            raise HttpError(403, "bad_token", "the action needs this run's token (printed by the server at start)")
        request = next(self._requests)
        fut: asyncio.Future = asyncio.get_running_loop().create_future()
        self._acks[request] = fut
        self._seq += 1
        self.transport.sendto(wire.action(self._seq, name, request, token))
        try:
            ack = await asyncio.wait_for(fut, ACK_TIMEOUT_S)
        except asyncio.TimeoutError:
            self._acks.pop(request, None)
            raise HttpError(504, "no_answer", "the real-time process did not answer (has the run ended?)") from None
        log.warning("operator %s: %s%s", name, ack["what"], "" if ack["accepted"] else " (refused)")
        return Response.json({"action": name, "accepted": ack["accepted"], "what": ack["what"]},
                             200 if ack["accepted"] else 409)
