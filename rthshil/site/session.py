"""One client's session with the site: the set-up, then its messages until DIE (asyncio).

:class:`GenericClientSession` speaks OpenSees' ``genericClient`` element, :class:`ActorSession`
OpenFresco's ActorSite (a ShadowSite client); both then answer the same actions from the
:class:`~rthshil.control.site.SiteCore`:

* ``setTrialResponse`` puts the trial into the core (a refused one, beyond the limits or not
  finite, ends the session with the robot held: the protocol has no way to say no);
* ``getForce`` (``getDaqResponse``) waits for the reading: in slow mode until the hold has been
  read, in real time until the step's instant, and answers the measured force (and displacement);
* the stiffness answers come from the core, damping and mass too, at once;
* ``commitState`` is counted, ``DIE`` ends the session cleanly.

Anything that does not fit the protocol (a set-up of the wrong size, an unknown action, a message
of the wrong length) ends the session with a :class:`~rthshil.protocol.opensees.ProtocolError`;
a client that closes or goes silent with :class:`~rthshil.site.channel.ClientGone`. Either way
the robot is held where it is, and the reason is the run's fault.
"""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..control.site import SiteCore
from ..protocol import opensees as p
from .channel import Channel, ClientGone


class Refused(RuntimeError):
    """The site refused a trial: the session ends, the robot held."""


@dataclass
class SessionReport:
    protocol: str
    peer: str
    ended: str = "running"  # DIE, refused, protocol error, client gone
    reason: str | None = None
    messages: dict[str, int] = field(default_factory=dict)
    data_size: int | None = None
    dofs: int | None = None
    byte_order: str | None = None
    reading_wait_ms_max: float = 0.0

    def as_dict(self) -> dict:
        return {"protocol": self.protocol, "peer": self.peer, "ended": self.ended, "reason": self.reason,
                "messages": dict(self.messages), "data_size": self.data_size, "dofs": self.dofs,
                "byte_order": self.byte_order, "reading_wait_ms_max": self.reading_wait_ms_max}


class Session:
    """What both protocols share: waiting for the core, and answering its actions."""

    protocol = "session"

    def __init__(self, core: SiteCore, channel: Channel, force_now: Callable[[float], np.ndarray],
                 silent_after_s: float, reading_timeout_s: float = 30.0, clock: Callable[[], float] = time.monotonic,
                 udp: bool = False):
        self.udp = udp
        self.core = core
        self.channel = channel
        self.force_now = force_now
        self.silent_after_s = silent_after_s
        self.reading_timeout_s = reading_timeout_s
        self.clock = clock
        self.report = SessionReport(self.protocol, channel.peer)
        self.layout: p.Layout | None = None
        self._reading = asyncio.Event()
        self._matrices: dict[int, bytes] = {}
        core.on_ready = self._reading.set

    async def run(self) -> SessionReport:
        """The whole session; never raises for what the client does."""
        r = self.report
        try:
            await self.setup()
            while True:
                if await self.message():
                    r.ended = "DIE"
                    break
        except p.ProtocolError as exc:
            r.ended, r.reason = "protocol error", f"malformed message from {r.peer}: {exc}"
        except ClientGone as exc:
            r.ended, r.reason = "client gone", f"{exc} ({r.peer})"
        except Refused as exc:
            r.ended, r.reason = "refused", str(exc)
        finally:
            self.channel.close()
            self.core.on_ready = None
        return r

    def count(self, action: int) -> None:
        m = self.report.messages
        name = p.ACTIONS[action]
        m[name] = m.get(name, 0) + 1

    async def setup(self) -> None:
        raise NotImplementedError

    async def message(self) -> bool:
        """One client message; True for DIE."""
        raise NotImplementedError

    async def udp_handshake(self) -> None:
        """Over UDP both clients first send the byte ``a`` and wait for ``b`` (OpenSees' and
        OpenFresco's UDP sockets alike)."""
        hello = await self.channel.receive(1, self.silent_after_s)
        if hello != p.ACTOR_HANDSHAKE_UDP[0]:
            raise p.ProtocolError(f"the UDP handshake is {hello!r}, not {p.ACTOR_HANDSHAKE_UDP[0]!r}")
        self.channel.send(p.ACTOR_HANDSHAKE_UDP[1])

    async def until_ready(self) -> None:
        """The robot at rest, its zero taken and its stiffness known (or the run held)."""
        deadline = self.clock() + self.reading_timeout_s + self.core.settings.settle_s + 30.0
        while self.core.phase in ("settle", "probe"):
            self._reading.clear()
            left = deadline - self.clock()
            if left <= 0:
                raise Refused("the site did not become ready (settle and stiffness probe) in time")
            try:
                await asyncio.wait_for(self._reading.wait(), min(left, 0.5))
            except TimeoutError:
                pass
        if not self.core.ready:
            raise Refused(f"the site cannot take trials: {self.core.fault or self.core.phase}")

    # -- the actions ----------------------------------------------------------------------------
    def trial(self, msg: np.ndarray) -> None:
        assert self.layout is not None
        t = self.layout.trial(msg)
        why = self.core.submit(t.disp, t.vel, t.accel, t.time, self.clock())
        if why is not None:
            shown = np.array2string(t.disp, precision=6)
            raise Refused(f"trial {shown} refused ({why}); the robot is held where it was")
        self._reading.clear()

    async def reading(self) -> tuple[np.ndarray, np.ndarray]:
        """The last trial's (DOF forces, DOF displacements), when the robot has it."""
        core = self.core
        t0 = self.clock()
        if core.predictor is not None:  # real time: the step's instant, not before
            due = core.predictor.due_wall(core.predictor.newest_time, t0)
            if due > t0:
                await asyncio.sleep(due - t0)
            out = core.reading(self.force_now(self.clock()))
        else:
            deadline = t0 + self.reading_timeout_s
            while (out := core.reading()) is None:
                if core.phase != "ready":
                    raise Refused(f"the site stopped: {core.fault or core.phase}")
                left = deadline - self.clock()
                if left <= 0:
                    raise Refused(f"no settled reading within {self.reading_timeout_s:g} s")
                self._reading.clear()
                try:
                    await asyncio.wait_for(self._reading.wait(), min(left, 0.5))
                except TimeoutError:
                    pass
        assert out is not None
        self.report.reading_wait_ms_max = max(self.report.reading_wait_ms_max, (self.clock() - t0) * 1e3)
        return out

    def matrix_reply(self, action: int) -> bytes:
        """The stiffness, damping or mass answer, column-major as OpenSees reads a Matrix. They do
        not change once the site is ready, and a client asks for one up to three times per step:
        each is encoded once."""
        reply = self._matrices.get(action)
        if reply is None:
            core = self.core
            if action in (p.GET_INITIAL_STIFF, p.GET_TANGENT_STIFF):
                m = core.stiffness_matrix()
            elif action == p.GET_DAMP:
                m = core.damping_matrix()
            else:
                m = core.mass_matrix()
            assert self.layout is not None
            reply = self._matrices[action] = self.layout.encode(m.ravel(order="F"))
        return reply

    async def answer(self, action: int, msg: np.ndarray) -> bool:
        """The actions both protocols share; True for DIE. A reply goes out with :meth:`reply`."""
        assert self.layout is not None
        core = self.core
        if action == p.SET_TRIAL:
            self.trial(msg)
        elif action == p.COMMIT:
            core.commit()
        elif action in (p.GET_FORCE, p.GET_DISP, p.GET_VEL, p.GET_ACCEL, p.GET_TIME):
            force, disp = await self.reading()
            if action == p.GET_FORCE:
                self.reply(force)
            elif action == p.GET_DISP:
                self.reply(disp)
            elif action == p.GET_TIME:
                self.reply([self.clock()])
            else:  # the measured velocity and acceleration are not read: the trial's
                self.reply(np.zeros(core.map.dofs))
        elif action in (p.GET_INITIAL_STIFF, p.GET_TANGENT_STIFF, p.GET_DAMP, p.GET_MASS):
            self.channel.send(self.matrix_reply(action))
        elif action == p.DIE:
            return True
        else:
            raise p.ProtocolError(f"action {action} ({p.ACTIONS.get(action, '?')}) is not one this site answers")
        return False

    def reply(self, *parts) -> None:
        assert self.layout is not None
        self.channel.send(self.layout.encode(*parts))


class GenericClientSession(Session):
    """The server side of OpenSees' ``genericClient`` element."""

    protocol = "generic-client"

    async def setup(self) -> None:
        if self.udp:
            await self.udp_handshake()
        data = await self.channel.receive(p.GENERIC_SETUP_BYTES, self.silent_after_s)
        self.layout = p.generic_client_layout(data, self.core.map.dofs)
        r = self.report
        r.data_size, r.dofs, r.byte_order = self.layout.data_size, self.layout.dofs, "little"
        await self.until_ready()

    async def message(self) -> bool:
        assert self.layout is not None
        msg = self.layout.decode(await self.channel.receive(self.layout.message_bytes, self.silent_after_s))
        action = self.layout.action(msg)
        self.count(action)
        if action in (p.OPEN, p.SETUP, p.EXECUTE, p.GET_DAQ, p.SHUTDOWN):
            raise p.ProtocolError(f"action {action} ({p.ACTIONS[action]}) is OpenFresco's, not genericClient's")
        return await self.answer(action, msg)


class ActorSession(Session):
    """OpenFresco's ActorSite, for a ShadowSite client (``udp``: the UDP handshake)."""

    protocol = "actor"

    async def setup(self) -> None:
        ch, r = self.channel, self.report
        if self.udp:
            await self.udp_handshake()
            order = "<"
        else:
            data = await ch.receive(4, self.silent_after_s)
            order = p.actor_byte_order(data)
            ch.send(data)  # echoed as received: the client checks it reads 1
        r.byte_order = "little" if order == "<" else "big"
        # until the set-up, messages are the default size
        self.layout = p.Layout(p.Sizes(0, 0, 0, 0, 0), p.Sizes(0, 0, 0, 0, 0), p.ACTOR_DEFAULT_SIZE, order)
        await self.until_ready()

    async def message(self) -> bool:
        layout = self.layout
        assert layout is not None
        msg = layout.decode(await self.channel.receive(layout.message_bytes, self.silent_after_s))
        action = layout.action(msg)
        self.count(action)
        if action == p.OPEN:
            self.reply([p.COMPLETED, msg[1], msg[2]])
            return False
        if action == p.SETUP:
            ctrl = p.actor_sizes(await self.channel.receive(p.SIZE_VECTOR_BYTES, self.silent_after_s), layout.order)
            daq = p.actor_sizes(await self.channel.receive(p.SIZE_VECTOR_BYTES, self.silent_after_s), layout.order)
            self.layout = p.actor_layout(float(msg[1]), ctrl, daq, layout.order, self.core.map.dofs)
            self.report.data_size, self.report.dofs = self.layout.data_size, self.layout.dofs
            return False
        if layout.ctrl.disp == 0 and action not in (p.DIE, p.SHUTDOWN):
            raise p.ProtocolError(f"action {action} ({p.ACTIONS[action]}) before the set-up")
        if action == p.GET_DAQ:
            self.reply(*self.daq(await self.reading()))
            return False
        if action == p.EXECUTE:
            return False
        if action in (p.DIE, p.SHUTDOWN):
            self.reply([p.RECEIVED, msg[1]])
            return True
        return await self.answer(action, msg)

    def daq(self, reading: tuple[np.ndarray, np.ndarray]) -> list[np.ndarray]:
        """The measured response packed as the set-up's data-acquisition sizes ask."""
        force, disp = reading
        d = self.layout.daq  # type: ignore[union-attr]
        n = self.core.map.dofs
        out = []
        for size, values in ((d.disp, disp), (d.vel, np.zeros(n)), (d.accel, np.zeros(n)), (d.force, force),
                             (d.time, np.array([self.clock()]))):
            out.append(np.resize(values, size) if size else np.zeros(0))
        return out


__all__ = ["ActorSession", "GenericClientSession", "Refused", "Session", "SessionReport"]
