"""A two-storey shear frame in openseespy whose first storey is tested by ``rthshil site``.

Run ``rthshil site`` first (it prints the port it listens on), then this script with the same port:

    rthshil site --listen 127.0.0.1:8090 --set specimen.model=spring \
        --set specimen.stiffness_n_per_m=2e4 --set specimen.mass_kg=0 &
    python docs/examples/site_frame.py --storey1 generic --port 8090 --out frame.json

``--storey1 elastic`` (an elastic spring) or ``steel01`` (a bilinear one) runs the same frame
all-numerically, the reference a hybrid run is compared with. SI units: m, N, kg, s. The frame:
floor masses ``--mass`` on storey springs ``--k1`` (the tested one) and ``--k2``, mass-proportional
damping ``--zeta`` at the first mode, under the El Centro 1940 record (rthshil's copy) scaled by
``--scale``, integrated with OpenSees' ``AlphaOS`` (alpha = 1) and the ``Linear`` algorithm, as
hybrid tests are: one trial per step, no iterations on a measured force. Writes the floors'
displacement histories as JSON.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

import openseespy.opensees as ops

RECORD = Path(__file__).resolve().parents[2] / "rthshil" / "model" / "groundmotions" / "elcentro.csv"


def ground_motion(path: Path, dt: float, duration: float, scale: float) -> list[float]:
    """The record from its first non-zero sample (rthshil's copies are padded with zeros),
    resampled at the analysis step (linear), m/s^2 times ``scale``."""
    with path.open() as fh:
        rows = [(float(t), float(a)) for t, a in list(csv.reader(fh))[1:]]
    first = next(i for i, (_, acc) in enumerate(rows) if acc != 0.0)
    rows = rows[max(0, first - 1):]
    t_start = rows[0][0]
    out, j = [], 0
    for i in range(int(round(duration / dt)) + 1):
        t = t_start + i * dt
        while j + 1 < len(rows) - 1 and rows[j + 1][0] <= t:
            j += 1
        (t0, a0), (t1, a1) = rows[j], rows[min(j + 1, len(rows) - 1)]
        w = 0.0 if t1 == t0 else min(max((t - t0) / (t1 - t0), 0.0), 1.0)
        out.append(scale * (a0 + w * (a1 - a0)))
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--storey1", choices=("generic", "elastic", "steel01"), default="generic")
    ap.add_argument("--port", type=int, default=8090)
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--udp", action="store_true", help="genericClient over UDP")
    ap.add_argument("--dt", type=float, default=0.01, help="analysis step (s)")
    ap.add_argument("--duration", type=float, default=3.0, help="seconds of the record")
    ap.add_argument("--scale", type=float, default=0.2, help="record scale")
    ap.add_argument("--mass", type=float, default=100.0, help="each floor's mass (kg)")
    ap.add_argument("--k1", type=float, default=2.0e4, help="storey 1 stiffness (N/m), the tested one")
    ap.add_argument("--k2", type=float, default=2.0e4, help="storey 2 stiffness (N/m)")
    ap.add_argument("--fy", type=float, default=60.0, help="steel01: storey 1 yield force (N)")
    ap.add_argument("--b", type=float, default=0.1, help="steel01: post-yield stiffness ratio")
    ap.add_argument("--zeta", type=float, default=0.02, help="damping ratio at the first mode")
    ap.add_argument("--out", help="JSON file of the floors' displacements")
    ap.add_argument("--write-record", metavar="FILE",
                    help="only write the unscaled record at --dt, one value per line (site_frame.tcl reads it)")
    a = ap.parse_args(argv)
    if a.write_record:
        Path(a.write_record).write_text("\n".join(f"{v:.9g}" for v in ground_motion(RECORD, a.dt, a.duration, 1.0)))
        return {}

    ops.wipe()
    ops.model("basic", "-ndm", 1, "-ndf", 1)
    for tag in (1, 2, 3):
        ops.node(tag, 0.0)
    ops.fix(1, 1)
    ops.mass(2, a.mass)
    ops.mass(3, a.mass)
    ops.uniaxialMaterial("Elastic", 2, a.k2)
    if a.storey1 == "generic":
        extra = ["-udp"] if a.udp else []
        ops.element("genericClient", 1, "-node", 1, 2, "-dof", 1, "-dof", 1, "-server", a.port, a.host,
                    *extra, "-noRayleigh")
    else:
        if a.storey1 == "elastic":
            ops.uniaxialMaterial("Elastic", 1, a.k1)
        else:
            ops.uniaxialMaterial("Steel01", 1, a.fy, a.k1, a.b)
        ops.element("zeroLength", 1, 1, 2, "-mat", 1, "-dir", 1)
    ops.element("zeroLength", 2, 2, 3, "-mat", 2, "-dir", 1)
    # the first mode of two equal floors on equal storeys: omega1 = 0.618 sqrt(k/m)
    k_mean = 0.5 * (a.k1 + a.k2)
    omega1 = 0.618 * math.sqrt(k_mean / a.mass)
    ops.rayleigh(2.0 * a.zeta * omega1, 0.0, 0.0, 0.0)
    acc = ground_motion(RECORD, a.dt, a.duration, a.scale)
    ops.timeSeries("Path", 1, "-dt", a.dt, "-values", *acc)
    ops.pattern("UniformExcitation", 1, 1, "-accel", 1)
    ops.constraints("Plain")
    ops.numberer("Plain")
    ops.system("BandGeneral")
    ops.integrator("AlphaOS", 1.0)
    ops.algorithm("Linear")
    ops.analysis("Transient")
    t, u1, u2 = [0.0], [0.0], [0.0]
    ok = 0
    for _ in range(len(acc) - 1):
        ok = ops.analyze(1, a.dt)
        if ok != 0:
            break
        t.append(ops.getTime())
        u1.append(ops.nodeDisp(2, 1))
        u2.append(ops.nodeDisp(3, 1))
    ops.wipe()  # a genericClient sends DIE here
    out = {"storey1": a.storey1, "dt": a.dt, "ok": ok == 0, "t": t, "u1": u1, "u2": u2}
    if a.out:
        Path(a.out).write_text(json.dumps(out))
    return out


if __name__ == "__main__":
    result = main()
    if not result:
        raise SystemExit(0)
    peak = max(map(abs, result["u2"]))
    print(f"{result['storey1']}: {len(result['t'])} steps, ok {result['ok']}, peak roof displacement {peak * 1e3:.2f} mm")
