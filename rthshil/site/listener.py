"""Where the site's client connects: a TCP server or a UDP endpoint that admits one client (asyncio).

Only the configured client's address is admitted; anyone else is refused at once and counted
(``foreign_client``). One session per run: a second connection while the first runs, or after it,
is refused and counted (``second_client``). Over UDP the first datagram from the client opens the
session; datagrams from another address are refused the same way, and a flood that the session
cannot keep up with is dropped and counted (``udp_overflow``) rather than queued without bound.
"""

from __future__ import annotations

import asyncio
import socket
from typing import Callable

from .channel import Channel, TcpChannel, UdpChannel
from .session import Session, SessionReport


class AdmittingChannel(TcpChannel):
    """A TCP channel that asks the listener to admit it once connected."""

    def __init__(self, listener: SiteListener):
        super().__init__()
        self.listener = listener

    def connection_made(self, transport) -> None:
        super().connection_made(transport)
        self.listener.admit_tcp(self)


def resolve_client(host: str) -> str:
    """The client's IPv4 address (a name is resolved once, here)."""
    try:
        return socket.gethostbyname(host)
    except OSError as exc:
        raise ValueError(f"the client '{host}' does not resolve: {exc}") from None


class SiteListener:
    def __init__(self, transport: str, host: str, port: int, client_ip: str,
                 make_session: Callable[[Channel, bool], Session]):
        self.transport = transport
        self.host, self.port = host, port
        self.client_ip = client_ip
        self.make_session = make_session
        self.refused: dict[str, int] = {}
        self.sessions = 0
        self.report: SessionReport | None = None
        self.done: asyncio.Future[SessionReport] = asyncio.get_running_loop().create_future()
        self._server: asyncio.base_events.Server | None = None
        self._udp: asyncio.DatagramTransport | None = None
        self._udp_channel: UdpChannel | None = None
        self._tasks: set[asyncio.Task] = set()

    def _refuse(self, why: str) -> None:
        self.refused[why] = self.refused.get(why, 0) + 1

    async def start(self) -> int:
        """Listen; the port bound (``port`` 0: one the system chose)."""
        if self.transport == "tcp":
            loop = asyncio.get_running_loop()
            self._server = await loop.create_server(self._tcp_channel, self.host, self.port, reuse_address=True)
            return self._server.sockets[0].getsockname()[1]
        loop = asyncio.get_running_loop()
        listener = self

        class Endpoint(asyncio.DatagramProtocol):
            def datagram_received(self, data: bytes, addr) -> None:
                listener.datagram(data, addr)

        self._udp, _ = await loop.create_datagram_endpoint(Endpoint, local_addr=(self.host, self.port))
        return self._udp.get_extra_info("sockname")[1]

    def _admit(self, ip: str) -> bool:
        if ip != self.client_ip:
            self._refuse("foreign_client")
            return False
        if self.sessions:
            self._refuse("second_client")
            return False
        self.sessions += 1
        return True

    def _tcp_channel(self) -> TcpChannel:
        return AdmittingChannel(self)

    def admit_tcp(self, channel: TcpChannel) -> None:
        """A TCP connection was made: start its session, or refuse it."""
        ip = channel.peer.rsplit(":", 1)[0]
        if not self._admit(ip):
            channel.close()
            return
        task = asyncio.ensure_future(self._session(self.make_session(channel, False)))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    def datagram(self, data: bytes, addr) -> None:
        """One datagram from ``addr``: to the session, or refused."""
        ch = self._udp_channel
        if ch is not None and addr[:2] == ch.addr[:2]:
            if not ch.closed:
                ch.put(data)
            else:
                self._refuse("after_session")
            return
        if ch is not None and addr[0] == self.client_ip:
            self._refuse("second_client")
            return
        if not self._admit(addr[0]):
            return
        assert self._udp is not None
        self._udp_channel = UdpChannel(self._udp, addr[:2])
        self._udp_channel.put(data)
        task = asyncio.ensure_future(self._session(self.make_session(self._udp_channel, True)))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _session(self, session: Session) -> None:
        report = await session.run()
        self.report = report
        if not self.done.done():
            self.done.set_result(report)

    def close(self) -> None:
        if self._server is not None:
            self._server.close()
        if self._udp is not None:
            self._udp.close()
        for t in self._tasks:
            t.cancel()

    def summary(self) -> dict:
        ch = self._udp_channel
        refused = dict(self.refused)
        if ch is not None and ch.overflow:
            refused["udp_overflow"] = ch.overflow
        return {"transport": self.transport, "client": self.client_ip, "sessions": self.sessions,
                "refused": refused, "session": None if self.report is None else self.report.as_dict()}


__all__ = ["SiteListener", "resolve_client"]
