"""``rthshil benchmark vrths``: the RTHS benchmark control problem over cases, records, plants and
controllers, through the one grid runner (parallel, resumable), and its tables and figure.

Output in ``--out``: ``points.jsonl`` (one line per case, record and controller, all its
plants), ``vrths.json`` (``runs``: one row per case, record, plant and controller with J1-J9,
the actuator's peak force, ``realizable`` and ``diverged``; ``summary``: per controller, case
and record the nominal plant's J and the mean and worst of each J over the perturbed plants),
``vrths.md`` (the tables the field publishes) and ``vrths.png`` (the nominal plant of case 1
under El Centro: the floors against the reference and the tracking, the sample controller
beside the best of the others).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..base.figures import pyplot, save
from ..base.jsonfile import write_json_and_markdown
from .grid import Store, run_grid
from .vrths import CONTROLLERS, Point, run_point

J_NAMES = [f"J{i}" for i in range(1, 10)]


def point_key(point: Point) -> str:
    doc = asdict(point)
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def _work(point: dict) -> dict:
    """One point in a worker (never raises: an error is a figure)."""
    try:
        out = run_point(Point(**point))
        out.pop("series", None)
        return out
    except Exception as exc:  # noqa: BLE001  (the row says what went wrong; the grid goes on)
        return {"error": f"{type(exc).__name__}: {exc}", "runs": []}


def run_benchmark(out: str | Path, cases: Sequence[int], records: Sequence[str], controllers: Sequence[str],
                  plants: int = 20, seed: int = 0, intensity: float = 0.4, integrator: str = "rk4",
                  workers: int = 0, progress: Callable[[int, int, dict], None] | None = None) -> dict:
    points = [Point(c, r, ctrl, plants, seed, intensity, integrator) for c in cases for r in records for ctrl in controllers]
    for p in points:
        p.check()
    store = Store(out)
    keyed = [(point_key(p), asdict(p)) for p in points]
    run_grid(keyed, _work, store, workers, None, progress)
    runs, errors, wall, steps = [], [], 0.0, 0
    for key, p in keyed:
        row = store.done.get(key)
        if row is None:
            continue
        if row.get("error"):
            errors.append({"case": p["case"], "record": p["record"], "controller": p["controller"], "error": row["error"]})
        runs.extend(row.get("runs", []))
        wall += row.get("wall_s", 0.0)
        steps += row.get("steps", 0) * row.get("lanes", 0)
    return {"benchmark": "vrths", "cases": list(cases), "records": list(records), "controllers": list(controllers),
            "plants": plants, "seed": seed, "intensity": intensity, "integrator": integrator,
            "runs": runs, "summary": summarize(runs), "errors": errors,
            "compute_s": wall, "lane_steps": steps,
            "us_per_lane_step": (wall / steps * 1e6) if steps else None}


def _stats(values: list[list[float | None]]) -> tuple[list[float | None], list[float | None]]:
    arr = np.array([[math.nan if v is None else v for v in row] for row in values], dtype=float)
    if arr.size == 0:
        return [None] * 9, [None] * 9
    with np.errstate(all="ignore"):
        mean, worst = np.nanmean(arr, axis=0), np.nanmax(arr, axis=0)
    bad = np.isnan(arr).any(axis=0)  # a diverged plant: the mean and worst are not defined
    return ([None if b or not math.isfinite(v) else float(v) for v, b in zip(mean, bad)],
            [None if b or not math.isfinite(v) else float(v) for v, b in zip(worst, bad)])


def summarize(runs: list[dict]) -> list[dict]:
    """Per controller, case and record: the nominal J, the mean and worst over the perturbed plants."""
    groups: dict[tuple, list[dict]] = {}
    for r in runs:
        groups.setdefault((r["controller"], r["case"], r["record"]), []).append(r)
    out = []
    for (ctrl, case, record), rs in sorted(groups.items(), key=lambda kv: (CONTROLLERS.index(kv[0][0])
                                                                            if kv[0][0] in CONTROLLERS else 99, kv[0][1:])):
        nominal = next((r for r in rs if r["plant"] == "nominal"), None)
        perturbed = [r for r in rs if r["plant"] != "nominal"]
        mean, worst = _stats([r["J"] for r in perturbed])
        out.append({"controller": ctrl, "case": case, "record": record,
                    "nominal": nominal["J"] if nominal else None, "perturbed_mean": mean, "perturbed_worst": worst,
                    "plants": len(perturbed), "max_force_n": max((r["max_force_n"] or math.inf) for r in rs),
                    "not_realizable": sum(not r["realizable"] for r in rs), "diverged": sum(r["diverged"] for r in rs)})
    return out


def criteria_cells(values: list[float | None] | None, count: int, j1_decimals: int = 1) -> str:
    """A table row's criteria cells: J1 (ms) with ``j1_decimals``, the others (%) with two, ``-``
    for a criterion that is not defined or a run without criteria (``count`` cells)."""
    if values is None:
        return " | ".join("-" for _ in range(count))
    return " | ".join("-" if v is None else (f"{v:.{j1_decimals}f}" if i == 0 else f"{v:.2f}")
                      for i, v in enumerate(values))


def _cells(values: list[float | None] | None) -> str:
    return criteria_cells(values, len(J_NAMES))


def markdown(result: dict) -> str:
    lines = [f"RTHS benchmark control problem (vRTHS), intensity {result['intensity']:g}, integrator "
             f"`{result['integrator']}`, {result['plants']} perturbed plants (seed {result['seed']}). J1 in ms, "
             "J2-J9 in %. `realizable`: runs whose actuator force stayed within 8900 N.", ""]
    head = "| controller | " + " | ".join(J_NAMES) + " | peak force (N) | not realizable | diverged |"
    sep = "|---" * (len(J_NAMES) + 4) + "|"
    for case in result["cases"]:
        for record in result["records"]:
            rows = [s for s in result["summary"] if s["case"] == case and s["record"] == record]
            if not rows:
                continue
            lines += [f"### Case {case}, {record}", "", head, sep]
            for s in rows:
                lines.append(f"| {s['controller']} (nominal) | {_cells(s['nominal'])} | {s['max_force_n']:.0f} | "
                             f"{s['not_realizable']} | {s['diverged']} |")
                if s["plants"]:
                    lines.append(f"| {s['controller']} (mean of {s['plants']}) | {_cells(s['perturbed_mean'])} | | | |")
                    lines.append(f"| {s['controller']} (worst of {s['plants']}) | {_cells(s['perturbed_worst'])} | | | |")
            lines.append("")
    if result.get("errors"):
        lines += ["Errors:", ""] + [f"- case {e['case']}, {e['record']}, {e['controller']}: {e['error']}" for e in result["errors"]]
    return "\n".join(lines) + "\n"


def best_controller(result: dict) -> str | None:
    """The controller (other than the sample) with the lowest mean nominal J4."""
    scores = {}
    for s in result["summary"]:
        if s["controller"] != "sample" and s["nominal"] and s["nominal"][3] is not None:
            scores.setdefault(s["controller"], []).append(s["nominal"][3])
    return min(scores, key=lambda c: float(np.mean(scores[c]))) if scores else None


def write_outputs(result: dict, out: str | Path, figure: bool = True) -> dict:
    out = Path(out)
    files = write_json_and_markdown(result, markdown(result), out, "vrths")
    plt = pyplot(required=False) if figure else None
    if plt is None:
        return files
    case = result["cases"][0]
    record = result["records"][0]
    shown = ["sample"] + ([best_controller(result)] if best_controller(result) else [])
    series = {c: run_point(Point(case, record, c, plants=0, seed=result["seed"], intensity=result["intensity"],
                                 integrator=result["integrator"], keep_series=True))["series"] for c in shown
              if c in result["controllers"]}
    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    for c, s in series.items():
        t = s["t"]
        for j in range(3):
            axes[j].plot(t, (s["y_n"][:, j] if j else s["x_m"]) * 1e3, lw=0.7, label=f"{c}: {'x_m' if j == 0 else f'y_n{j + 1}'}")
        axes[3].plot(t, (s["x_m"] - s["y_n"][:, 0]) * 1e3, lw=0.6, label=f"{c}: x_m - y_n1")
    if series:
        s = next(iter(series.values()))
        for j in range(3):
            axes[j].plot(s["t"], s["x_r"][:, j] * 1e3, "k--", lw=0.6, label=f"reference x_r{j + 1}")
    for j, ax in enumerate(axes):
        ax.set_ylabel("tracking error (mm)" if j == 3 else f"floor {j + 1} (mm)")
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(True, alpha=0.3)
    axes[0].set_title(f"vRTHS benchmark, case {case}, {record} x {result['intensity']:g}, nominal plant")
    axes[-1].set_xlabel("t (s)")
    save(fig, out / "vrths.png", dpi=110)
    files["figure"] = str(out / "vrths.png")
    return files
