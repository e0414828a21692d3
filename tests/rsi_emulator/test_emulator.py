"""rsi_emulator: against an independent RSI server; controller behaviour; imperfections; timeout."""

import asyncio

import numpy as np
import pytest

from rsi_emulator.cell import Cell
from rsi_emulator.controller import PosCorr, PosCorrMon, RsiController, RsiStopped
from rsi_emulator.emulator import Emulator, EmulatorSettings
from rthshil.model.scenario import load_scenario
from rthshil.protocol.ethernet import load_ethernet_config
from rthshil.transfer.plant import CartesianMotion

ETH = load_ethernet_config()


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

    from rthshil.transfer.arms import load_arm

    robot = CartesianMotion("kr16")
    assert robot.start_mm[:3] == pytest.approx((1200.0, 0.0, 900.0))
    assert abs(abs(robot.start_mm[4]) - 180.0) < 1e-6 or abs(robot.start_mm[3]) == pytest.approx(180.0)
    q_start = robot.joints_deg()
    for _ in range(500):
        robot.step(0.001, (1e-3, 0.0, -2e-3, 0.0, 0.0, 0.0))  # X Y Z (m), no turn
    assert robot.positions() == pytest.approx((1e-3, 0.0, -2e-3, 0.0, 0.0, 0.0), abs=1e-6)
    # the joints it reports (AIPos) put the flange where it says, by an independent forward kinematics
    model, fid = load_arm("kr16")
    data = model.createData()
    for q_deg, offset_mm in ((q_start, (0.0, 0.0, 0.0)), (robot.joints_deg(), (1.0, 0.0, -2.0))):
        pin.framesForwardKinematics(model, data, np.radians(q_deg))
        assert data.oMf[fid].translation * 1e3 == pytest.approx(np.array(robot.start_mm[:3]) + offset_mm, abs=1e-3)
