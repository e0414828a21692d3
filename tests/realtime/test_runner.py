"""rthshil.rsi.runner: the one server life cycle, and listeners on the housekeeping side."""

import asyncio
import gc
import socket
import threading
import time
import weakref

import numpy as np
import pytest

from rthshil.control.record import COL
from rthshil.protocol.ethernet import load_ethernet_config
from rthshil.rsi.listener import Listener
from rthshil.rsi.runner import ServerRunner
from rthshil.rsi.server import RsiServer
from rthshil.rsi.tasks import HoldTask

from ..helpers.udppeers import send_robot

ETH = load_ethernet_config()
MSG = '<Rob Type="KUKA"><RIst X="0" Y="0" Z="900.0" A="0" B="0" C="0"/><IPOC>{ipoc}</IPOC></Rob>'


def _robot(port, n, stop):
    # at least 0.3 s in all: the runner's once-a-"second" status (0.2 s here) runs
    send_robot(port, n, stop, lambda k: (1000 + 4 * k, MSG.format(ipoc=1000 + 4 * k)), pause_s=0.001)


class Collect(Listener):
    def __init__(self):
        self.rows, self.seconds, self.stopped = [], 0, False

    def on_rows(self, rows):
        self.rows.append(rows)

    def on_second(self, status):
        self.seconds += 1

    def stop(self):
        self.stopped = True


class Broken(Listener):
    stopped = False

    def on_rows(self, rows):
        raise RuntimeError("disk full")

    def stop(self):
        self.stopped = True


async def test_listeners_get_every_row_a_broken_one_is_detached_and_gc_is_thawed():
    collect, broken = Collect(), Broken()
    runner = ServerRunner(RsiServer(ETH, HoldTask(), "127.0.0.1"), listeners=[collect, broken], status_log=False,
                          status_every_s=0.2)
    port = await runner.start()
    assert not gc.isenabled()  # frozen before the first datagram
    stop = threading.Event()
    robot = asyncio.create_task(asyncio.to_thread(_robot, port, 300, stop))
    summary = await runner.run(stop_when=lambda: robot.done())
    assert gc.isenabled()
    rows = np.vstack(collect.rows)
    assert len(rows) == summary["replies"] == 300 and list(rows[:, COL["ipoc"]]) == [1000 + 4 * k for k in range(300)]
    assert collect.stopped and broken.stopped and summary["listener_errors"] == 1
    assert summary["ended"] == "stop condition" and collect.seconds >= 1


async def test_an_error_in_the_run_still_closes_thaws_and_stops_the_listeners():
    collect = Collect()
    runner = ServerRunner(RsiServer(ETH, HoldTask(), "127.0.0.1"), listeners=[collect], status_log=False)
    await runner.start()

    def explode():
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        await runner.run(stop_when=explode)
    assert gc.isenabled() and collect.stopped and runner.transport.is_closing()


async def test_interrupt_ends_the_run_with_a_summary():
    runner = ServerRunner(RsiServer(ETH, HoldTask(), "127.0.0.1"), status_log=False)
    await runner.start()
    asyncio.get_running_loop().call_later(0.2, runner.interrupt)
    summary = await runner.run(duration_s=30)
    assert summary["ended"] == "interrupted" and gc.isenabled()


async def test_a_starved_host_is_counted_and_a_silent_robot_still_trips_the_watchdog_once():
    server = RsiServer(ETH, HoldTask(), "127.0.0.1", watchdog_s=0.1)
    runner = ServerRunner(server, status_log=False)
    port = await runner.start()
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    loop = asyncio.get_running_loop()

    def starve():  # the event loop is blocked for 300 ms right after a datagram
        s.sendto(MSG.format(ipoc=1000).encode(), ("127.0.0.1", port))
        time.sleep(0.3)

    loop.call_later(0.1, starve)
    summary = await runner.run(duration_s=0.8)
    s.close()
    assert summary["starved_ticks"] >= 1  # the late tick did not judge the robot
    # the next tick, on time, sees the robot really silent: the watchdog trips, once
    assert summary["watchdog_trips"] == 1


class _Cycle:
    def __init__(self):
        self.me = self  # a reference cycle: only the collector frees it


async def test_cycles_made_while_serving_are_collected_at_the_next_tick_not_once_a_status():
    # the young generation is collected every housekeeping tick (50 ms), so each pass is short;
    # here the status comes once a minute, so a pass tied to it would free nothing during the run
    runner = ServerRunner(RsiServer(ETH, HoldTask(), "127.0.0.1"), status_log=False, status_every_s=60.0)
    port = await runner.start()
    stop = threading.Event()
    robot = asyncio.create_task(asyncio.to_thread(_robot, port, 300, stop))
    freed: list[int] = []
    made: list[int] = []
    freed_while_serving = []

    def each_tick():
        if runner.server.gc_frozen:
            if not made:
                weakref.finalize(_Cycle(), freed.append, 1)
                made.append(1)
            elif freed:
                freed_while_serving.append(True)
                stop.set()  # seen: the robot may stop
        return robot.done()

    summary = await runner.run(stop_when=each_tick)
    assert made and freed_while_serving, summary
