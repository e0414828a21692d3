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


