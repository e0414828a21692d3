"""rsi_emulator: against an independent RSI server; controller behaviour; imperfections; timeout."""

import asyncio
import re
import time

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


def _cycle_by_hand(emu: Emulator, at_reply: bool, cycles: int = 150) -> tuple[list[bytes], list[float]]:
    """The emulator's cycle without sockets or clock. Each cycle takes the reply to the last
    datagram (``at_reply``: as the emulator does when the reply comes in time,
    :meth:`Emulator.take_reply`; else the cycle's steps written out here: the controller, the
    correction entering the cell, the cell simulated to the next cycle), then builds its datagram."""
    from rthshil.protocol.codec import SenEncoder

    enc = SenEncoder(ETH)
    period = emu.send_period_s
    datagrams, forces = [], []
    correction = (0.0,) * 6
    reply = None
    for k in range(1, cycles + 1):
        t = k * period
        if not at_reply or k == 1:  # the reference: the module's steps 1 and 2 at the cycle (and no reply yet)
            correction = emu.controller.end_cycle(reply)
            emu.cell.push_correction(t - period, correction[:6])
            emu.cell.advance_to(t + period)
        datagrams.append(emu.build(4 * k, t, correction))
        forces.append(emu.cell.force_at(t) if emu.cell.multi is None else emu.cell.axis_forces_at(t))
        z = -3.0 * np.sin(2 * np.pi * 2.0 * t)  # mm: the lower mass touches the ground
        values = {"DEF_EStr": "x", "RKorr.X": 0.4 * z, "RKorr.Y": -0.3 * z, "RKorr.Z": z, "Stop": 0}
        ipoc, _, reply = emu.decoder.decode(enc.encode(4 * k, [values.get(n, 0.0) for n in enc.slots]))
        if at_reply:
            correction = emu.take_reply(reply, (k + 1) * period)
    return datagrams, forces


@pytest.mark.parametrize("scenario", ["kist-table1", "kist-table1-3d"])
def test_the_cycle_done_at_its_reply_changes_no_datagram_and_no_force(scenario):
    """When the reply comes in time, the emulator does the next cycle's work with it at once (the
    correction in force, the cell simulated to the cycle after), so that the cycle's datagram
    leaves at its deadline with no simulation before it. The datagrams (RIst, AIPos: the arm's
    axes) and the specimen's forces are those of the cycle doing that work itself, bit for bit;
    and the reply did take the cell to the next cycle."""
    from rthshil.model.multiscenario import load_any_scenario

    sc = load_any_scenario(scenario)
    runs = []
    for at_reply in (True, False):
        emu = Emulator(ETH, EmulatorSettings(actuator="kr16", pre_delay_s=0.010, post_delay_s=0.016), sc,
                       status_stream=None)
        runs.append(_cycle_by_hand(emu, at_reply))
        if at_reply:
            # the reply to datagram 150 did cycle 151's work: the cell simulated up to cycle 152
            assert emu.cell.t == pytest.approx(152 * emu.send_period_s)
    (d_reply, f_reply), (d_cycle, f_cycle) = runs
    assert d_reply == d_cycle
    assert np.array_equal(np.asarray(f_reply), np.asarray(f_cycle))
    assert len(set(d_reply)) == len(d_reply)  # the datagrams did change from cycle to cycle
    assert max(np.ptp(np.asarray(f_cycle), axis=0).ravel()) > 1.0  # and the specimen was pushed (N)


def test_a_cell_error_while_simulating_at_a_reply_ends_the_run_as_the_cycles_own():
    """An error of the cell (an arm with no inverse kinematics for the pose) raised while the
    emulator does a cycle's work at the server's reply is not lost in the transport's callback,
    nor is the run continued on a cell left half-stepped: that cycle raises it, as when it does
    the work itself."""
    from rthshil.rsi.server import RsiServer
    from rthshil.rsi.tasks import HoldTask
    from rthshil.transfer.actuators import LimitViolation

    async def main():
        server = RsiServer(ETH, HoldTask(), "127.0.0.1", freeze_gc=False)
        loop = asyncio.get_running_loop()
        tr, _ = await loop.create_datagram_endpoint(lambda: server, local_addr=("127.0.0.1", 0))
        port = tr.get_extra_info("sockname")[1]
        emu = Emulator(ETH, EmulatorSettings(server=("127.0.0.1", port), duration_s=5.0, timeout=1000),
                       load_scenario("kist-table1"), status_stream=None)
        advance, received, calls, in_reply = emu.cell.advance_to, emu.datagram_received, [], []

        def failing(t_end):  # the first simulating at a reply after 20 calls fails
            calls.append(t_end)
            if len(calls) > 20 and in_reply:
                raise LimitViolation("no inverse kinematics for this offset (injected)")
            advance(t_end)

        def reply(data, addr):
            in_reply.append(1)
            try:
                received(data, addr)
            finally:
                in_reply.pop()

        emu.cell.advance_to, emu.datagram_received = failing, reply
        try:
            await emu.run()
        finally:
            tr.close()
        return emu, calls

    with pytest.raises(LimitViolation, match="injected"):
        asyncio.run(main())


class _HoldingPeer(asyncio.DatagramProtocol):
    """An RSI server (:class:`~rthshil.rsi.server.RsiServer`, HoldTask) in the emulator's loop that,
    every ``every`` datagrams, holds the whole loop as a busy host holds a loopback's process:
    ``before_reading`` (s) between the datagram's arrival and the server reading it (so that the
    emulator's next tick and the reply come ready at one wake-up), or ``after_answering`` (s) once
    the reply has left (the tick after comes that much late)."""

    def __init__(self, every: int, before_reading: float = 0.0, after_answering: float = 0.0):
        from rthshil.rsi.server import RsiServer
        from rthshil.rsi.tasks import HoldTask

        self.server = RsiServer(ETH, HoldTask(), "127.0.0.1", freeze_gc=False)
        self.every, self.before, self.after = every, before_reading, after_answering
        self.n = 0
        self.holds = 0
        self.ipocs: list[int] = []

    def connection_made(self, transport):
        self.server.connection_made(transport)

    def datagram_received(self, data, addr):
        self.n += 1
        self.ipocs.append(int(re.search(rb"<IPOC>(\d+)</IPOC>", data).group(1)))
        loop = asyncio.get_running_loop()
        held = self.n % self.every == 10
        self.holds += held
        if held and self.before:
            def hold_then_read():
                time.sleep(self.before)
                loop.call_soon(self.server.datagram_received, data, addr)

            loop.call_soon(hold_then_read)
            return
        self.server.datagram_received(data, addr)
        if held and self.after:
            loop.call_soon(time.sleep, self.after)


def _against(peer: _HoldingPeer, **settings) -> dict:
    async def main():
        loop = asyncio.get_running_loop()
        tr, _ = await loop.create_datagram_endpoint(lambda: peer, local_addr=("127.0.0.1", 0))
        emu = Emulator(ETH, EmulatorSettings(server=("127.0.0.1", tr.get_extra_info("sockname")[1]),
                                             duration_s=1.6, timeout=1000, **settings), status_stream=None)
        summary = await emu.run()
        tr.close()
        return summary

    return asyncio.run(main())


def test_a_reply_waiting_in_the_socket_at_the_tick_is_on_time():
    """The loop held 4.5 ms before the server read the datagram: the reply leaves in the same
    wake-up as the emulator's tick, which asyncio queues first. A KR C4 judges its reply by what
    has come at its tick; the emulator looks in its socket there and reads it, not a late packet."""
    peer = _HoldingPeer(every=50, before_reading=0.0045)
    c = _against(peer)["counters"]
    assert peer.holds >= 6
    assert c["read_at_tick"] >= peer.holds - 2  # each hold: a reply found in the socket at the tick
    assert c["late"] <= 2  # only what a loaded machine adds: without the look, one a hold


def test_a_controller_held_past_its_tick_resumes_from_there_and_gives_each_reply_its_cycle():
    """The loop held 10 ms after a reply: the emulator's next tick is 6 ms late. It does not send
    the cycles it missed back to back (each of those replies would have had less than nothing of
    its cycle); its clock, the cell's and the sensor's resume from there, and the server sees one
    datagram per IPOC step as always."""
    peer = _HoldingPeer(every=50, after_answering=0.010)
    summary = _against(peer)
    c = summary["counters"]
    assert peer.holds >= 6
    assert c["overruns"] >= peer.holds - 1 and summary["overrun_ms"] >= 4.0 * (peer.holds - 1)
    assert c["late"] <= 2  # caught up instead: the datagram after each hold late as well
    assert set(np.diff(peer.ipocs)) == {4}


def test_a_planned_stall_still_catches_up_its_deadlines():
    """``stall_s`` is a controller that stalls and then sends what it missed: a burst to test a
    server against, so its ticks do not resume from the stall."""
    summary = _against(_HoldingPeer(every=10**9), stall_s=0.02, stall_every_s=0.4)
    c = summary["counters"]
    assert c["overruns"] == 0 and summary["overrun_ms"] == 0.0
    assert c["late"] >= 3  # each stall: its burst's replies cannot all have come
