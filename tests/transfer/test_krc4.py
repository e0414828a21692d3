"""The realistic KR C4: each imperfection does what its setting says, and bad values are refused."""

import math

import numpy as np
import pytest

from rsi_emulator.cell import Cell
from rthshil.base.config import ConfigError
from rthshil.model.overrides import apply_overrides
from rthshil.model.scenario import load_scenario
from rthshil.model.settings import REALISTIC, ControllerImperfections
from rthshil.model.specimen import Specimen
from rthshil.studies.virtual import VirtualExperiment
from rthshil.transfer.delays import TransportDelay
from rthshil.transfer.krc4 import ForceSampling, VaryingDelay
from rthshil.transfer.plant import CartesianMotion, Plant, VerticalMotion
from rthshil.transfer.settings import TransferSettings


def _delays(settings, n=2000, tau=0.016, seed=0):
    d = VaryingDelay(tau, settings, np.random.default_rng(seed))
    for k in range(n):
        d.push(k * 0.004, float(k))
    return d


def test_the_processing_delay_varies_within_its_bound_and_commands_never_overtake():
    c = ControllerImperfections(processing_jitter_s=0.002, processing_walk_s=0.003, processing_spread_max_s=0.004)
    d = _delays(c)
    arrivals = d.sample_times()
    assert all(b >= a for a, b in zip(arrivals, arrivals[1:]))  # in order
    delays = [a - k * 0.004 for k, a in enumerate(arrivals)]
    assert min(delays) >= 0.016 - 0.004 - 1e-12 and max(delays) <= 0.016 + 0.004 + 1e-12
    assert max(delays) - min(delays) > 0.004  # it does vary
    s = d.summary()
    assert s["samples"] == 2000 and s["min_ms"] == pytest.approx(min(delays) * 1e3)
    assert d.earliest_s == pytest.approx(0.012)
    # the value at an arrival is the sample that arrived then
    assert d.value(arrivals[500]) == pytest.approx(500.0)


def test_the_same_seed_gives_the_same_delays_and_another_seed_others():
    c = ControllerImperfections(processing_jitter_s=0.001)
    a, b, other = _delays(c, 200), _delays(c, 200), _delays(c, 200, seed=1)
    assert a.sample_times() == b.sample_times() and a.sample_times() != other.sample_times()


def test_without_variation_the_plant_keeps_the_plain_transport_delay():
    motion = VerticalMotion("ideal", 0.001, 0.0)
    plant = Plant(motion, 0.01, 0.01, 0.001, controller=ControllerImperfections(start_pose_error_m=0.001))
    assert type(plant.pre[0]) is TransportDelay
    varying = Plant(VerticalMotion("ideal", 0.001, 0.0), 0.01, 0.01, 0.001,
                    controller=ControllerImperfections(processing_jitter_s=0.001))
    assert isinstance(varying.pre[0], VaryingDelay) and varying.pre_delay_s == pytest.approx(0.006)


def test_force_samples_are_as_old_as_the_phase_and_as_noisy_as_the_sensor():
    s = ForceSampling(ControllerImperfections(clock_phase_s=0.00025), 0.001, np.random.default_rng(0))
    s.reset(1.0, 10)
    assert s.sample(1.0) == 1.0
    assert s.sample(2.0) == pytest.approx(2.0 - 0.25 * (2.0 - 1.0))  # a quarter step old
    noisy = ForceSampling(ControllerImperfections(sensor_noise_n=0.05), 0.001, np.random.default_rng(1))
    noisy.reset(0.0, 20000)
    x = np.array([noisy.sample(3.0) for _ in range(20000)])
    assert x.mean() == pytest.approx(3.0, abs=0.002) and x.std() == pytest.approx(0.05, rel=0.03)
    with pytest.raises(ConfigError, match="clock_phase_s"):
        ForceSampling(ControllerImperfections(clock_phase_s=0.001), 0.001, np.random.default_rng(0))


@pytest.mark.parametrize("key, value, message", [
    ("processing_jitter_s", -0.001, "zero or more"),
    ("sensor_noise_n", math.nan, "finite"),
    ("processing_walk_tau_s", 0.0, "positive"),
    ("clock_drift_ppm", 5000.0, "1000"),
    ("start_pose_error_m", 0.05, "wrong set-up"),
    ("gravity_compensation", -0.1, r"\[0, 1.5\]"),
    ("datagram_loss", 0.9, "probability"),
])
def test_an_implausible_imperfection_is_refused_when_loaded(key, value, message):
    sc = load_scenario("kist-table2-experiment")
    with pytest.raises(ConfigError, match=message):
        apply_overrides(sc, {f"transfer.controller.{key}": value})


def test_a_typo_in_the_transfer_table_names_the_key(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('name = "x"\n[transfer.controller]\nprocesing_jitter_s = 0.001\n')
    with pytest.raises(ConfigError, match="procesing_jitter_s"):
        load_scenario(p)
    p.write_text('name = "x"\n[transfer]\nactuator = "kr61"\n')
    sc = load_scenario(p)
    with pytest.raises(ConfigError, match="kr61"):
        TransferSettings.of(sc)


def test_the_experiment_scenario_holds_the_documented_realistic_values():
    sc = load_scenario("kist-table2-experiment")
    assert sc.transfer.controller == REALISTIC
    assert (sc.transfer.actuator, sc.transfer.motion_model) == ("kr16", "pd")
    assert (sc.transfer.pre_delay_s, sc.transfer.post_delay_s) == (0.016, 0.016)
    table2 = load_scenario("kist-table2")
    assert (sc.ilc, sc.kp, sc.npc, sc.solver, sc.specimen, sc.numerical) == \
        (table2.ilc, table2.kp, table2.npc, table2.solver, table2.specimen, table2.numerical)


def test_the_controller_clock_sets_the_plants_pace():
    sc = load_scenario("kist-table1")
    sc = apply_overrides(sc, {"transfer.controller.clock_drift_ppm": 100.0})
    exp = VirtualExperiment(sc, TransferSettings.of(sc))
    exp.run(1)
    assert exp.plant.t == pytest.approx(sc.trial_steps * 0.001 * (1 + 1e-4), rel=1e-9)


def test_a_start_pose_error_moves_the_specimen_and_not_the_measurement():
    sc = load_scenario("kist-table1")
    runs = {}
    for e in (0.0, 0.002):
        s = apply_overrides(sc, {"transfer.controller.start_pose_error_m": e})
        r = VirtualExperiment(s, TransferSettings.of(s)).run(1)
        runs[e] = r.trials[0]
    # 2 mm higher: the specimen meets the ground later, while z'meas at the start is the same
    assert runs[0.002].contact_onset_s > runs[0.0].contact_onset_s
    spec = Specimen(sc)
    plant = Plant(VerticalMotion("ideal", 0.001, sc.z0), 0.01, 0.01, 0.001, spec,
                  controller=ControllerImperfections(start_pose_error_m=0.002))
    assert spec.y == pytest.approx(sc.y0 + 0.002) and plant.measured(0.0)[0] == pytest.approx(sc.z0)


def test_the_emulators_cell_runs_the_same_imperfect_plant():
    sc = load_scenario("kist-table2-experiment")
    c = ControllerImperfections(processing_jitter_s=0.001, start_pose_error_m=0.001, seed=3)
    cell = Cell(CartesianMotion("ideal"), 0.016, 0.016, 0.004, sc, controller=c)
    assert isinstance(cell.plant.pre[0], VaryingDelay) and cell.plant.start_error == 0.001
    assert cell.horizon() == -math.inf
    cell.push_correction(0.0, (0.0, 0.0, 0.0))
    assert cell.horizon() == pytest.approx(0.016 - 0.004)  # runs ahead only as far as the shortest delay


def test_lost_datagrams_skip_a_pc_cycle_or_leave_the_robot_holding():
    sc = load_scenario("kist-table1")
    lossy = apply_overrides(sc, {"transfer.controller.datagram_loss": 0.05, "transfer.controller.seed": 4})
    exp = VirtualExperiment(lossy, TransferSettings.of(lossy))
    r = exp.run(2)
    lost = r.as_dict()["datagrams_lost"]
    # about 5 % of 2 x 1000 cycles each way, and every trial still complete and learned from
    assert 50 <= lost["to_pc"] <= 150 and 50 <= lost["to_robot"] <= 150
    assert all(t.completed and t.learned for t in r.trials)
    clean = VirtualExperiment(sc, TransferSettings.of(sc)).run(2)
    assert clean.as_dict()["datagrams_lost"] == {"to_pc": 0, "to_robot": 0}
    assert r.trials[0].e_rms_rel != clean.trials[0].e_rms_rel
