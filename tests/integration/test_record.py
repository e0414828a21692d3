"""rthshil.record: one row format; the server's record and the virtual one agree column by column."""

import numpy as np
import pytest

from rthshil.control.record import COL, COLUMNS, RecordWriter, RowRing, read_record, trial_rows
from rthshil.studies.virtual import VirtualExperiment
from rthshil.transfer.settings import TransferSettings

from ..helpers.cellrobot import server_trial as _server_trial


def test_the_server_and_the_virtual_experiment_record_the_same_trial_column_by_column(table1, tmp_path):
    server_rows, task, _ = _server_trial(table1, 0.008)
    virtual = VirtualExperiment(table1, TransferSettings(0.008, 0.008, "ideal"))
    kept = []
    virtual.run(1, on_trial=lambda r, rec: kept.append(trial_rows(rec, r.trial)))
    virtual_rows = kept[0]
    assert task.results[0].completed and len(server_rows) == len(virtual_rows) == table1.trial_cycles + 1
    # both through the CSV writer and back, as a user compares the files
    paths = []
    for name, rows in (("server", server_rows), ("virtual", virtual_rows)):
        w = RecordWriter(tmp_path / f"{name}.csv")
        w.write(rows)
        w.close()
        paths.append(tmp_path / f"{name}.csv")
    a, b = read_record(paths[0]), read_record(paths[1])
    assert (tmp_path / "server.csv").read_text().splitlines()[0] == ",".join(COLUMNS)
    for col in ("trial", "k"):
        assert np.array_equal(a[:, COL[col]], b[:, COL[col]]), col
    t_a = a[:, COL["t_s"]] - a[0, COL["t_s"]]
    assert t_a == pytest.approx(b[:, COL["t_s"]], abs=1e-6)
    # The only difference is the RSI boundary: the reply carries mm with 4 decimals (0.05 um
    # rounding), which the loop carries on; and the CSV's 9 significant digits.
    for col in ("z_m", "zad_m", "z_meas_m"):
        assert np.max(np.abs(a[:, COL[col]] - b[:, COL[col]])) < 1e-7, col
    for col in ("f_meas_n", "f_damping_n"):  # a 0.05 um step on the 1e6 N/m ground is 0.05 N
        assert np.max(np.abs(a[:, COL[col]] - b[:, COL[col]])) < 0.05, col
    assert np.median(np.abs(a[:, COL["f_meas_n"]] - b[:, COL["f_meas_n"]])) < 1e-3
    # cycle 0 has the start force, never NaN, and the last row is a full row
    assert a[0, COL["f_meas_n"]] == pytest.approx(table1.static_interface_force_n, rel=1e-5)
    assert np.all(np.isfinite(a[:, COL["z_m"]:COL["f_damping_n"] + 1]))
    # and the specimen touched the ground in both
    assert a[:, COL["f_meas_n"]].min() < -5 and b[:, COL["f_meas_n"]].min() < -5


def test_a_12ms_cycle_keeps_model_time_equal_to_robot_time_and_matches_virtual_at_12ms(table1):
    from rthshil.model.scenario import at_command_period

    rows, task, _ = _server_trial(table1, 0.012, cycle_s=0.012)
    sc12 = at_command_period(table1, 0.012)
    assert task.scenario.solver.command_every == 12 and task.loop.cycles == sc12.trial_cycles + 1 == 335
    r = task.results[0]
    robot_time = rows[-1, COL["t_s"]] - rows[0, COL["t_s"]]
    assert r.simulated_s == pytest.approx(robot_time, abs=1e-9) == pytest.approx(sc12.trial_duration_s)
    v = VirtualExperiment(sc12, TransferSettings(0.012, 0.012, "ideal")).run(1).trials[0]
    assert r.e_rms_rel == pytest.approx(v.e_rms_rel, rel=1e-4)  # the reply's 4-decimal mm, nothing else


def test_ring_drains_new_rows_and_counts_overruns():
    ring = RowRing(capacity=4, columns=2)
    for i in range(3):
        ring.put((i, 10 * i))
    assert ring.drain()[:, 0].tolist() == [0, 1, 2] and len(ring.drain()) == 0
    for i in range(3, 10):
        ring.put((i, 10 * i))
    assert ring.drain()[:, 0].tolist() == [6, 7, 8, 9] and ring.overruns == 3


def test_trial_rows_use_the_force_of_the_step_ending_at_each_command(table1):
    res = VirtualExperiment(table1, TransferSettings(0.01, 0.01, "ideal")).run(1)
    rec = res.last
    rows = trial_rows(rec, 1)
    every = table1.solver.command_every
    k = 7
    assert rows[k, COL["f_meas_n"]] == rec.force_meas[k * every - 1]
    assert rows[k, COL["f_damping_n"]] == rec.force_damping[k * every - 1]
    assert rows[k, COL["z_m"]] == rec.z_cycle[k] and rows[k, COL["zad_m"]] == rec.z_command[k]
    assert rows[0, COL["f_meas_n"]] == table1.static_interface_force_n and rows[0, COL["f_damping_n"]] == 0.0
