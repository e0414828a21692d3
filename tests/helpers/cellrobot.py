"""A deterministic robot for server tests: the emulator's cell, datagrams on an injected clock.

Datagram k arrives at exactly k cycles; the reply's correction enters the cell as the KR C4
emulator's controller would apply it; the sensor reads the specimen's force at any instant.
Only the transport's timing is taken away, so a run is repeatable to the last bit, and extra
(hostile) datagrams can be slipped in between the robot's own.
"""

import re
from types import SimpleNamespace

from rsi_emulator.cell import Cell
from rthshil.control.record import COL
from rthshil.model.period import CommandPeriod
from rthshil.protocol.ethernet import load_ethernet_config
from rthshil.rsi.rths import RthsTask
from rthshil.rsi.server import RsiServer
from rthshil.rsi.settings import ForceChannel
from rthshil.transfer.plant import CartesianMotion

ETH = load_ethernet_config()
ROB = ('<Rob Type="KUKA"><RIst X="{x:.9f}" Y="0.0" Z="{z:.9f}" A="0.0" B="180.0" C="0.0"/>'
       '<RSol X="1200.0" Y="0.0" Z="{sol:.4f}" A="0.0" B="180.0" C="0.0"/>'
       '<Delay D="{delay}"/><IPOC>{ipoc}</IPOC></Rob>')
START_Z_MM = 900.0


class Transport:
    def __init__(self):
        self.replies = []

    def sendto(self, data, addr):
        self.replies.append(data.decode())


class CellSensor:
    """The specimen's force at any instant, as a sensor sample stamped with that instant."""

    def __init__(self, cell):
        self.cell = cell

    def valid_sample_at(self, t):
        return SimpleNamespace(t=t, wrench=(0.0, 0.0, self.cell.force_at(t), 0.0, 0.0, 0.0))

    latest = None  # no sample of its own to show

    def summary(self):
        return {"replies": 0}


def server_trial(scenario, delay_s, cycle_s=0.004, trials=1, inject=None, task=None, max_cycles=20_000, hook=None,
                 late=None, cell=None):
    """Run ``trials`` rths trials (or ``task``) through the real server against the cell.

    ``inject``: {k: [bytes, ...]} datagrams sent from the robot's address just before datagram k.
    ``hook(k, server)`` is called before datagram k (a test's housekeeping), and with k = -1 at
    the end. ``late(k)``: the robot's ``Delay`` count at datagram k (its late packets so far; 0).
    Returns (the trial rows of the server's record, the task, the server)."""
    period = CommandPeriod(cycle_s)
    cell = cell or Cell(CartesianMotion("ideal"), delay_s, delay_s, cycle_s, scenario)
    task = task or RthsTask(scenario, CellSensor(cell), trials=trials, settle_s=0.0, return_s=0.0,
                            force=ForceChannel(), period=period)
    now = [0]
    server = RsiServer(ETH, task, freeze_gc=False, period=period, clock_ns=lambda: now[0])
    server.transport = tr = Transport()
    corr = 0.0
    k = 0
    step = period.ipoc_step
    while not task.finished and k < max_cycles:
        t = k * cycle_s
        if k:
            cell.push_correction(t - cycle_s, (0.0, 0.0, corr))
            cell.advance_to(t + cycle_s)
        now[0] = round(t * 1e9)
        if hook is not None:
            hook(k, server)
        for extra in (inject or {}).get(k, []):
            server.datagram_received(extra, ("127.0.0.1", 50000))
        z = START_Z_MM + cell.measured_offset_mm(t)[2]
        n = len(tr.replies)
        server.datagram_received(ROB.format(x=1200.0, z=z, sol=START_Z_MM + corr, delay=late(k) if late else 0,
                                            ipoc=1000 + k * step).encode(),
                                 ("127.0.0.1", 50000))
        if len(tr.replies) > n:
            corr = float(re.search(r'<RKorr [^>]*Z="([-0-9.e]+)"', tr.replies[-1]).group(1))
        k += 1
    if hook is not None:
        hook(-1, server)  # the end of the run
    rows = server.ring.drain()
    return rows[rows[:, COL["phase"]] == 1], task, server
