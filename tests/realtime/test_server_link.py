"""RSI codec and server, held to an independent KR C4-side client written from the protocol."""

import asyncio
import re
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from rthshil.protocol.ethernet import load_ethernet_config
from rthshil.rsi.server import RsiServer
from rthshil.rsi.settings import SineSettings
from rthshil.rsi.tasks import HoldTask, SineTask

from ..conftest import DATA  # noqa: F401
from ..helpers.datagrams import CONTROLLER, HOSTILE, MINIMAL, SIMULATOR

ETH = load_ethernet_config()


class _Running:
    """An RsiServer on 127.0.0.1 with an ephemeral port, run in the test's event loop."""

    def __init__(self, task, **kw):
        self.server = RsiServer(ETH, task, "127.0.0.1", **kw)

    async def __aenter__(self):
        loop = asyncio.get_running_loop()
        self.transport, _ = await loop.create_datagram_endpoint(lambda: self.server, local_addr=("127.0.0.1", 0))
        self.port = self.transport.get_extra_info("sockname")[1]
        return self

    async def __aexit__(self, *exc):
        self.transport.close()
        self.server.thaw()


def _client(port, shape, n, garbage_every=10, pace_s=0.0, source="127.0.0.1"):
    """The independent client: plain sockets, XML written by hand, replies checked by regex."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((source, 0))
    s.settimeout(0.5)
    ok = 0
    ipoc = 115859599
    sent_garbage = 0
    t_next = time.perf_counter()
    for i in range(n):
        if garbage_every and i % garbage_every == garbage_every - 1:
            s.sendto(HOSTILE[sent_garbage % len(HOSTILE)], ("127.0.0.1", port))
            sent_garbage += 1
        ipoc += 4
        s.sendto(shape.format(ipoc=ipoc, z=640.0).encode(), ("127.0.0.1", port))
        try:
            reply = s.recv(4096).decode()
        except socket.timeout:
            continue
        m = re.fullmatch(r'<Sen Type="ImFree">.*<IPOC>(\d+)</IPOC></Sen>', reply)
        if m and int(m.group(1)) == ipoc:
            ok += 1
        if pace_s:
            t_next += pace_s
            time.sleep(max(0.0, t_next - time.perf_counter()))
    s.close()
    return ok, sent_garbage


@pytest.mark.parametrize("shape", [CONTROLLER, SIMULATOR, MINIMAL], ids=["controller", "simulator", "minimal"])
async def test_2500_datagrams_get_2500_matching_replies_despite_garbage(shape):
    async with _Running(HoldTask()) as run:
        ok, garbage = await asyncio.to_thread(_client, run.port, shape, 2500)
    assert ok == 2500
    c = run.server.counters
    assert sum(c.rejected.values()) == garbage == 250 and c.replies == 2500


async def test_paced_at_4ms_the_replies_all_match():
    async with _Running(HoldTask()) as run:
        ok, _ = await asyncio.to_thread(_client, run.port, CONTROLLER, 250, 10, 0.004)
    assert ok == 250
    assert run.server.latency.percentiles()["p50_us"] < 4000


async def test_another_sender_gets_no_reply():
    async with _Running(HoldTask()) as run:
        ok, _ = await asyncio.to_thread(_client, run.port, MINIMAL, 3, 0, 0.0, "127.0.0.2")
    assert ok == 0 and run.server.counters.foreign == 3 and run.server.counters.replies == 0




async def test_sine_task_runs_through_the_server():
    task = SineTask(SineSettings(amplitude_mm=(2.0, 3.0, 4.0), frequency_hz=(1.0, 1.0, 1.0), duration_s=0.5, ramp_s=0.1))
    async with _Running(task) as run:
        await asyncio.to_thread(_client, run.port, SIMULATOR, 150, 0, 0.004)
    zs = [c[3] for c in task.commanded]
    assert max(zs) > 3.0 and task.finished


def test_a_killed_recorder_leaves_a_readable_file_up_to_its_last_second(tmp_path):
    path = tmp_path / "rec.csv"
    code = f"""
import os, signal
import numpy as np
from rthshil.control.record import RecordWriter
r = RecordWriter({str(path)!r})
row = lambda i: (i, i * 0.004, 1, 1, i, 0.1, 0.1, 0.1, 3.7, 0.0, 50.0, 0)
r.on_rows(np.array([row(i) for i in range(500)]))
r.on_second({{}})
r.on_rows(np.array([row(i) for i in range(500, 700)]))  # buffered, not yet synced
os.kill(os.getpid(), signal.SIGKILL)
"""
    proc = subprocess.run([sys.executable, "-c", code], check=False)
    assert proc.returncode == -9
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape == (500, 12) and data[-1, 0] == 499


def _bound_port(proc) -> int:
    """The ephemeral port a ``serve --listen 127.0.0.1:0`` bound, from its first status line."""
    line = proc.stderr.readline()
    m = re.search(r"rthshil serve: task \w+ on 127\.0\.0\.1:(\d+)", line)
    assert m, line
    return int(m.group(1))


def test_serve_cli_runs_the_hold_task(tmp_path):
    out = tmp_path / "serve.json"
    proc = subprocess.Popen([sys.executable, "-m", "rthshil", "serve", "--task", "hold", "--listen", "127.0.0.1:0",
                             "--duration", "3", "--json", str(out)], stderr=subprocess.PIPE, text=True)
    port = _bound_port(proc)
    ok, _ = _client(port, CONTROLLER, 50, 0)
    proc.wait(timeout=10)
    import json

    d = json.loads(out.read_text())
    assert ok == 50 and d["replies"] == 50 and d["ended"] == "duration" and proc.returncode == 0


def test_ctrl_c_ends_serve_with_a_summary(tmp_path):
    import json
    import signal

    out = tmp_path / "s.json"
    proc = subprocess.Popen([sys.executable, "-m", "rthshil", "serve", "--task", "hold", "--listen", "127.0.0.1:0",
                             "--json", str(out)], stderr=subprocess.PIPE, text=True)
    _bound_port(proc)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=10)
    d = json.loads(out.read_text())
    assert proc.returncode == 0 and d["interrupted"] is True and "latency" in d


