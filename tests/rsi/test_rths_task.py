"""The rths task through the real server and force-sensor driver, against a test-side robot."""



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
    # trial 1: the robot reports 100 late packets between datagrams 300 and 400 (10 % of the trial)
    task, server = _starved_run(table1, late=lambda k: min(max(0, k - 300), 100) if k < 1500 else 100)
    r = task.results  # the trial is aborted once 31 cycles were late, and again while the lateness lasts
    assert len(r) >= 2 and all((x.trial, x.learned, x.repeated) == (1, False, True) for x in r[:-1])
    assert all("late or missed" in x.reason and "more than 3.0%" in x.reason for x in r[:-1])
    assert (r[-1].trial, r[-1].learned, r[-1].completed) == (1, True, True)
    assert server.counters.robot_late == 100 and task.summary()["repeated_by_cause"] == {"starved": len(r) - 1}
    # a few late cycles, as an idle host has, are learned from
    calm, _ = _starved_run(table1, late=lambda k: min(k // 200, 5))
    assert [(x.trial, x.learned) for x in calm.results] == [(1, True)]


def test_a_trial_with_too_many_stale_force_samples_is_not_learned_from_and_runs_again(table1):
    # 0.5 s of force samples 5 ms old (older than stale_after_s, 2.5 ms): 12 % of the steps
    task, _ = _starved_run(table1, stale_from=(200, 325))
    r = task.results
    assert all((x.learned, x.repeated) == (False, True) and "force samples stale" in x.reason for x in r[:-1])
    assert len(r) >= 2 and r[-1].learned and r[-1].completed
