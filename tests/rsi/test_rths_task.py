"""The rths task through the real server and force-sensor driver, against a test-side robot."""



import pytest

from rthshil.rsi.rths import RthsTask
from rthshil.rsi.settings import ForceChannel


def test_force_age_rule_holds_the_last_force_and_faults_when_it_is_too_old(table1):
    from types import SimpleNamespace

    from rthshil.protocol.codec import RobMessage

    class Sensor:
        def __init__(self):
            self.samples = []

        def valid_sample_at(self, t):
            ok = [s for s in self.samples if s.t <= t]
            return ok[-1] if ok else None

    sensor = Sensor()
    sc = table1
    task = RthsTask(sc, sensor, trials=1, settle_s=0.0, return_s=0.0,
                    force=ForceChannel(fault_after_s=0.05, max_repeats=0))
    f0 = sc.static_interface_force_n
    sensor.samples.append(SimpleNamespace(t=0.0, wrench=(0, 0, f0, 0, 0, 0)))
    msg = RobMessage(1, "KUKA", {"RIst": (0, 0, 900.0, 0, 0, 0)})
    task.on_cycle(msg, 0.0, 1, 0.0)  # no settle: trial cycle 0, no forces
    assert task.phase == "trial" and task.driver.invalid_force_samples == 0
    task.on_cycle(msg, 0.004, 1, 0.004)  # the sample is 0..3 ms old at the 4 steps: the last one is stale (> 2.5 ms)
    assert task.driver.invalid_force_samples == 1
    task.on_cycle(msg, 0.008, 1, 0.008)  # 4..7 ms old: all 4 stale, the force held, no fault yet
    assert task.fault is None and task.driver.invalid_force_samples == 5
    task.on_cycle(msg, 0.1, 1, 0.1)  # the newest valid force is ~100 ms old
    assert "no valid force" in task.fault


def test_a_trial_the_host_spoiled_is_aborted_unlearned_and_run_again(table1):
    from types import SimpleNamespace

    from rthshil.protocol.codec import RobMessage

    class Sensor:
        t_last = 0.0

        def valid_sample_at(self, t):
            return SimpleNamespace(t=min(t, self.t_last), wrench=(0, 0, f0, 0, 0, 0))

    f0 = table1.static_interface_force_n
    sensor = Sensor()
    task = RthsTask(table1, sensor, trials=1, settle_s=0.0, return_s=0.02, force=ForceChannel(max_repeats=1))
    msg = RobMessage(1, "KUKA", {"RIst": (0, 0, 900.0, 0, 0, 0)})
    t = 0.0
    for _ in range(10):  # a trial runs with fresh forces
        sensor.t_last = t
        task.on_cycle(msg, t, 1, t)
        t += 0.004
    task.on_cycle(msg, t + 0.1, 1, t + 0.1)  # the host stalled: no sample for 100 ms
    assert task.fault is None and task.phase == "return"
    r = task.results[-1]
    assert (r.trial, r.learned, r.repeated) == (1, False, True) and "no valid force" in r.reason
    assert not task.loop.ilc.delta.any()  # nothing learned from it
    for _ in range(10):  # back at the start: trial 1 again
        t += 0.004
        sensor.t_last = t
        task.on_cycle(msg, t, 1, t)
    assert task.phase == "trial" and task.driver.trial == 1
    task.on_cycle(msg, t + 0.1, 1, t + 0.1)  # spoiled again: past max_repeats it is a fault
    assert "no valid force" in task.fault and task.driver.trials == 1




def _starved_run(table1, late=None, stale_from=None, trials=1):
    """Trials through the real server against the cell robot; ``late(k)`` the robot's Delay count,
    ``stale_from`` a (k0, k1) window of datagrams whose force samples are all 5 ms old."""
    from ..helpers.cellrobot import CartesianMotion, Cell, CellSensor, server_trial

    class LaggingSensor(CellSensor):
        lag_s = 0.0

        def valid_sample_at(self, t):
            s = super().valid_sample_at(t - self.lag_s)
            return None if s is None else s.__class__(t=t - self.lag_s, wrench=s.wrench)

    cell = Cell(CartesianMotion("ideal"), 0.008, 0.008, 0.004, table1)
    sensor = LaggingSensor(cell)
    task = RthsTask(table1, sensor, trials=trials, settle_s=0.0, return_s=0.0, force=ForceChannel(max_repeats=3))

    def hook(k, server):
        if stale_from is not None:
            sensor.lag_s = 0.005 if stale_from[0] <= k < stale_from[1] else 0.0

    rows, task, server = server_trial(table1, 0.008, trials=trials, task=task, late=late, hook=hook, cell=cell)
    return task, server


def test_a_trial_with_too_many_late_cycles_is_not_learned_from_and_runs_again(table1):
    # trial 1: the robot reports 100 late packets, every other datagram from 300 on (10 % of the
    # trial, never two in a row)
    task, server = _starved_run(table1, late=lambda k: min(max(0, (k - 299) // 2), 100) if k < 1500 else 100)
    r = task.results  # the trial is aborted once 31 cycles were late, and again while the lateness lasts
    assert len(r) >= 2 and all((x.trial, x.learned, x.repeated) == (1, False, True) for x in r[:-1])
    assert all("late or missed" in x.reason and "more than 3.0%" in x.reason for x in r[:-1])
    assert (r[-1].trial, r[-1].learned, r[-1].completed) == (1, True, True)
    assert server.counters.robot_late == 100 and task.summary()["repeated_by_cause"] == {"starved": len(r) - 1}
    # a few late cycles, as an idle host has, are learned from
    calm, _ = _starved_run(table1, late=lambda k: min(k // 200, 5))
    assert [(x.trial, x.learned) for x in calm.results] == [(1, True)]


def test_a_stall_of_late_cycles_in_a_row_is_not_learned_from_though_its_share_is_small(table1):
    # 20 late packets in a row (80 ms of a held correction) from datagram 300: 2 % of the trial
    task, _ = _starved_run(table1, late=lambda k: min(max(0, k - 300), 20) if k < 1500 else 20)
    r = task.results
    assert len(r) >= 2 and (r[0].learned, r[0].repeated) == (False, True)
    assert "cycles in a row late or missed (more than 60 ms)" in r[0].reason
    assert r[-1].learned and r[-1].completed


def test_a_trial_with_too_many_stale_force_samples_is_not_learned_from_and_runs_again(table1):
    # 0.5 s of force samples 5 ms old (older than stale_after_s, 2.5 ms): 12 % of the steps
    task, _ = _starved_run(table1, stale_from=(200, 325))
    r = task.results
    assert all((x.learned, x.repeated) == (False, True) and "force samples stale" in x.reason for x in r[:-1])
    assert len(r) >= 2 and r[-1].learned and r[-1].completed


class _SpringSensor:
    """A sensor on a spring specimen under an ideal flange: F = F0 + k (z - z_c) below the contact."""

    def __init__(self, f0, k, contact_m):
        from types import SimpleNamespace

        self.make = SimpleNamespace
        self.f0, self.k, self.contact = f0, k, contact_m
        self.z, self.t_dead = None, None

    def valid_sample_at(self, t):
        if self.t_dead is not None and t > self.t_dead:
            return self.make(t=self.t_dead, wrench=(0, 0, self.f0, 0, 0, 0))
        f = self.f0 + self.k * min(0.0, self.z - self.contact)
        return self.make(t=t, wrench=(0, 0, f, 0, 0, 0))


def _robot_loop(task, sensor, z_start_mm, cycles, z_of=lambda z: z):
    """An ideal robot: RIst Z = the start + the correction last replied (mm)."""
    from rthshil.protocol.codec import RobMessage

    corr_mm, t = 0.0, 0.0
    for _ in range(cycles):
        z_mm = z_start_mm + corr_mm
        sensor.z = z_of(task.z0 + (z_mm - z_start_mm) * 1e-3)
        out = task.on_cycle(RobMessage(1, "KUKA", {"RIst": (0, 0, z_mm, 0, 0, 0)}), t, 1, t)
        corr_mm = out[2]
        t += 0.004
        if task.finished:
            break
    return corr_mm


def test_the_rths_task_touches_off_then_runs_its_trials_from_the_corrected_start(table1):
    sc = table1
    contact = sc.z0 - sc.y0 - 0.0015  # the specimen 1.5 mm lower than the model puts it
    sensor = _SpringSensor(sc.static_interface_force_n, sc.specimen.stiffness_n_per_m, contact)
    task = RthsTask(sc, sensor, trials=1, settle_s=0.1, return_s=0.1, touch_off=True)
    assert task.phase == "touch-off"
    corr = _robot_loop(task, sensor, 900.0, 20000)
    s = task.summary()
    assert task.fault is None and task.finished and s["touch_off"]["status"] == "done"
    assert s["touch_off"]["offset_m"] == pytest.approx(-0.0015, abs=5e-6)
    assert s["trials"][0]["completed"] and corr == 0.0  # back at the start pose at the end


def test_a_sensor_that_dies_during_the_touch_off_stops_it_with_a_fault(table1):
    sc = table1
    sensor = _SpringSensor(sc.static_interface_force_n, sc.specimen.stiffness_n_per_m, sc.z0 - sc.y0)
    sensor.t_dead = 1.0  # in the approach
    task = RthsTask(sc, sensor, trials=1, settle_s=0.1, return_s=0.1, touch_off=True,
                    force=ForceChannel(fault_after_s=0.05))
    _robot_loop(task, sensor, 900.0, 2000)
    assert task.fault.startswith("touch-off stopped: ") and "no valid force" in task.fault
    assert not task.results and task.summary()["touch_off"]["status"] == "stopped"


def test_a_trial_s_end_is_learned_from_after_its_reply(table1):
    """The cycle that ends a trial returns its command before Eq. 1 learns; the server's call after
    the reply does it, once."""
    from types import SimpleNamespace

    import numpy as np

    from rthshil.protocol.codec import RobMessage

    f0 = table1.static_interface_force_n

    class Sensor:
        def valid_sample_at(self, t):
            return SimpleNamespace(t=t, wrench=(0, 0, f0, 0, 0, 0))

    task = RthsTask(table1, Sensor(), trials=2, settle_s=0.0, return_s=0.02)
    msg = RobMessage(1, "KUKA", {"RIst": (0, 0, 900.0, 0, 0, 0)})
    loop, t = task.loop, 0.0
    while task.phase == "trial" or t == 0.0:
        task.on_cycle(msg, t, 1, t)
        t += 0.004
    assert task.phase == "return" and loop.trial == 0 and not np.any(loop.ilc.delta)  # not learned yet
    task.after_reply()
    assert loop.trial == 1 and np.any(loop.ilc.delta) and len(task.results) == 1
    task.after_reply()  # nothing more to do
    assert loop.trial == 1 and len(task.results) == 1
