"""The fully emulated loopback and the latency benchmark (real UDP on 127.0.0.1, virtual CAN)."""

import asyncio
import json
import threading

import numpy as np
import pytest

from rthshil.cli import main
from rthshil.lab.latency import phase_delay
from rthshil.lab.loopback import run_loopback
from rthshil.model.period import CommandPeriod
from rthshil.model.scenario import load_scenario
from rthshil.rsi.listener import Listener
from rthshil.studies.virtual import VirtualExperiment
from rthshil.transfer.settings import TransferSettings

from ..helpers.roomy import ROOMY_HEALTH, roomy_force


class _Threads(Listener):
    """Counts the process's threads once a second while the lab runs."""

    def __init__(self):
        self.seen: set[threading.Thread] = set()

    def on_second(self, status: dict) -> None:
        self.seen |= set(threading.enumerate())


def test_loopback_learns_and_agrees_with_the_virtual_experiment(table1):
    threads, before = _Threads(), set(threading.enumerate())
    res = asyncio.run(run_loopback(table1, TransferSettings(0.01, 0.01, "kr16"), 2, settle_s=0.3, return_s=0.5,
                                   health=ROOMY_HEALTH, monitor=lambda server, emu: threads))
    # the lab is one event loop: no thread for the simulated sensor or for the driver's notifier
    assert threads.seen and not threads.seen - before
    d = res.as_dict()
    assert d["rsi_timeouts"] == 0 and d["fault"] is None
    # a trial the loaded host spoiled (a sensor sample over 50 ms late) is aborted and repeated
    e = [t["e_rms_rel"] for t in d["trials"] if t["learned"]]
    assert len(e) == 2 and e[1] < 0.75 * e[0]
    virtual = VirtualExperiment(table1, TransferSettings(0.01, 0.01, "kr16")).run(1).trials[0].e_rms_rel
    assert abs(e[0] / virtual - 1.0) < 0.25  # same physics; the transport only adds timing
    for key in ("e_max_m", "npc_max_force_n", "npc_energy_j", "late_packets", "reply_latency_p99_us"):
        assert key in d["trials"][0]
    assert {"z_meas_vs_ref_rms_m", "force_vs_ref_rms_n", "simulated_s", "wall_s", "late_packets",
            "latency"} <= set(d)


def test_a_12ms_loopback_keeps_model_time_equal_to_robot_time_and_agrees_with_virtual(table1, tmp_path):
    from rthshil.control.record import COL, read_record
    from rthshil.model.scenario import at_command_period

    rec = tmp_path / "lb12.csv"
    res = asyncio.run(run_loopback(table1, TransferSettings(0.012, 0.012, "ideal"), 1, settle_s=0.2, return_s=0.0, record=str(rec),
                                   period=CommandPeriod(0.012), health=ROOMY_HEALTH))
    d = res.as_dict()
    assert d["fault"] is None and d["server"]["ipoc_step"] == 12 and d["server"]["stream_ipoc_step"] == 12
    trial = [t for t in d["trials"] if t["learned"]][0]
    sc12 = at_command_period(table1, 0.012)
    rows = read_record(rec)
    rows = rows[(rows[:, COL["phase"]] == 1) & (rows[:, COL["trial"]] == 1)]
    robot_time = rows[-1, COL["t_s"]] - rows[0, COL["t_s"]]  # from the robot's IPOC
    assert len(rows) == sc12.trial_cycles + 1 == 335
    assert trial["simulated_s"] == pytest.approx(robot_time, abs=1e-6) == pytest.approx(4.008)
    virtual = VirtualExperiment(sc12, TransferSettings(0.012, 0.012, "ideal")).run(1).trials[0].e_rms_rel
    assert abs(trial["e_rms_rel"] / virtual - 1.0) < 0.25  # same physics; the transport only adds timing


def test_a_loopback_touch_off_on_the_kr_c4_model_finds_the_start_pose_error_and_contact_is_on_time():
    # the same TouchOff the server runs against a real robot: here over RSI to the emulated KR C4
    sc = load_scenario("kist-table2-experiment")  # the specimen 1 mm higher than the PC thinks
    res = asyncio.run(run_loopback(sc, TransferSettings.of(sc), 1, settle_s=0.3, return_s=0.5, touch_off=True,
                                   health=ROOMY_HEALTH, force=roomy_force(sc.static_interface_force_n)))
    d = res.as_dict()
    t = d["touch_off"]
    assert d["fault"] is None and t["status"] == "done"
    assert t["offset_m"] == pytest.approx(-0.001, abs=1e-4)  # over RSI: 4 ms cycles, the sensor's 1 kHz samples
    assert t["max_departure_n"] <= sc.touch_off.max_force_n
    trial = [x for x in d["trials"] if x["learned"]][0]
    assert abs(trial["contact_onset_error_ms"]) <= 12.0  # without the touch-off: +64 ms


def test_phase_delay_resolves_below_one_sample():
    t = np.arange(0, 20, 0.004)
    c = 5 * np.sin(2 * np.pi * 0.7 * t)
    m = 5 * np.sin(2 * np.pi * 0.7 * (t - 0.0317)) + np.random.default_rng(0).normal(0, 0.01, t.size)
    delay, gain = phase_delay(t, c, m, 0.7)
    assert delay == pytest.approx(0.0317, abs=5e-5) and gain == pytest.approx(1.0, abs=1e-3)


def test_bench_latency_against_the_emulator_finds_32_ms(tmp_path):
    out = tmp_path / "lat.json"
    rc = main(["bench", "latency", "--emulate", "--actuator", "ideal", "--pre-delay-ms", "16",
               "--post-delay-ms", "16", "--duration", "5", "--json", str(out)])
    d = json.loads(out.read_text())
    assert rc == 0 and d["verdict"] == "PASS"
    assert abs(d["estimated_delay_ms"] - 32.0) <= 1.0 and d["lost"] == 0
    assert set(d["axes"]) == {"X", "Y", "Z"} and d["packets"] > 1000


def test_bench_latency_fails_when_the_delay_is_not_the_expected_one(tmp_path):
    out = tmp_path / "lat.json"
    rc = main(["bench", "latency", "--emulate", "--pre-delay-ms", "8", "--post-delay-ms", "8",
               "--duration", "4", "--json", str(out)])
    d = json.loads(out.read_text())
    assert rc == 1 and d["verdict"] == "FAIL" and abs(d["estimated_delay_ms"] - 16.0) <= 1.0


def test_a_controller_that_stops_before_the_campaign_ends_is_a_fault():
    """An RSITimeout (a starved host's late replies) ends the run early: a fault, exit 1, not a
    short campaign that looks done."""
    from rthshil.lab.emulated import cut_short

    stopped = {"stop": "KSS29002 ETHERNET1 return error RSITimeout"}
    assert cut_short(True, stopped) is None
    assert "RSITimeout" in cut_short(False, stopped)


def test_a_simulated_sensor_that_does_not_answer_at_the_start_is_a_fault_in_one_line(monkeypatch, tmp_path, capsys):
    """A simulated sensor that cannot answer the driver's identity request (once seen with two
    loopbacks at SCHED_FIFO on 2 cores, when it had a thread of its own): the CLI says so in one
    line and exits 1, no traceback."""
    from ftsensor import SimulatedSensor

    monkeypatch.setattr(SimulatedSensor, "serve_on", lambda self, loop: None)  # it never answers
    out = tmp_path / "run.json"
    code = main(["loopback", "--trials", "1", "--quiet", "--json", str(out)])
    err = capsys.readouterr().err
    assert code == 1
    assert "the simulated force sensor did not answer" in err and "no reply to SERIAL" in err
    assert "Traceback" not in err
