"""ftsensor: codec, an independent client against the simulated sensor, driver flags and counters."""

import asyncio
import json
import struct

import can
import numpy as np
import pytest

from ftsensor import Faults, FTSensor, SampleFlag, SimulatedSensor
from ftsensor import protocol as p
from ftsensor.cli import main as ftsensor_main
from ftsensor.driver import LATE_WAIT_S
from ftsensor.selectable import SelectableVirtualBus

WRENCH = (12.5, -30.0, 150.0, 2.5, -1.25, 0.75)


def _bus_pair(name):
    """(the driver's bus, the device's): the device's keeps the simulator's stamps, as the emulated
    lab's does."""
    return (can.Bus(interface="virtual", channel=name),
            can.Bus(interface="virtual", channel=name, preserve_timestamps=True))


def test_a_reply_the_host_holds_back_keeps_the_instant_the_device_sent_it():
    """The simulator's thread is held 20 ms between the request and its reply (here inside the
    wrench callback; on a busy host, by the scheduler): the frames are stamped when the device put
    them on the bus, which is what the driver tells a late reply from the next one by."""
    import time

    client, dev_bus = _bus_pair("held-back")

    def slow_wrench():
        time.sleep(0.02)
        return WRENCH

    sim = SimulatedSensor(dev_bus, 0x21, wrench=slow_wrench, noise_counts=0.0)
    sim.start()
    try:
        t_ask = time.time()
        client.send(can.Message(arbitration_id=(0x21 << 4) | 0x0, data=b"", is_extended_id=False))
        frames = [client.recv(timeout=1.0), client.recv(timeout=1.0)]
        t_got = time.time()
        assert all(m is not None for m in frames)
        for m in frames:
            assert t_ask <= m.timestamp and t_got - m.timestamp >= 0.019, (t_ask, m.timestamp, t_got)
    finally:
        sim.stop()
        client.shutdown()
        dev_bus.shutdown()


def test_an_independent_client_reads_the_simulated_sensor():
    """A client written only from the published protocol: raw frames and struct."""
    client, dev_bus = _bus_pair("independent")
    sim = SimulatedSensor(dev_bus, 0x21, wrench=lambda: WRENCH, noise_counts=0.0, offset_counts=[0] * 6)
    sim.start()
    try:
        def ask(op, data=b"", replies=1):
            client.send(can.Message(arbitration_id=(0x21 << 4) | op, data=data, is_extended_id=False))
            out = {}
            while len(out) < replies:
                m = client.recv(timeout=1.0)
                assert m is not None, "no reply"
                out[m.arbitration_id & 0xF] = bytes(m.data)
            return out

        assert ask(0x5)[0x5].rstrip(b"\0") == b"FT33030S"
        cpf, cpt = struct.unpack(">II", ask(0x7)[0x7])
        assert ask(0x8)[0x8] == bytes([2, 3])  # N and N m
        matrix = []
        for r in range(6):
            rep = ask(0x2, bytes([r]), replies=3)
            matrix.append(struct.unpack(">ff", rep[2]) + struct.unpack(">ff", rep[3]) + struct.unpack(">ff", rep[4]))
        rep = ask(0x0, replies=2)
        status, g0, g2, g4 = struct.unpack(">Hhhh", rep[0])
        g1, g3, g5 = struct.unpack(">hhh", rep[1])
        assert status == 0
        gauges = np.array([g0, g1, g2, g3, g4, g5], float)
        ft = np.array(matrix) @ gauges / np.array([cpf] * 3 + [cpt] * 3)
        # within quantisation: half a count on every gauge through the (float32) matrix
        q = 0.5 * np.abs(np.array(matrix)).sum(axis=1) / np.array([cpf] * 3 + [cpt] * 3)
        assert np.all(np.abs(ft - WRENCH) <= q + 1e-6 * np.abs(WRENCH))
        assert np.count_nonzero(np.array(matrix) - np.diag(np.diag(matrix))) == 30  # non-diagonal
    finally:
        sim.stop()
        client.shutdown()
        dev_bus.shutdown()


@pytest.fixture(params=["thread", "loop"])
def serving(request):
    """How the simulated sensor runs: its own thread on python-can's virtual bus, or the event loop
    on the selectable one (the emulated lab's way)."""
    return request.param


async def _with_sensor(serving, name, sim_kwargs, body, **drv):
    if serving == "loop":
        bus, dev_bus = SelectableVirtualBus(name), SelectableVirtualBus(name, preserve_timestamps=True)
    else:
        bus, dev_bus = _bus_pair(name)
    sim = SimulatedSensor(dev_bus, **sim_kwargs)
    if serving == "loop":
        sim.serve_on(asyncio.get_running_loop())
    else:
        sim.start()
    sensor = FTSensor(bus, **drv)
    try:
        await sensor.start(poll=False)
        return await body(sensor, sim)
    finally:
        await sensor.stop()
        sim.stop()
        bus.shutdown()
        dev_bus.shutdown()


async def test_driver_reads_identity_tares_and_recovers_the_wrench(serving):
    load = {"w": (0.0,) * 6}

    async def body(sensor, sim):
        ident = sensor.identity
        assert ident.serial == "FT33030S" and ident.counts_per_force == 1_000_000
        assert np.allclose(np.array(ident.matrix), sim.matrix, rtol=1e-6)
        raw = await _answered(sensor)
        assert np.max(np.abs(raw.wrench)) > 0.5  # the gauge offsets before tare
        await sensor.tare(50)
        assert sensor.bias == pytest.approx(sim.offset, abs=1.0)
        load["w"] = WRENCH
        # the simulated sensor samples its load on its own thread: the first reply after a change
        # may still carry the old load (seen once on a loaded machine), the next ones the new
        for _ in range(50):
            s = await sensor.poll()
            if s.valid and np.allclose(s.wrench, WRENCH, atol=0.1):
                break
            await asyncio.sleep(0.005)
        assert s.valid and s.latency_s > 0
        assert np.allclose(s.wrench, WRENCH, atol=0.1)
        return s

    await _with_sensor(serving, "identity", {"wrench": lambda: load["w"], "noise_counts": 0.0}, body)


async def _answered(sensor, tries: int = 50):
    """The first poll the simulator answered in time: on a busy host its thread may miss a poll's
    2 ms (a timeout sample, which the tests of timeouts count); what these tests look at is the
    reply."""
    for _ in range(tries):
        s = await sensor.poll()
        if not s.flags & SampleFlag.TIMEOUT:
            return s
    raise AssertionError(f"{tries} polls in a row timed out")


async def _until_polled(sensor, polls: int, limit_s: float = 60.0) -> None:
    """Wait for a number of polls, not for a time: a loaded machine polls slower, never fewer."""
    for _ in range(int(limit_s / 0.01)):
        if sensor.counters["polls"] >= polls:
            return
        await asyncio.sleep(0.01)
    raise AssertionError(f"only {sensor.counters['polls']} polls in {limit_s:g} s")


async def test_dropped_replies_are_invalid_samples_and_counted_timeouts(serving):
    async def body(sensor, sim):
        sensor.start_polling()
        await _until_polled(sensor, 300)
        return sensor

    sensor = await _with_sensor(serving, "drops", {"faults": Faults(drop_every=10)}, body)
    c = sensor.counters
    assert c["polls"] >= 300 and c["timeouts"] >= c["polls"] // 12
    bad = [s for s in sensor.samples() if s.flags & SampleFlag.TIMEOUT]
    assert bad and all(np.isnan(s.wrench).all() for s in bad)  # never a silent zero


async def test_status_errors_saturation_and_a_stuck_gauge_are_flagged(serving):
    faults = Faults()

    async def body(sensor, sim):
        assert (await _answered(sensor)).valid
        faults.status_word = 1 << 4  # supply voltage high
        s = await _answered(sensor)
        assert s.flags & SampleFlag.STATUS_ERROR and p.decode_status(s.status)[-1] == "any_error"
        faults.status_word = 0
        sim.wrench = lambda: (5000.0, 0, 0, 0, 0, 0)  # far beyond the 330 N range
        s = await _answered(sensor)
        assert s.flags & SampleFlag.SATURATED and np.isnan(s.wrench[0])
        sim.wrench = lambda: (0.0,) * 6
        faults.stuck_gauge = 2
        for _ in range(40):  # 10 equal readings in a row flag it; a poll that timed out on a busy machine does not count
            s = await sensor.poll()
            if s.flags & SampleFlag.STUCK_GAUGE:
                break
        assert s.flags & SampleFlag.STUCK_GAUGE
        return sensor

    sensor = await _with_sensor(serving, "faults", {"faults": faults}, body, stuck_after=10)
    c = sensor.counters
    assert c["status_errors"] == 1 and c["saturated"] == 1 and c["stuck_gauge"] >= 1


async def test_calibration_select_and_adc_diagnostics(serving):
    async def body(sensor, sim):
        await sensor.set_calibration(3)
        assert sim.calibration_index == 3 and sensor.identity.serial == "FT33030S"
        assert await sensor.adc_diagnostic(2) == 2050  # the simulator's diagnostic value
        return sensor

    await _with_sensor(serving, "calib", {}, body)


async def test_a_missing_sensor_is_a_clear_timeout():
    bus = can.Bus(interface="virtual", channel="nobody")
    sensor = FTSensor(bus, identity_timeout_s=0.05)
    try:
        with pytest.raises(TimeoutError, match="no reply to SERIAL"):
            await sensor.start()
    finally:
        bus.shutdown()


def test_probe_with_a_simulated_sensor_reports_its_figures(tmp_path):
    # The 1 kHz figure itself is a benchmark (ftsensor probe ... --json), not a timed test.
    out = tmp_path / "probe.json"
    assert ftsensor_main(["probe", "--interface", "virtual", "--channel", "probe-test", "--simulate",
                          "--seconds", "1", "--tare", "20", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["identity"]["serial"] == "FT33030S"
    # polled on an absolute 1 kHz schedule: never faster (a late wake-up is caught up, not doubled)
    assert d["samples"] > 20 and 0 < d["rate_hz"] <= 1000.0 * 1.02
    # no faults injected: the only invalid samples are timeouts (lost also counts the tare's; how
    # many there are depends on the machine's load: a benchmark's figure, not this test's)
    assert d["counters"]["saturated"] == d["counters"]["status_errors"] == d["counters"]["stuck_gauge"] == 0
    assert d["invalid_samples"] <= d["lost"] and d["invalid_samples"] < d["samples"]
    # the simulated sensor carries a constant 30 N: tare under it zeroes it
    assert d["mean_wrench"]["Fz_n"] == pytest.approx(0.0, abs=0.2)
    assert {"p50_us", "p99_us"} <= set(d["latency"])


async def test_valid_sample_at_skips_invalid_samples(serving):
    async def body(sensor, sim):
        good = await _answered(sensor)
        sim.faults.drop_every = 1  # every reply dropped from now on
        bad = await sensor.poll()
        assert not bad.valid and sensor.sample_at(bad.t + 1e-6) is bad
        assert sensor.valid_sample_at(bad.t + 1e-6) is good
        assert sensor.valid_sample_at(good.t - 1.0) is None
        return sensor

    await _with_sensor(serving, "validat", {"faults": Faults()}, body, reply_timeout_s=0.003)


async def test_a_reply_that_comes_after_its_poll_timed_out_is_discarded_not_taken_for_the_next(serving):
    """The protocol has no sequence numbers: a late reply must never become the next poll's reading.
    The simulated wrench is a ramp in time, so a stale reading shows a value older than its stamp."""
    import time

    t0 = time.monotonic()
    rate = 500.0  # N/s: a reading 2 ms or more out of date is 1 N or more low

    injected = {}

    async def body(sensor, sim):
        sensor.start_polling()
        await _until_polled(sensor, 400)
        injected["sim"] = sim
        return sensor

    # 4 ms late: past the poll's 2 ms timeout, and 3 ms inside the driver's wait for a late reply
    # (the timeout and LATE_WAIT_S, 7 ms after the request). A reply later than that wait is one the
    # protocol cannot tell from the next (no sequence numbers); a busy host delays the simulator's
    # replies further, so the margin is what keeps this test about the driver, not the host
    late_s = 0.004
    assert 2e-3 < late_s and late_s + 3e-3 <= 2e-3 + LATE_WAIT_S
    sensor = await _with_sensor(serving, "late", {"wrench": lambda: (0.0, 0.0, 20.0 + rate * (time.monotonic() - t0), 0, 0, 0),
                                         "noise_counts": 0.0, "faults": Faults(late_every=25, late_s=late_s)}, body)
    c = sensor.counters
    injected["late"] = injected["sim"].gauge_replies // 25  # the sensor and the simulator have stopped
    # each reply the simulator sent late was seen late and discarded (a loaded machine makes more
    # replies late, never fewer; the last one may still be on its way when polling stops)
    assert injected["late"] >= 10 and c["timeouts"] >= injected["late"] - 1
    assert c["late_replies"] >= injected["late"] - 1
    valid = [s for s in sensor.samples() if s.valid]
    assert len(valid) > 200
    # a reading is of the instant its request left (the device samples when it gets it), never older
    lag = [(20.0 + rate * (s.t - t0)) - s.wrench[2] for s in valid]
    assert max(lag) < 0.5, f"a stale reading: {max(lag) / rate * 1e3:.1f} ms old"


async def test_a_tare_whose_polling_died_raises_at_once_with_the_error_never_waits_forever():
    # an error inside the polling (here the gauges' conversion) ends the polling task; a tare
    # waiting for its samples must not wait for ever for one that cannot come
    from ftsensor import PollingStopped

    bus, dev_bus = _bus_pair("polling-dies")
    sim = SimulatedSensor(dev_bus, wrench=lambda: WRENCH)
    sim.start()
    sensor = FTSensor(bus)
    try:
        await sensor.start(poll=False)

        def broken(gauges):
            raise ArithmeticError("calibration lost")

        sensor.to_wrench = broken
        sensor.start_polling()
        with pytest.raises(PollingStopped, match="calibration lost"):
            await asyncio.wait_for(sensor.tare(10), timeout=30.0)
        with pytest.raises(PollingStopped, match="calibration lost"):  # and again, at once
            await asyncio.wait_for(sensor.wait_sample(), timeout=30.0)
    finally:
        await sensor.stop()
        sim.stop()
        bus.shutdown()
        dev_bus.shutdown()


async def test_the_emulated_lab_names_a_driver_whose_polling_died_at_the_start():
    from rthshil.lab.emulated import EmulatedLab
    from rthshil.lab.loopback import LoopbackFault
    from rthshil.model.period import DEFAULT_PERIOD
    from rthshil.model.scenario import load_scenario
    from rthshil.rsi.tasks import HoldTask
    from rthshil.transfer.settings import TransferSettings

    lab = EmulatedLab(TransferSettings(), DEFAULT_PERIOD)

    def broken(gauges):
        raise ArithmeticError("calibration lost")

    lab.sensor.to_wrench = broken
    with pytest.raises(LoopbackFault, match=r"driver failed at the start .*calibration lost"):
        await asyncio.wait_for(lab.run(HoldTask(), load_scenario("kist-table1")), timeout=60.0)


async def test_after_a_stall_the_schedule_starts_afresh_and_the_polling_never_bursts(serving):
    """The loop is held 40 ms (a stalled host), far more than the 20 slots the polling catches up:
    the schedule starts afresh (counted), and the 1 kHz goes on from there. Catching up all 40
    slots would poll back to back (each reply takes about 0.5 ms): about 40 polls in the 20 ms
    after, not 20 or so."""
    import time

    async def body(sensor, sim):
        sensor.start_polling()
        for _ in range(20):
            await sensor.wait_sample()
        resyncs0 = sensor.counters["schedule_resyncs"]
        time.sleep(0.04)  # the whole loop held
        n0 = sensor.counters["polls"]
        t_back = time.monotonic()
        while time.monotonic() - t_back < 0.02:
            await sensor.wait_sample()
        polled = sensor.counters["polls"] - n0
        assert sensor.counters["schedule_resyncs"] > resyncs0, sensor.counters
        # 20 ms back: at most a poll a slot (20), and one at once; a slower host only polls less
        assert polled <= 24, (polled, sensor.counters)
        return sensor

    await _with_sensor(serving, "stalled", {"faults": Faults()}, body, reply_timeout_s=0.02)
