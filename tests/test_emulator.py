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
import pytest

from rsi_emulator.cell import Cell
from rthshil.plant import CartesianMotion
from rsi_emulator.controller import PosCorr, PosCorrMon, RsiController, RsiStopped
from rsi_emulator.emulator import Emulator, EmulatorSettings
from rthshil.rsi.ethernet import load_ethernet_config
from rthshil.scenario import load_scenario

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


@pytest.mark.realtime
def test_against_an_independent_server_period_and_total_delay():
    srv = IndependentServer()
    srv.start()
    try:
        emu, summary = _emulate(srv.port, duration_s=3.0, pre_delay_ms=16, post_delay_ms=16)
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


@pytest.mark.realtime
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


@pytest.mark.realtime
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


def _reply(z=None, stop=0, **extra):
    r = {"Stop": stop, "DEF_EStr": "x"}
    if z is not None:
        r["RKorr.Z"] = z
    r.update(extra)
    return r


def test_absolute_and_relative_corrections():
    absolute = RsiController(ETH, "absolute")
    assert absolute.end_cycle(_reply(1.0))[2] == 1.0
    assert absolute.end_cycle(_reply(1.0))[2] == 1.0  # measured from the RSI_ON pose
    relative = RsiController(ETH, "relative")
    relative.end_cycle(_reply(1.0))
    assert relative.end_cycle(_reply(1.0))[2] == 2.0  # added up cycle by cycle
    # with HOLDON a relative set-up keeps moving on the last value when replies lack it
    assert relative.end_cycle({"Stop": 0})[2] == 3.0


def test_holdon_keeps_or_drops_a_missing_element():
    cfg = load_ethernet_config()
    ctrl = RsiController(cfg, "absolute")
    ctrl.end_cycle(_reply(2.0))
    assert ctrl.end_cycle({"Stop": 0})[2] == 2.0  # RKorr.Z has HOLDON="1"
    ctrl.holdon["RKorr.Z"] = False
    assert ctrl.end_cycle({"Stop": 0})[2] == 0.0


def test_poscorr_limits_clamp_and_the_monitor_stops():
    ctrl = RsiController(ETH, "absolute", poscorr=PosCorr(lower_mm=(-5, -5, -5), upper_mm=(5, 5, 5)),
                         monitor=PosCorrMon(max_trans_mm=8.0))
    assert ctrl.end_cycle(_reply(7.0))[2] == 5.0  # clamped by POSCORR
    with pytest.raises(RsiStopped, match="POSCORRMON: maximum translation exceeded") as err:
        ctrl.end_cycle(_reply(9.0))
    assert err.value.error
    with pytest.raises(RsiStopped):
        ctrl.end_cycle(_reply(1.0))  # stopped stays stopped


def test_stop_flag_and_timeout_modes():
    ctrl = RsiController(ETH)
    with pytest.raises(RsiStopped, match="Stop signal") as err:
        ctrl.end_cycle(_reply(0.0, stop=1))
    assert not err.value.error
    consecutive = RsiController(ETH, timeout=3)
    cumulative = RsiController(ETH, timeout=3, timeout_mode="cumulative")
    for ctrl in (consecutive, cumulative):
        ctrl.end_cycle(None)
        ctrl.end_cycle(None)
        ctrl.end_cycle(_reply(0.0))
    consecutive.end_cycle(None)  # a good reply between: the count started again
    assert consecutive.late_total == 3 and consecutive.stopped is None
    with pytest.raises(RsiStopped, match="RSITimeout"):
        cumulative.end_cycle(None)  # three late in all


def test_loss_duplication_and_reordering_are_applied_and_counted():
    from rthshil.rsi.server import RsiServer
    from rthshil.rsi.tasks import HoldTask

    async def main():
        server = RsiServer(ETH, HoldTask(), "127.0.0.1", freeze_gc=False)
        loop = asyncio.get_running_loop()
        tr, _ = await loop.create_datagram_endpoint(lambda: server, local_addr=("127.0.0.1", 0))
        port = tr.get_extra_info("sockname")[1]
        emu = Emulator(ETH, EmulatorSettings(server=("127.0.0.1", port), duration_s=2.0, loss=0.05,
                                             duplicate=0.05, reorder=0.05, timeout=1000),
                       status_stream=None)
        summary = await emu.run()
        tr.close()
        return server, summary

    server, summary = asyncio.run(main())
    c = summary["counters"]
    assert c["lost_out"] > 0 and c["lost_in"] > 0 and c["duplicated"] > 0 and c["reordered"] > 0
    assert c["late"] >= c["lost_out"] + c["lost_in"] - c["reordered"]
    assert server.counters.stale_ipoc > 0  # the server saw repeats and reordered datagrams
    assert summary["delay_reported"] == c["late"]


def test_cell_pre_delay_must_cover_a_cycle_and_the_specimen_feeds_the_force():
    robot = CartesianMotion("ideal")
    with pytest.raises(ValueError, match="at least one cycle"):
        Cell(robot, 0.002, 0.01, 0.004)
    sc = load_scenario("kist-table1")
    cell = Cell(robot, 0.008, 0.008, 0.004, sc)
    assert cell.force_at(0.0) == pytest.approx(sc.static_interface_force_n)
    for k in range(1, 500):
        cell.push_correction((k - 1) * 0.004, (0.0, 0.0, -20.0 * min(1.0, k / 250)))
        cell.advance_to(k * 0.004)
    assert cell.force_at(cell.t) < -5.0  # lowered 20 mm: the lower mass is on the ground
    assert cell.measured_offset_mm(cell.t)[2] == pytest.approx(-20.0)


def test_arm_robot_reports_its_pose_and_joints():
    import pinocchio as pin

    from rthshil.robot_arm import load_arm

    robot = CartesianMotion("kr16")
    assert robot.start_mm[:3] == pytest.approx((1200.0, 0.0, 900.0))
    assert abs(abs(robot.start_mm[4]) - 180.0) < 1e-6 or abs(robot.start_mm[3]) == pytest.approx(180.0)
    q_start = robot.joints_deg()
    for _ in range(500):
        robot.step(0.001, (1e-3, 0.0, -2e-3))
    assert robot.positions() == pytest.approx((1e-3, 0.0, -2e-3), abs=1e-6)
    # the joints it reports (AIPos) put the flange where it says, by an independent forward kinematics
    model, fid = load_arm("kr16")
    data = model.createData()
    for q_deg, offset_mm in ((q_start, (0.0, 0.0, 0.0)), (robot.joints_deg(), (1.0, 0.0, -2.0))):
        pin.framesForwardKinematics(model, data, np.radians(q_deg))
        assert data.oMf[fid].translation * 1e3 == pytest.approx(np.array(robot.start_mm[:3]) + offset_mm, abs=1e-3)
