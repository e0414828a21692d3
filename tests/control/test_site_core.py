"""The site's pure core: ramp and hold, the predictor-corrector, the element map, the core's phases.

The robot here is a pure delay of the command (a few cycles) and the specimen a spring; each
test drives the core cycle by cycle, as the RSI task does."""

import math
from collections import deque

import numpy as np
import pytest

from rthshil.base.config import ConfigError, from_mapping
from rthshil.control.predictor import PredictorCorrector
from rthshil.control.ramphold import RampHold
from rthshil.control.site import ElementMap, SiteCore
from rthshil.model.sitesettings import RealtimeSettings, SiteSettings, SlowSettings

CYCLE = 0.004
STEP = 0.5e-3  # the server's per-cycle step limit (m)


class DelayedSpring:
    """A robot that is where it was commanded ``lag`` cycles ago, on a spring of ``k`` N/m."""

    def __init__(self, lag=5, k=2e4, offset=0.0):
        self.q = deque([np.zeros(1)] * lag, maxlen=lag)
        self.k, self.offset = k, offset

    def __call__(self, command):
        x = self.q[0].copy()
        self.q.append(np.array(command, dtype=float))
        return x, self.k * x + self.offset


def test_a_ramp_keeps_under_the_step_limit_and_the_hold_is_read_settled():
    rh = RampHold(SlowSettings(max_speed_mm_s=1000.0), CYCLE, 1, STEP)
    robot = DelayedSpring()
    assert rh.impose(np.array([0.004]))
    cmd, x, f = np.zeros(1), np.zeros(1), np.zeros(1)
    last = 0.0
    for _ in range(200):
        cmd = rh.cycle(x, f)
        assert abs(cmd[0] - last) <= 0.9 * STEP + 1e-12
        last = cmd[0]
        x, f = robot(cmd)
        if rh.reading is not None:
            break
    r = rh.reading
    assert r is not None and r.settled and r.position_m[0] == pytest.approx(0.004)
    assert r.force_n[0] == pytest.approx(80.0)
    assert not rh.impose(np.array([0.004 + 1e-8]))  # the same target: its reading stands
    assert rh.reading is r


def test_a_hold_that_does_not_settle_is_corrected_then_counted():
    """A compliant robot stops 2 % short of every command: corrected by its error, it settles."""
    rh = RampHold(SlowSettings(settle_timeout_s=0.08, corrections=3), CYCLE, 1, STEP)
    rh.impose(np.array([0.002]))
    x = np.zeros(1)
    for _ in range(400):
        cmd = rh.cycle(x, 2e4 * x)
        x = 0.98 * cmd
        if rh.reading is not None:
            break
    assert rh.reading is not None and rh.reading.settled and rh.reading.corrections >= 1
    never = RampHold(SlowSettings(settle_timeout_s=0.04, corrections=1), CYCLE, 1, STEP)
    never.impose(np.array([0.002]))
    for _ in range(400):
        never.cycle(np.zeros(1), np.zeros(1))  # a robot that never moves
        if never.reading is not None:
            break
    assert never.reading is not None and not never.reading.settled and never.unsettled == 1


def test_the_corrector_interpolates_and_the_predictor_extrapolates():
    pc = PredictorCorrector(RealtimeSettings(compensator="none", max_extrapolation_s=0.01), CYCLE, 1, 0.0)
    w = 2 * math.pi * 2.0
    dt = 0.001
    for i in range(6):  # targets of x = sin(w t) at 1 ms, all arrived at wall 0
        t = i * dt
        pc.target(t, np.array([math.sin(w * t)]), np.array([w * math.cos(w * t)]),
                  np.array([-w * w * math.sin(w * t)]), now_wall=t)
    assert pc.motion(0.0025)[0] == pytest.approx(math.sin(w * 0.0025), abs=1e-7)  # Hermite between targets
    assert pc.motion(0.007)[0] == pytest.approx(math.sin(w * 0.007), abs=1e-5)  # 2 ms past the newest


def test_the_clock_waits_for_a_late_client_and_counts_the_step():
    pc = PredictorCorrector(RealtimeSettings(compensator="none", max_extrapolation_s=0.002), CYCLE, 1, 0.0)
    z = np.zeros(1)
    pc.target(0.0, z, z, z, now_wall=100.0)
    pc.target(0.001, z, z, z, now_wall=100.0005)  # early: not late
    assert pc.late_steps == 0
    assert pc.clock(100.010) == pytest.approx(0.003)  # it runs to the newest plus 2 ms, then waits
    assert pc.clock_waits == 1
    assert pc.due_wall(0.002, 100.010) == 100.010  # a step the clock has passed is due now
    assert pc.target(0.002, z, z, z, now_wall=100.010)  # the clock waited for it: late
    assert pc.late_steps == 1
    assert pc.due_wall(0.010, 100.010) == pytest.approx(100.017)  # a step ahead: when the clock gets there


def test_the_command_leads_by_the_delay_and_never_jumps():
    pc = PredictorCorrector(RealtimeSettings(compensator="lead"), CYCLE, 1, 0.010)
    v = 0.05  # m/s: a ramp, the client's steps 0.9 ms before they are due
    cmds = []
    for i in range(200):
        t = i * 0.001
        pc.target(t, np.array([v * t]), np.array([v]), np.zeros(1), now_wall=max(0.0, t - 0.0009))
        if i % 4 == 3:
            cmds.append((t, pc.cycle(t, np.zeros(1))[0]))
    t, c = cmds[-1]
    assert c == pytest.approx(v * (t + 0.010), rel=1e-6)  # 10 ms ahead while the client keeps up
    steps = np.diff([c for _, c in cmds])
    assert steps.min() >= 0 and steps.max() <= 1.25 * v * CYCLE * (1 + 1e-9)  # never backwards, never a jump
    assert pc.late_steps == 0 and pc.clock_waits == 0


def test_the_element_map_turns_drift_into_the_axis_and_forces_back():
    m = ElementMap(SiteSettings())  # two DOFs: the drift u2 - u1
    assert m.axes_m(np.array([0.001, 0.004]))[0] == pytest.approx(0.003)
    assert m.dof_forces(np.array([60.0])).tolist() == [-60.0, 60.0]
    np.testing.assert_allclose(m.matrix(np.array([2e4])), [[2e4, -2e4], [-2e4, 2e4]])
    mm = ElementMap(SiteSettings(dofs=1, length_unit_m=0.001, force_unit_n=1000.0))  # mm and kN
    assert mm.axes_m(np.array([3.0]))[0] == pytest.approx(0.003)
    assert mm.dof_forces(np.array([60.0]))[0] == pytest.approx(0.06)
    assert mm.matrix(np.array([2e4]))[0, 0] == pytest.approx(0.02)  # kN/mm


@pytest.mark.parametrize("fields, why", [
    ({"axes": ["q"]}, "site.axes"), ({"dofs": 3}, "transform"), ({"transform": [[1.0, 1.0, 1.0]]}, "transform"),
    ({"transform": [[0.0, 0.0]]}, "row of zeros"), ({"max_displacement_mm": -1.0}, "max_displacement_mm"),
    ({"stiffness_n_per_m": [0.0]}, "stiffness"), ({"stiffness_n_per_m": [1.0, 2.0]}, "one per axis"),
    ({"slow": {"tolerance_mm": 0.0}}, "tolerance_mm"), ({"slow": {"corrections": -1}}, "corrections"),
    ({"realtime": {"lead_s": 2.0}}, "lead_s"), ({"realtime": {"max_extrapolation_s": math.nan}}, "max_extrapolation"),
    ({"realtime": {"compensator": "magic"}}, "compensator"), ({"settle_s": 0.0}, "settle_s"),
])
def test_a_site_setting_that_makes_no_sense_is_refused(fields, why):
    with pytest.raises(ConfigError, match=why):
        from_mapping(SiteSettings, fields, "site")


def run_core(core, robot, cycles, submit=None):
    for k in range(cycles):
        if submit is not None:
            submit(k)
        x, f = robot(core.ramp.command if core.predictor is None else core.ramp.command)
        core.cycle(k * CYCLE, x, f)


def test_the_core_zeroes_the_force_probes_the_stiffness_and_refuses_what_is_out_of_bounds():
    core = SiteCore(SiteSettings(settle_s=0.1), "slow", CYCLE, STEP)
    robot = DelayedSpring(k=2e4, offset=3.0)  # the sensor reads 3 N at rest
    events = []
    core.on_ready = lambda: events.append(core.phase)
    run_core(core, robot, 600)
    assert core.phase == "ready" and events[-1] == "ready"
    assert core.f_home[0] == pytest.approx(3.0)
    assert core.stiffness[0] == pytest.approx(2e4, rel=1e-6) and core.stiffness_source == "identified"
    z = np.zeros(2)
    assert core.submit(np.array([0.0, math.nan]), z, z, 0.0, 0.0) == "non-finite"
    assert core.submit(np.array([0.0, 10.0]), z, z, 0.0, 0.0) == "beyond_limit"
    assert core.refused == {"non-finite": 1, "beyond_limit": 1}
    assert core.submit(np.array([0.001, 0.003]), z, z, 0.01, 0.0) is None
    run_core(core, robot, 200)
    force, disp = core.reading()
    assert force == pytest.approx([-40.0, 40.0], abs=1e-6)  # the spring's 40 N at 2 mm of drift, zeroed
    assert disp == pytest.approx([0.001, 0.003], abs=1e-9)


def test_a_stiffness_probe_that_finds_nothing_holds_the_site():
    core = SiteCore(SiteSettings(settle_s=0.04), "slow", CYCLE, STEP)
    run_core(core, DelayedSpring(k=0.0), 600)
    assert core.phase == "held" and "no positive stiffness" in core.fault


def test_a_stale_force_is_never_part_of_a_mean():
    rh = RampHold(SlowSettings(max_speed_mm_s=1000.0), CYCLE, 1, STEP)
    rh.impose(np.array([0.001]))
    robot = DelayedSpring()
    x, f = np.zeros(1), np.zeros(1)
    for k in range(300):
        cmd = rh.cycle(x, f)
        x, f = robot(cmd)
        if rh.phase == "average" and rh.stale_skipped == 0:
            f = np.array([math.nan])  # one stale sample inside the window
        if rh.reading is not None:
            break
    assert rh.stale_skipped == 1 and rh.reading is not None
    assert rh.reading.force_n[0] == pytest.approx(20.0)
    core = SiteCore(SiteSettings(settle_s=0.1, stiffness_n_per_m=(2e4,)), "slow", CYCLE, STEP)
    for k in range(25):  # 25 cycles of rest, the tenth stale (and far off, as a broken reading would be)
        core.cycle(k * CYCLE, np.zeros(1), np.array([math.nan if k == 10 else 5.0]))
    assert core.phase == "settle"  # one more cycle of rest for the stale one
    core.cycle(0.1, np.zeros(1), np.array([5.0]))
    assert core.phase == "ready" and core.f_home[0] == 5.0


class DeadSensor:
    """A force source whose samples stopped at ``t`` (what an FTSensor gives once its sensor is gone)."""

    def __init__(self, t: float = 0.0):
        from ftsensor import Sample, SampleFlag

        self.sample = Sample(t, 1e-4, (0.0, 0.0, 1.0, 0.0, 0.0, 0.0), (0,) * 6, 0, SampleFlag.OK)

    def valid_sample_at(self, t):
        return self.sample

    @property
    def latest(self):
        return self.sample

    def summary(self):
        return {}


def test_a_dead_sensor_faults_the_site_only_while_a_reading_depends_on_it():
    from rthshil.protocol.codec import RobMessage
    from rthshil.rsi.settings import ForceChannel
    from rthshil.rsi.site import SiteTask

    core = SiteCore(SiteSettings(settle_s=0.1, stiffness_n_per_m=(2e4,)), "slow", CYCLE, STEP)
    core.phase, core.f_home = "ready", np.zeros(1)
    task = SiteTask(core, DeadSensor(), ForceChannel())
    msg = RobMessage(1, None, {"RIst": (0.0, 0.0, 900.0, 0.0, 0.0, 0.0)})
    task.on_cycle(msg, 0.0, 1, 10.0)  # idle, no client: counted, no fault
    assert task.fault is None and task.sensor_gaps == 1
    z = np.zeros(2)
    assert core.submit(np.array([0.0, 0.001]), z, z, 0.0, 10.0) is None
    task.on_cycle(msg, 0.004, 1, 10.004)
    assert "force sensor: no valid force" in task.fault and core.phase == "held"


def test_a_slow_hold_waits_out_a_sensor_gap_that_real_time_steps_cannot():
    """A busy host can keep the sensor's thread from answering for a few hundred ms: a slow hold
    waits for fresh samples up to site.slow.sensor_dead_s (1 s); real-time steps fault at the
    channel's fault_after_s (50 ms)."""
    from rthshil.protocol.codec import RobMessage
    from rthshil.rsi.settings import ForceChannel
    from rthshil.rsi.site import SiteTask

    msg = RobMessage(1, None, {"RIst": (0.0, 0.0, 900.0, 0.0, 0.0, 0.0)})
    z = np.zeros(2)
    for mode, age, faults in (("slow", 0.3, False), ("slow", 1.2, True), ("realtime", 0.3, True)):
        core = SiteCore(SiteSettings(settle_s=0.1, stiffness_n_per_m=(2e4,)), mode, CYCLE, STEP)
        core.phase, core.f_home = "ready", np.zeros(1)
        task = SiteTask(core, DeadSensor(t=10.0), ForceChannel())
        assert core.submit(np.array([0.0, 0.001]), z, z, 0.0, 10.0) is None
        assert core.measuring
        task.on_cycle(msg, 0.004, 1, 10.0 + age)
        assert (task.fault is not None) == faults, (mode, age, task.fault)
        assert task.summary()["max_force_age_ms"] == pytest.approx(age * 1e3)
        assert core.phase == ("held" if faults else "ready")


def test_the_projects_compensators_can_lead_the_motion_instead():
    """compensator = "extrapolation": the project's polynomial extrapolation of the target, 10 ms
    ahead; on a ramp it leads by exactly that."""
    pc = PredictorCorrector(RealtimeSettings(compensator="extrapolation"), CYCLE, 1, 0.010)
    v = 0.05
    c = 0.0
    for i in range(400):
        t = i * 0.001
        pc.target(t, np.array([v * t]), np.array([v]), np.zeros(1), now_wall=max(0.0, t - 0.0009))
        if i % 4 == 3:
            c = pc.cycle(t, np.zeros(1))[0]
    assert c == pytest.approx(v * (0.399 + 0.010), rel=1e-6)
    assert pc.summary()["compensators"][0]["kind"] == "extrapolation"


def test_the_summary_names_the_first_cause_of_a_fault_not_what_followed_from_it():
    """The sensor dies while a hold is read: the server stops the robot, the lab stops, the
    supervisor sees the run end before the client's DIE. ``fault`` is the sensor."""
    from rthshil.model.scenario import load_scenario
    from rthshil.protocol.codec import RobMessage
    from rthshil.rsi.settings import ForceChannel
    from rthshil.rsi.site import SiteTask
    from rthshil.site.run import SiteRun, SiteSupervisor, site_summary

    core = SiteCore(SiteSettings(settle_s=0.1, stiffness_n_per_m=(2e4,)), "slow", CYCLE, STEP)
    core.phase, core.f_home = "ready", np.zeros(1)
    task = SiteTask(core, DeadSensor(t=10.0), ForceChannel())
    run = SiteRun("generic-client", "tcp", "127.0.0.1", 0, "127.0.0.1", "slow", 60.0)
    sup = SiteSupervisor(run, core, task, announce=lambda text: None)
    z = np.zeros(2)
    assert core.submit(np.array([0.0, 0.001]), z, z, 0.0, 10.0) is None
    task.on_cycle(RobMessage(1, None, {"RIst": (0.0, 0.0, 900.0, 0.0, 0.0, 0.0)}), 0.004, 1, 12.0)
    sup.ended_by({"ended": "stop condition"})
    out = site_summary(run, "emulated", load_scenario("kist-table1"), core, task, sup,
                       {"ended": "stop condition", "fault": task.fault}, {})
    assert out["fault"] == "force sensor: no valid force for 2000 ms" and out["ended"] == "fault"
    assert out["faults"] == [out["fault"], "the run ended before the client's DIE: stop condition"]
