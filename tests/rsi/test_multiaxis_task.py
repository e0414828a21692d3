"""The multi-axis rths task under a lost link and a dead sensor: the trial is aborted, nothing is
learned from it, the robot is held (in the task, as the one-axis task does)."""

from __future__ import annotations

import time

import numpy as np

from ftsensor.driver import Sample
from rthshil.model.multiscenario import load_multi_axis_scenario
from rthshil.model.overrides import apply_overrides
from rthshil.protocol.codec import RobDecoder
from rthshil.protocol.ethernet import default_config_path, load_ethernet_config
from rthshil.rsi.multirths import MultiAxisRthsTask

ROB = ('<Rob Type="KUKA">\r\n<RIst X="1200.00000" Y="0.00000" Z="{z:.5f}" A="-180.00000" B="0.00000" '
       'C="-180.00000"/>\r\n<RSol X="1200.00000" Y="0.00000" Z="900.00000" A="-180.00000" B="0.00000" '
       'C="-180.00000"/>\r\n<Delay D="0"/>\r\n<IPOC>{ipoc}</IPOC>\r\n</Rob>\r\n')


class Sensor:
    """A sensor that answers with a fresh zero wrench, until it dies."""

    def __init__(self):
        self.dead_after: float | None = None

    def valid_sample_at(self, t):
        if self.dead_after is not None and t > self.dead_after:
            return Sample(self.dead_after, 0.0002, (0.0,) * 6, (0,) * 6, 0, 0)
        return Sample(t - 0.0003, 0.0002, (0.0,) * 6, (0,) * 6, 0, 0)


def drive(task, sensor, cycles, start=0):
    dec = RobDecoder(load_ethernet_config(default_config_path("cartesian")))
    out = []
    for i in range(start, start + cycles):
        msg = dec.decode(ROB.format(ipoc=1000 + 4 * i, z=900.0).encode())
        out.append(task.on_cycle(msg, i * 0.004, 1, time.monotonic()))
    return out


def task_of(sensor):
    sc = apply_overrides(load_multi_axis_scenario("kist-table1-3d"), {"excitation.frequency_hz": 2.0})
    return MultiAxisRthsTask(sc, sensor, trials=3, settle_s=0.02, return_s=0.02)


def test_a_lost_link_mid_trial_aborts_it_unlearned():
    sensor = Sensor()
    task = task_of(sensor)
    corrections = drive(task, sensor, 40)
    assert task.phase == "trial"
    assert all(len(c) == 6 and c[3:] == (0.0, 0.0, 0.0) for c in corrections)  # no turn asked
    task.on_link_lost()
    assert task.fault is not None and "link lost" in task.fault
    assert task.results[-1].reason == "link lost" and not task.results[-1].learned
    assert all(np.all(ilc.delta == 0.0) for ilc in task.loop.ilc)


def test_a_dead_sensor_spoils_the_trial_and_it_runs_again():
    sensor = Sensor()
    task = task_of(sensor)
    drive(task, sensor, 40)
    assert task.phase == "trial"
    sensor.dead_after = time.monotonic()
    time.sleep(0.08)  # older than the force's fault_after_s (50 ms)
    drive(task, sensor, 2, start=40)
    spoiled = [r for r in task.results if r.repeated]
    assert spoiled and not spoiled[0].learned and "force sensor" in spoiled[0].reason
    assert all(np.all(ilc.delta == 0.0) for ilc in task.loop.ilc)
    assert task.record_row()[0] != 1  # out of the trial: the row's physics are NaN
    assert np.isnan(task.record_row()[3])


def test_a_trial_s_end_is_closed_in_parts_one_after_each_reply_and_learns_as_at_once():
    """The cycle that ends a trial returns its command; then each reply closes one part: the close,
    Eq. 1 on x, on y, on z, the result (its tracking figures, then the NPC's and the contact's; a
    run with a reference has a third part). What it learns is what a closing all at once learns."""
    sensor = Sensor()
    parted, whole = task_of(sensor), task_of(sensor)
    for task in (parted, whole):
        k = 0
        while task.phase != "return":
            drive(task, sensor, 1, start=k)
            k += 1
    learned = [[ilc.trials_learned for ilc in parted.loop.ilc]]
    made = [len(parted.results_made)]
    summarised = [len(parted.summary()["trials"])]  # the runner's status once a second runs no part
    for _ in range(6):
        parted.after_reply()
        learned.append([ilc.trials_learned for ilc in parted.loop.ilc])
        made.append(len(parted.results_made))
        summarised.append(len(parted.summary()["trials"]))
    assert learned == [[0, 0, 0], [0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 1, 1], [1, 1, 1], [1, 1, 1]]
    assert made == [0, 0, 0, 0, 0, 0, 1]
    assert summarised == made
    assert parted.summary()["trials"] == [r.as_dict() for r in parted.results]
    assert len(whole.results) == 1 and [i.trials_learned for i in whole.loop.ilc] == [1, 1, 1]  # at once
    for a, b in zip(parted.loop.ilc, whole.loop.ilc):
        np.testing.assert_array_equal(a.delta, b.delta)
    assert any(np.any(i.delta) for i in whole.loop.ilc)
    assert parted.results[0].e_rms_rel == whole.results[0].e_rms_rel
