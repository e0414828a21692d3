"""``rthshil benchmark marths``: the maRTHS problem on the robot, over records, plants and
controllers, through the one grid runner (parallel, resumable), scored J1-J10 per axis.

Each point is one record, one controller and one plant: a campaign of the multi-axis virtual
experiment (:mod:`rthshil.studies.multivirtual`) on the record's ``marths-*`` scenario, the
plant the emulated KR16 (Pinocchio, its whole flange pose) behind the loopback's delays (10 ms
each side, the nominal plant) or behind delays drawn from +-25 % of them (the perturbed plants,
seeded). The controllers:

* ``none``: plain tracking, no compensation, no learning (one trial);
* ``extrapolation``, ``ats``: the field's delay compensators on each axis (one trial);
* ``ilc``: Eq. 1 per axis, ``mimo``: Eq. 1 through the identified coupling (``--trials`` trials,
  the last one scored);
* ``ats+ilc``: both (``--trials`` trials).

Output in ``--out``: ``points.jsonl`` (one line per point) and ``marths.json`` (``runs``: one row
per record, plant and controller with ``J: {"x": [J1..J10], "theta": [J1..J10]}`` and
``diverged``; ``summary``: per controller and record the nominal plant's J and the worst over
the perturbed ones), ``marths.md`` (the tables).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..base.config import ConfigError
from ..base.jsonfile import write_json_and_markdown
from .grid import Store, run_grid

CONTROLLERS = ("none", "extrapolation", "ats", "ilc", "mimo", "ats+ilc")
LEARNING = ("ilc", "mimo", "ats+ilc")
AXIS_NAMES = {"x": "x", "b": "theta"}
J_NAMES = [f"J{i}" for i in range(1, 11)]


def controller_overrides(name: str) -> dict:
    """The scenario's settings for a controller."""
    if name not in CONTROLLERS:
        raise ConfigError(f"--controller: unknown '{name}' (choose from all, {', '.join(CONTROLLERS)})")
    ilc = name in LEARNING
    out: dict = {"ilc.enabled": ilc, "compensator.kind": "ats" if name.startswith("ats") else
                 ("extrapolation" if name == "extrapolation" else "none")}
    if name == "mimo":
        out["ilc_coupling"] = "mimo"
    return out


@dataclass(frozen=True)
class Point:
    record: str
    controller: str
    plant: int  # 0: nominal; 1..: perturbed
    seed: int = 0
    intensity: float = 0.4
    trials: int = 5
    actuator: str = "kr16"
    duration_s: float | None = None

    def delays_s(self) -> tuple[float, float]:
        if self.plant == 0:
            return 0.010, 0.010
        rng = np.random.default_rng([self.seed, self.plant])
        pre, post = 0.010 * rng.uniform(0.75, 1.25, 2)
        return max(float(pre), 0.004), float(post)


def scenario_of(point: Point):
    from ..model.multiscenario import load_multi_axis_scenario
    from ..model.overrides import apply_overrides

    builtin = f"marths-{point.record}"
    base = load_multi_axis_scenario(builtin if builtin in ("marths-elcentro", "marths-kobe", "marths-morganhill")
                                    else "marths-elcentro")
    overrides = {"excitation.record": point.record, "excitation.intensity": point.intensity,
                 **controller_overrides(point.controller)}
    if point.duration_s is not None:
        overrides["excitation.duration_s"] = point.duration_s
    return apply_overrides(base, overrides)


def run_point(point: Point) -> dict:
    from ..model.marths import reference_response
    from ..model.refcache import cached_multi_axis_reference
    from ..transfer.settings import TransferSettings
    from .marthscriteria import axis_criteria
    from .multivirtual import MultiAxisExperiment

    t0 = time.perf_counter()
    sc = scenario_of(point)
    pre, post = point.delays_s()
    transfer = TransferSettings.of_defaults(sc.transfer, point.actuator)
    transfer = TransferSettings(pre, post, transfer.actuator, transfer.actuator_options, transfer.controller)
    trials = point.trials if point.controller in LEARNING else 1
    hybrid = cached_multi_axis_reference(sc)
    campaign = MultiAxisExperiment(sc, transfer).run(trials, hybrid)
    rec = campaign.last
    diverged = campaign.diverged
    J: dict[str, list | None] = {}
    if not diverged:
        period = sc.solver.command_period_s
        ref = reference_response(sc.excitation.ground_motion(), dt=sc.solver.dt_s)
        every = sc.solver.command_every
        ref_axes = np.column_stack([ref.x_m, ref.theta_rad])[::every]
        ref_floors = ref.floors_m[1:, ::every].T
        # the trial runs on to a whole command period; the reference ends with the record
        c = min(rec.cycles_done, len(ref_axes), len(hybrid.z))
        ref_axes, ref_floors = ref_axes[:c], ref_floors[:c]
        for j, axis in enumerate(sc.axes):
            floors = (rec.observed[:c], ref_floors) if axis == "x" else None
            J[AXIS_NAMES[axis]] = _finite(axis_criteria(rec.z_cycle[:c, j], rec.z_meas[:c, j], hybrid.z[:c, j],
                                                        ref_axes[:, j], period, floors))
    else:
        J = {name: None for name in AXIS_NAMES.values()}
    last = campaign.trials[-1]
    return {"runs": [{"record": point.record, "plant": "nominal" if point.plant == 0 else f"perturbed-{point.plant}",
                      "controller": point.controller, "J": J, "diverged": diverged,
                      "pre_delay_ms": pre * 1e3, "post_delay_ms": post * 1e3, "trials": len(campaign.trials),
                      "e_rms_rel_axes": last.e_rms_rel_axes, "reason": last.reason,
                      "peak_force_n": float(np.max(np.abs(rec.force_meas[: rec.steps_done, 0]), initial=0.0)),
                      "peak_moment_nm": float(np.max(np.abs(rec.force_meas[: rec.steps_done, 1]), initial=0.0)),
                      "mimo": campaign.mimo}],
            "wall_s": time.perf_counter() - t0, "simulated_s": campaign.simulated_s}


def _finite(values: list) -> list:
    return [None if v is None or not math.isfinite(v) else round(float(v), 6) for v in values]


def _work(point: dict) -> dict:
    """One point in a worker (never raises: an error is a figure)."""
    try:
        return run_point(Point(**point))
    except Exception as exc:  # noqa: BLE001  (the row says what went wrong; the grid goes on)
        return {"error": f"{type(exc).__name__}: {exc}", "runs": []}


def point_key(point: Point) -> str:
    return hashlib.sha256(json.dumps(asdict(point), sort_keys=True).encode()).hexdigest()[:16]


def run_benchmark(out: str | Path, records: Sequence[str], controllers: Sequence[str], plants: int = 0,
                  seed: int = 0, intensity: float = 0.4, trials: int = 5, actuator: str = "kr16",
                  duration_s: float | None = None, workers: int = 0,
                  progress: Callable[[int, int, dict], None] | None = None) -> dict:
    points = [Point(r, c, p, seed, intensity, trials, actuator, duration_s)
              for r in records for c in controllers for p in range(plants + 1)]
    for p in points:
        scenario_of(p)  # a bad record or controller stops here, before any point runs
    store = Store(out)
    keyed = [(point_key(p), asdict(p)) for p in points]
    run_grid(keyed, _work, store, workers, None, progress)
    runs, errors, wall = [], [], 0.0
    for key, p in keyed:
        row = store.done.get(key)
        if row is None:
            continue
        if row.get("error"):
            errors.append({"record": p["record"], "controller": p["controller"], "plant": p["plant"],
                           "error": row["error"]})
        runs.extend(row.get("runs", []))
        wall += row.get("wall_s", 0.0)
    return {"benchmark": "marths", "records": list(records), "controllers": list(controllers), "plants": plants,
            "seed": seed, "intensity": intensity, "trials": trials, "actuator": actuator, "duration_s": duration_s,
            "runs": runs, "summary": summarize(runs), "errors": errors, "compute_s": wall}


def summarize(runs: list[dict]) -> list[dict]:
    """Per controller and record: the nominal plant's J and the worst over the perturbed plants."""
    groups: dict[tuple, list[dict]] = {}
    for r in runs:
        groups.setdefault((r["controller"], r["record"]), []).append(r)
    out = []
    for (ctrl, record), rs in sorted(groups.items(), key=lambda kv: (CONTROLLERS.index(kv[0][0]), kv[0][1])):
        nominal = next((r for r in rs if r["plant"] == "nominal"), None)
        perturbed = [r for r in rs if r["plant"] != "nominal"]
        worst = {}
        for axis in AXIS_NAMES.values():
            rows = [r["J"][axis] for r in perturbed if r["J"].get(axis) is not None]
            if rows and len(rows) == len(perturbed):
                arr = np.array([[math.nan if v is None else v for v in row] for row in rows])
                with np.errstate(all="ignore"):
                    w = np.nanmax(arr, axis=0)
                worst[axis] = [None if not math.isfinite(v) else float(v) for v in w]
            else:
                worst[axis] = None
        out.append({"controller": ctrl, "record": record, "nominal": nominal["J"] if nominal else None,
                    "perturbed_worst": worst if perturbed else None, "plants": len(perturbed),
                    "diverged": sum(r["diverged"] for r in rs)})
    return out


def _cells(values: list | None) -> str:
    from .benchmark_vrths import criteria_cells

    return criteria_cells(values, len(J_NAMES), j1_decimals=0)


def markdown(result: dict) -> str:
    lines = [f"maRTHS on the robot ({result['actuator']}), intensity {result['intensity']:g}, {result['plants']} "
             f"perturbed plants (seed {result['seed']}), learning controllers scored on trial {result['trials']}. "
             "J1 in ms, the others in %; J4 is not defined, J8 and J10 are for x only.", ""]
    head = "| controller | axis | " + " | ".join(J_NAMES) + " | diverged |"
    sep = "|---" * (len(J_NAMES) + 3) + "|"
    for record in result["records"]:
        rows = [s for s in result["summary"] if s["record"] == record]
        if not rows:
            continue
        lines += [f"### {record}", "", head, sep]
        for s in rows:
            for axis in AXIS_NAMES.values():
                nominal = s["nominal"][axis] if s["nominal"] else None
                lines.append(f"| {s['controller']} | {axis} | {_cells(nominal)} | {s['diverged']} |")
                if s["plants"] and s["perturbed_worst"]:
                    lines.append(f"| {s['controller']} (worst of {s['plants']}) | {axis} | "
                                 f"{_cells(s['perturbed_worst'][axis])} | |")
        lines.append("")
    if result.get("errors"):
        lines += ["Errors:", ""] + [f"- {e['record']}, {e['controller']}, plant {e['plant']}: {e['error']}"
                                    for e in result["errors"]]
    return "\n".join(lines) + "\n"


def write_outputs(result: dict, out: str | Path) -> dict[str, str]:
    return write_json_and_markdown(result, markdown(result), Path(out), "marths")
