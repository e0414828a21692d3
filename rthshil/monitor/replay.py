"""Replay: the monitor's picture of a recorded run, for the post-test review.

``rthshil monitor --replay RECORD.csv`` reads a record (:mod:`rthshil.record`: the server's,
the loopback's or ``virtual --record``'s) and serves the same page with a time slider. What the
live page gets from the real-time process is rebuilt from the rows:

* the trials: each run of trial rows (phase 1) with its number; ``e_rms_rel`` =
  RMS(z - z'meas) / max|z| over its cycles (the paper's measure, as in the run), the NPC's
  largest |Fd| at the command instants. A trial whose number comes again was aborted and run
  again. With ``--summary RUN.json`` (the run's JSON: ``loopback --json``, ``serve --json``)
  the trials are the run's own figures instead, NPC energy included;
* the link: reply-latency percentiles and histogram over the record, and the flags' counts
  (corrections clipped, Stop replies, IPOC gaps, stale IPOCs, the operator's actions);
* the events: the first Stop, each operator action, the gaps, from the flags;
* the reference z_ref/F_ref where ``--scenario`` names the run's scenario.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..base.config import ConfigError
from ..base.stats import Histogram
from ..control.record import (
    COL,
    COLUMNS,
    FLAG_CLIPPED,
    FLAG_GAP,
    FLAG_HELD,
    FLAG_OPERATOR,
    FLAG_STALE,
    FLAG_STOP,
    TRIAL_PHASE,
    read_record,
)
from . import wire
from .state import MonitorState, page_columns

MAX_WINDOW_ROWS = 6000


def _trial_runs(rows: np.ndarray) -> list[tuple[int, np.ndarray]]:
    """(trial number, its rows) for each contiguous run of trial rows."""
    phase, trial = rows[:, COL["phase"]], rows[:, COL["trial"]]
    in_trial = phase == TRIAL_PHASE
    runs: list[tuple[int, np.ndarray]] = []
    start = None
    for i in range(len(rows) + 1):
        same = (i < len(rows) and in_trial[i] and start is not None and trial[i] == trial[start])
        if start is not None and not same:
            runs.append((int(trial[start]), rows[start:i]))
            start = None
        if i < len(rows) and in_trial[i] and start is None:
            start = i
    return runs


def trials_from_rows(rows: np.ndarray) -> list[dict]:
    runs = _trial_runs(rows)
    out = []
    for j, (n, r) in enumerate(runs):
        z, zm, fd = r[:, COL["z_m"]], r[:, COL["z_meas_m"]], r[:, COL["f_damping_n"]]
        ok = np.isfinite(z) & np.isfinite(zm)
        e = (z - zm)[ok]
        peak = float(np.max(np.abs(z[ok]))) if ok.any() else math.nan
        repeated = any(m == n for m, _ in runs[j + 1:])
        out.append({"trial": n, "e_rms_rel": float(np.sqrt(np.mean(e * e)) / peak) if len(e) > 2 and peak > 0
                    else None, "e_max_m": float(np.max(np.abs(e))) if len(e) else None,
                    "npc_max_force_n": float(np.nanmax(np.abs(fd))) if np.isfinite(fd).any() else None,
                    "npc_energy_j": None, "cycles": int(len(r)), "repeated": repeated, "learned": None,
                    "stable": None, "reason": "aborted, run again" if repeated else None})
    return out


def _trials_from_summary(path: str) -> list[dict]:
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"--summary {path}: {exc}") from None
    trials = doc.get("trials") or doc.get("task", {}).get("trials")
    if not isinstance(trials, list):
        raise ConfigError(f"--summary {path}: no trials in it (a loopback or serve --task rths JSON)")
    return [{k: (v if not isinstance(v, float) or math.isfinite(v) else None) for k, v in t.items()} for t in trials]


def _status(rows: np.ndarray) -> dict:
    flags = rows[:, COL["flags"]].astype(int)
    lat = rows[:, COL["latency_us"]]
    lat = lat[np.isfinite(lat)]
    hist = Histogram(100_000)
    if len(lat):
        hist.add_values(lat.astype(int))
    p = hist.percentiles()
    return {"datagrams": len(rows), "replies": len(rows), "clipped": int(np.count_nonzero(flags & FLAG_CLIPPED)),
            "stop_replies": int(np.count_nonzero(flags & FLAG_STOP)), "ipoc_gaps": int(np.count_nonzero(flags & FLAG_GAP)),
            "stale_ipoc": int(np.count_nonzero(flags & FLAG_STALE)),
            "operator_actions": int(np.count_nonzero(flags & FLAG_OPERATOR)),
            "held_rows": int(np.count_nonzero(flags & FLAG_HELD)),
            "latency_p50_us": p.get("p50_us"), "latency_p99_us": p.get("p99_us"), "latency_max_us": p.get("max_us"),
            "latency_counts": wire.latency_bins(hist.counts).astype(int).tolist(),
            "edges_us": list(wire.LATENCY_EDGES_US), "robot_time_s": float(rows[-1, COL["t_s"]]) if len(rows) else None}


def _events(state: MonitorState, rows: np.ndarray) -> None:
    t, flags = rows[:, COL["t_s"]], rows[:, COL["flags"]].astype(int)
    for i in np.flatnonzero(flags & FLAG_OPERATOR)[:200]:
        state.add_event("action", "operator action" + (" (hold)" if flags[i] & FLAG_HELD else ""), float(t[i]))
    stops = np.flatnonzero(flags & FLAG_STOP)
    if len(stops):
        state.add_event("stop", "Stop sent to the robot", float(t[stops[0]]))
    for i in np.flatnonzero(flags & FLAG_GAP)[:200]:
        state.add_event("info", "IPOC gap before this datagram", float(t[i]))


class Replay:
    """A record loaded for the page: the state (trials, link, events) and windows of rows."""

    def __init__(self, record: str, summary: str | None = None, scenario=None):
        try:
            rows = read_record(record)
        except (OSError, ValueError) as exc:
            raise ConfigError(f"--replay {record}: not a readable record ({exc})") from None
        with open(record) as fh:
            head = fh.readline().strip().split(",")
        if tuple(head) != COLUMNS:
            raise ConfigError(f"--replay {record}: not an rthshil record (columns {','.join(head[:4])}...)")
        if not len(rows):  # the header alone: a run killed before its first second
            raise ConfigError(f"--replay {record}: the record holds no rows yet")
        self.rows = rows
        self.state = MonitorState("replay")
        self.state.ended = True
        if scenario is not None:
            from ..model.refcache import cached_reference

            ref = cached_reference(scenario)
            every = scenario.solver.command_every
            self.state.set_meta({"scenario": scenario.name, "command_period_s": scenario.solver.command_period_s,
                                 "trials": 0, "trial_cycles": scenario.trial_cycles + 1,
                                 "z_ref": ref.z[::every], "f_ref": ref.force[::every]})
        self.state.meta["record"] = str(record)
        trials = _trials_from_summary(summary) if summary else trials_from_rows(rows)
        for t in trials:
            self.state.add_trial(t)
        self.state.meta["trials"] = self.state.meta.get("trials") or len({t["trial"] for t in trials})
        self.state.status = _status(rows)
        _events(self.state, rows)
        self.state.rows_received = len(rows)
        self.t = rows[:, COL["t_s"]]
        self.state.take_updates()

    @property
    def span(self) -> tuple[float, float]:
        return (float(self.t[0]), float(self.t[-1])) if len(self.t) else (0.0, 0.0)

    def window(self, t_end: float, span_s: float) -> dict:
        """The page's columns of the rows in [t_end - span_s, t_end], at most
        :data:`MAX_WINDOW_ROWS` (evenly thinned)."""
        if not (math.isfinite(t_end) and math.isfinite(span_s) and span_s > 0):
            raise ValueError("t and span must be finite, span positive")
        i0, i1 = np.searchsorted(self.t, [t_end - span_s, t_end], side="left")
        i1 = min(len(self.t), i1 + 1)
        step = max(1, -(-(i1 - i0) // MAX_WINDOW_ROWS))
        rows = self.rows[i0:i1:step]
        return {"cols": page_columns(rows, self.state.z_ref, self.state.f_ref), "total": int(i1 - i0), "step": step}

    def snapshot(self) -> dict:
        doc = self.state.snapshot()
        t0, t1 = self.span
        doc["replay"] = {"t_min": t0, "t_max": t1}
        doc["rows"] = self.window(t1, min(10.0, max(t1 - t0, 1e-3)))
        return doc
