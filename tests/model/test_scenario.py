import pytest

from rthshil.base.config import ConfigError, to_mapping
from rthshil.model.overrides import apply_overrides, dump_toml
from rthshil.model.scenario import at_command_period, load_scenario
from rthshil.model.substructure import base_motion

from ..conftest import DATA


def test_builtin_tables_hold_the_papers_parameters():
    t1, t2 = load_scenario("kist-table1"), load_scenario("kist-table2")
    assert (t1.numerical.mass_kg, t1.specimen.mass_kg, t1.numerical.damping_n_s_per_m) == (9.6187, 0.3813, 500.0)
    assert (t1.ilc.lp, t1.ilc.q, t1.ilc.q_cut_hz, t1.kp, t1.solver.integrator) == (0.5, "lowpass", 4.0, 0.0, "ode3")
    assert (t2.specimen.mass_kg, t2.numerical.damping_n_s_per_m, t2.specimen.damping_n_s_per_m) == (0.0995, 100.0, 0.0)
    assert (t2.ilc.lp, t2.ilc.q, t2.ilc.q_scalar, t2.kp, t2.solver.integrator) == (0.04, "scalar", 0.85, 0.25, "ode8")
    for sc in (t1, t2):
        assert sc.npc.gd_kg_per_s == 800.0 and sc.npc.t_lp_s == 0.01
        assert sc.specimen.ground_damping == pytest.approx(1.5 * 0.2 * 1e6)
        assert sc.trial_cycles == 1000 and sc.trial_steps == 4000


def test_initial_state_is_the_static_equilibrium_of_the_spec(table1):
    g, s, n = 9.81, table1.specimen, table1.numerical
    z0 = 0.013 + 0.1 + s.mass_kg * g / s.stiffness_n_per_m
    assert table1.z0 == pytest.approx(z0, abs=1e-15)
    base = base_motion(table1)
    assert base.zex0 == pytest.approx(z0 + 0.2 + (n.mass_kg + s.mass_kg) * g / n.stiffness_n_per_m, abs=1e-12)
    zex, zexdot = base(2.0)
    assert zex == pytest.approx(base.zex0 - 0.02) and zexdot == pytest.approx(0.0, abs=1e-15)


def test_the_command_period_follows_the_robot_cycle(table1):
    sc12 = at_command_period(table1, 0.012)
    assert sc12.solver.command_every == 12 and sc12.solver.dt_s == table1.solver.dt_s
    # 4 s is 333.3 cycles of 12 ms: the trial runs on to the next whole cycle
    assert (sc12.trial_cycles, sc12.trial_steps, sc12.trial_duration_s) == (334, 4008, pytest.approx(4.008))
    assert at_command_period(table1, 0.004) is table1
    with pytest.raises(ConfigError, match="not a whole number"):
        at_command_period(table1, 0.0045)


def test_scenario_round_trips_through_toml(tmp_path, table1):
    path = tmp_path / "mine.toml"
    path.write_text(dump_toml(to_mapping(table1)))
    assert load_scenario(path) == table1


def test_a_typo_in_a_scenario_file_names_the_key_and_the_fix(tmp_path):
    path = tmp_path / "typo.toml"
    path.write_text('name = "x"\n[ilc]\nlpp = 0.5\n')
    with pytest.raises(ConfigError, match=r"unknown key 'ilc.lpp'; did you mean 'lp'"):
        load_scenario(path)


@pytest.mark.parametrize("override, message", [
    ({"ilc.q": "median"}, "must be one of"),
    ({"solver.dt_s": -1.0}, "must be positive"),
    ({"specimen.mass_kg": "heavy"}, "must be a number"),
    ({"solver.integrator": "euler"}, "must be one of"),
])
def test_bad_values_are_rejected_with_their_path(table1, override, message):
    with pytest.raises(ConfigError, match=message):
        apply_overrides(table1, override)


def test_matrix_model_file_is_checked():
    sc = load_scenario(DATA / "two_dof.toml")
    assert sc.numerical.matrices.interface_dof == 1
    with pytest.raises(ConfigError, match=r"must all be n x n \(mass 1x2"):
        apply_overrides(sc, {"numerical.matrices.mass": [[1.0, 0.0]]})
