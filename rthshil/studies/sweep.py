"""Sweeps: a grid of virtual campaigns, run in parallel worker processes or on a Dask cluster.

A grid file (TOML) names the base scenario, the campaign and the axes to vary::

    scenario = "kist-table1"          # built-in or a scenario file (relative to the grid file)
    trials = 20
    actuators = ["second-order", "kr16"]   # default: the scenario's [transfer], else second-order
    delays_ms = [10.0, 30.0]          # tau, each side; default: the scenario's [transfer], else 10
    seeds = [0, 1, 2]                 # the controller's noise seeds (transfer.controller.seed)
    touch_off = true                  # every campaign starts with the touch-off (default false)
    [grid]                            # any scenario field by its dotted name (as --set)
    "ilc.q_cut_hz" = [2.0, 4.0, 8.0]
    "npc.gd_kg_per_s" = [200.0, 800.0]

Every combination is one *point*: one campaign of ``rthshil virtual``'s core (the same
:class:`~rthshil.virtual.VirtualExperiment`), judged against the reference solution. Each finished point is appended
at once to ``points.jsonl`` in the output folder (one JSON line, fsynced), keyed by its
settings: a sweep run again skips the points it finds there (resumable after a crash, a Ctrl-C
or a cluster that went away), and a point whose settings are invalid is recorded with its
error, never retried silently. The tidy table (``results.csv``, ``results.json``: one row per
point, its settings as columns, then its figures) and the heat maps are written from that file.

Figures per point: ``e_rms_rel_first``, ``e_rms_rel_last``, ``ratio`` (first / last),
``npc_max_force_n`` (over the campaign), then the last trial against the reference
(:mod:`rthshil.control.fidelity`): ``contact_onset_error_ms``, ``z_meas_vs_ref_rms_m`` and
``force_vs_ref_rms_n``; ``diverged``, ``wall_s``, ``error``, and the curves ``e_rms_rel_curve``
and ``force_vs_ref_curve`` (every trial's, in the JSON only). With delay-aware ILC
(``ilc.align``) the e_rms_rel figures are of the error it learns on, re-aligned by the
measurement-side delay; the fidelity figures are always what the experiment delivered.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, Callable

from ..base.config import ConfigError, load_toml
from ..base.figures import pyplot, save
from ..base.jsonfile import write_json
from .grid import Store, run_grid

FIGURES = ("e_rms_rel_first", "e_rms_rel_last", "ratio", "npc_max_force_n", "contact_onset_error_ms",
           "z_meas_vs_ref_rms_m", "force_vs_ref_rms_n", "diverged", "wall_s", "error")
NUMERIC = FIGURES[:7]


@dataclass(frozen=True)
class Grid:
    scenario: str
    trials: int
    actuators: tuple[str | None, ...]  # None: the scenario's [transfer]
    delays_ms: tuple[float | None, ...]
    axes: dict[str, tuple[Any, ...]]
    name: str = "sweep"
    touch_off: bool = False

    def points(self) -> list[dict[str, Any]]:
        keys = list(self.axes)
        out = []
        for actuator, delay, values in itertools.product(self.actuators, self.delays_ms,
                                                         itertools.product(*self.axes.values())):
            # touch_off only where set: the keys of the points without it stay what they were
            out.append({"actuator": actuator, "delay_ms": delay, **dict(zip(keys, values)),
                        **({"touch_off": True} if self.touch_off else {})})
        return out


def load_grid(path: str | Path) -> Grid:
    from ..model.scenario import BUILTIN
    from ..transfer.registry import ACTUATORS

    p = Path(path)
    if not p.exists():
        raise ConfigError(f"no grid file {path}")
    data = load_toml(p)
    known = {"scenario", "trials", "actuators", "delays_ms", "grid", "name", "seeds", "touch_off"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"{p.name}: unknown key(s) {', '.join(unknown)} (known: {', '.join(sorted(known))})")
    scenario = str(data.get("scenario", "kist-table1"))
    if scenario not in BUILTIN and not Path(scenario).is_absolute():
        scenario = str((p.parent / scenario).resolve())
    trials = data.get("trials", 20)
    if not isinstance(trials, int) or trials < 1:
        raise ConfigError(f"{p.name}: trials must be a positive whole number, got {trials!r}")
    actuators = tuple(data.get("actuators", [None]))
    for a in actuators:
        if a is None:
            continue
        if a not in ACTUATORS:
            raise ConfigError(f"{p.name}: unknown actuator {a!r} (choose from {', '.join(ACTUATORS)})")
    delays = tuple(float(d) for d in data["delays_ms"]) if "delays_ms" in data else (None,)
    if any(not (math.isfinite(d) and d >= 0) for d in delays if d is not None):
        raise ConfigError(f"{p.name}: delays_ms must be zero or more, got {list(delays)}")
    axes = data.get("grid", {})
    if not isinstance(axes, dict) or any(not isinstance(v, list) or not v for v in axes.values()):
        raise ConfigError(f"{p.name}: [grid] maps each dotted scenario key to a non-empty list of values")
    seeds = data.get("seeds")
    if seeds is not None:
        if not isinstance(seeds, list) or not seeds or any(not isinstance(s, int) or s < 0 for s in seeds):
            raise ConfigError(f"{p.name}: seeds must be a non-empty list of whole numbers >= 0, got {seeds!r}")
        axes = {**axes, "transfer.controller.seed": seeds}
    touch_off = data.get("touch_off", False)
    if not isinstance(touch_off, bool):
        raise ConfigError(f"{p.name}: touch_off must be true or false, got {touch_off!r}")
    grid = Grid(scenario, trials, actuators, delays, {k: tuple(v) for k, v in axes.items()},
                str(data.get("name", p.stem)), touch_off)
    _check_keys(grid)
    return grid


def _check_keys(grid: Grid) -> None:
    """Every axis names a scenario field: checked once, before anything runs."""
    from ..model.overrides import apply_overrides
    from ..model.scenario import load_scenario

    base = load_scenario(grid.scenario)
    for key, values in grid.axes.items():
        apply_overrides(base, {key: values[0]})  # ConfigError naming a typo


def point_key(scenario: str, trials: int, point: dict[str, Any]) -> str:
    """A point's key in ``points.jsonl``: a hash of the campaign and its settings."""
    doc = {"scenario": scenario, "trials": trials, **point}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def run_point(scenario: str, trials: int, point: dict[str, Any]) -> dict[str, Any]:
    """One campaign (in a worker process or on a cluster's worker); never raises."""
    t0 = time.perf_counter()
    try:
        from ..model.overrides import apply_overrides
        from ..model.refcache import cached_reference
        from ..model.scenario import load_scenario
        from ..transfer.registry import actuator_options
        from ..transfer.settings import TransferSettings
        from .virtual import VirtualExperiment

        overrides = {k: v for k, v in point.items() if k not in ("actuator", "delay_ms", "touch_off")}
        sc = load_scenario(scenario)
        sc = apply_overrides(sc, overrides) if overrides else sc
        actuator, delay = point.get("actuator"), point.get("delay_ms")
        opts = actuator_options(actuator, None, None, None) if actuator else None
        transfer = TransferSettings.of(sc, actuator, None if delay is None else delay * 1e-3, options=opts)
        ref = cached_reference(sc) if sc.has_reference else None
        result = VirtualExperiment(sc, transfer, touch_off=bool(point.get("touch_off"))).run(trials, ref)
        # the error ILC learns on: e_track, or with delay-aware ILC the error at the robot itself
        curve = [t.e_rms_rel if t.e_rms_rel_aligned is None else t.e_rms_rel_aligned for t in result.trials]
        first, last = curve[0], curve[-1]
        final = result.trials[-1]
        nan = lambda x: math.nan if x is None else x  # noqa: E731
        figures = {"e_rms_rel_first": first, "e_rms_rel_last": last,
                   "ratio": first / last if last > 0 else math.nan,
                   "npc_max_force_n": max(t.npc_max_force_n for t in result.trials),
                   "contact_onset_error_ms": nan(final.contact_onset_error_ms),
                   "z_meas_vs_ref_rms_m": nan(final.z_meas_vs_ref_rms_m),
                   "force_vs_ref_rms_n": nan(final.force_vs_ref_rms_n),
                   "diverged": bool(result.diverged), "error": None, "e_rms_rel_curve": curve,
                   "force_vs_ref_curve": [nan(t.force_vs_ref_rms_n) for t in result.trials]}
        if result.touch_off is not None:
            figures["touch_off_offset_m"] = result.touch_off["offset_m"]
    except Exception as exc:  # a bad point is a row with its error, not a dead sweep
        figures = {name: math.nan for name in NUMERIC} | {"diverged": None, "error": f"{type(exc).__name__}: {exc}"}
    return figures | {"wall_s": time.perf_counter() - t0}


def run_sweep(grid: Grid, out: str | Path, workers: int = 0, scheduler: str | None = None,
              progress: Callable[[int, int, dict], None] | None = None) -> dict:
    """Run the points not yet in ``out``; returns the summary (and writes the table)."""
    store = Store(out, NUMERIC)
    keyed = [(point_key(grid.scenario, grid.trials, p), p) for p in grid.points()]
    skipped = sum(1 for k, _ in keyed if k in store.done)
    t0 = time.perf_counter()
    n = run_grid(keyed, partial(run_point, grid.scenario, grid.trials), store, workers, scheduler, progress)
    wall = time.perf_counter() - t0
    rows = [store.done[k] for k, _ in keyed if k in store.done]
    table = write_table(rows, grid, Path(out))
    return {"grid": grid.name, "points": len(keyed), "run": n, "skipped_done": skipped, "wall_s": wall,
            "points_per_s": n / wall if wall > 0 and n else None,
            "workers": workers or (os.cpu_count() or 1), "scheduler": scheduler, **table}


def write_table(rows: list[dict], grid: Grid, out: Path) -> dict:
    """``results.csv`` and ``results.json`` (one row per point), and the heat maps."""
    import csv

    columns = ["actuator", "delay_ms", *(["touch_off"] if grid.touch_off else []), *grid.axes, *FIGURES]
    with (out / "results.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for r in rows:  # a figure that is not a number (null in the JSON files) is nan here
            w.writerow([math.nan if r.get(c) is None and c in NUMERIC else r.get(c) for c in columns])
    write_json(out / "results.json", {"grid": grid.name, "scenario": grid.scenario, "trials": grid.trials,
                                      "columns": columns, "rows": [{c: r.get(c) for c in columns} for r in rows]},
               indent=1)
    figures = heat_maps(rows, grid, out)
    return {"csv": str(out / "results.csv"), "json": str(out / "results.json"), "figures": figures,
            "errors": sum(1 for r in rows if r.get("error"))}


def heat_maps(rows: list[dict], grid: Grid, out: Path) -> list[str]:
    """Final e_rms_rel over the first two grid axes (or delay x first axis), per actuator and
    the rest of the point; needs matplotlib (the plot extra), else none."""
    axes = list(grid.axes)
    if len(axes) >= 2:
        xk, yk = axes[0], axes[1]
    elif len(axes) == 1 and len(grid.delays_ms) > 1:
        xk, yk = axes[0], "delay_ms"
    else:
        return []
    plt = pyplot(required=False)
    if plt is None:
        return []
    import numpy as np

    xs = sorted({r[xk] for r in rows})
    ys = sorted({r[yk] for r in rows})
    groups: dict[tuple, list[dict]] = {}
    rest = [k for k in ["actuator", "delay_ms", *axes] if k not in (xk, yk)]
    for r in rows:
        groups.setdefault(tuple(r[k] for k in rest), []).append(r)
    paths = []
    for gkey, grows in groups.items():
        z = np.full((len(ys), len(xs)), np.nan)
        for r in grows:
            v = r.get("e_rms_rel_last")
            if isinstance(v, (int, float)) and math.isfinite(v) and v > 0:
                z[ys.index(r[yk]), xs.index(r[xk])] = math.log10(v)
        fig, ax = plt.subplots(figsize=(5.5, 4.2))
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(xs)), [f"{x:g}" if isinstance(x, float) else str(x) for x in xs])
        ax.set_yticks(range(len(ys)), [f"{y:g}" if isinstance(y, float) else str(y) for y in ys])
        ax.set_xlabel(xk)
        ax.set_ylabel(yk)
        label = ", ".join(f"{k}={v}" for k, v in zip(rest, gkey))
        ax.set_title(f"log10 final e_rms_rel ({grid.trials} trials)\n{label}", fontsize=9)
        fig.colorbar(im, ax=ax)
        name = "heatmap_" + "_".join(str(v).replace("/", "-") for v in gkey) + ".png"
        save(fig, out / name, dpi=110)
        paths.append(str(out / name))
    return paths
