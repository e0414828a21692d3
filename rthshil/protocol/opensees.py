"""The messages OpenSees and OpenFresco exchange with an experimental site (pure: bytes in and out).

Both message sets carry fixed-size arrays of IEEE doubles, no header and no length field: the
set-up tells both ends the size (``data_size`` doubles) and every later message is exactly that
long. What is in them (from OpenSees' ``GenericClient`` and OpenFresco's ``ShadowExpSite`` /
``ActorExpSite`` sources; docs/opensees-site.md has the whole exchange):

* ``genericClient`` (an OpenSees element whose forces come from the site): the client opens with
  11 32-bit ints, the control sizes (disp, vel, accel, force, time), the data-acquisition sizes
  (the same five) and ``data_size``; then messages ``[action, disp, vel, accel, force, time, 0...]``
  (the control sizes' lengths). Actions are :data:`ACTIONS`; 10 and 7-9, 11-15 are answered with
  one message, 3, 5 and 99 are not.
* OpenFresco's ActorSite: a 4-byte int 1 echoed (TCP; its byte order is the client's) or the byte
  ``a`` answered by ``b`` (UDP); ``[1, tag, version]`` answered ``[0, tag, version]``;
  ``[2, data_size]`` and two 5-int size vectors (control, data acquisition); trials ``[3, ...]``,
  ``[6]`` answered with the measured response packed from index 0, commits ``[5, ...]`` and
  ``[99, tag]`` answered ``[4, tag]``.

:class:`Layout` holds the sizes of one connection and turns a message into a :class:`Trial` or
a reply into bytes; it refuses (``ProtocolError``) what does not fit.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

# RemoteTest_* numbers (OpenFresco's FrescoGlobals.h; genericClient uses the same)
OPEN, SETUP, SET_TRIAL, EXECUTE, COMMIT, GET_DAQ = 1, 2, 3, 4, 5, 6
GET_DISP, GET_VEL, GET_ACCEL, GET_FORCE, GET_TIME = 7, 8, 9, 10, 11
GET_INITIAL_STIFF, GET_TANGENT_STIFF, GET_DAMP, GET_MASS = 12, 13, 14, 15
SHUTDOWN, DIE = 98, 99
COMPLETED, RECEIVED = 0, 4  # return codes
ACTIONS = {
    SET_TRIAL: "setTrialResponse", COMMIT: "commitState", GET_FORCE: "getForce", GET_DISP: "getDisp",
    GET_VEL: "getVel", GET_ACCEL: "getAccel", GET_TIME: "getTime", GET_INITIAL_STIFF: "getInitialStiff",
    GET_TANGENT_STIFF: "getTangentStiff", GET_DAMP: "getDamp", GET_MASS: "getMass", DIE: "DIE",
    OPEN: "open", SETUP: "setup", EXECUTE: "execute", GET_DAQ: "getDaqResponse", SHUTDOWN: "shutdown",
}
GENERIC_SETUP_BYTES = 11 * 4
SIZE_VECTOR_BYTES = 5 * 4
ACTOR_DEFAULT_SIZE = 256
MAX_DATA_SIZE = 65536  # doubles (512 KiB): a set-up asking for more is refused as oversize
UDP_CHUNK_BYTES = 9126  # OpenFresco's UDP socket splits a longer message into datagrams of this size
ACTOR_HANDSHAKE_UDP = (b"a", b"b")


class ProtocolError(ValueError):
    """A message that does not fit the protocol: the connection is closed, the robot held."""


@dataclass(frozen=True)
class Sizes:
    """Lengths of the five response kinds: displacement, velocity, acceleration, force, time."""

    disp: int
    vel: int
    accel: int
    force: int
    time: int

    @property
    def total(self) -> int:
        return self.disp + self.vel + self.accel + self.force + self.time

    def as_tuple(self) -> tuple[int, int, int, int, int]:
        return (self.disp, self.vel, self.accel, self.force, self.time)


@dataclass(frozen=True)
class Trial:
    """One trial (SI of the client's model units, per element DOF): what ``setTrialResponse`` carries."""

    disp: np.ndarray
    vel: np.ndarray
    accel: np.ndarray
    time: float

    @property
    def finite(self) -> bool:
        return bool(np.isfinite(self.disp).all() and np.isfinite(self.vel).all() and np.isfinite(self.accel).all()
                    and math.isfinite(self.time))


@dataclass(frozen=True)
class Layout:
    """The sizes a connection agreed on and the byte order of its doubles (``"<"`` or ``">"``)."""

    ctrl: Sizes
    daq: Sizes
    data_size: int
    order: str = "<"

    @property
    def message_bytes(self) -> int:
        return 8 * self.data_size

    @property
    def dofs(self) -> int:
        """The element's DOFs: the length of its control displacement."""
        return self.ctrl.disp

    def decode(self, data: bytes) -> np.ndarray:
        """The message's doubles (a read-only view of ``data``)."""
        if len(data) != self.message_bytes:
            raise ProtocolError(f"a message of {len(data)} bytes, the set-up agreed on {self.message_bytes}")
        return np.frombuffer(data, dtype=f"{self.order}f8")

    def action(self, msg: np.ndarray) -> int:
        a = float(msg[0])
        if not math.isfinite(a) or a != round(a) or int(a) not in ACTIONS:
            raise ProtocolError(f"unknown action {a!r}")
        return int(a)

    def trial(self, msg: np.ndarray) -> Trial:
        """The trial in a ``setTrialResponse`` (or commit) message, after its action number."""
        c = self.ctrl
        i = 1
        disp = msg[i:i + c.disp]
        i += c.disp
        vel = msg[i:i + c.vel] if c.vel else np.zeros(c.disp)
        i += c.vel
        accel = msg[i:i + c.accel] if c.accel else np.zeros(c.disp)
        i += c.accel + c.force
        time = float(msg[i]) if c.time else math.nan
        return Trial(disp.astype(float), vel.astype(float), accel.astype(float), time)

    def encode(self, *parts: np.ndarray | list[float] | tuple[float, ...]) -> bytes:
        """A reply: the parts one after the other from index 0, zeros to ``data_size``."""
        out = np.zeros(self.data_size, dtype=f"{self.order}f8")
        i = 0
        for p in parts:
            v = np.asarray(p, dtype=float).ravel()
            out[i:i + v.size] = v
            i += v.size
        return out.tobytes()


def _check_sizes(sizes: Sizes, what: str) -> None:
    for name, v in zip(("disp", "vel", "accel", "force", "time"), sizes.as_tuple()):
        if not 0 <= v <= MAX_DATA_SIZE:
            raise ProtocolError(f"set-up: {what} size {name} = {v} is not a size")


def _layout(ctrl: Sizes, daq: Sizes, data_size: int, order: str, dofs: int) -> Layout:
    _check_sizes(ctrl, "control")
    _check_sizes(daq, "data acquisition")
    if ctrl.disp != dofs:
        raise ProtocolError(f"set-up: the element has {ctrl.disp} DOFs, this site maps {dofs} "
                            "(site.dofs in the settings)")
    if ctrl.time not in (0, 1) or daq.time not in (0, 1):
        raise ProtocolError("set-up: a time size other than 0 or 1")
    if ctrl.vel not in (0, dofs) or ctrl.accel not in (0, dofs):
        raise ProtocolError("set-up: control velocity and acceleration sizes must be 0 or the DOFs")
    if data_size > MAX_DATA_SIZE:
        raise ProtocolError(f"set-up: data size {data_size} doubles is oversize (at most {MAX_DATA_SIZE})")
    need = max(1 + ctrl.total, daq.total, dofs * dofs, 2)
    if data_size < need:
        raise ProtocolError(f"set-up: data size {data_size} is too small for its own messages (needs {need})")
    return Layout(ctrl, daq, data_size, order)


def generic_client_layout(data: bytes, dofs: int) -> Layout:
    """The layout a ``genericClient`` set-up (11 native ints) gives, checked against the site's DOFs."""
    if len(data) != GENERIC_SETUP_BYTES:
        raise ProtocolError(f"a set-up of {len(data)} bytes, genericClient sends {GENERIC_SETUP_BYTES}")
    v = struct.unpack("<11i", data)
    return _layout(Sizes(*v[0:5]), Sizes(*v[5:10]), v[10], "<", dofs)


def actor_byte_order(data: bytes) -> str:
    """The client's byte order from its 4-byte handshake (the int 1)."""
    if len(data) != 4:
        raise ProtocolError(f"a handshake of {len(data)} bytes, ActorSite expects a 4-byte int")
    if struct.unpack("<i", data)[0] == 1:
        return "<"
    if struct.unpack(">i", data)[0] == 1:
        return ">"
    raise ProtocolError("the handshake is not the int 1 in either byte order")


def actor_sizes(data: bytes, order: str) -> Sizes:
    """A 5-int size vector of an ActorSite set-up."""
    if len(data) != SIZE_VECTOR_BYTES:
        raise ProtocolError(f"a size vector of {len(data)} bytes, ActorSite sends {SIZE_VECTOR_BYTES}")
    return Sizes(*struct.unpack(f"{order}5i", data))


def actor_layout(data_size: float, ctrl: Sizes, daq: Sizes, order: str, dofs: int) -> Layout:
    """The layout an ActorSite set-up gives (``[2, data_size]`` and its two size vectors)."""
    if not math.isfinite(data_size) or data_size != round(data_size):
        raise ProtocolError(f"set-up: data size {data_size!r} is not a whole number")
    return _layout(ctrl, daq, int(data_size), order, dofs)


__all__ = [
    "ACTIONS", "ACTOR_DEFAULT_SIZE", "ACTOR_HANDSHAKE_UDP", "COMMIT", "COMPLETED", "DIE", "EXECUTE",
    "GENERIC_SETUP_BYTES", "GET_ACCEL", "GET_DAMP", "GET_DAQ", "GET_DISP", "GET_FORCE", "GET_INITIAL_STIFF",
    "GET_MASS", "GET_TANGENT_STIFF", "GET_TIME", "GET_VEL", "Layout", "MAX_DATA_SIZE", "OPEN", "ProtocolError",
    "RECEIVED", "SETUP", "SET_TRIAL", "SHUTDOWN", "SIZE_VECTOR_BYTES", "Sizes", "Trial", "UDP_CHUNK_BYTES",
    "actor_byte_order", "actor_layout", "actor_sizes", "generic_client_layout",
]
