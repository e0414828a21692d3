"""The multirate hybrid step: held velocity, per-step forces, catch-up, command law."""

import numpy as np
import pytest

from rthshil.control.hybrid import HybridLoop
from rthshil.model.overrides import apply_overrides
from rthshil.model.substructure import NumericalSubstructure


def _loop(table1, **overrides):
    sc = apply_overrides(table1, overrides) if overrides else table1
    loop = HybridLoop(sc)
    loop.start_trial()
    return loop


def test_measured_velocity_is_held_for_the_steps_until_the_next_measurement(table1):
    loop = _loop(table1)
    f0 = table1.static_interface_force_n
    z = loop.z0
    loop.cycle(z, ())
    measurements = [z - 1e-5, z - 3e-5, z - 7e-5]
    for zm in measurements:
        loop.cycle(zm, [f0] * 4)
    held = loop.record.zdot_meas_held[:12]
    # steps 0-3 ran before any difference existed; 4-7 use (m1 - z0)/4 ms; 8-11 (m2 - m1)/4 ms
    assert np.all(held[:4] == 0.0)
    assert held[4:8] == pytest.approx([(measurements[0] - z) / 0.004] * 4)
    assert held[8:12] == pytest.approx([(measurements[1] - measurements[0]) / 0.004] * 4)


def test_each_step_uses_its_own_force_sample_and_matches_the_plain_integrator(table1):
    loop = _loop(table1, **{"npc.enabled": False})
    ref = NumericalSubstructure(table1)
    rng = np.random.default_rng(1)
    forces = table1.static_interface_force_n + rng.normal(0, 2.0, 40)
    loop.cycle(loop.z0, ())
    for c in range(10):
        chunk = forces[4 * c: 4 * c + 4]
        loop.cycle(loop.z0, chunk)
        for f in chunk:
            ref.step(float(f))
    assert loop.record.force_meas[:40] == pytest.approx(forces)
    assert loop.record.force_ad[:40] == pytest.approx(forces)  # NPC off: F'ad = F'
    assert loop.numerical.z == ref.z and loop.numerical.zdot == ref.zdot


def test_missed_datagrams_make_the_integrator_catch_up(table1):
    loop = _loop(table1)
    f0 = table1.static_interface_force_n
    loop.cycle(loop.z0, ())
    loop.cycle(loop.z0, [f0] * 4)
    zm = loop.z0 - 8e-5
    loop.cycle(zm, [f0] * 8)  # one datagram lost: 8 ms of force samples
    assert loop.numerical.k == 12
    assert loop.record.cycles_done == 4  # cycle index 3 holds this measurement
    assert loop.record.z_meas[3] == zm
    loop.cycle(zm, [f0] * 4)
    # the measured velocity the NPC holds over the next steps: the motion over the 8 ms
    assert loop.record.zdot_meas_held[12:16] == pytest.approx([-8e-5 / 0.008] * 4)


def test_command_law_with_ilc_and_task_space_p(table1):
    loop = HybridLoop(apply_overrides(table1, {"kp": 0.25}))
    loop.ilc.delta[:] = 1e-3  # as if learned: a trial uses the dILC it starts with
    loop.start_trial()
    zm = loop.z0 - 2e-4
    zad = loop.cycle(zm, ())
    assert zad == pytest.approx(loop.z0 + 1e-3 + 0.25 * (loop.z0 - zm))
    assert loop.record.e_track[0] == pytest.approx(2e-4)


def test_commands_are_bounded_and_nan_holds_the_last_command(table1):
    loop = HybridLoop(table1)
    loop.ilc.delta[:] = 5.0  # absurd learned offset
    loop.start_trial()
    assert loop.cycle(loop.z0, ()) == pytest.approx(loop.z0 + 0.1)
    assert loop.record.command_clipped == 1
    loop = _loop(table1)
    f0 = table1.static_interface_force_n
    loop.cycle(loop.z0, ())
    good = loop.cycle(loop.z0, [f0] * 4)
    held = loop.cycle(float("nan"), [f0] * 4)
    assert held == good and loop.record.faults == 1 and loop.record.command_clipped == 1


def test_a_trial_has_n_plus_one_cycles_and_learning_happens_at_its_end(table1):
    loop = _loop(table1)
    f0 = table1.static_interface_force_n
    loop.cycle(loop.z0, ())
    for _ in range(table1.trial_cycles):
        loop.cycle(loop.z0 - 1e-4, [f0] * 4)
    assert loop.finished and loop.numerical.steps_left == 0
    with pytest.raises(RuntimeError, match="trial is over"):
        loop.cycle(loop.z0, [f0] * 4)
    rec = loop.end_trial()
    assert rec.cycles_done == 1001 and np.any(loop.ilc.delta != 0.0)


def test_a_cycle_the_pc_did_not_see_is_marked_not_recorded_as_perfect_tracking(table1):
    from rthshil.control.record import COL, FLAG_MISSED, trial_rows

    loop = _loop(table1)
    f0 = table1.static_interface_force_n
    loop.cycle(loop.z0, ())
    loop.cycle(loop.z0 - 1e-5, [f0] * 4)
    loop.cycle(loop.z0 - 3e-5, [f0] * 8)  # the datagram of cycle 2 was lost
    rec = loop.record
    assert list(rec.seen[:4]) == [True, True, False, True] and rec.missed == 1
    assert np.isnan(rec.e_track[2]) and np.isnan(rec.z_meas[2]) and np.isnan(rec.z_command[2])
    assert rec.z_cycle[2] == rec.z[8]  # the model's own z at t_2 is known
    assert np.isfinite(rec.e_rms_rel()) and rec.e_max() == max(abs(rec.e_track[k]) for k in (0, 1, 3))
    rows = trial_rows(rec, 1)
    assert rows[2, COL["flags"]] == FLAG_MISSED and np.isnan(rows[2, COL["z_meas_m"]])
    assert rows[1, COL["flags"]] == 0 and rows[3, COL["flags"]] == 0
    # what Eq. 1 learns from fills the cycle in from its neighbours, not with a perfect 0
    filled = rec.filled(rec.e_track)
    assert filled[2] == pytest.approx(0.5 * (rec.e_track[1] + rec.e_track[3])) and filled[2] != 0.0
