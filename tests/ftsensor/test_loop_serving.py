"""ftsensor on one event loop: the selectable virtual bus, the loop timer, the sensor served from the loop."""

import asyncio
import select
import threading
import time

import can
import pytest

from ftsensor import FTSensor, SimulatedSensor
from ftsensor import protocol as p
from ftsensor.looptimer import LoopTimer
from ftsensor.selectable import SelectableVirtualBus


def test_a_selectable_bus_shares_its_channel_with_plain_virtual_buses_and_its_descriptor_says_a_frame_waits():
    sel = SelectableVirtualBus("sel-shared")
    plain = can.Bus(interface="virtual", channel="sel-shared")
    try:
        assert select.select([sel.fileno()], [], [], 0)[0] == []  # nothing waiting
        assert sel.recv(0) is None
        for i in range(3):
            plain.send(can.Message(arbitration_id=0x200 + i, data=bytes([i]), is_extended_id=False))
        assert select.select([sel.fileno()], [], [], 0)[0] == [sel.fileno()]
        got = [sel.recv(0) for _ in range(3)]
        assert [m.arbitration_id for m in got] == [0x200, 0x201, 0x202]  # each frame once, in order
        assert sel.recv(0) is None and select.select([sel.fileno()], [], [], 0)[0] == []
        sel.send(can.Message(arbitration_id=0x300, data=b"\x01", is_extended_id=False))
        m = plain.recv(1.0)
        assert m is not None and m.arbitration_id == 0x300  # and the other way
        t0 = time.monotonic()
        assert sel.recv(0.05) is None and time.monotonic() - t0 >= 0.04  # a timeout waits, then gives None
    finally:
        sel.shutdown()
        plain.shutdown()
    assert sel.fileno() == -1


async def test_a_notifier_reads_a_selectable_bus_on_the_loop_with_no_thread():
    bus = SelectableVirtualBus("sel-notifier")
    other = can.Bus(interface="virtual", channel="sel-notifier")
    reader = can.AsyncBufferedReader()
    threads = set(threading.enumerate())
    notifier = can.Notifier(bus, [reader], loop=asyncio.get_running_loop())
    try:
        assert not set(threading.enumerate()) - threads  # python-can started no reader thread
        other.send(can.Message(arbitration_id=0x123, data=b"\x07", is_extended_id=False))
        msg = await asyncio.wait_for(reader.get_message(), 2.0)
        assert msg.arbitration_id == 0x123 and bytes(msg.data) == b"\x07"
    finally:
        notifier.stop()
        bus.shutdown()
        other.shutdown()


async def test_the_loop_timer_runs_each_callback_in_order_and_never_before_its_instant():
    loop = asyncio.get_running_loop()
    timer = LoopTimer(loop)
    ran: list[tuple[str, float, float]] = []
    done = loop.create_future()
    try:
        now = time.monotonic()
        plan = [("c", now + 0.006), ("a", now + 0.0004), ("b", now + 0.0004), ("past", now - 1.0), ("d", now + 0.002)]
        for name, when in plan:
            timer.call_at(when, lambda name=name, when=when: ran.append((name, when, time.monotonic())))
        timer.call_at(now + 0.007, lambda: done.set_result(None))
        await asyncio.wait_for(done, 5.0)
        assert [r[0] for r in ran] == ["past", "a", "b", "d", "c"]  # by instant, ties in the order asked
        assert all(t_ran >= when for _, when, t_ran in ran)
        assert timer.pending == 0
    finally:
        timer.close()


async def test_wait_until_returns_at_its_instant_never_before_and_a_cancelled_wait_leaves_the_timer_working():
    loop = asyncio.get_running_loop()
    errors = []
    loop.set_exception_handler(lambda lp, ctx: errors.append(ctx.get("exception")))
    timer = LoopTimer(loop)
    try:
        when = time.monotonic() + 0.003
        await asyncio.wait_for(timer.wait_until(when), 5.0)
        assert time.monotonic() >= when
        await asyncio.wait_for(timer.wait_until(time.monotonic() - 1.0), 5.0)  # past: at once
        waiter = asyncio.ensure_future(timer.wait_until(time.monotonic() + 0.002))
        await asyncio.sleep(0)
        waiter.cancel()  # its callback still fires, on a future already cancelled: nothing raised
        when = time.monotonic() + 0.004
        await asyncio.wait_for(timer.wait_until(when), 5.0)
        assert time.monotonic() >= when and waiter.cancelled() and timer.pending == 0
        assert errors == []
    finally:
        timer.close()
        loop.set_exception_handler(None)


async def test_a_timer_callback_that_raises_leaves_the_later_ones_armed():
    loop = asyncio.get_running_loop()
    errors = []
    loop.set_exception_handler(lambda lp, ctx: errors.append(ctx.get("exception")))
    timer = LoopTimer(loop)
    done = loop.create_future()
    try:
        now = time.monotonic()

        def boom():
            raise RuntimeError("boom")

        timer.call_at(now + 0.001, boom)
        timer.call_at(now + 0.003, lambda: done.set_result("later"))
        assert await asyncio.wait_for(done, 5.0) == "later"
        assert len(errors) == 1 and isinstance(errors[0], RuntimeError)
    finally:
        timer.close()
        loop.set_exception_handler(None)


async def test_served_from_the_loop_a_reply_never_reaches_the_driver_before_the_device_could_send_it():
    """The turnaround and the frames' bit time are the device's: a reply comes then or later, with
    its frames stamped at that instant, and the driver reads the wrench it was asked for."""
    bus, dev = SelectableVirtualBus("sel-sensor"), SelectableVirtualBus("sel-sensor", preserve_timestamps=True)
    wrench = (10.0, -20.0, 150.0, 1.0, -0.5, 0.25)
    sim = SimulatedSensor(dev, wrench=lambda: wrench, noise_counts=0.0, offset_counts=[0] * 6, turnaround_s=400e-6)
    threads = set(threading.enumerate())
    sim.serve_on(asyncio.get_running_loop())
    sensor = FTSensor(bus, reply_timeout_s=1.0)  # about order and instants, not a loaded host's timeouts
    try:
        await sensor.start(poll=False)
        assert not set(threading.enumerate()) - threads  # neither the device nor the driver's notifier has one
        bits = sum(p.frame_bits(len(frame)) for frame in p.encode_gauges(0, [0] * 6))  # the reply's two frames
        least = 400e-6 + bits / 1_000_000
        samples = [await sensor.poll() for _ in range(50)]
        assert all(s.valid for s in samples)
        assert min(s.latency_s for s in samples) >= least  # never sooner than the device could answer
        assert max(abs(a - b) for a, b in zip(samples[-1].wrench, wrench)) < 0.05
    finally:
        await sensor.stop()
        bus.shutdown()
    client = can.Bus(interface="virtual", channel="sel-sensor")  # a raw client: the frames' stamps
    try:
        wall_asked = time.time()
        client.send(can.Message(arbitration_id=p.can_id(0x20, p.Op.GAUGES), data=b"", is_extended_id=False))
        frames = [await asyncio.to_thread(client.recv, 2.0) for _ in range(2)]
        assert all(f is not None and f.timestamp >= wall_asked + least for f in frames)
        assert sim.requests >= 51
    finally:
        sim.stop()
        client.shutdown()
        dev.shutdown()


def test_serving_from_a_loop_needs_a_bus_with_a_descriptor():
    bus = can.Bus(interface="virtual", channel="plain-no-fd")
    try:
        sim = SimulatedSensor(bus)
        with pytest.raises(NotImplementedError):
            sim.serve_on(asyncio.new_event_loop())
    finally:
        bus.shutdown()


async def test_served_from_the_loop_a_reply_held_back_keeps_the_next_behind_it_as_the_device_does():
    """A gauge reply injected 5 ms late: the next request's reply, due sooner, still leaves after it,
    its stamp moved with it, as from a device that answers in order."""
    from ftsensor import Faults

    dev = SelectableVirtualBus("sel-order", preserve_timestamps=True)
    client = can.Bus(interface="virtual", channel="sel-order")
    sim = SimulatedSensor(dev, faults=Faults(late_every=1, late_s=0.005))
    sim.serve_on(asyncio.get_running_loop())
    try:
        gauges = can.Message(arbitration_id=p.can_id(0x20, p.Op.GAUGES), data=b"", is_extended_id=False)
        serial = can.Message(arbitration_id=p.can_id(0x20, p.Op.SERIAL), data=b"", is_extended_id=False)
        client.send(gauges)
        client.send(serial)  # not a gauge request: not made late itself
        frames = [await asyncio.to_thread(client.recv, 2.0) for _ in range(3)]
        ops = [p.split_id(f.arbitration_id)[1] for f in frames]
        assert ops == [p.Op.GAUGES, p.Op.GAUGES_2, p.Op.SERIAL]
        assert frames[2].timestamp >= frames[0].timestamp
    finally:
        sim.stop()
        client.shutdown()
        dev.shutdown()
