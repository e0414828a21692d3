"""The monitor's wire: binary datagrams between the real-time process and the monitor process.

The real-time process (the RSI server) never encodes JSON or speaks HTTP: its
:class:`~rthshil.monitor.feed.MonitorFeed` packs numbers with :mod:`struct` and NumPy into UDP
datagrams on 127.0.0.1, sent with a non-blocking ``send`` (a full socket buffer or a vanished
monitor drops the datagram and counts it). The monitor process decodes them, keeps the state and
serves the page. Every datagram starts with a 12-byte header:

======== ====== =============================================================================
magic    4 B    ``RTM1`` (real-time process to monitor) or ``RTC1`` (monitor to real-time)
kind     1 B    :data:`ROWS`, :data:`STATUS`, :data:`TRIAL`, :data:`EVENT`, :data:`META`,
                :data:`ACK` (to the monitor); :data:`ACTION` (to the real-time process)
pad      3 B    zero
seq      4 B    little-endian u32, +1 per datagram of the sender: the receiver counts gaps
======== ====== =============================================================================

Bodies (little-endian):

* ``ROWS``: u16 columns, u16 rows, then rows x columns float64: record rows
  (:data:`rthshil.record.COLUMNS`, or a multi-axis run's
  :func:`rthshil.control.multirecord.server_columns`), at most :func:`rows_per_datagram` per datagram.
* ``STATUS``: float64 per :data:`STATUS_FIELDS` (NaN: not known), then u16 bins and u32
  counts of the reply-latency histogram over :data:`LATENCY_EDGES_US`.
* ``TRIAL``: float64 per :data:`TRIAL_FIELDS`, then the reason (UTF-8, may be empty).
* ``EVENT``: u8 :data:`EVENT_KINDS` index, then the text (UTF-8).
* ``META``: float64 command period (s), trials, cycles per trial, reference points n, then u16
  name length and u16 axes length, the scenario's name (UTF-8), the interface's axes (ASCII, a
  comma list: a multi-axis run's, whose rows have five physics columns per axis; empty for one
  axis), then n float64 z_ref (m) and n float64 F_ref (N) at the command period from the
  trial's start (n = 0: no reference).
* ``ACTION``: u8 :data:`ACTIONS` index, u32 request id, then the run's token (ASCII).
* ``ACK``: u32 request id, u8 accepted, then what happened (UTF-8).

A datagram that is short, has a foreign magic, an unknown kind or an inconsistent length raises
:class:`WireError` (the receiver counts it).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

MAGIC_FEED = b"RTM1"
MAGIC_CONTROL = b"RTC1"
HEADER = struct.Struct("<4sB3xI")
ROWS, STATUS, TRIAL, EVENT, META, ACK, ACTION = range(1, 8)
KIND_NAMES = {ROWS: "rows", STATUS: "status", TRIAL: "trial", EVENT: "event", META: "meta", ACK: "ack",
              ACTION: "action"}
MAX_DATAGRAM = 60_000
MAX_ROWS = 500  # 500 x 12 x 8 B = 48 kB: one datagram on loopback
MAX_TEXT = 2000

ACTIONS = ("stop", "abort", "hold", "release")
EVENT_KINDS = ("info", "fault", "stop", "action", "end")

STATUS_FIELDS = (
    "datagrams", "replies", "rejected", "foreign", "ipoc_gaps", "cycles_missed", "stale_ipoc",
    "robot_late_packets", "delay_anomalies", "clipped", "stop_replies", "watchdog_trips", "resyncs",
    "hot_path_errors", "record_overruns", "latency_p50_us", "latency_p99_us", "latency_max_us",
    "phase", "trial", "trials", "held", "stop", "repeated_trials", "force_age_p99_us",
    "invalid_force_samples", "sensor_replies", "sensor_timeouts", "sensor_errors", "sensor_saturated",
    "sensor_status_errors", "sensor_stuck_gauge", "sensor_status_word", "sensor_flags",
    "feed_dropped", "robot_time_s", "site_trials", "site_late_steps",
)
TRIAL_FIELDS = (
    "trial", "e_rms_rel", "e_max_m", "npc_max_force_n", "npc_energy_j", "max_abs_deviation_m", "completed",
    "learned", "stable", "repeated", "invalid_force_samples", "commands_clipped", "nonfinite_measurements",
    "simulated_s",
)
# reply-latency histogram bins (us): 0..1000 by 50, then to 100 ms in steps growing 1.5x
LATENCY_EDGES_US = tuple(range(0, 1001, 50)) + tuple(int(1000 * 1.5 ** i) for i in range(1, 12)) + (100_000,)

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_ROWS_HEAD = struct.Struct("<HH")
_META_HEAD = struct.Struct("<ddddHH")
_ACTION_HEAD = struct.Struct("<BI")
_ACK_HEAD = struct.Struct("<IB")
_STATUS = struct.Struct(f"<{len(STATUS_FIELDS)}d")
_TRIAL = struct.Struct(f"<{len(TRIAL_FIELDS)}d")


class WireError(ValueError):
    """A datagram that is not the monitor wire's."""


@dataclass
class Message:
    kind: int
    seq: int
    body: object  # per kind: np.ndarray, dict, (str, str), ...


def _text(s: str) -> bytes:
    return s.encode("utf-8", "replace")[:MAX_TEXT]


def header(magic: bytes, kind: int, seq: int) -> bytes:
    return HEADER.pack(magic, kind, seq & 0xFFFFFFFF)


def rows(seq: int, block: np.ndarray) -> bytes:
    block = np.ascontiguousarray(block, dtype="<f8")
    n, cols = block.shape
    if n > MAX_ROWS:
        raise ValueError(f"at most {MAX_ROWS} rows per datagram, got {n}")
    return header(MAGIC_FEED, ROWS, seq) + _ROWS_HEAD.pack(cols, n) + block.tobytes()


def status(seq: int, values: dict[str, float], latency_counts: np.ndarray) -> bytes:
    vec = [float(values.get(name, math.nan)) for name in STATUS_FIELDS]
    counts = np.asarray(latency_counts, dtype="<u4")
    return (header(MAGIC_FEED, STATUS, seq) + _STATUS.pack(*vec) + _U16.pack(len(counts)) + counts.tobytes())


def trial(seq: int, values: dict[str, float], reason: str | None) -> bytes:
    vec = [float(values.get(name, math.nan)) for name in TRIAL_FIELDS]
    return header(MAGIC_FEED, TRIAL, seq) + _TRIAL.pack(*vec) + _text(reason or "")


def event(seq: int, kind: str, text: str) -> bytes:
    return header(MAGIC_FEED, EVENT, seq) + bytes([EVENT_KINDS.index(kind)]) + _text(text)


def rows_per_datagram(columns: int) -> int:
    """Rows of this many columns that fit one datagram (and at most :data:`MAX_ROWS`)."""
    return max(1, min(MAX_ROWS, (MAX_DATAGRAM - 64) // (8 * max(1, columns))))


def meta(seq: int, scenario: str, command_period_s: float, trials: int, trial_cycles: int,
         z_ref: np.ndarray | None, f_ref: np.ndarray | None, axes: tuple[str, ...] = ()) -> bytes:
    name = _text(scenario)[:200]
    axis_text = ",".join(axes).encode("ascii")[:64]
    z = np.zeros(0) if z_ref is None else np.asarray(z_ref, dtype="<f8")
    f = np.zeros(0) if f_ref is None else np.asarray(f_ref, dtype="<f8")
    if len(z) != len(f):
        raise ValueError("z_ref and F_ref differ in length")
    return (header(MAGIC_FEED, META, seq)
            + _META_HEAD.pack(command_period_s, trials, trial_cycles, len(z), len(name), len(axis_text)) + name
            + axis_text + z.tobytes() + f.tobytes())


def ack(seq: int, request: int, accepted: bool, what: str) -> bytes:
    return header(MAGIC_FEED, ACK, seq) + _ACK_HEAD.pack(request & 0xFFFFFFFF, int(accepted)) + _text(what)


def action(seq: int, name: str, request: int, token: str) -> bytes:
    return (header(MAGIC_CONTROL, ACTION, seq) + _ACTION_HEAD.pack(ACTIONS.index(name), request & 0xFFFFFFFF)
            + token.encode("ascii", "replace")[:256])


def decode(data: bytes, magic: bytes = MAGIC_FEED) -> Message:
    """One datagram as a :class:`Message`; :class:`WireError` if it is not one."""
    if len(data) < HEADER.size or len(data) > MAX_DATAGRAM + HEADER.size:
        raise WireError(f"a datagram of {len(data)} bytes")
    got, kind, seq = HEADER.unpack_from(data)
    if got != magic:
        raise WireError("foreign magic")
    body = memoryview(data)[HEADER.size:]
    try:
        return Message(kind, seq, _BODIES[kind](body))
    except KeyError:
        raise WireError(f"unknown kind {kind}") from None
    except (struct.error, ValueError, IndexError, UnicodeDecodeError) as exc:
        raise WireError(f"a malformed {KIND_NAMES.get(kind, kind)} datagram: {exc}") from None


def _decode_rows(b: memoryview) -> np.ndarray:
    cols, n = _ROWS_HEAD.unpack_from(b)
    data = b[_ROWS_HEAD.size:]
    if len(data) != cols * n * 8 or n > MAX_ROWS:
        raise ValueError(f"{len(data)} bytes for {n} rows of {cols} columns")
    return np.frombuffer(data, dtype="<f8").reshape(n, cols).copy()


def _decode_status(b: memoryview) -> dict:
    vals = _STATUS.unpack_from(b)
    (bins,) = _U16.unpack_from(b, _STATUS.size)
    counts = b[_STATUS.size + 2:]
    if len(counts) != 4 * bins or bins != len(LATENCY_EDGES_US) - 1:
        raise ValueError(f"{len(counts)} bytes for a histogram of {bins} bins")
    out = dict(zip(STATUS_FIELDS, vals))
    out["latency_counts"] = np.frombuffer(counts, dtype="<u4").astype(int).tolist()
    return out


def _decode_trial(b: memoryview) -> dict:
    out = dict(zip(TRIAL_FIELDS, _TRIAL.unpack_from(b)))
    out["reason"] = bytes(b[_TRIAL.size:]).decode("utf-8") or None
    return out


def _decode_event(b: memoryview) -> tuple[str, str]:
    return EVENT_KINDS[b[0]], bytes(b[1:]).decode("utf-8")


def _decode_meta(b: memoryview) -> dict:
    period, trials, cycles, n, name_len, axes_len = _META_HEAD.unpack_from(b)
    n = int(n)
    off = _META_HEAD.size
    name = bytes(b[off:off + name_len]).decode("utf-8")
    off += name_len
    axes = tuple(a for a in bytes(b[off:off + axes_len]).decode("ascii").split(",") if a)
    if any(a not in ("x", "y", "z", "a", "b", "c") for a in axes):
        raise ValueError(f"unknown axes {axes}")
    off += axes_len
    arrays = b[off:]
    if len(arrays) != 16 * n or not (math.isfinite(period) and period > 0):
        raise ValueError(f"{len(arrays)} bytes for {n} reference points, period {period}")
    a = np.frombuffer(arrays, dtype="<f8")
    return {"scenario": name, "command_period_s": period, "trials": int(trials), "trial_cycles": int(cycles),
            "axes": list(axes), "z_ref": a[:n].copy(), "f_ref": a[n:].copy()}


def _decode_ack(b: memoryview) -> dict:
    request, ok = _ACK_HEAD.unpack_from(b)
    return {"request": request, "accepted": bool(ok), "what": bytes(b[_ACK_HEAD.size:]).decode("utf-8")}


def _decode_action(b: memoryview) -> dict:
    index, request = _ACTION_HEAD.unpack_from(b)
    return {"action": ACTIONS[index], "request": request,
            "token": bytes(b[_ACTION_HEAD.size:]).decode("ascii")}


_BODIES = {ROWS: _decode_rows, STATUS: _decode_status, TRIAL: _decode_trial, EVENT: _decode_event,
           META: _decode_meta, ACK: _decode_ack, ACTION: _decode_action}


def latency_bins(counts_1us: np.ndarray) -> np.ndarray:
    """A 1-us histogram (:class:`rthshil.stats.Histogram` counts) over :data:`LATENCY_EDGES_US`."""
    edges = np.minimum(np.asarray(LATENCY_EDGES_US[:-1]), len(counts_1us) - 1)
    return np.add.reduceat(np.asarray(counts_1us), edges)
