"""The structural specimens: a linear spring-damper-mass and a bilinear one that is OpenSees' Steel01."""

import math

import numpy as np
import pytest

from rthshil.base.config import ConfigError
from rthshil.model.overrides import apply_overrides
from rthshil.model.specimen import BilinearSpecimen, Specimen, SpringSpecimen, make_specimen

from ..helpers.opensees import needs_openseespy


def spring(table1, **fields):
    return apply_overrides(table1, {"specimen.model": "spring", **{f"specimen.{k}": v for k, v in fields.items()}})


def test_the_model_chooses_the_specimen(table1):
    assert isinstance(make_specimen(table1), Specimen)
    assert isinstance(make_specimen(spring(table1)), SpringSpecimen)
    bl = apply_overrides(table1, {"specimen.model": "bilinear", "specimen.yield_force_n": 5.0})
    assert isinstance(make_specimen(bl), BilinearSpecimen)


def test_a_spring_gives_k_u_plus_c_v_plus_m_a_plus_its_weight(table1):
    sc = spring(table1, stiffness_n_per_m=2e4, damping_n_s_per_m=50.0, mass_kg=2.0)
    sp = make_specimen(sc)
    sp.reset()
    z0 = sp.zp
    weight = 2.0 * sc.g
    assert sp.force == pytest.approx(weight)
    dt = 0.001
    f = sp.step(dt, z0 + 0.003, 0.2)  # from rest to 0.2 m/s in one step: a = 200 m/s^2
    assert f == pytest.approx(2e4 * 0.003 + 50.0 * 0.2 + 2.0 * 200.0 + weight)
    f = sp.step(dt, z0 + 0.003, 0.2)  # the same velocity: no inertia
    assert f == pytest.approx(2e4 * 0.003 + 50.0 * 0.2 + weight)
    assert not sp.in_contact


@pytest.mark.parametrize("fields, why", [
    ({"specimen.model": "bilinear"}, "yield_force_n"),
    ({"specimen.model": "bilinear", "specimen.yield_force_n": -1.0}, "yield_force_n"),
    ({"specimen.model": "bilinear", "specimen.yield_force_n": 5.0, "specimen.post_yield_ratio": 1.0},
     "post_yield_ratio"),
    ({"specimen.model": "spring", "specimen.mass_kg": -1.0}, "mass_kg"),
    ({"specimen.model": "spring", "specimen.damping_n_s_per_m": math.nan}, "damping"),
    ({"specimen.model": "coil"}, "model"),
])
def test_a_specimen_setting_that_makes_no_sense_is_refused(table1, fields, why):
    with pytest.raises(ConfigError, match=why):
        apply_overrides(table1, fields)


def test_a_structural_specimen_has_a_reference_on_the_1_dof_substructure_and_no_touch_off(table1, tmp_path):
    from rthshil.control.hybrid import HybridLoop
    from rthshil.control.trials import TrialDriver
    from rthshil.model.matrix_files import write_model
    from rthshil.model.shear_building import shear_building

    sc = spring(table1)
    assert sc.has_reference and table1.has_reference
    from rthshil.model.scenario import load_scenario

    on_frame = apply_overrides(load_scenario(write_model(shear_building(3), tmp_path, "b3")),
                               {"specimen.model": "spring"})
    assert not on_frame.has_reference
    with pytest.raises(ConfigError, match="touch-off"):
        TrialDriver(HybridLoop(sc), 1, touch_off=True)


@needs_openseespy
def test_the_bilinear_specimen_is_opensees_steel01(table1):
    """Drive both with the same cyclic displacement of growing amplitude: the same force."""
    import openseespy.opensees as ops

    k, fy, b = 2e4, 60.0, 0.1
    sc = apply_overrides(table1, {"specimen.model": "bilinear", "specimen.stiffness_n_per_m": k,
                                  "specimen.yield_force_n": fy, "specimen.post_yield_ratio": b,
                                  "specimen.mass_kg": 0.0, "specimen.damping_n_s_per_m": 0.0})
    sp = make_specimen(sc)
    sp.reset()
    z0 = sp.zp
    t = np.arange(4000) * 0.001
    u = 0.012 * (t / t[-1]) * np.sin(2 * np.pi * 2.0 * t)  # up to 4 times the yield displacement
    ops.wipe()
    ops.uniaxialMaterial("Steel01", 1, fy, k, b)
    ops.testUniaxialMaterial(1)
    ours, theirs = [], []
    for x in u:
        ours.append(sp.step(0.001, z0 + x, 0.0))
        ops.setStrain(float(x))
        theirs.append(ops.getStress())
    ops.wipe()
    assert max(abs(np.array(theirs))) > 1.2 * fy  # it yielded and hardened
    np.testing.assert_allclose(ours, theirs, atol=1e-9 * fy)


def test_the_structural_reference_is_the_linear_ode_for_a_spring_and_converges_for_the_bilinear(table1):
    """The reference of a spring specimen (RK4 sub-steps through the specimen's own force law)
    against SciPy's Radau on the same linear equation of motion, written out here; the bilinear
    one against itself at twice the sub-steps."""
    from scipy.integrate import solve_ivp

    from rthshil.model.reference import reference_solution, structural_reference
    from rthshil.model.substructure import base_motion

    sc = spring(table1, stiffness_n_per_m=2e4, damping_n_s_per_m=30.0, mass_kg=0.5)
    ref = reference_solution(sc)
    num, s, g = sc.numerical, sc.specimen, sc.g
    zex0, half_a = base_motion(sc).zex0, 0.5 * sc.excitation.amplitude_m
    w = 2 * math.pi * sc.excitation.frequency_hz

    def rhs(t, y):
        z, v = y
        zex, zexd = zex0 - half_a * (1 - math.cos(w * t)), -half_a * w * math.sin(w * t)
        f_num = num.stiffness_n_per_m * (zex - z - num.rest_length_m) + num.damping_n_s_per_m * (zexd - v)
        a = (f_num - num.mass_kg * g - s.stiffness_n_per_m * (z - sc.z0) - s.damping_n_s_per_m * v
             - s.mass_kg * g) / (num.mass_kg + s.mass_kg)
        return [v, a]

    sol = solve_ivp(rhs, (0, ref.t[-1]), [sc.z0, 0.0], method="Radau", t_eval=ref.t, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(ref.z, sol.y[0], atol=1e-9)
    assert ref.summary()["contact_start_s"] != ref.summary()["contact_start_s"]  # NaN: no contact
    bl = apply_overrides(table1, {"specimen.model": "bilinear", "specimen.yield_force_n": 2.0})
    a, b = structural_reference(bl, 16), structural_reference(bl, 32)
    assert np.max(np.abs(a.z - b.z)) < 1e-10 and np.max(np.abs(a.force)) > 2.0 * 1.0  # it yields and holds
