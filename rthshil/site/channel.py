"""The byte transports a site client talks over: a TCP stream or UDP datagrams (asyncio).

Both give a session whole messages of a known size (:meth:`Channel.receive`) and take its
replies (:meth:`Channel.send`). Over TCP a message is the next ``n`` bytes of the stream; over
UDP it is one datagram, or several of at most :data:`~rthshil.protocol.opensees.UDP_CHUNK_BYTES`
for a message longer than that (as OpenFresco's UDP socket splits them). A datagram that does
not fit what is expected is a :class:`~rthshil.protocol.opensees.ProtocolError`; the peer closing
or going silent is :class:`ClientGone`.
"""

from __future__ import annotations

import asyncio
import socket
from typing import Protocol

from ..protocol.opensees import UDP_CHUNK_BYTES, ProtocolError


class ClientGone(ConnectionError):
    """The client closed the connection, vanished mid-message or said nothing for too long."""


class Channel(Protocol):
    peer: str  # the client's address, "HOST:PORT"

    async def receive(self, n: int, timeout_s: float) -> bytes:
        """The next message of exactly ``n`` bytes."""
        ...

    def send(self, data: bytes) -> None: ...

    def close(self) -> None: ...


class TcpChannel(asyncio.Protocol):
    """A client's TCP stream, buffered here: a message already received costs no wait at all (a
    real-time client sends seven messages per 1 ms step; a task and a timer for each would be
    half of that millisecond on a loaded 2-core machine)."""

    def __init__(self) -> None:
        self.peer = "?"
        self.transport: asyncio.Transport | None = None
        self.buffer = bytearray()
        self.bytes_in = self.bytes_out = 0
        self.closed = False
        self._waiter: asyncio.Future[None] | None = None
        self._quickack = getattr(socket, "TCP_QUICKACK", None)  # a Linux socket option
        self.sock = None

    # -- asyncio.Protocol ---------------------------------------------------------------------
    def connection_made(self, transport) -> None:
        self.transport = transport
        peer = transport.get_extra_info("peername")
        self.peer = f"{peer[0]}:{peer[1]}" if peer else "?"
        self.sock = transport.get_extra_info("socket")
        if self.sock is not None:
            self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    def data_received(self, data: bytes) -> None:
        self.buffer += data
        self._ack_now()
        self._wake()

    def connection_lost(self, exc) -> None:
        self.closed = True
        self._wake()

    def _wake(self) -> None:
        w = self._waiter
        if w is not None and not w.done():
            w.set_result(None)

    def _ack_now(self) -> None:
        """Acknowledge at once. A client sends a message that needs no reply (a trial) and then one that
        does: with the kernel's delayed acknowledgement and the client's Nagle, the second waits
        up to 40 ms for the first's ACK. Linux clears TCP_QUICKACK after a while, so it is set
        after every read (measured: 1500 genericClient steps took 60 s without it, 0.7 s with it)."""
        if self.sock is not None and self._quickack is not None:
            try:
                self.sock.setsockopt(socket.IPPROTO_TCP, self._quickack, 1)
            except OSError:
                pass

    # -- Channel ------------------------------------------------------------------------------
    async def receive(self, n: int, timeout_s: float) -> bytes:
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        while len(self.buffer) < n:
            if self.closed:
                got = len(self.buffer)
                raise ClientGone("the client closed the connection" if not got else
                                 f"the client closed the connection {got} bytes into a message of {n}")
            left = deadline - loop.time()
            if left <= 0:
                raise ClientGone(f"the client said nothing for {timeout_s:g} s")
            self._waiter = loop.create_future()
            timer = loop.call_later(left, self._wake)
            try:
                await self._waiter
            finally:
                timer.cancel()
                self._waiter = None
        data = bytes(self.buffer[:n])
        del self.buffer[:n]
        self.bytes_in += n
        return data

    def send(self, data: bytes) -> None:
        t = self.transport
        if t is not None and not t.is_closing():
            t.write(data)
            self.bytes_out += len(data)

    def close(self) -> None:
        t = self.transport
        if t is not None and not t.is_closing():
            t.close()


class UdpChannel:
    """One client's datagrams, put here by the site's UDP endpoint (:mod:`rthshil.site.listener`)."""

    def __init__(self, transport: asyncio.DatagramTransport, addr: tuple[str, int], max_queue: int = 256):
        self.transport = transport
        self.addr = addr
        self.peer = f"{addr[0]}:{addr[1]}"
        self.queue: asyncio.Queue[bytes] = asyncio.Queue(max_queue)
        self.overflow = 0  # datagrams dropped because the session did not keep up (a flood)
        self.bytes_in = self.bytes_out = 0
        self.closed = False

    def put(self, data: bytes) -> None:
        try:
            self.queue.put_nowait(data)
        except asyncio.QueueFull:
            self.overflow += 1

    async def receive(self, n: int, timeout_s: float) -> bytes:
        parts: list[bytes] = []
        got = 0
        while got < n:
            try:
                data = await asyncio.wait_for(self.queue.get(), timeout_s)
            except TimeoutError:
                raise ClientGone(f"the client said nothing for {timeout_s:g} s") from None
            if self.closed:
                raise ClientGone("the channel was closed")
            if got + len(data) > n or (len(data) != min(n - got, UDP_CHUNK_BYTES)):
                raise ProtocolError(f"a datagram of {len(data)} bytes where {min(n - got, UDP_CHUNK_BYTES)} "
                                    f"were expected (a message of {n})")
            parts.append(data)
            got += len(data)
        self.bytes_in += n
        return b"".join(parts)

    def send(self, data: bytes) -> None:
        if self.closed:
            return
        for i in range(0, len(data), UDP_CHUNK_BYTES):
            self.transport.sendto(data[i:i + UDP_CHUNK_BYTES], self.addr)
        self.bytes_out += len(data)

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.queue.put_nowait(b"") if not self.queue.full() else None


__all__ = ["Channel", "ClientGone", "TcpChannel", "UdpChannel"]
