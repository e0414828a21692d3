"""``rthshil bench rsi --axes 6``: the ``rths`` hot path with one axis and with six, alternately.

Two server processes, each a real ``rthshil serve --task rths`` run (:func:`rthshil.rsi.serve.serve`:
the sensor driver polling a simulated six-axis sensor on its own python-can virtual bus, the
trial driver, the hybrid loop, the record), one with the one-axis ``kist-table1`` and one with a
six-axis scenario (:data:`SIX_AXES`: the interface body turning and translating on a coupled
spring, a coupled 6 x 6 specimen). One client sends controller-style ``<Rob>`` datagrams every
4 ms to both on the same tick (the order alternating) and measures each round trip; each server reports its own
arrival-to-``sendto`` latency. ``p99_ratio_six_to_one`` is the six-axis server's p99 over the
one-axis server's (both as the servers measure them, and as the client does). With a ``priority``
(``--realtime-priority N``) both servers run at SCHED_FIFO N, as deploy/rthshil.toml runs the server,
and the client one below it, where the host permits.
"""

from __future__ import annotations

import asyncio
import json
import os
import select
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..base.stats import percentiles
from ..model.period import DEFAULT_PERIOD
from .rsi import client_priority

SIX_AXES = """# a six-axis interface for the hot-path benchmark (rthshil bench rsi --axes 6)
name = "six-axes-bench"
axes = ["x", "y", "z", "a", "b", "c"]
[excitation]
frequency_hz = 0.25
amplitude = [0.005, 0.004, 0.01, 0.005, 0.004, 0.003]
[numerical]
mass_kg = 9.6187
inertia_kg_m2 = 0.1
stiffness = [[8000, 500, 300, 0, 0, 0], [500, 6000, 200, 0, 0, 0], [300, 200, 10000, 0, 0, 0],
             [0, 0, 0, 100, 5, 0], [0, 0, 0, 5, 80, 3], [0, 0, 0, 0, 3, 60]]
damping = [[400, 25, 15, 0, 0, 0], [25, 300, 10, 0, 0, 0], [15, 10, 500, 0, 0, 0],
           [0, 0, 0, 5, 0.25, 0], [0, 0, 0, 0.25, 4, 0.15], [0, 0, 0, 0, 0.15, 3]]
[specimen]
model = "coupled"
[specimen.coupled]
axes = ["x", "y", "z", "a", "b", "c"]
stiffness = [[2000, 100, 0, 0, 0, 0], [100, 2000, 0, 0, 0, 0], [0, 0, 4000, 0, 0, 0],
             [0, 0, 0, 20, 0, 0], [0, 0, 0, 0, 20, 0], [0, 0, 0, 0, 0, 20]]
"""
ROB = ('<Rob Type="KUKA">\r\n<RIst X="1200.00000" Y="0.00000" Z="900.00000" A="0.00000" B="180.00000" '
       'C="0.00000"/>\r\n<RSol X="1200.00000" Y="0.00000" Z="900.00000" A="0.00000" B="180.00000" C="0.00000"/>\r\n'
       '<Delay D="0"/>\r\n<IPOC>{ipoc}</IPOC>\r\n</Rob>\r\n')


def serve_main(argv: list[str]) -> int:
    """``python -m rthshil.bench.rsiaxes SCENARIO PORT SECONDS JSON RECORD [PRIORITY]``: one server
    run (with a PRIORITY at SCHED_FIFO, the deployed ``[realtime] priority``)."""
    import can

    from ftsensor import SimulatedSensor

    from ..model.multiscenario import load_any_scenario
    from ..protocol.ethernet import default_config_path, load_ethernet_config
    from ..rsi.serve import ServeRun, serve
    from ..rsi.settings import RealtimeSection, ServeConfig

    scenario, port, seconds, out, record = argv[0], int(argv[1]), float(argv[2]), argv[3], argv[4]
    priority = int(argv[5]) if len(argv) > 5 else None
    channel = f"rthshil-bench-axes-{port}"
    dev = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)  # the simulator's stamps
    sim = SimulatedSensor(dev)
    sim.start()
    eth = load_ethernet_config(default_config_path("cartesian"))
    try:
        summary = asyncio.run(serve(ServeConfig(realtime=RealtimeSection(priority=priority)), ServeRun(
            "rths", eth, "127.0.0.1", port, "127.0.0.1", load_any_scenario(scenario), trials=1000,
            duration_s=seconds, record=record, can=f"virtual:{channel}")))
    finally:
        sim.stop()
        dev.shutdown()
    Path(out).write_text(json.dumps({"latency": summary["latency"], "replies": summary["replies"],
                                     "rejected": summary["rejected"], "task": summary["task"]["task"],
                                     "fault": summary.get("fault"), "gc_young_max_us": summary.get("gc_young_max_us"),
                                     "starved_ticks": summary.get("starved_ticks"),
                                     "realtime": summary.get("realtime"),
                                     "steps_ahead": summary["task"].get("steps_ahead")}))
    return 0


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_ready(sock: socket.socket, port: int, timeout_s: float = 60.0) -> int:
    """Until the server answers (it opens its sensor first); returns the IPOC it was probed with."""
    end = time.monotonic() + timeout_s
    ipoc = 1
    while time.monotonic() < end:
        ipoc += 4
        sock.sendto(ROB.format(ipoc=ipoc).encode(), ("127.0.0.1", port))
        try:
            sock.recv(4096)
            return ipoc
        except (socket.timeout, ConnectionRefusedError):
            time.sleep(0.004)
    raise TimeoutError(f"the server on {port} did not answer within {timeout_s:g} s")


def run(datagrams: int = 10_000, axes: int = 6, priority: int | None = None) -> dict:
    """The bench; with ``priority`` both servers run at SCHED_FIFO ``priority`` (the deployed
    real-time tuning, where permitted) and the client one below it."""
    if axes != 6:
        raise ValueError("the bench compares one axis with six (--axes 6)")
    tmp = Path(tempfile.mkdtemp(prefix="rthshil-bench-axes-"))
    (tmp / "six.toml").write_text(SIX_AXES)
    period = DEFAULT_PERIOD
    seconds = datagrams * period.cycle_s + 30.0
    lanes = {"one": "kist-table1", "six": str(tmp / "six.toml")}
    procs, ports, socks = {}, {}, {}
    try:
        for lane, scenario in lanes.items():
            ports[lane] = _free_port()
            procs[lane] = subprocess.Popen([sys.executable, "-m", "rthshil.bench.rsiaxes", scenario, str(ports[lane]),
                                            str(seconds), str(tmp / f"{lane}.json"), str(tmp / f"{lane}.csv"),
                                            *([str(priority)] if priority is not None else [])],
                                           stderr=open(tmp / f"{lane}.err", "w"))
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            s.settimeout(0.5)
            socks[lane] = s
        ipoc = {lane: _wait_ready(socks[lane], ports[lane]) for lane in lanes}
        for s in socks.values():  # the replies to the probes
            s.settimeout(0.05)
            try:
                while True:
                    s.recv(4096)
            except socket.timeout:
                pass
            s.settimeout(0.5)
        rtt: dict[str, list[float]] = {lane: [] for lane in lanes}
        client_rt = client_priority(priority)  # the robot's stand-in as well, for the loop only
        t_next = time.perf_counter()
        for i in range(datagrams):
            # both lanes' datagrams leave on the tick, as a KR C4's do (one lane waiting for the
            # other's reply made its arrivals a reply later every other cycle: a server that
            # forecasts the next datagram, the six-axis one, then never took its steps ahead)
            order = ("one", "six") if i % 2 == 0 else ("six", "one")  # neither always first
            sent: dict[socket.socket, tuple[str, int]] = {}
            for lane in order:
                ipoc[lane] += period.ipoc_step
                sent[socks[lane]] = (lane, time.perf_counter_ns())
                socks[lane].sendto(ROB.format(ipoc=ipoc[lane]).encode(), ("127.0.0.1", ports[lane]))
            deadline = time.perf_counter() + 0.5
            while sent and (left := deadline - time.perf_counter()) > 0:
                for s in select.select(list(sent), [], [], left)[0]:
                    lane, t0 = sent.pop(s)
                    try:
                        s.recv(4096)
                    except OSError:  # the server gone (port unreachable): no round trip, its summary says why
                        continue
                    rtt[lane].append(time.perf_counter_ns() - t0)
            t_next += period.cycle_s
            time.sleep(max(0.0, t_next - time.perf_counter()))
        if client_rt is not None:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        for lane, p in procs.items():
            p.terminate()  # SIGTERM: the run ends and writes its summary
        servers = {}
        for lane, p in procs.items():
            p.wait(timeout=60)
            path = tmp / f"{lane}.json"
            if not path.exists():
                raise RuntimeError(f"the {lane}-axis server wrote no summary: {(tmp / f'{lane}.err').read_text()[-800:]}")
            servers[lane] = json.loads(path.read_text())
        client = {lane: percentiles(v, scale=1e-3) for lane, v in rtt.items()}
        server_p99 = {lane: servers[lane]["latency"].get("p99_us") for lane in lanes}
        ratio = server_p99["six"] / server_p99["one"] if server_p99["one"] else None
        client_ratio = client["six"]["p99_us"] / client["one"]["p99_us"] if client["one"] else None
        return {"benchmark": "rths hot path, one axis and six, alternately, 127.0.0.1, 4 ms cycle",
                "datagrams": datagrams, "scenarios": {"one": "kist-table1", "six": "six axes (x y z a b c)"},
                "server_measured": {lane: servers[lane]["latency"] for lane in lanes},
                "client_measured": client, "replies": {lane: servers[lane]["replies"] for lane in lanes},
                "faults": {lane: servers[lane]["fault"] for lane in lanes},
                "gc_young_max_us": {lane: servers[lane]["gc_young_max_us"] for lane in lanes},
                "server_realtime": {lane: servers[lane]["realtime"] for lane in lanes}, "client_realtime": client_rt,
                "steps_ahead": {lane: servers[lane]["steps_ahead"] for lane in lanes},
                "p99_ratio_six_to_one": ratio, "client_p99_ratio_six_to_one": client_ratio, "target_ratio": 1.2,
                "pass": bool(ratio is not None and ratio <= 1.2)}
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
        for s in socks.values():
            s.close()


if __name__ == "__main__":
    sys.exit(serve_main(sys.argv[1:]))
