"""``rthshil bench latency``: the paper's check of the link's total delay.

The server commands a 3-D task-space sine (task ``sine``: one frequency per axis, faded in and
out) for the given duration and records RIst per datagram. The total delay from command to
measured position (receiving and pre-processing, trajectory tracking, measuring,
post-processing and sending; 32 ms in the paper over RSI) is estimated per axis.

The method: on the record between the fades, fit ``a sin(w t) + b cos(w t) + c`` at the axis's
known frequency to the commanded and to the measured motion by linear least squares, and take
the phase lag over ``w``. With the time base of both signals the robot's own (IPOC), this
resolves well below one 4 ms sample, is insensitive to noise and offsets (the fit averages
thousands of cycles), and measures exactly what the paper calls the total delay: the phase lag
of the robot's motion behind the command at the test frequency, tracking dynamics included.
(A cross-correlation peak would be quantised to the cycle and need interpolation; at one pure
frequency the phase is the same information, measured directly.) The gain ratio of the fit is
reported beside it. The overall figure is the mean over the axes.
"""

from __future__ import annotations

import asyncio
import math
import sys
import time
from dataclasses import replace

import numpy as np

from ..model.period import DEFAULT_PERIOD, CommandPeriod
from ..protocol.ethernet import load_ethernet_config
from ..rsi.runner import ServerRunner
from ..rsi.server import RsiServer
from ..rsi.settings import SineSettings
from ..rsi.tasks import SineTask
from ..transfer.settings import TransferSettings


def phase_delay(t: np.ndarray, command: np.ndarray, measured: np.ndarray, f_hz: float) -> tuple[float, float]:
    """Delay (s) of ``measured`` behind ``command`` at ``f_hz``, and their gain ratio."""
    w = 2.0 * math.pi * f_hz
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    (ac, bc, _), *_ = np.linalg.lstsq(basis, command, rcond=None)
    (am, bm, _), *_ = np.linalg.lstsq(basis, measured, rcond=None)
    lag = math.atan2(bc, ac) - math.atan2(bm, am)
    lag = (lag + math.pi) % (2.0 * math.pi) - math.pi
    return lag / w, math.hypot(am, bm) / math.hypot(ac, bc)


def analyse(task: SineTask) -> dict:
    s = task.settings
    cmd = {round(t, 9): (x, y, z) for t, x, y, z in task.commanded}
    meas = [(t, x, y, z) for t, x, y, z in task.measured]
    if len(meas) < 10:
        raise RuntimeError("too few RIst samples to estimate a delay")
    t = np.array([m[0] for m in meas])
    m = np.array([m[1:] for m in meas])
    m = m - m[0]  # RIst relative to the pose at the start (absolute corrections)
    c = np.array([cmd.get(round(ti, 9), (np.nan,) * 3) for ti in t])
    keep = (t > s.ramp_s + 0.5) & (t < s.duration_s - s.ramp_s) & np.all(np.isfinite(c), axis=1)
    axes = {}
    for i, name in enumerate("XYZ"):
        if s.amplitude_mm[i] == 0:
            continue
        d, gain = phase_delay(t[keep], c[keep, i], m[keep, i], s.frequency_hz[i])
        axes[name] = {"delay_ms": d * 1e3, "gain": gain, "frequency_hz": s.frequency_hz[i],
                      "amplitude_mm": s.amplitude_mm[i]}
    return {"axes": axes, "estimated_delay_ms": float(np.mean([a["delay_ms"] for a in axes.values()])),
            "samples": int(keep.sum()), "t": t, "command": c, "measured": m}


async def run_latency(duration_s: float, robot: str, listen_port: int, emulated: TransferSettings | None = None,
                      settings: SineSettings | None = None, period: CommandPeriod = DEFAULT_PERIOD) -> dict:
    """The sine for ``duration_s`` against the robot at ``robot`` (the server listening on
    ``listen_port``), or with ``emulated`` (the emulator's actuator and delays) on 127.0.0.1."""
    emulate = emulated is not None
    eth = load_ethernet_config()
    sine = replace(settings or SineSettings(), duration_s=duration_s)
    task = SineTask(sine)
    server = RsiServer(eth, task, "127.0.0.1" if emulate else robot, period=period)
    runner = ServerRunner(server, "127.0.0.1" if emulate else "0.0.0.0", 0 if emulate else listen_port,
                          status_log=not emulate)
    port = await runner.start()
    emu = emu_task = None
    t0 = time.monotonic()
    try:
        if emulated is not None:
            from rsi_emulator.emulator import Emulator, EmulatorSettings

            emu = Emulator(eth, EmulatorSettings(server=("127.0.0.1", port), actuator=emulated.actuator,
                                                 actuator_options=emulated.actuator_options,
                                                 pre_delay_s=emulated.pre_delay_s, post_delay_s=emulated.post_delay_s,
                                                 period=period), status_stream=None)
            emu_task = asyncio.create_task(emu.run())
        else:
            print(f"rthshil bench latency: waiting for the robot {robot} on port {port} ...", file=sys.stderr)

        def stop() -> bool:
            if emu_task is not None and emu_task.done():
                return True
            return bool(task.fault and server.last_arrival is None and task.commanded)  # the link was lost

        summary = await runner.run(stop_when=stop, stop_grace_s=0.1, handle_signals=not emulate)
        if emu is not None:
            emu.stop_requested = True
            await emu_task
    finally:
        if emu_task is not None and not emu_task.done():
            emu_task.cancel()
        runner.close()
    result = analyse(task)
    return {"result": result, "server": summary, "emulator": emu.summary() if emu else None,
            "wall_s": time.monotonic() - t0}


def report(run: dict, expect_ms: float, tolerance_ms: float) -> dict:
    r, srv = run["result"], run["server"]
    delay = r["estimated_delay_ms"]
    lost = srv["cycles_missed"]
    ok = abs(delay - expect_ms) <= tolerance_ms
    out = {
        "benchmark": "total delay, command to measured position (3-D task-space sine over RSI)",
        "packets": srv["replies"], "lost": lost, "late": srv["robot_late_packets"],
        "estimated_delay_ms": delay, "axes": r["axes"], "samples_used": r["samples"],
        "reply_latency": srv["latency"], "expect_ms": expect_ms, "tolerance_ms": tolerance_ms,
        "verdict": "PASS" if ok else "FAIL", "method": "phase lag of a least-squares sine fit at each axis's frequency",
        "server": srv,
    }
    if run.get("emulator"):
        out["emulator"] = run["emulator"]
    return out
