"""A virtual run's record, as a server run would have written it (for the monitor's replay)."""

import numpy as np

from rthshil.control.record import COL, RecordWriter, trial_rows
from rthshil.studies.virtual import VirtualExperiment
from rthshil.transfer.settings import TransferSettings


def virtual_record(table1, tmp_path, trials=3):
    """``trials`` virtual trials of ``table1`` written as ``tmp_path/run.csv``; (path, results)."""
    kept, results = [], []
    virtual = VirtualExperiment(table1, TransferSettings(0.008, 0.008, "ideal"))
    t0 = [0.0]

    def keep(r, rec):
        rows = trial_rows(rec, r.trial, t0_s=t0[0])
        t0[0] += rows[-1, COL["t_s"]] - rows[0, COL["t_s"]] + 0.004
        kept.append(rows)
        results.append(r)

    virtual.run(trials, on_trial=keep)
    w = RecordWriter(tmp_path / "run.csv")
    w.write(np.vstack(kept))
    w.close()
    return tmp_path / "run.csv", results
