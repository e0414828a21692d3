"""What the monitor process knows of a run: the last seconds of record rows, the trials, the
status, the events; fed by the wire (live) or by a record (replay), read by the page as JSON.

The page's columns (SI units, one entry per command cycle; ``null`` where a value does not
exist, e.g. the physics outside a trial):

``t`` robot time (s) · ``phase`` 0 settle, 1 trial, 2 return, 3 done, 4 touch-off · ``trial`` · ``k`` ·
``z`` numerical z · ``zm`` measured z'meas · ``zad`` the command · ``e`` e_track = z - z'meas ·
``f`` F' · ``fd`` Fd (Eq. 2) · ``fad`` F'ad = F' + Fd · ``zref``, ``fref`` the reference at
cycle k of the trial · ``lat`` reply latency (us) · ``flags`` (:mod:`rthshil.record`).

A multi-axis run (its META names the axes) has, beside ``t``, ``phase``, ``trial``, ``k``, ``lat``
and ``flags``, per axis ``a``: ``z.a``, ``zm.a``, ``zad.a``, ``e.a``, ``f.a``, ``fd.a`` (m or rad,
N or N m).
"""

from __future__ import annotations

import collections
import math

import numpy as np

from ..control.record import COL
from . import wire

WINDOW_S = 30.0  # rows kept for a page that connects (or reconnects) mid-run
MAX_EVENTS = 500


def _clean(values) -> list:
    return [v if math.isfinite(v) else None for v in np.asarray(values, dtype=float).tolist()]


AXIS_KEYS = ("z", "zm", "zad", "e", "f", "fd")


def axes_columns(rows: np.ndarray, axes: tuple[str, ...] | list[str]) -> dict[str, list]:
    """A multi-axis run's page columns (see the module's table)."""
    rows = np.atleast_2d(rows)
    names = ["t", "phase", "trial", "k", "lat", "flags"] + [f"{key}.{a}" for a in axes for key in AXIS_KEYS]
    if len(rows) == 0 or rows.shape[1] != 7 + 5 * len(axes):
        return {name: [] for name in names}
    out = {"t": _clean(rows[:, 1]), "phase": _clean(rows[:, 2]), "trial": _clean(rows[:, 3]), "k": _clean(rows[:, 4]),
           "lat": _clean(rows[:, -2]), "flags": _clean(rows[:, -1])}
    for j, a in enumerate(axes):
        z, zad, zm, f, fd = (rows[:, 5 + 5 * j + i] for i in range(5))
        out |= {f"z.{a}": _clean(z), f"zm.{a}": _clean(zm), f"zad.{a}": _clean(zad), f"e.{a}": _clean(z - zm),
                f"f.{a}": _clean(f), f"fd.{a}": _clean(fd)}
    return out


def page_columns(rows: np.ndarray, z_ref: np.ndarray, f_ref: np.ndarray,
                 axes: tuple[str, ...] | list[str] = ()) -> dict[str, list]:
    """The page's columns of record rows (see the module's table); a multi-axis run's with ``axes``."""
    if axes:
        return axes_columns(rows, axes)
    rows = np.atleast_2d(rows)
    if rows.shape[1] == 0 or len(rows) == 0:
        return {name: [] for name in ("t", "phase", "trial", "k", "z", "zm", "zad", "e", "f", "fd", "fad", "zref",
                                      "fref", "lat", "flags")}
    c = {name: rows[:, i] for name, i in COL.items()}
    k = c["k"]
    zref = np.full(len(rows), np.nan)
    fref = np.full(len(rows), np.nan)
    if len(z_ref):
        ok = (c["phase"] == 1) & (k >= 0) & (k < len(z_ref))
        idx = k[ok].astype(int)
        zref[ok], fref[ok] = z_ref[idx], f_ref[idx]
    return {
        "t": _clean(c["t_s"]), "phase": _clean(c["phase"]), "trial": _clean(c["trial"]), "k": _clean(k),
        "z": _clean(c["z_m"]), "zm": _clean(c["z_meas_m"]), "zad": _clean(c["zad_m"]),
        "e": _clean(c["z_m"] - c["z_meas_m"]), "f": _clean(c["f_meas_n"]), "fd": _clean(c["f_damping_n"]),
        "fad": _clean(c["f_meas_n"] + c["f_damping_n"]), "zref": _clean(zref), "fref": _clean(fref),
        "lat": _clean(c["latency_us"]), "flags": _clean(c["flags"]),
    }


class MonitorState:
    """The monitor's picture of one run. :meth:`apply` takes a wire :class:`~wire.Message`;
    :meth:`take_updates` gives the page's increments since the last call (the broadcaster's),
    :meth:`snapshot` the whole picture (a page that connects)."""

    def __init__(self, mode: str = "live"):
        self.mode = mode
        self.meta: dict = {"scenario": "", "command_period_s": None, "trials": 0, "trial_cycles": 0, "axes": []}
        self.z_ref = np.zeros(0)
        self.f_ref = np.zeros(0)
        self._rows = np.zeros((0, len(COL)))
        self.rows_received = 0
        self.status: dict = {}
        self.trials: list[dict] = []
        self.events: collections.deque[dict] = collections.deque(maxlen=MAX_EVENTS)
        self.ended = False
        self.feed = {"datagrams": 0, "malformed": 0, "lost": 0, "foreign": 0}
        self._last_seq: int | None = None
        self._pending_rows: list[np.ndarray] = []
        self._pending: list[tuple[str, object]] = []
        self.clock_t: float = math.nan  # robot time of the newest row

    # -- the wire -----------------------------------------------------------------------------------
    def datagram(self, data: bytes) -> wire.Message | None:
        """One datagram from the real-time process; a malformed one is counted and dropped."""
        try:
            msg = wire.decode(data)
        except wire.WireError:
            self.feed["malformed"] += 1
            return None
        self.feed["datagrams"] += 1
        if self._last_seq is not None and msg.seq > self._last_seq + 1:
            self.feed["lost"] += msg.seq - self._last_seq - 1
        self._last_seq = msg.seq
        self.apply(msg)
        return msg

    def apply(self, msg: wire.Message) -> None:
        kind, body = msg.kind, msg.body
        if kind == wire.ROWS:
            self.add_rows(body)  # type: ignore[arg-type]
        elif kind == wire.STATUS:
            self.status = {k: (v if not isinstance(v, float) or math.isfinite(v) else None)
                           for k, v in body.items()}  # type: ignore[union-attr]
            self.status["edges_us"] = list(wire.LATENCY_EDGES_US)
            self._pending.append(("status", self.status))
        elif kind == wire.TRIAL:
            self.add_trial(body)  # type: ignore[arg-type]
        elif kind == wire.EVENT:
            what, text = body  # type: ignore[misc]
            self.add_event(what, text)
            if what == "end":
                self.ended = True
        elif kind == wire.META:
            self.set_meta(body)  # type: ignore[arg-type]

    def set_meta(self, meta: dict) -> None:
        z, f = np.asarray(meta.pop("z_ref", ())), np.asarray(meta.pop("f_ref", ()))
        new = meta | {"has_reference": bool(len(z))}
        if new != self.meta or len(z) != len(self.z_ref):
            self.meta, self.z_ref, self.f_ref = new, z, f
            self._pending.append(("meta", self.meta_doc()))

    def meta_doc(self) -> dict:
        period = self.meta.get("command_period_s")
        t = (np.arange(len(self.z_ref)) * period).tolist() if len(self.z_ref) and period else []
        return self.meta | {"ref": {"t": t, "z": _clean(self.z_ref), "f": _clean(self.f_ref)}}

    @property
    def axes(self) -> list[str]:
        return self.meta.get("axes") or []

    def add_rows(self, rows: np.ndarray) -> None:
        width = 7 + 5 * len(self.axes) if self.axes else len(COL)
        if rows.ndim != 2 or rows.shape[1] != width or not len(rows):
            self.feed["malformed"] += int(rows.ndim != 2 or rows.shape[1] != width)
            return
        self.rows_received += len(rows)
        self._pending_rows.append(rows)
        r = np.vstack([self._rows, rows]) if len(self._rows) and self._rows.shape[1] == width else rows
        t = r[:, COL["t_s"]]
        self.clock_t = float(t[-1])
        r = r[t >= self.clock_t - WINDOW_S] if t[0] < self.clock_t - WINDOW_S else r
        self._rows = r

    def add_trial(self, trial: dict) -> None:
        doc = {k: (v if not isinstance(v, float) or math.isfinite(v) else None) for k, v in trial.items()}
        for name in ("trial", "invalid_force_samples", "commands_clipped", "nonfinite_measurements"):
            if isinstance(doc.get(name), float):
                doc[name] = int(doc[name])
        for name in ("completed", "learned", "stable", "repeated"):
            if doc.get(name) is not None:
                doc[name] = bool(doc[name])
        self.trials.append(doc)
        self._pending.append(("trial", doc))

    def add_event(self, kind: str, text: str, t: float | None = None) -> None:
        e = {"kind": kind, "text": text, "t": t if t is not None else (self.clock_t if math.isfinite(self.clock_t)
                                                                       else None)}
        self.events.append(e)
        self._pending.append(("event", e))

    # -- the page ------------------------------------------------------------------------------------
    def take_updates(self) -> list[tuple[str, object]]:
        """``(event name, document)`` of what changed since the last call, rows first."""
        out: list[tuple[str, object]] = []
        if self._pending_rows:
            rows = np.vstack(self._pending_rows)
            self._pending_rows.clear()
            out.append(("rows", {"cols": page_columns(rows, self.z_ref, self.f_ref, self.axes),
                                 "total": self.rows_received}))
        out.extend(self._pending)
        self._pending.clear()
        return out

    def snapshot(self) -> dict:
        return {
            "mode": self.mode, "meta": self.meta_doc(), "ended": self.ended,
            "rows": {"cols": page_columns(self._rows, self.z_ref, self.f_ref, self.axes), "total": self.rows_received},
            "status": self.status, "trials": list(self.trials), "events": list(self.events), "feed": dict(self.feed),
        }
