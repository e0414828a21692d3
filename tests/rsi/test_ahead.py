"""Work done before the robot's datagram: the arrival forecast, the force steps worked out ahead,
and the server calling a task's ``ahead`` on the loop before each datagram is due."""

from __future__ import annotations

import asyncio
import socket
from types import SimpleNamespace

import numpy as np
import pytest

from rthshil.protocol.ethernet import load_ethernet_config
from rthshil.rsi.arrival import ArrivalForecast
from rthshil.rsi.axesforces import AxesForceChannel
from rthshil.rsi.forces import ForceSteps
from rthshil.rsi.server import RsiServer
from rthshil.rsi.tasks import TrialFreeTask

ETH = load_ethernet_config()
ROB = ('<Rob Type="KUKA"><RIst X="0.0" Y="0.0" Z="0.0" A="0.0" B="0.0" C="0.0"/>'
       '<RSol X="0.0" Y="0.0" Z="0.0" A="0.0" B="0.0" C="0.0"/><Delay D="0"/><IPOC>{ipoc}</IPOC></Rob>')


def test_the_forecast_follows_the_median_offset_not_the_last_datagram_s_delay():
    f = ArrivalForecast(step_s=10e-6)
    assert f.next_at(0.004) is None
    rng = np.random.default_rng(5)
    delays = 2.0e-3 + np.where(rng.random(2000) < 0.2, rng.uniform(0, 1e-3, 2000), rng.uniform(0, 50e-6, 2000))
    for k, d in enumerate(delays):  # 20 % of the datagrams up to 1 ms later, the rest within 50 us
        f.seen(100.0 + k * 0.004 + d, k * 0.004)
    median = float(np.median(delays))
    assert f.next_at(2000 * 0.004) == pytest.approx(100.0 + 2000 * 0.004 + median, abs=30e-6)
    before = f.next_at(2001 * 0.004)
    f.seen(100.0 + 2000 * 0.004 + median + 1e-3, 2000 * 0.004)  # one datagram 1 ms late
    assert f.next_at(2001 * 0.004) - before == pytest.approx(10e-6, abs=1e-9)  # one step, not its 1 ms
    f.reset()
    assert f.next_at(1.0) is None
    for bad in (0.0, -1e-6, float("nan")):
        with pytest.raises(ValueError, match="positive time"):
            ArrivalForecast(bad)
        with pytest.raises(ValueError, match="reseed time must be a positive time"):
            ArrivalForecast(reseed_s=bad)


def test_an_arrival_more_than_a_cycle_off_starts_the_forecast_afresh():
    """The robot's clock jumped 100 ms without a new session (or the link's delay changed for
    good): the next forecast follows at once, where steps of 5 us would take 20 000 datagrams;
    a datagram late by less than the cycle still moves it by one step."""
    f = ArrivalForecast(step_s=5e-6, reseed_s=0.004)
    for k in range(100):
        f.seen(50.0 + k * 0.004 + 2e-3, k * 0.004)
    f.seen(50.0 + 100 * 0.004 + 2e-3 + 3e-3, 100 * 0.004)  # 3 ms late: within the cycle
    assert f.next_at(101 * 0.004) == pytest.approx(50.0 + 101 * 0.004 + 2e-3 + 5e-6, abs=1e-9) and f.reseeds == 0
    f.seen(50.1 + 101 * 0.004 + 2e-3, 101 * 0.004)  # from here every datagram comes 100 ms later
    assert f.next_at(102 * 0.004) == pytest.approx(50.1 + 102 * 0.004 + 2e-3, abs=1e-9) and f.reseeds == 1
    plain = ArrivalForecast(step_s=5e-6)  # without a reseed time: the median's steps only
    plain.seen(1.0, 0.0)
    plain.seen(1.104, 0.004)
    assert plain.next_at(0.008) == pytest.approx(1.008 + 5e-6, abs=1e-9) and plain.reseeds == 0


class Stepped:
    """A sensor with one sample a millisecond, at 0.2 ms past each millisecond."""

    def __init__(self):
        self.samples = {k: SimpleNamespace(t=k * 1e-3 + 0.2e-3, wrench=(1.0 * k, 0.0, -2.0, 0.0, 0.0, 0.0))
                        for k in range(100)}

    def valid_sample_at(self, t):
        k = int((t - 0.2e-3) // 1e-3)
        return self.samples.get(k)


def test_force_steps_worked_out_ahead_are_taken_when_the_datagram_picks_the_same_samples():
    sensor = Stepped()
    ahead = ForceSteps(sensor, AxesForceChannel(("x", "z"), (0.0, 4.0)), 0.001, 4, [0.0, 4.0])
    plain = ForceSteps(sensor, AxesForceChannel(("x", "z"), (0.0, 4.0)), 0.001, 4, [0.0, 4.0])
    early = ahead.ahead(1, 0.0100)  # expected at 10.0 ms
    assert ahead.age.n == 0  # nothing counted ahead
    got, invalid = ahead.samples(1, 0.01005)  # came 50 us later: the same samples
    assert [f for f in got] == early and all(a is b for a, b in zip(got, early))  # the very lists
    want, invalid_plain = plain.samples(1, 0.01005)
    assert got == want and invalid == invalid_plain and ahead.age.counts.tolist() == plain.age.counts.tolist()
    early = ahead.ahead(1, 0.0140)
    got, _ = ahead.samples(1, 0.01425)  # 0.25 ms later: the steps at 11.25 .. 13.25 ms pick newer samples
    want, _ = plain.samples(1, 0.01425)
    assert got == want and got != early
    assert ahead.last_force == plain.last_force


class Ahead(TrialFreeTask):
    """A task that works ahead: records when it was called and for which arrival."""

    name = "ahead"
    ahead_s = 0.5e-3

    def __init__(self, fail_at: int | None = None):
        self.cycles = 0
        self.calls: list[tuple[float, float, int]] = []
        self.fail_at = fail_at

    def on_cycle(self, msg, t_robot, cycles, t_arrival, late=0):
        self.cycles += 1
        return (0.0,) * 6

    def ahead(self, t_arrival):
        self.calls.append((asyncio.get_running_loop().time(), t_arrival, self.cycles))
        if self.fail_at is not None and len(self.calls) == self.fail_at:
            raise ValueError("ahead failed")

    def summary(self):
        return {}


async def _robot(port: int, datagrams: int, period_s: float = 0.004) -> None:
    loop = asyncio.get_running_loop()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setblocking(False)
    try:
        t0 = loop.time()
        for k in range(datagrams):
            await asyncio.sleep(max(0.0, t0 + k * period_s - loop.time()))
            sock.sendto(ROB.format(ipoc=1000 + 4 * k).encode(), ("127.0.0.1", port))
        await asyncio.sleep(0.02)
    finally:
        sock.close()


async def _serve(task, datagrams: int) -> RsiServer:
    loop = asyncio.get_running_loop()
    server = RsiServer(ETH, task, freeze_gc=False)
    transport, _ = await loop.create_datagram_endpoint(lambda: server, local_addr=("127.0.0.1", 0))
    try:
        await _robot(transport.get_extra_info("sockname")[1], datagrams)
    finally:
        transport.close()
        await asyncio.sleep(0)
    return server


async def test_the_server_calls_ahead_between_datagrams_once_each_and_never_after_its_datagram():
    task = Ahead()
    server = await _serve(task, 40)
    assert server.counters.replies == 40 and server.fault is None
    assert len(task.calls) >= 20  # a loaded host may let a datagram come before its call: then none
    cycles_seen = [c for _, _, c in task.calls]
    assert len(set(cycles_seen)) == len(cycles_seen)  # once per datagram at most
    assert all(1 <= c <= 40 for c in cycles_seen)  # each after a datagram (the last: for one that never came)
    for t_called, t_expected, _ in task.calls:
        assert t_expected > t_called - 0.1  # the arrival it works for is the next one, not a past one


async def test_an_error_ahead_is_counted_and_stops_the_robot_as_one_on_the_hot_path():
    task = Ahead(fail_at=3)
    server = await _serve(task, 30)
    assert server.stop and "ahead failed" in server.fault and server.counters.hot_path_errors == 1
    assert len(task.calls) == 3  # none once stopped


async def test_a_task_that_does_not_work_ahead_is_never_called_ahead():
    class Plain(Ahead):
        ahead_s = None

    task = Plain()
    server = await _serve(task, 20)
    assert server.counters.replies == 20 and task.calls == []
