"""Sweeps: a grid of virtual campaigns, run in parallel worker processes or on a Dask cluster.

A grid file (TOML) names the base scenario, the campaign and the axes to vary::

    scenario = "kist-table1"          # built-in or a scenario file (relative to the grid file)
    trials = 20
    actuators = ["second-order", "kr16"]   # default: the scenario's [transfer], else second-order
    delays_ms = [10.0, 30.0]          # tau, each side; default: the scenario's [transfer], else 10
    seeds = [0, 1, 2]                 # the controller's noise seeds (transfer.controller.seed)
    [grid]                            # any scenario field by its dotted name (as --set)
    "ilc.q_cut_hz" = [2.0, 4.0, 8.0]
    "npc.gd_kg_per_s" = [200.0, 800.0]

Every combination is one *point*: one campaign of ``rthshil virtual``'s core (the same
:class:`~rthshil.virtual.VirtualExperiment`), no reference. Each finished point is appended
at once to ``points.jsonl`` in the output folder (one JSON line, fsynced), keyed by its
settings: a sweep run again skips the points it finds there (resumable after a crash, a Ctrl-C
or a cluster that went away), and a point whose settings are invalid is recorded with its
error, never retried silently. The tidy table (``results.csv``, ``results.json``: one row per
point, its settings as columns, then its figures) and the heat maps are written from that file.

Figures per point: ``e_rms_rel_first``, ``e_rms_rel_last``, ``ratio`` (first / last),
``npc_max_force_n`` (over the campaign), ``contact_onset_error_ms`` (the last trial's contact
onset against the reference's), ``diverged``, ``wall_s``, ``error``, and ``e_rms_rel_curve``
(every trial's, in the JSON only). With delay-aware ILC (``ilc.align``) the e_rms_rel figures
are of the error it learns on, re-aligned by the measurement-side delay.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

from .config import ConfigError, load_toml

FIGURES = ("e_rms_rel_first", "e_rms_rel_last", "ratio", "npc_max_force_n", "contact_onset_error_ms", "diverged",
           "wall_s", "error")
NUMERIC = FIGURES[:5]


@dataclass(frozen=True)
class Grid:
    scenario: str
    trials: int
    actuators: tuple[str | None, ...]  # None: the scenario's [transfer]
    delays_ms: tuple[float | None, ...]
    axes: dict[str, tuple[Any, ...]]
    name: str = "sweep"

    def points(self) -> list[dict[str, Any]]:
        keys = list(self.axes)
        out = []
        for actuator, delay, values in itertools.product(self.actuators, self.delays_ms,
                                                         itertools.product(*self.axes.values())):
            out.append({"actuator": actuator, "delay_ms": delay, **dict(zip(keys, values))})
        return out


def load_grid(path: str | Path) -> Grid:
    from .actuators import ACTUATORS
    from .scenario import BUILTIN

    p = Path(path)
    if not p.exists():
        raise ConfigError(f"no grid file {path}")
    data = load_toml(p)
    known = {"scenario", "trials", "actuators", "delays_ms", "grid", "name", "seeds"}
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
    grid = Grid(scenario, trials, actuators, delays, {k: tuple(v) for k, v in axes.items()},
                str(data.get("name", p.stem)))
    _check_keys(grid)
    return grid


def _check_keys(grid: Grid) -> None:
    """Every axis names a scenario field: checked once, before anything runs."""
    from .overrides import apply_overrides
    from .scenario import load_scenario

    base = load_scenario(grid.scenario)
    for key, values in grid.axes.items():
        apply_overrides(base, {key: values[0]})  # ConfigError naming a typo


def point_key(point: dict[str, Any], grid: Grid) -> str:
    doc = {"scenario": grid.scenario, "trials": grid.trials, **point}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def run_point(scenario: str, trials: int, point: dict[str, Any]) -> dict[str, Any]:
    """One campaign (in a worker process or on a cluster's worker); never raises."""
    t0 = time.perf_counter()
    try:
        from .actuators import actuator_options
        from .overrides import apply_overrides
        from .scenario import load_scenario
        from .virtual import TransferSettings, VirtualExperiment

        from .refcache import cached_reference

        overrides = {k: v for k, v in point.items() if k not in ("actuator", "delay_ms")}
        sc = load_scenario(scenario)
        sc = apply_overrides(sc, overrides) if overrides else sc
        actuator, delay = point.get("actuator"), point.get("delay_ms")
        opts = actuator_options(actuator, None, None, None) if actuator else None
        transfer = TransferSettings.of(sc, actuator, None if delay is None else delay * 1e-3, options=opts)
        ref = cached_reference(sc) if sc.numerical.opensees is None else None
        result = VirtualExperiment(sc, transfer).run(trials, ref)
        # the error ILC learns on: e_track, or with delay-aware ILC the error at the robot itself
        curve = [t.e_rms_rel if t.e_rms_rel_aligned is None else t.e_rms_rel_aligned for t in result.trials]
        first, last = curve[0], curve[-1]
        ref_onset, last_onset = result.reference_contact_onset_s(), result.trials[-1].contact_onset_s
        onset = None if ref_onset is None or last_onset is None else (last_onset - ref_onset) * 1e3
        figures = {"e_rms_rel_first": first, "e_rms_rel_last": last,
                   "ratio": first / last if last > 0 else math.nan,
                   "npc_max_force_n": max(t.npc_max_force_n for t in result.trials),
                   "contact_onset_error_ms": math.nan if onset is None else onset,
                   "diverged": bool(result.diverged), "error": None, "e_rms_rel_curve": curve}
    except Exception as exc:  # a bad point is a row with its error, not a dead sweep
        figures = {name: math.nan for name in NUMERIC} | {"diverged": None, "error": f"{type(exc).__name__}: {exc}"}
    return figures | {"wall_s": time.perf_counter() - t0}


class Store:
    """``points.jsonl``: one line per finished point, appended and fsynced as it comes."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.path = self.folder / "points.jsonl"
        self.done: dict[str, dict] = {}
        if self.path.exists():
            for line in self.path.read_text().splitlines():
                try:
                    row = json.loads(line)
                    self.done[row["key"]] = row
                except (ValueError, KeyError, TypeError):
                    continue  # a line cut short by a kill: that point runs again

    def add(self, row: dict) -> None:
        with self.path.open("a") as fh:
            fh.write(json.dumps(row, allow_nan=True) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        self.done[row["key"]] = row


def run_sweep(grid: Grid, out: str | Path, workers: int = 0, scheduler: str | None = None,
              progress: Callable[[int, int, dict], None] | None = None) -> dict:
    """Run the points not yet in ``out``; returns the summary (and writes the table)."""
    store = Store(out)
    keyed = [(point_key(p, grid), p) for p in grid.points()]
    todo = [(k, p) for k, p in keyed if k not in store.done]
    skipped = len(keyed) - len(todo)
    t0 = time.perf_counter()
    n = 0
    for key, point, figures in _execute(grid, todo, workers, scheduler):
        row = {"key": key, **point, **figures}
        store.add(row)
        n += 1
        if progress:
            progress(n, len(todo), row)
    wall = time.perf_counter() - t0
    rows = [store.done[k] for k, _ in keyed if k in store.done]
    table = write_table(rows, grid, Path(out))
    return {"grid": grid.name, "points": len(keyed), "run": n, "skipped_done": skipped, "wall_s": wall,
            "points_per_s": n / wall if wall > 0 and n else None,
            "workers": workers or (os.cpu_count() or 1), "scheduler": scheduler, **table}


def _execute(grid: Grid, todo: list, workers: int, scheduler: str | None) -> Iterable[tuple[str, dict, dict]]:
    if not todo:
        return
    if scheduler:
        try:
            from distributed import Client, as_completed
        except ImportError:
            raise ConfigError("--scheduler needs the cluster extra: pip install 'rthshil[cluster]'") from None
        try:
            client = Client(scheduler, timeout="10s")
        except OSError as exc:
            raise ConfigError(f"--scheduler {scheduler}: no Dask scheduler answers ({exc})") from None
        try:
            futures = {client.submit(run_point, grid.scenario, grid.trials, p, pure=False): (k, p) for k, p in todo}
            for fut in as_completed(futures):
                key, point = futures[fut]
                yield key, point, fut.result()
        finally:
            client.close()
        return
    from concurrent.futures import ProcessPoolExecutor, as_completed as done_first

    n = workers or (os.cpu_count() or 1)
    if n == 1:
        for key, point in todo:
            yield key, point, run_point(grid.scenario, grid.trials, point)
        return
    with ProcessPoolExecutor(max_workers=n) as pool:
        futures = {pool.submit(run_point, grid.scenario, grid.trials, p): (k, p) for k, p in todo}
        for fut in done_first(futures):
            key, point = futures[fut]
            yield key, point, fut.result()


def write_table(rows: list[dict], grid: Grid, out: Path) -> dict:
    """``results.csv`` and ``results.json`` (one row per point), and the heat maps."""
    import csv

    columns = ["actuator", "delay_ms", *grid.axes, *FIGURES]
    with (out / "results.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for r in rows:
            w.writerow([r.get(c) for c in columns])
    clean = [{c: (None if isinstance(r.get(c), float) and not math.isfinite(r[c]) else r.get(c)) for c in columns}
             for r in rows]
    (out / "results.json").write_text(json.dumps({"grid": grid.name, "scenario": grid.scenario, "trials": grid.trials,
                                                  "columns": columns, "rows": clean}, indent=1) + "\n")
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
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import numpy as np
    except ImportError:
        return []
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
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        paths.append(str(out / name))
    return paths


def bench(points: int = 12, trials: int = 5, folder: str | Path | None = None) -> dict:
    """Throughput of one grid with 1 worker and with 2 (fresh folders, so nothing is skipped)."""
    import tempfile

    values = [round(1.0 + 0.5 * i, 3) for i in range(points)]
    grid = Grid("kist-table1", trials, ("second-order",), (10.0,), {"ilc.q_cut_hz": tuple(values)}, "bench")
    runs = {}
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        for workers in (1, 2):
            t0 = time.perf_counter()
            summary = run_sweep(grid, Path(tmp) / f"w{workers}", workers)
            runs[workers] = {"wall_s": time.perf_counter() - t0, "points": summary["run"],
                             "points_per_s": summary["run"] / (time.perf_counter() - t0)}
    ratio = runs[2]["points_per_s"] / runs[1]["points_per_s"]
    return {"benchmark": f"rthshil sweep: {points} campaigns of {trials} trials, 1 vs 2 local workers",
            "one_worker": runs[1], "two_workers": runs[2], "speed_up": ratio, "target_speed_up": 1.7,
            "pass": ratio >= 1.7, "cpu_count": os.cpu_count()}

