"""The link under stress, real UDP: stalls, jitter and loss never make an applied step exceed the
limit; a foreign flood is dropped by the kernel; faults reach the summary and the exit code."""

import asyncio
import json
import subprocess
import sys
import time

from rthshil.protocol.ethernet import load_ethernet_config
from rthshil.rsi.runner import ServerRunner
from rthshil.rsi.server import RsiServer
from rthshil.rsi.settings import Limits, SineSettings
from rthshil.rsi.tasks import HoldTask, SineTask

ETH = load_ethernet_config()
FLOOD = """
import socket, sys, time
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.2", 0))
port, seconds = int(sys.argv[1]), float(sys.argv[2])
msg = b'<Rob Type="KUKA"><RIst X="0" Y="0" Z="900.0" A="0" B="0" C="0"/><IPOC>%d</IPOC></Rob>'
end, n = time.monotonic() + seconds, 0
while time.monotonic() < end and n < 2_000_000:
    try:
        s.sendto(msg % (1000 + 4 * n), ("127.0.0.1", port))
    except OSError:
        pass
    n += 1
print(n)
"""


def _emulator(port, *extra):
    return subprocess.Popen([sys.executable, "-m", "rsi_emulator", "--server", f"127.0.0.1:{port}", "--json", "-",
                             *extra], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)


async def _serve(task, emulator_args, flood_s=0.0, limits=Limits()):
    server = RsiServer(ETH, task, "127.0.0.1", limits)
    runner = ServerRunner(server, "127.0.0.1", 0, status_log=False)
    port = await runner.start()
    emu = _emulator(port, *emulator_args)
    flood = None
    if flood_s:
        for _ in range(400):  # until the robot's first datagram has come: the socket is connected to it
            if server.counters.connects:
                break
            await asyncio.sleep(0.05)
        flood = subprocess.Popen([sys.executable, "-c", FLOOD, str(port), str(flood_s)], stdout=subprocess.PIPE, text=True)
    summary = await runner.run(stop_when=lambda: emu.poll() is not None, stop_when_finished=False)
    out, _ = await asyncio.to_thread(emu.communicate, timeout=30)
    sent = int(flood.communicate(timeout=30)[0]) if flood else 0
    return summary, json.loads(out), sent


def test_stalls_jitter_and_loss_never_make_an_applied_step_exceed_the_limit():
    # 20 mm at 2 Hz asks for 250 mm/s: twice what 0.5 mm per 4 ms cycle allows, so the bound works all the time
    task = SineTask(SineSettings(amplitude_mm=(20.0, 0.0, 20.0), frequency_hz=(2.0, 1.0, 2.0), duration_s=30, ramp_s=0.2))
    summary, emu, _ = asyncio.run(_serve(task, ["--duration", "4", "--stall-ms", "30", "--stall-every-s", "0.5",
                                                "--jitter-ms", "4", "--loss", "0.05", "--timeout", "1000"]))
    assert summary["clipped"] > 500 and emu["counters"]["lost_out"] > 0
    assert emu["max_applied_step_mm"] <= Limits().max_step_mm + 1e-4  # the reply's 4 decimals


def test_a_foreign_flood_is_dropped_by_the_kernel_and_the_robot_is_answered():
    summary, emu, flooded = asyncio.run(_serve(HoldTask(), ["--duration", "4"], flood_s=3.0))
    c = emu["counters"]
    assert flooded > 10_000  # full speed from 127.0.0.2 for 3 s
    # connected to the robot: the kernel, not Python, dropped them (a few came before the connect)
    assert summary["kernel_filtered_sessions"] >= 1 and summary["foreign"] < 0.01 * flooded
    # the robot is answered through the flood: the flooder spins one of the two cores, so on a
    # machine that is busy as well a few replies come late (98 % seen under load). The assertions
    # above hold the mechanism (the kernel drops the flood); this one that the robot is answered
    assert c["matched"] >= 0.9 * emu["cycles"] and summary["stop_replies"] == 0
    assert "RSI_OFF" in emu["stop"]


def test_a_wrong_robot_address_is_a_fault_that_says_so(tmp_path):
    """Datagrams come, none from the configured robot: the summary says to check --robot."""
    async def main():
        server = RsiServer(ETH, HoldTask(), "127.0.0.5")
        runner = ServerRunner(server, "127.0.0.1", 0, status_log=False)
        port = await runner.start()
        emu = _emulator(port, "--duration", "0.5", "--timeout", "1000")
        summary = await runner.run(stop_when=lambda: emu.poll() is not None, stop_when_finished=False)
        await asyncio.to_thread(emu.communicate, timeout=30)
        return summary

    summary = asyncio.run(main())
    assert summary["replies"] == 0 and summary["foreign"] > 50
    assert "0 datagrams from the configured robot 127.0.0.5" in summary["fault"] and "--robot" in summary["fault"]


def test_sigint_ends_serve_promptly_after_a_hostile_ipoc():
    import re
    import signal
    import socket

    proc = subprocess.Popen([sys.executable, "-m", "rthshil", "serve", "--task", "sine", "--listen", "127.0.0.1:0",
                             "--json", "-"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    port = int(re.search(r"on 127\.0\.0\.1:(\d+)", proc.stderr.readline()).group(1))
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.settimeout(1.0)
    rob = '<Rob Type="KUKA"><RIst X="0" Y="0" Z="900.0" A="0" B="0" C="0"/><IPOC>{}</IPOC></Rob>'
    for ipoc in (1000, 1004, 1008 + 10**9, 1008):  # the third is off the clock by 1e9 ms
        s.sendto(rob.format(ipoc).encode(), ("127.0.0.1", port))
        if ipoc != 1008 + 10**9:
            s.recv(4096)
    s.close()
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=10)
    elapsed = time.monotonic() - t0
    d = json.loads(out)
    assert d["ended"] == "interrupted" and d["rejected"]["ipoc_jump"] == 1 and d["replies"] == 3
    assert elapsed < 3.0  # within 1 s on an idle machine; the margin is for a loaded one
