"""One hostile datagram from the robot's own address, mid-trial (rths) and mid-sine: the server
keeps answering, robot time does not move, nothing corrupted is learned from, and it is counted."""

import numpy as np
import pytest

from rthshil.rsi.server import RsiServer
from rthshil.rsi.settings import Limits, SineSettings
from rthshil.rsi.tasks import SineTask

from ..helpers.cellrobot import ETH, START_Z_MM, server_trial

MID = 500  # mid-trial: the specimen is near the ground
GOOD_IPOC = 1000 + MID * 4


def _rob(ipoc=GOOD_IPOC, z=START_Z_MM, sol=START_Z_MM, delay=0):
    return (f'<Rob Type="KUKA"><RIst X="1200.0" Y="0.0" Z="{z}" A="0.0" B="180.0" C="0.0"/>'
            f'<RSol X="1200.0" Y="0.0" Z="{sol}" A="0.0" B="180.0" C="0.0"/><Delay D="{delay}"/>'
            f'<IPOC>{ipoc}</IPOC></Rob>').encode()


def _cases(good):
    """Each hostile datagram, slipped in just before the robot's datagram with IPOC ``good``."""
    return {
        # a datagram off the robot's clock: rejected, the stream goes on as if it had never come
        "ipoc_plus_1e9": (_rob(ipoc=good - 4 + 10**9), "ipoc_jump", True),
        "ipoc_plus_1": (_rob(ipoc=good - 3), "ipoc_jump", True),
        "ipoc_10_400": (_rob(ipoc=10**400), "bad_ipoc", True),
        # an impossible pose: rejected, and the trial it fell in is not learned from (run again)
        "rist_1e308": (_rob(ipoc=good, z=1e308), "implausible_pose", False),
        "rist_100mm_off": (_rob(ipoc=good, z=START_Z_MM - 100.0), "implausible_speed", False),
    }


CASES = _cases(GOOD_IPOC)


@pytest.fixture(scope="module")
def clean(table1):
    rows, task, server = server_trial(table1, 0.008, trials=2)
    return rows, task, server


@pytest.mark.parametrize("case", list(CASES))
def test_one_hostile_datagram_mid_trial(table1, clean, case):
    data, reason, same_trial = CASES[case]
    rows, task, server = server_trial(table1, 0.008, trials=2, inject={MID: [data]})
    c_rows, c_task, c_server = clean
    assert server.counters.rejected.get(reason) == 1 and server.fault is None and task.fault is None
    assert server.counters.replies == server.counters.datagrams - 1  # every datagram of the robot's answered
    assert server.counters.hot_path_errors == 0
    r = task.results
    if same_trial:  # never reached the task: the run is the clean run, to the bit
        assert [x.e_rms_rel for x in r] == [x.e_rms_rel for x in c_task.results]
        assert server.robot_time == c_server.robot_time
    else:  # trial 1 had a rejected measurement: not learned from, run again; then trials 1 and 2
        assert (r[0].trial, r[0].learned, r[0].repeated) == (1, False, True)
        assert "rejected measurement" in r[0].reason
        assert [(x.trial, x.learned) for x in r[1:]] == [(1, True), (2, True)]
        # the repeat starts where the aborted trial left the cell (no return phase here), so it is
        # close to the clean run's trials, not equal; what matters is that nothing was learned
        assert r[1].e_rms_rel == pytest.approx(c_task.results[0].e_rms_rel, rel=0.05)
        assert r[2].e_rms_rel == pytest.approx(c_task.results[1].e_rms_rel, rel=0.05)
    # robot time follows the robot's IPOC, one cycle per datagram
    assert server.robot_time == pytest.approx((server.last_ipoc - server.robot_clock.ipoc0) * 1e-3)
    learned = [x for x in r if x.learned]
    assert all(np.isfinite(x.e_rms_rel) and x.e_max_m < 1e-3 for x in learned)


def test_a_delay_count_that_jumps_is_not_followed(table1):
    rows, task, server = server_trial(table1, 0.008, trials=1, inject={MID: [_rob(ipoc=GOOD_IPOC - 2, delay=10**18)]})
    assert server.counters.robot_late < 10 and server.counters.rejected["ipoc_jump"] == 1
    server2 = RsiServer(ETH, SineTask(SineSettings(duration_s=1.0)), freeze_gc=False)

    class T:
        def sendto(self, data, addr):
            pass

    server2.transport = T()
    for k, d in enumerate([0, 0, 1, 10**18, 2]):
        server2.datagram_received(_rob(ipoc=1000 + 4 * k, delay=d), ("127.0.0.1", 5))
    assert server2.counters.robot_late == 2 and server2.counters.delay_anomalies == 1


@pytest.mark.parametrize("case", list(CASES))
def test_one_hostile_datagram_mid_sine(case):
    data, reason, _ = _cases(1000 + 4 * 100)[case]
    task = SineTask(SineSettings(amplitude_mm=(0.0, 0.0, 2.0), frequency_hz=(1.0, 1.0, 1.0), duration_s=1.0,
                                 ramp_s=0.1))
    server = RsiServer(ETH, task, freeze_gc=False, limits=Limits())
    sent = []

    class T:
        def sendto(self, d, addr):
            sent.append(d.decode())

    server.transport = T()
    applied = 0.0
    import re

    for k in range(300):
        if k == 100:
            server.datagram_received(data, ("127.0.0.1", 5))
        server.datagram_received(_rob(ipoc=1000 + 4 * k, z=START_Z_MM + applied, sol=START_Z_MM + applied),
                                 ("127.0.0.1", 5))
        applied = float(re.search(r'<RKorr [^>]*Z="([-0-9.e]+)"', sent[-1]).group(1))
        if task.finished:
            break
    assert server.counters.rejected.get(reason) == 1 and server.fault is None and task.fault is None
    assert len(task.commanded) == k + 1 and task.commanded[-1][0] == pytest.approx(k * 0.004)
    steps = np.abs(np.diff([float(re.search(r'<RKorr [^>]*Z="([-0-9.e]+)"', r).group(1)) for r in sent]))
    assert steps.max() <= Limits().max_step_mm + 1e-9
