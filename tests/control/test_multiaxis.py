"""The multi-axis hybrid loop: one axis is the one-axis loop, three axes learn on every axis."""

from __future__ import annotations

import numpy as np
import pytest

from rthshil.model.multireference import multi_axis_reference
from rthshil.model.multiscenario import MultiAxisScenario, MultiExcitation, MultiNumerical, load_multi_axis_scenario
from rthshil.model.overrides import apply_overrides
from rthshil.model.reference import reference_solution
from rthshil.model.scenario import load_scenario
from rthshil.studies.multivirtual import MultiAxisExperiment, convergence, run_multi_axis_campaign
from rthshil.studies.virtual import run_campaign
from rthshil.transfer.settings import TransferSettings


def one_axis_as_multi() -> MultiAxisScenario:
    """kist-table1 written as a multi-axis scenario with the single axis z."""
    sc = load_scenario("kist-table1")
    n = sc.numerical
    return MultiAxisScenario(
        name="kist-table1-z", axes=("z",), g=sc.g, kp=sc.kp,
        excitation=MultiExcitation(frequency_hz=sc.excitation.frequency_hz, amplitude=(sc.excitation.amplitude_m,)),
        numerical=MultiNumerical(mass_kg=n.mass_kg, stiffness=((n.stiffness_n_per_m,),),
                                 damping=((n.damping_n_s_per_m,),), rest_length_m=n.rest_length_m),
        ilc=sc.ilc, npc=sc.npc, solver=sc.solver)


def test_one_axis_is_the_one_axis_loop():
    """Trial by trial the same errors as the one-axis virtual experiment (same objects, same plant)."""
    one = load_scenario("kist-table1")
    multi = one_axis_as_multi()
    transfer = TransferSettings.of(one)
    a = run_campaign(one, transfer, 3, with_reference=False)
    b = MultiAxisExperiment(multi, TransferSettings.of_defaults(multi.transfer)).run(3)
    for ta, tb in zip(a.trials, b.trials):
        assert tb.e_rms_rel == pytest.approx(ta.e_rms_rel, rel=1e-9)
        assert tb.e_rms_rel_axes["z"] == pytest.approx(ta.e_rms_rel, rel=1e-9)
    np.testing.assert_allclose(b.last.z_meas[:, 0], a.last.z_meas, rtol=0, atol=1e-12)


def test_one_axis_reference_is_the_one_axis_reference():
    one = load_scenario("kist-table1")
    ref1 = reference_solution(one)
    ref = multi_axis_reference(one_axis_as_multi())
    every = one.solver.command_every
    np.testing.assert_allclose(ref.z[:, 0], ref1.z[::every][: len(ref.z)], atol=2e-8)
    np.testing.assert_allclose(ref.force[:, 0], ref1.force[::every][: len(ref.z)], atol=2e-4)


@pytest.fixture(scope="module")
def three_axes():
    sc = load_multi_axis_scenario("kist-table1-3d")
    transfer = TransferSettings.of_defaults(sc.transfer)
    dec = run_multi_axis_campaign(sc, transfer, 6)
    mimo = run_multi_axis_campaign(apply_overrides(sc, {"ilc_coupling": "mimo"}), transfer, 6)
    return dec, mimo


def test_decentralised_ilc_converges_on_every_axis(three_axes):
    dec, _ = three_axes
    assert all(t.stable and t.learned for t in dec.trials)
    for axis, ratio in convergence(dec.trials).items():
        assert ratio >= 10.0, (axis, ratio)
    last = dec.trials[-1]
    # and the run follows its reference: the measured interface within 0.1 mm on every axis
    assert max(last.axes[a]["z_meas_vs_ref_rms"] for a in "xyz") < 1e-4
    assert set(last.e_rms_rel_axes) == {"x", "y", "z"}


def test_mimo_is_at_least_as_good_as_decentralised(three_axes):
    dec, mimo = three_axes
    assert mimo.mimo is not None and mimo.mimo["delay_ms"][0] > 0
    for axis in ("x", "y", "z"):
        assert mimo.trials[-1].e_rms_rel_axes[axis] <= 1.02 * dec.trials[-1].e_rms_rel_axes[axis]


def test_self_tuning_ilc_on_every_axis():
    """``ilc.tuning = "auto"``: each axis identified and designed on its own, every axis learning."""
    sc = apply_overrides(load_multi_axis_scenario("kist-table1-3d"), {"ilc.tuning": "auto"})
    transfer = TransferSettings.of_defaults(sc.transfer, "kr16")
    exp = MultiAxisExperiment(sc, transfer)
    campaign = exp.run(6)
    assert all(t.stable for t in campaign.trials)
    assert exp.loop.tuners is not None
    for axis, tuner in zip(sc.axes, exp.loop.tuners):
        assert tuner.decisions and tuner.decisions[0]["reason"] == "identified", axis
        assert tuner.fc is not None and tuner.lead_s > 0
    first, last = campaign.trials[0].e_rms_rel_axes, campaign.trials[-1].e_rms_rel_axes
    for axis in ("x", "y", "z"):
        assert last[axis] < 0.6 * first[axis], axis
    with pytest.raises(Exception, match="not with ilc_coupling"):
        MultiAxisExperiment(apply_overrides(sc, {"ilc_coupling": "mimo"}), transfer)


def test_the_numerical_substructure_steps_its_state_space():
    """The interface body's state as the loop steps it (the base's free response, worked out once,
    plus the response to F'ad, one product per step) is the state space stepped as written:
    ``x(k+1) = Phi x(k) + forcing(k) + H [1, F'ad(k)]``."""
    from rthshil.model.multinumerical import MultiNumericalSubstructure, base_motion

    sc = load_multi_axis_scenario("kist-table1-3d")
    num = MultiNumericalSubstructure(sc)
    st = num.stepper
    t0 = np.arange(sc.trial_steps) * sc.solver.dt_s
    forcing = st.prescribed_forcing(lambda t: np.column_stack(base_motion(sc, t)), t0)
    x = np.concatenate([sc.z0, np.zeros(sc.n)])
    rng = np.random.default_rng(3)
    for k in range(800):
        f = (sc.static_interface_force_n + rng.normal(0.0, 5.0, sc.n)).tolist()
        z, zdot = num.values()
        np.testing.assert_allclose(z, x[: sc.n], rtol=0, atol=1e-12)
        np.testing.assert_allclose(zdot, x[sc.n:], rtol=0, atol=1e-10)
        num.step(f)
        x = st.phi @ x + forcing[k] + st.h_held @ np.concatenate([[1.0], f])
    assert np.max(np.abs(x[: sc.n] - sc.z0)) > 1e-4  # it moved
    num.reset()
    np.testing.assert_array_equal(num.z, sc.z0)


def test_the_mimo_identification_sees_the_specimen_through_the_robot_s_measurement_lag():
    """RIst trails the motion the specimen feels (here by 10 ms); the force does not. Fitted
    against the motion as reported, the maRTHS specimen would show ~50x its damping and ~16x its
    mass; advanced by the identified lag, its K, C and M come back."""
    from rthshil.control.mimo import advanced, measurement_lag, specimen_fit

    T, lag = 0.004, 0.010
    k = np.array([[2.3241e6, 8.6123e5], [8.6123e5, 1.0860e6]])
    c = np.array([[390.7, 52.3], [52.3, 92.2]])
    m = np.diag([7.685, 0.8095])
    t = np.arange(2500) * T

    def motion(t):
        return np.column_stack([1e-3 * np.sin(2 * np.pi * 0.7 * t) + 4e-4 * np.sin(2 * np.pi * 3.1 * t + 1),
                                5e-4 * np.sin(2 * np.pi * 1.3 * t + 0.3) + 2e-4 * np.sin(2 * np.pi * 4.3 * t)])

    w = 2 * np.pi * np.array([[0.7, 3.1], [1.3, 4.3]])
    x = motion(t)
    v = np.column_stack([1e-3 * w[0, 0] * np.cos(w[0, 0] * t) + 4e-4 * w[0, 1] * np.cos(w[0, 1] * t + 1),
                         5e-4 * w[1, 0] * np.cos(w[1, 0] * t + 0.3) + 2e-4 * w[1, 1] * np.cos(w[1, 1] * t)])
    a = -np.column_stack([1e-3 * w[0, 0] ** 2 * np.sin(w[0, 0] * t) + 4e-4 * w[0, 1] ** 2 * np.sin(w[0, 1] * t + 1),
                          5e-4 * w[1, 0] ** 2 * np.sin(w[1, 0] * t + 0.3) + 2e-4 * w[1, 1] ** 2 * np.sin(w[1, 1] * t)])
    f = x @ k.T + v @ c.T + a @ m.T
    reported = motion(t - lag)
    found = measurement_lag(reported, f, T, 0.020)
    assert abs(found - lag) < 2e-4
    n = len(t) - int(np.ceil(found / T)) - 1
    xa = advanced(reported, found, T, n)
    va = np.gradient(xa, T, axis=0)
    ks, cs, ms, coupled = specimen_fit(xa, va, np.gradient(va, T, axis=0), f[:n])
    assert coupled
    np.testing.assert_allclose(ks, k, rtol=0.01)
    assert np.max(np.abs(cs - c)) < 0.1 * np.max(np.abs(k)) * T  # the damping, not K times the lag
    _, c_raw, m_raw, _ = specimen_fit(reported, np.gradient(reported, T, axis=0),
                                      np.gradient(np.gradient(reported, T, axis=0), T, axis=0), f)
    assert c_raw[0, 0] > 20 * c[0, 0] and np.max(np.abs(ms - m)) < 0.2 * m_raw[0, 0]


def test_mimo_learns_each_axis_decoupled_at_its_own_loop_gain():
    """The MIMO learning function L = P^-1 diag(max(|P_ii|, 1)) makes the model's trial-to-trial
    map P L diagonal and real, each axis at its loop gain where that is above 1: the phase and the
    coupling gone; so per frequency it is never slower than decentralised learning nor than
    P^-1. One axis without a specimen: the delay's phase lead."""
    from rthshil.control.mimo import CoupledLoop, MimoLearning

    sc = load_multi_axis_scenario("marths-elcentro")
    k = np.array([[2.3241e6, 8.6123e5], [8.6123e5, 1.0860e6]])
    loop = CoupledLoop(np.array([0.02, 0.02]), k, np.array([[390.7, 52.3], [52.3, 92.2]]),
                       np.diag([7.685, 0.8095]), True, 0.01)
    mimo = MimoLearning(sc, 1000)
    p, learn = mimo.loop_response(loop), mimo.learning_function(loop)
    pl = p @ learn
    gain = np.maximum(np.abs(p[:, [0, 1], [0, 1]]), 1.0)
    np.testing.assert_allclose(pl[:, [0, 1], [0, 1]], gain, atol=1e-9)
    np.testing.assert_allclose(pl[:, [0, 1], [1, 0]], 0.0, atol=1e-9)
    f = mimo.frequencies()
    mode = int(np.argmin(np.abs(f - 2.5)))
    assert gain[mode, 1] > 1.02 and np.max(np.abs(p[f < 5][:, 1, 0])) > 0.01  # theta's mode; a coupled loop
    lp = 0.5
    assert np.all(np.abs(1 - lp * gain) <= np.abs(1 - lp * p[:, [0, 1], [0, 1]]) + 1e-12)
    assert np.all(np.abs(1 - lp * gain) <= 1 - lp + 1e-12)

    one = one_axis_as_multi()
    alone = MimoLearning(one, 100)
    free = CoupledLoop(np.array([0.02]), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), False, 0.01)
    w = 2 * np.pi * alone.frequencies()
    np.testing.assert_allclose(alone.learning_function(free)[:, 0, 0], np.exp(1j * w * 0.02), atol=1e-12)


def test_mimo_beats_decentralised_on_both_maRTHS_axes():
    """The maRTHS problem on the emulated KR16 (the record's first 12 s, 4 trials): MIMO's tracking
    (J2) is at most decentralised ILC's on x and on theta, both learning with Lp = 0.5."""
    from rthshil.studies.benchmark_marths import Point, run_point

    j2 = {c: run_point(Point("elcentro", c, 0, trials=4, duration_s=12.0))["runs"][0]["J"] for c in ("ilc", "mimo")}
    for axis in ("x", "theta"):
        assert j2["mimo"][axis][1] <= j2["ilc"][axis][1], (axis, j2)


def test_a_cycle_s_record_rows_are_written_after_its_command_and_none_is_lost():
    """The loop returns its command before it writes the cycle's rows (the server's reply goes out
    first): they are in the record once anyone asks (write_record, the next cycle, the trial's
    end), with a catch-up cycle's skipped cycles, and the trial's record is the same whether it
    was asked for after every cycle or only at the end."""
    from rthshil.control.multiaxis import MultiAxisLoop

    sc = load_multi_axis_scenario("kist-table1-3d")
    asked, never = MultiAxisLoop(sc), MultiAxisLoop(sc)
    for loop in (asked, never):
        loop.start_trial()
    rng = np.random.default_rng(5)
    every = sc.solver.command_every
    zm = sc.z0.copy()
    for call in range(59):
        cycles = 3 if call == 20 else 1  # two datagrams missed: one call integrates three cycles' steps
        forces = [] if call == 0 else [(sc.static_interface_force_n + rng.normal(0.0, 2.0, sc.n)).tolist()
                                       for _ in range(cycles * every)]
        zad = asked.cycle(zm, forces)
        k = asked.record.cycles_done - 1
        assert np.isnan(asked.record.z_command[k]).all()  # not yet written: the command first
        asked.write_record()
        np.testing.assert_array_equal(asked.record.z_command[k], zad)
        np.testing.assert_array_equal(never.cycle(zm, forces), zad)
        zm = zm + rng.normal(0.0, 1e-5, sc.n)
    a, b = asked.abort_trial(), never.abort_trial()
    assert a.cycles_done == b.cycles_done == 61 and a.steps_done == b.steps_done == 60 * every
    for name in ("z", "zdot", "force_meas", "force_damping", "force_ad", "z_cycle", "z_meas", "e_track", "z_command"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)
    assert np.isfinite(b.z_cycle[:61]).all() and np.isfinite(b.z_command[[19, 22]]).all()
    assert np.isnan(b.z_command[20:22]).all()  # the two cycles no datagram came for: no command
    np.testing.assert_array_equal(b.z_cycle[20:22], b.z[[20 * every, 21 * every]])  # theirs from the steps
    assert (b.force_meas[: 60 * every] != 0.0).all()  # every step's force is in


def test_a_multi_axis_trial_closes_in_parts_one_axis_or_one_group_of_figures_each_as_at_once():
    """The server runs a trial's closing one part after each reply: each axis' Eq. 1, then the
    result in parts of its own (tracking; NPC and contact; against the reference). Part by part,
    the result and the learned commands are those of the closing run at once, and no observer
    sees the result before its last part."""
    from rthshil.control.multiaxis import MultiAxisLoop
    from rthshil.control.trials import TrialDriver

    sc = apply_overrides(load_multi_axis_scenario("kist-table1-3d"), {"excitation.duration_s": 0.4})
    ref = multi_axis_reference(sc)
    drivers = [TrialDriver(MultiAxisLoop(sc), 2, settle_cycles=2, return_cycles=5, reference=ref) for _ in range(2)]
    rng = np.random.default_rng(3)
    forces = [[(sc.static_interface_force_n + rng.normal(0.0, 1.0, sc.n)).tolist()
               for _ in range(sc.solver.command_every)] for _ in range(sc.trial_cycles + 1)]
    for d in drivers:
        k = 0
        while d.phase == "settle" or d.phase == "trial":
            zm = d.z0 + 1e-4 * np.sin(0.05 * k)
            d.cycle(zm, forces[min(k, len(forces) - 1)] if d.wants_forces else ())
            k += d.phase == "trial"
    parts, at_once = drivers
    n = 0
    while parts.results_made == []:
        parts.finish_part()
        n += 1
        assert n < 20
    assert n == 1 + len(sc.axes) + 3  # the close, Eq. 1 per axis, then the result in three parts
    a, b = parts.results[0].as_dict(), at_once.results[0].as_dict()
    assert a == b and a["z_meas_vs_ref_rms_m"] is not None and set(a["e_rms_rel_axes"]) == {"x", "y", "z"}
    for ia, ib in zip(parts.loop.ilc, at_once.loop.ilc):
        assert ia.trials_learned == 1 and np.abs(ia.delta).max() > 0.0
        np.testing.assert_array_equal(ia.delta, ib.delta)


@pytest.mark.parametrize("name", ["kist-table1-3d", "marths-elcentro"])
def test_steps_integrated_ahead_are_the_steps_of_the_cycle_bit_for_bit_and_undone_when_their_forces_differ(name):
    """The server integrates a cycle's steps before its datagram comes (``advance``) and the cycle
    takes them as far as its forces are the same. Against a loop that never advances: advancing
    with the cycle's forces, with forces that differ from the first step or from the third on
    (the cycle goes back to the state before it and integrates its own), before a cycle that
    catches up a missed one, or before a trial's end, the records are the same bit for bit."""
    from rthshil.control.multiaxis import MultiAxisLoop

    sc = apply_overrides(load_multi_axis_scenario(name), {"excitation.duration_s": 0.6})
    rng = np.random.default_rng(11)
    cycles = sc.trial_cycles + 1
    forces = [[(sc.static_interface_force_n + rng.normal(0.0, 2.0, sc.n)).tolist()
               for _ in range(sc.solver.command_every)] for _ in range(cycles)]
    wrong = [[[v + 1.0 for v in f] for f in fs] for fs in forces]
    late = [fs[:2] + ws[2:] for fs, ws in zip(forces, wrong)]  # the same for two steps, then not
    z = [(sc.z0 + 1e-4 * np.sin(0.07 * k + np.arange(sc.n))).tolist() for k in range(cycles)]

    def run(how: str) -> tuple[list, dict]:
        loop = MultiAxisLoop(sc)
        out = []
        for trial, end in ((0, cycles), (1, cycles // 2)):  # the second trial aborted half-way
            loop.start_trial()
            k = 0
            while k < end:
                fk = (forces[k] + forces[k + 1] if k == 7 else forces[k]) if k else []  # 7: a missed cycle caught up
                ahead = {"right": forces, "wrong": wrong, "late": late}.get(how)
                if how == "mixed":
                    ahead = (forces, wrong, late)[k % 3]
                if ahead is not None:
                    loop.advance(ahead[k])
                out.append(loop.cycle(z[k], fk).tolist())
                k += 2 if k == 7 else 1
            if how != "plain":
                loop.advance(forces[k % cycles])  # ahead of a cycle that never comes: undone
            rec = loop.end_trial() if trial == 0 else loop.abort_trial()
            loop.write_record()
            out += [rec.z.tolist(), rec.force_ad.tolist(), rec.z_meas.tolist(), loop.npc.p_error,
                    loop.npc.guard_hits, [i.delta.tolist() for i in loop.ilc]]
        return out, loop.ahead_counts

    plain, none = run("plain")
    assert none == {"taken": 0, "partly": 0, "redone": 0, "undone": 0}
    n = (cycles - 2) + (cycles // 2 - 2)  # cycles advanced: not the first, not the one caught up
    for how, counts in [("right", {"partly": 2, "redone": 0}),  # caught up: 4 of its 8 steps ahead
                        ("wrong", {"taken": 0, "partly": 0}),
                        ("late", {"taken": 0, "redone": 0})]:
        got, seen = run(how)
        assert repr(got) == repr(plain), how  # every float to its last bit (and NaN where plain has NaN)
        assert {key: seen[key] for key in counts} == counts, (how, seen)
        assert seen["taken"] + seen["partly"] + seen["redone"] == n and seen["undone"] == 1, (how, seen)
    assert repr(run("mixed")[0]) == repr(plain)
    assert np.abs(np.array(plain[cycles - 2])).max() > 0.0  # it did move
