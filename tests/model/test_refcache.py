"""The reference cache: computed once per scenario, keyed by everything it depends on."""

import numpy as np
import pytest

import rthshil.model.multireference as multireference
import rthshil.model.refcache as refcache
from rthshil.model.matrix_files import write_model
from rthshil.model.overrides import apply_overrides
from rthshil.model.scenario import load_scenario
from rthshil.model.shear_building import shear_building


def count_solves(monkeypatch, tmp_path, module, name: str) -> list[str]:
    """A fresh cache folder, and the names of the scenarios ``module.name`` solves from now on."""
    monkeypatch.setenv("RTHSHIL_CACHE_DIR", str(tmp_path / "cache"))
    calls = []
    real = getattr(module, name)

    def counting(*a, **k):
        calls.append(a[0].name)
        return real(*a, **k)

    monkeypatch.setattr(module, name, counting)
    return calls


@pytest.fixture()
def counted(monkeypatch, tmp_path):
    return count_solves(monkeypatch, tmp_path, refcache, "reference_solution")


def test_the_second_call_reads_the_first_ones_arrays(table1, counted):
    a = refcache.cached_reference(table1)
    b = refcache.cached_reference(table1)
    assert len(counted) == 1
    for f in refcache.FIELDS:
        assert np.array_equal(getattr(a, f), getattr(b, f))


def test_any_change_of_the_scenario_or_its_files_is_another_reference(table1, counted, tmp_path):
    refcache.cached_reference(table1)
    refcache.cached_reference(apply_overrides(table1, {"specimen.gap_m": 0.014}))
    refcache.cached_reference(table1, rtol=1e-9)
    assert len(counted) == 3
    path = write_model(shear_building(3), tmp_path / "m", "three")
    sc = load_scenario(path)
    refcache.cached_reference(sc)
    refcache.cached_reference(sc)
    assert len(counted) == 4
    np.save(tmp_path / "m" / "constant_force.npy", shear_building(3, storey_mass_kg=9.0).constant_force)
    refcache.cached_reference(load_scenario(path))  # same scenario fields, other file contents
    assert len(counted) == 5


def test_a_broken_cache_file_is_computed_again(table1, counted):
    refcache.cached_reference(table1)
    key = refcache.reference_key(table1, "LSODA", 1e-8, 1e-10)
    path = refcache.cache_dir() / f"{key}.npz"
    path.write_bytes(b"not a numpy archive")
    ref = refcache.cached_reference(table1)
    assert len(counted) == 2 and len(ref.z) == table1.trial_steps + 1
    assert refcache.cached_reference(table1) is not None and len(counted) == 2  # rewritten whole


def test_off_and_an_unwritable_folder_just_compute(table1, counted, monkeypatch, tmp_path):
    monkeypatch.setenv("RTHSHIL_CACHE_DIR", "off")
    refcache.cached_reference(table1)
    refcache.cached_reference(table1)
    assert len(counted) == 2
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setenv("RTHSHIL_CACHE_DIR", str(blocker / "sub"))  # a folder inside a file: cannot be made
    assert refcache.cached_reference(table1) is not None and len(counted) == 3


@pytest.fixture()
def counted_multi(monkeypatch, tmp_path):
    return count_solves(monkeypatch, tmp_path, multireference, "multi_axis_reference")


def short_3d():
    from rthshil.model.multiscenario import load_multi_axis_scenario

    return apply_overrides(load_multi_axis_scenario("kist-table1-3d"), {"excitation.frequency_hz": 2.5})  # 0.4 s


def test_a_multi_axis_reference_is_solved_once_and_read_back_bit_for_bit(counted_multi):
    sc = short_3d()
    solved = refcache.cached_multi_axis_reference(sc, cycles=80)
    read = refcache.cached_multi_axis_reference(sc, cycles=80)
    assert len(counted_multi) == 1
    direct = multireference.multi_axis_reference(sc, cycles=80)
    for f in ("t", "z", "force"):
        assert np.array_equal(getattr(read, f), getattr(direct, f)) and np.array_equal(getattr(solved, f),
                                                                                        getattr(direct, f))
    assert read.axes == direct.axes == ("x", "y", "z")


def test_a_multi_axis_reference_is_another_when_its_model_changes_not_when_a_controller_does(counted_multi):
    sc = short_3d()
    refcache.cached_multi_axis_reference(sc, cycles=60)
    refcache.cached_multi_axis_reference(apply_overrides(sc, {"ilc.lp": 0.3, "npc.gd_kg_per_s": 50.0}), cycles=60)
    assert len(counted_multi) == 1  # the controllers do not move the monolithic model
    refcache.cached_multi_axis_reference(sc, cycles=70)
    refcache.cached_multi_axis_reference(apply_overrides(sc, {"specimen.contact.gap_m": 0.014}), cycles=60)
    refcache.cached_multi_axis_reference(apply_overrides(sc, {"numerical.mass_kg": 12.0}), cycles=60)
    assert len(counted_multi) == 4


def test_a_ground_motion_file_with_other_contents_is_another_multi_axis_reference(counted_multi, tmp_path):
    from rthshil.model.multiscenario import load_multi_axis_scenario

    t = np.arange(0.0, 0.6, 0.01)
    path = tmp_path / "quake.csv"
    np.savetxt(path, np.column_stack([t, 0.5 * np.sin(2 * np.pi * 2.0 * t)]), delimiter=",", header="t,acc")
    sc = apply_overrides(load_multi_axis_scenario("marths-elcentro"),
                         {"excitation.record": str(path), "excitation.duration_s": 0.5})
    first = refcache.cached_multi_axis_reference(sc)
    refcache.cached_multi_axis_reference(sc)
    assert len(counted_multi) == 1
    np.savetxt(path, np.column_stack([t, 0.8 * np.sin(2 * np.pi * 2.0 * t)]), delimiter=",", header="t,acc")
    again = refcache.cached_multi_axis_reference(sc)  # the same scenario fields, another record
    assert len(counted_multi) == 2
    assert np.max(np.abs(again.z[:, 0])) > 1.3 * np.max(np.abs(first.z[:, 0]))
