"""A small, strict HTTP/1.1 server on asyncio streams, for the monitor page.

The standard library has no asyncio HTTP server; the monitor needs little of HTTP: ``GET`` of a
few static files and JSON documents, one Server-Sent Events stream, one ``POST`` of a small JSON
body. Every request is read with limits and answered with ``Connection: close`` (but the event
stream, which stays open). What is refused gets a 4xx and is counted by reason in
:attr:`HttpServer.rejected`:

* a request head over :data:`MAX_HEAD` bytes or with more than :data:`MAX_HEADERS` headers
  (431), a body over :data:`MAX_BODY` bytes (413), a malformed request line or a body without
  ``Content-Length`` (400), a head not complete within :data:`HEAD_TIMEOUT_S` (408);
* a ``Host`` that is not the address the server listens on (421: a page on another site that
  resolves its name to 127.0.0.1, DNS rebinding), an ``Origin`` that is not the page's own (403);
* an unknown path (404), a method the path does not take (405);
* more than :data:`MAX_CONNECTIONS` connections at once (503); a handler's own error is a 500,
  counted as ``handler_error`` and logged.

Handlers are plain coroutines ``handler(request) -> Response``; an event stream is a
``Response`` with ``stream`` set, an async iterator of ready-encoded ``bytes`` chunks, written
with a bounded wait for each (a slow or vanished browser is disconnected, never waited for).
"""

from __future__ import annotations

import asyncio
import json
import logging
from dataclasses import dataclass, field
from http import HTTPStatus
from typing import AsyncIterator, Awaitable, Callable
from urllib.parse import parse_qs, urlsplit

from ..base.jsonfile import dumps

log = logging.getLogger("rthshil.monitor.http")

MAX_HEAD = 8192
MAX_HEADERS = 40
MAX_BODY = 4096
HEAD_TIMEOUT_S = 5.0
WRITE_TIMEOUT_S = 2.0
MAX_CONNECTIONS = 32


class HttpError(Exception):
    def __init__(self, status: int, reason: str, message: str = ""):
        super().__init__(message or reason)
        self.status, self.reason, self.message = status, reason, message or reason


@dataclass
class Request:
    method: str
    path: str
    query: dict[str, list[str]]
    headers: dict[str, str]
    body: bytes = b""
    peer: tuple | None = None

    def json(self) -> dict:
        try:
            doc = json.loads(self.body or b"{}")
        except (ValueError, UnicodeDecodeError):
            raise HttpError(400, "bad_json", "the body is not JSON") from None
        if not isinstance(doc, dict):
            raise HttpError(400, "bad_json", "the body must be a JSON object")
        return doc

    def arg(self, name: str, default: str | None = None) -> str | None:
        v = self.query.get(name)
        return v[0] if v else default


@dataclass
class Response:
    status: int = 200
    body: bytes = b""
    content_type: str = "application/json"
    headers: dict[str, str] = field(default_factory=dict)
    stream: AsyncIterator[bytes] | None = None

    @classmethod
    def json(cls, doc: object, status: int = 200) -> "Response":
        return cls(status, dumps(doc).encode())


Handler = Callable[[Request], Awaitable[Response]]

SECURITY_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "no-referrer",
    "Content-Security-Policy": "default-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:",
    "Cache-Control": "no-store",
}


class HttpServer:
    """Routes ``(method, path) -> handler`` on ``host:port``; see the module's rules."""

    def __init__(self, host: str, port: int):
        self.host, self.port = host, port
        self.routes: dict[str, dict[str, Handler]] = {}
        self.rejected: dict[str, int] = {}
        self.served = 0
        self.connections = 0
        self._server: asyncio.base_events.Server | None = None
        self._allowed_hosts: set[str] = set()

    def route(self, method: str, path: str, handler: Handler) -> None:
        self.routes.setdefault(path, {})[method] = handler

    def count(self, reason: str) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1

    async def start(self) -> int:
        self._server = await asyncio.start_server(self._connection, self.host, self.port, limit=MAX_HEAD)
        self.port = self._server.sockets[0].getsockname()[1]
        names = {self.host, "localhost", "127.0.0.1", "[::1]"} if self.host in ("127.0.0.1", "localhost", "::1") \
            else {self.host}
        self._allowed_hosts = {f"{n}:{self.port}" for n in names}
        return self.port

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
            await self._server.wait_closed()

    # -- one connection --------------------------------------------------------------------------
    async def _connection(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.connections += 1
        try:
            if self.connections > MAX_CONNECTIONS:
                raise HttpError(503, "too_many_connections")
            try:
                req = await asyncio.wait_for(self._read(reader), HEAD_TIMEOUT_S)
            except asyncio.TimeoutError:
                raise HttpError(408, "timeout") from None
            req.peer = writer.get_extra_info("peername")
            resp = await self._dispatch(req)
        except HttpError as e:
            self.count(e.reason)
            resp = Response.json({"error": e.message}, e.status)
        except Exception as exc:  # a handler's bug: a 500 and a log line, never a dead server
            self.count("handler_error")
            log.error("handler error: %r", exc)
            resp = Response.json({"error": "internal error (logged by the monitor)"}, 500)
        except (ConnectionError, asyncio.IncompleteReadError):
            self.connections -= 1
            writer.close()
            return
        try:
            await self._write(writer, resp)
        except (ConnectionError, asyncio.TimeoutError, OSError):
            self.count("client_gone")
        finally:
            self.connections -= 1
            writer.close()

    async def _read(self, reader: asyncio.StreamReader) -> Request:
        try:
            head = await reader.readuntil(b"\r\n\r\n")
        except asyncio.LimitOverrunError:
            raise HttpError(431, "oversize_head", f"the request head exceeds {MAX_HEAD} bytes") from None
        except ValueError:  # the limit, hit inside readuntil's buffer
            raise HttpError(431, "oversize_head", f"the request head exceeds {MAX_HEAD} bytes") from None
        try:
            lines = head.decode("latin-1").split("\r\n")
            method, target, version = lines[0].split(" ")
        except ValueError:
            raise HttpError(400, "bad_request", "a malformed request line") from None
        if not version.startswith("HTTP/1.") or not target.startswith("/"):
            raise HttpError(400, "bad_request", "a malformed request line")
        headers: dict[str, str] = {}
        for line in lines[1:]:
            if not line:
                continue
            name, sep, value = line.partition(":")
            if not sep or not name.strip():
                raise HttpError(400, "bad_request", "a malformed header")
            headers[name.strip().lower()] = value.strip()
        if len(headers) > MAX_HEADERS:
            raise HttpError(431, "oversize_head", f"more than {MAX_HEADERS} headers")
        url = urlsplit(target)
        body = b""
        if method in ("POST", "PUT", "PATCH"):
            try:
                length = int(headers["content-length"])
            except (KeyError, ValueError):
                raise HttpError(411 if "content-length" not in headers else 400, "no_length",
                                "a body needs a Content-Length") from None
            if length < 0 or length > MAX_BODY:
                raise HttpError(413, "oversize_body", f"the body exceeds {MAX_BODY} bytes")
            body = await reader.readexactly(length)
        return Request(method, url.path, parse_qs(url.query), headers, body)

    async def _dispatch(self, req: Request) -> Response:
        if req.headers.get("host", "") not in self._allowed_hosts:
            raise HttpError(421, "foreign_host", "this server answers to its own address only")
        origin = req.headers.get("origin")
        if origin is not None and origin not in {f"http://{h}" for h in self._allowed_hosts}:
            raise HttpError(403, "foreign_origin", "requests from another site are refused")
        methods = self.routes.get(req.path)
        if methods is None:
            raise HttpError(404, "not_found", f"no such path: {req.path[:100]}")
        handler = methods.get(req.method)
        if handler is None:
            raise HttpError(405, "method", f"{req.method[:10]} is not allowed on {req.path[:100]}")
        resp = await handler(req)
        self.served += 1
        return resp

    async def _write(self, writer: asyncio.StreamWriter, resp: Response) -> None:
        phrase = HTTPStatus(resp.status).phrase
        headers = {"Content-Type": resp.content_type, **SECURITY_HEADERS, **resp.headers}
        if resp.stream is None:
            headers |= {"Content-Length": str(len(resp.body)), "Connection": "close"}
        head = f"HTTP/1.1 {resp.status} {phrase}\r\n" + "".join(f"{k}: {v}\r\n" for k, v in headers.items()) + "\r\n"
        writer.write(head.encode("latin-1") + resp.body)
        await asyncio.wait_for(writer.drain(), WRITE_TIMEOUT_S)
        if resp.stream is not None:
            try:
                async for chunk in resp.stream:
                    writer.write(chunk)
                    await asyncio.wait_for(writer.drain(), WRITE_TIMEOUT_S)  # a stalled browser: disconnected
            finally:
                await resp.stream.aclose()  # type: ignore[attr-defined]
