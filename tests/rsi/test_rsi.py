"""RSI codec and server, held to an independent KR C4-side client written from the protocol."""

import math
import re

import numpy as np
import pytest

from rthshil.base.config import ConfigError
from rthshil.model.period import CommandPeriod
from rthshil.protocol.codec import Rejected, RobDecoder, SenEncoder
from rthshil.protocol.ethernet import default_config_path, load_ethernet_config
from rthshil.rsi.server import RsiServer
from rthshil.rsi.settings import Limits
from rthshil.rsi.tasks import TrialFreeTask

from ..conftest import DATA  # noqa: F401
from ..helpers.datagrams import CONTROLLER, HOSTILE, MINIMAL, SIMULATOR

ETH = load_ethernet_config()


def test_shipped_config_is_the_deploy_copy_and_has_the_defaults():
    from pathlib import Path

    deploy = Path(__file__).resolve().parents[2] / "deploy" / "krc4" / "RTHS_RSI_ETHERNET.xml"
    assert deploy.read_bytes() == default_config_path().read_bytes()
    assert (ETH.port, ETH.sentype) == (49152, "ImFree")
    assert [c.tag for c in ETH.receive][1:7] == ["RKorr.X", "RKorr.Y", "RKorr.Z", "RKorr.A", "RKorr.B", "RKorr.C"]


def test_config_errors_name_the_problem(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text(default_config_path().read_text().replace('TAG="RKorr.Z" TYPE="DOUBLE"', 'TAG="RKorr.Z" TYPE="FLOAT"'))
    with pytest.raises(ConfigError, match="RKorr.Z has TYPE 'FLOAT'"):
        load_ethernet_config(bad)
    bad.write_text(default_config_path().read_text().replace("DEF_RIst", "DEF_RIstt"))
    with pytest.raises(ConfigError, match="unknown runtime tag DEF_RIstt"):
        load_ethernet_config(bad)




def test_decoder_accepts_all_three_shapes_and_rejects_hostile_input():
    dec = RobDecoder(ETH)
    for shape in (CONTROLLER, SIMULATOR, MINIMAL):
        m = dec.decode(shape.format(ipoc=115859599, z=640.0).encode())
        assert m.ipoc == 115859599
    m = dec.decode(CONTROLLER.format(ipoc=7, z=641.5).encode())
    assert m.values["RIst"][2] == 641.5 and m.values["Delay"] == 0 and m.type == "KUKA"
    assert dec.decode(SIMULATOR.format(ipoc=7, z=1).encode()).type == "KUKA"
    reasons = set()
    for bad in HOSTILE:
        with pytest.raises(Rejected) as err:
            dec.decode(bad)
        reasons.add(err.value.reason)
    assert {"malformed", "dtd_or_entity", "non_finite", "oversize", "bad_ipoc", "not_rob", "empty"} <= reasons


def test_encoder_follows_the_receive_part():
    enc = SenEncoder(ETH)
    out = enc.encode(42, ["a<b", 0.0, 0.0, 1.23456, 0.0, 0.0, 0.0, True]).decode()
    assert out.startswith('<Sen Type="ImFree"><EStr>a&lt;b</EStr><RKorr X="0.0000" Y="0.0000" Z="1.2346"')
    assert out.endswith("<Stop>1</Stop><IPOC>42</IPOC></Sen>")


class _Step(TrialFreeTask):
    """A task that sends the given corrections, one per cycle, and keeps what it was called with."""

    name = "step"

    def __init__(self, values):
        self.values = list(values)
        self.calls = []

    def on_cycle(self, msg, t_robot, cycles, t_arrival, late=0):
        self.calls.append((msg.ipoc, t_robot, cycles))
        return self.values.pop(0) if self.values else (0.0,) * 6

    def on_link_lost(self):
        self.lost = True

    def summary(self):
        return {}


FEED = ('<Rob TYPE="KUKA"><RIst X="1768.0" Y="0.0" Z="{z}" A="0.0" B="90.0" C="0.0"/>'
        '<RSol X="1768.0" Y="0.0" Z="{sol}" A="0.0" B="90.0" C="0.0"/><IPOC>{ipoc}</IPOC></Rob>')


def _feed(server, ipocs, z=640.0, applies=True):
    """An in-process robot: RSol reports the last reply's correction as applied (``applies``),
    or the RSI_ON pose for ever (a robot that applies nothing)."""
    class T:
        sent = []

        def sendto(self, data, addr):
            self.sent.append(data.decode())

    t = T()
    server.transport = t
    applied = 0.0
    for ip in ipocs:
        server.datagram_received(FEED.format(ipoc=ip, z=z, sol=640.0 + applied).encode(), ("127.0.0.1", 50000))
        if applies and t.sent:
            applied = _z(t.sent[-1])
    return t.sent


def _z(reply):
    return float(re.search(r' Z="([-0-9.]+)"', reply).group(1))


def test_corrections_are_bounded_in_size_and_step_and_nan_stops():
    task = _Step([(0, 0, 10.0, 0, 0, 0)] * 3 + [(0, 0, 1e6, 0, 0, 0)] * 200 + [(0, 0, math.nan, 0, 0, 0)])
    server = RsiServer(ETH, task, limits=Limits(max_translation_mm=20.0, max_step_mm=0.5), freeze_gc=False)
    sent = _feed(server, range(100, 100 + 4 * 205, 4))
    zs = [_z(r) for r in sent]
    assert zs[:3] == [0.5, 1.0, 1.5]  # rate-limited
    assert max(np.abs(np.diff(zs))) <= 0.5 + 1e-9 and max(zs) == 20.0  # absolute bound
    assert "<Stop>1</Stop>" in sent[-1] and server.fault == "non-finite correction"
    assert _z(sent[-1]) == 20.0  # the last bounded value is held, never NaN


def test_the_step_bound_holds_against_what_the_robot_reports_it_applied():
    task = _Step([(0, 0, 10.0, 0, 0, 0)] * 10)
    server = RsiServer(ETH, task, limits=Limits(max_step_mm=0.5), freeze_gc=False)
    sent = _feed(server, range(100, 140, 4), applies=False)  # a stalled robot: RSol stays at the RSI_ON pose
    assert [_z(r) for r in sent] == [0.5] * 10  # each reply one step from what the robot applied, not from the last reply


def test_the_ipoc_step_is_the_configured_cycle_gaps_are_caught_up_and_stale_ipocs_do_not_advance():
    task = _Step([])
    server = RsiServer(ETH, task, freeze_gc=False)
    _feed(server, [1000, 1004, 1008, 1020, 1020, 1016, 1024])  # step 4, a gap of 3, a repeat, an old one
    assert server.robot_clock.ipoc_step == 4
    assert [c for _, _, c in task.calls] == [1, 1, 1, 3, 1]
    assert server.counters.cycles_missed == 2 and server.counters.stale_ipoc == 2
    assert task.calls[-1][1] == pytest.approx(6 * 0.004)  # robot time from IPOC, not the PC clock


def test_a_12ms_cycle_counts_robot_time_in_12ms_cycles():
    task = _Step([])
    server = RsiServer(ETH, task, period=CommandPeriod(0.012), freeze_gc=False)
    _feed(server, [5000 + 12 * k for k in range(30)])
    assert server.robot_clock.ipoc_step == 12 and server.fault is None
    assert [c for _, _, c in task.calls] == [1] * 30
    assert task.calls[-1][1] == pytest.approx(29 * 0.012)


def test_a_robot_on_another_cycle_than_the_configuration_is_stopped():
    task = _Step([])
    server = RsiServer(ETH, task, period=CommandPeriod(0.004), freeze_gc=False)  # the KRL runs #IPO (12 ms)
    sent = _feed(server, [5000 + 12 * k for k in range(40)])
    assert "cycle_ms" in server.fault and server.stop
    assert "<Stop>1</Stop>" in sent[-1] and "<Stop>0</Stop>" in sent[0]


def test_watchdog_tells_the_task_when_datagrams_stop():
    task = _Step([])
    server = RsiServer(ETH, task, watchdog_s=0.1, freeze_gc=False)
    _feed(server, [10, 14])
    assert not server.check_watchdog(server.last_arrival + 0.05)
    assert server.check_watchdog(server.last_arrival + 0.2) and task.lost and server.counters.watchdog == 1


def test_serve_config_resolves_paths_from_its_folder_and_names_typos(tmp_path):
    from rthshil.rsi.settings import load_serve_config

    (tmp_path / "krc4").mkdir()
    (tmp_path / "krc4" / "eth.xml").write_text(default_config_path().read_text().replace("49152", "49999"))
    cfg_file = tmp_path / "cell.toml"
    cfg_file.write_text('[server]\nrobot = "192.168.1.20"\nethernet_config = "krc4/eth.xml"\n'
                        '[limits]\nmax_step_mm = 0.2\n')
    cfg = load_serve_config(cfg_file)
    assert load_ethernet_config(cfg.path(cfg.server.ethernet_config)).port == 49999
    assert cfg.server.robot == "192.168.1.20" and cfg.limits.max_step_mm == 0.2
    cfg_file.write_text('[server]\nrobott = "x"\n')
    with pytest.raises(ConfigError, match=r"unknown key 'server.robott'; did you mean 'robot'"):
        load_serve_config(cfg_file)


def test_a_simulator_that_counts_ipoc_in_cycles_runs_on_the_configured_cycle_time():
    task = _Step([])
    server = RsiServer(ETH, task, freeze_gc=False)  # 4 ms
    _feed(server, [7000 + k for k in range(40)])  # IPOC + 1 per datagram, as some simulators do
    assert server.fault is None and server.summary()["ipoc_counts"] == "cycles"
    assert [c for _, _, c in task.calls] == [1] * 40
    assert task.calls[-1][1] == pytest.approx(39 * 0.004)  # robot time: 39 cycles of 4 ms, not 39 ms
    # ... but once a session counts ms, one datagram of IPOC + 1 is off the clock
    server2 = RsiServer(ETH, _Step([]), freeze_gc=False)
    _feed(server2, [1000, 1004, 1008, 1012, 1016, 1017, 1020])
    assert server2.counters.rejected["ipoc_jump"] == 1 and server2.summary()["ipoc_counts"] == "ms"


def test_what_a_task_puts_off_until_its_reply_runs_after_it_and_an_error_there_stops_the_robot():
    class PutOff(_Step):
        after: list[int] = []

        def after_reply(self):
            self.after.append(len(server.transport.sent))  # the replies sent so far
            if len(self.calls) == 3:
                raise ValueError("learning failed")

    task = PutOff([(0, 0, 0.1, 0, 0, 0)] * 10)
    server = RsiServer(ETH, task, freeze_gc=False)
    sent = _feed(server, range(100, 124, 4), applies=False)
    assert task.after[:3] == [1, 2, 3]  # each after its own reply went out
    assert server.stop and "learning failed" in server.fault and server.counters.hot_path_errors == 0
    assert all("<Stop>1</Stop>" in r for r in sent[3:])  # the robot is told to stop from the next reply
