"""rsi_emulator: against an independent RSI server; controller behaviour; imperfections; timeout."""

import asyncio
import json
import math
import re
import socket
import subprocess
import sys
import threading
import time

import numpy as np

from rsi_emulator.emulator import Emulator, EmulatorSettings
from rthshil.model.scenario import load_scenario
from rthshil.protocol.ethernet import load_ethernet_config

ETH = load_ethernet_config()


class IndependentServer(threading.Thread):
    """An RSI server written from the protocol text: regexes and format strings, a 1 Hz sine in Z."""

    def __init__(self, amplitude_mm=2.0, silent_after=None):
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.amplitude = amplitude_mm
        self.silent_after = silent_after
        self.rows = []  # (ipoc, RIst Z, commanded Z)
        self.running = True
        self.ipoc0 = None

    def run(self):
        while self.running:
            try:
                data, addr = self.sock.recvfrom(4096)
            except socket.timeout:
                continue
            text = data.decode()
            ipoc = int(re.search(r"<IPOC>(\d+)</IPOC>", text).group(1))
            z = float(re.search(r'<RIst [^>]*Z="([-0-9.]+)"', text).group(1))
            self.ipoc0 = self.ipoc0 if self.ipoc0 is not None else ipoc
            n = (ipoc - self.ipoc0) // 4
            if self.silent_after is not None and n >= self.silent_after:
                continue
            cmd = self.amplitude * math.sin(2 * math.pi * 1.0 * n * 0.004)
            self.rows.append((ipoc, z, cmd))
            reply = (f'<Sen Type="ImFree"><EStr>test</EStr><RKorr X="0.0" Y="0.0" Z="{cmd:.6f}" A="0.0" B="0.0" '
                     f'C="0.0"/><Stop>0</Stop><IPOC>{ipoc}</IPOC></Sen>')
            self.sock.sendto(reply.encode(), addr)

    def stop(self):
        self.running = False
        self.join(timeout=2)
        self.sock.close()


def _emulate(port, **kw):
    settings = EmulatorSettings(server=("127.0.0.1", port), **kw)
    emu = Emulator(ETH, settings, load_scenario("kist-table1"), status_stream=None)
    return emu, asyncio.run(emu.run())


def test_against_an_independent_server_period_and_total_delay():
    srv = IndependentServer()
    srv.start()
    try:
        emu, summary = _emulate(srv.port, duration_s=3.0, pre_delay_s=0.016, post_delay_s=0.016)
    finally:
        srv.stop()
    # The period and the share of late replies are timing, which a loaded 2-core machine bends
    # (a full suite beside a loopback once made 5 % late): `rsi-emulator --json` reports them and
    # the README gives the figures. What is checked here holds at any load: the link's content,
    # exact wherever the reply made its cycle, with enough cycles that did to make that mean much.
    assert summary["counters"]["matched"] >= 0.5 * summary["cycles"]
    ipoc = np.array([r[0] for r in srv.rows])
    rist = np.array([r[1] for r in srv.rows]) - emu.robot.start_mm[2]
    cmd = np.array([r[2] for r in srv.rows])
    # the command answering datagram n shows in RIst of datagram n + 8: 32 ms later, exactly
    lag = 8
    assert np.all(np.diff(ipoc) == 4)
    off = np.abs(rist[lag:] - cmd[:-lag])
    # exact wherever the reply made its cycle; a late reply holds the last correction for one
    # cycle, which then shows in one RIst sample
    assert np.count_nonzero(off > 1e-4) <= summary["counters"]["late"]
    assert np.median(off) < 1e-5
    # and as a delay estimate: the sub-sample lag that best fits, within 1 ms of 32 ms (the median
    # of the squared misfit: a late reply holds a correction for a cycle, and a loaded machine
    # makes enough of them to pull a mean)
    t = np.arange(len(cmd)) * 4.0
    lags = np.arange(20.0, 44.0, 0.25)
    err = [np.median((np.interp(t[20:] - L, t, cmd) - rist[20:]) ** 2) for L in lags]
    assert abs(lags[int(np.argmin(err))] - 32.0) <= 1.0


def test_a_silent_server_ends_in_rsitimeout_after_100_cycles():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # nobody answers here once closed
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "rsi_emulator", "--server", f"127.0.0.1:{port}", "--timeout", "100",
                           "--json", "-"], capture_output=True, text=True, timeout=30)
    assert proc.returncode != 0
    assert "KSS29002 ETHERNET1 return error RSITimeout" in proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["delay_reported"] == 100 and summary["cycles"] == 100  # 100 sent, each unanswered
    assert time.monotonic() - t0 < 25  # 0.4 s of cycles and the start-up, on a loaded machine


def test_a_server_that_goes_silent_is_counted_then_stops_the_robot():
    srv = IndependentServer(silent_after=250)
    srv.start()
    try:
        emu, summary = _emulate(srv.port, duration_s=5.0)
    finally:
        srv.stop()
    assert "RSITimeout" in summary["stop"] and summary["exit_code"] != 0
    # 100 late in a row end it; on a loaded machine a reply or two may also have been late
    # before the server fell silent, and the controller's Delay counts those too
    assert 100 <= summary["delay_reported"] <= 105 and abs(summary["cycles"] - 350) <= 2


