"""The multi-axis experiment over RSI: kist-table1-3d through the server, the emulated KR16 moving
its flange in x, y and z, the simulated six-axis sensor on CAN; against the virtual run of the
same core and robot model."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from rthshil.control.multirecord import server_columns
from rthshil.lab.loopback import loopback_transfer
from rthshil.lab.multiloopback import run_multi_axis_loopback
from rthshil.model.multiscenario import load_multi_axis_scenario
from rthshil.model.period import DEFAULT_PERIOD
from rthshil.studies.multivirtual import run_multi_axis_campaign


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    sc = load_multi_axis_scenario("kist-table1-3d")
    transfer = loopback_transfer(sc, "kr16", None, None, DEFAULT_PERIOD)
    record = tmp_path_factory.mktemp("multiaxis") / "record.csv"
    loop = asyncio.run(run_multi_axis_loopback(sc, transfer, 3, DEFAULT_PERIOD, str(record)))
    virtual = run_multi_axis_campaign(sc, transfer, 1, with_reference=False)
    return loop, virtual, record


def test_loopback_trial_one_equals_virtual(runs):
    loop, virtual, _ = runs
    first = [t for t in loop.campaign.trials if not t.repeated][0]
    for axis in ("x", "y", "z"):
        assert first.e_rms_rel_axes[axis] == pytest.approx(virtual.trials[0].e_rms_rel_axes[axis], rel=0.01)


def test_every_axis_learns_and_the_others_stay_still(runs):
    loop, _, _ = runs
    trials = [t for t in loop.campaign.trials if not t.repeated]
    assert len(trials) == 3 and all(t.stable for t in trials)
    for axis in ("x", "y", "z"):
        errors = [t.e_rms_rel_axes[axis] for t in trials]
        assert errors[2] < 0.6 * errors[0], (axis, errors)
    still = loop.as_dict()["uncommanded_axes"]
    assert set(still) == {"a_deg", "b_deg", "c_deg"} and max(still.values()) < 0.01
    assert loop.server["clipped"] == 0


def test_the_record_has_every_axis(runs):
    _, _, record = runs
    with open(record) as fh:
        header = fh.readline().strip().split(",")
        rows = np.loadtxt(fh, delimiter=",")
    assert header == server_columns(("x", "y", "z"))
    trial = rows[rows[:, header.index("phase")] == 1]
    for axis in ("x", "y", "z"):
        assert np.all(np.isfinite(trial[:, header.index(f"{axis}_meas_m")]))
    # the lateral axes really moved: the base's 10 mm and 6 mm raised cosines
    assert np.ptp(trial[:, header.index("x_meas_m")]) > 5e-3 and np.ptp(trial[:, header.index("y_meas_m")]) > 3e-3


def test_marths_over_rsi_turns_the_flange_as_virtual_does():
    """The frame's joint in x and b: RKorr X and B to the KR16, the moment from the six-axis sensor
    (rated for the specimen), the turn read back from RIst's orientation."""
    from rthshil.model.overrides import apply_overrides

    sc = apply_overrides(load_multi_axis_scenario("marths-elcentro"),
                         {"excitation.duration_s": 7.0, "ilc.enabled": False})
    transfer = loopback_transfer(sc, "kr16", None, None, DEFAULT_PERIOD)
    loop = asyncio.run(run_multi_axis_loopback(sc, transfer, 1, DEFAULT_PERIOD))
    virtual = run_multi_axis_campaign(sc, transfer, 1, with_reference=False)
    (first,) = [t for t in loop.campaign.trials if not t.repeated]
    assert first.stable
    for axis in ("x", "b"):
        assert first.e_rms_rel_axes[axis] == pytest.approx(virtual.trials[0].e_rms_rel_axes[axis], rel=0.03)
    still = loop.as_dict()["uncommanded_axes"]
    assert set(still) == {"y_mm", "z_mm", "a_deg", "c_deg"}
    assert max(still["y_mm"], still["z_mm"]) < 0.05 and max(still["a_deg"], still["c_deg"]) < 0.01
