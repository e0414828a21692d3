"""``rthshil bench sensor``: the emulated lab's sensor pair on one loop, its CPU per poll in JSON."""

from __future__ import annotations

import json
import math

from rthshil.cli import main


def test_the_sensor_bench_polls_the_simulated_sensor_and_reports_its_cost(tmp_path, capsys):
    out = tmp_path / "sensor.json"
    assert main(["bench", "sensor", "--duration", "0.5", "--repeat", "2", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["benchmark"] == "sensor" and len(d["runs"]) == 2 and d["faults"] == []
    for run in d["runs"]:
        c = run["counters"]
        # every poll measured was answered or timed out (but the one in flight at either end of the
        # window), none garbled; timing is not judged here
        assert run["polls"] == c["polls"] > 0 and abs(c["replies"] + c["timeouts"] - c["polls"]) <= 1
        assert c["errors"] == 0 and c["replies"] > 0  # (a reply that came after its timeout leaves stray frames)
        assert math.isfinite(run["cpu_us_per_poll"]) and run["cpu_us_per_poll"] > 0
        assert 0 < run["core_share"] and run["latency"]["p50_us"] > 0
        grid = run["poll_interval_ms"]  # the intervals between requests: their spread is the benchmark's
        assert list(grid) == ["p1_ms", "p10_ms", "p50_ms", "p90_ms", "p99_ms", "max_ms"]
        assert 0 < grid["p1_ms"] <= grid["p50_ms"] <= grid["p99_ms"] <= grid["max_ms"]
    assert min(r["cpu_us_per_poll"] for r in d["runs"]) <= d["cpu_us_per_poll_median"] <= max(
        r["cpu_us_per_poll"] for r in d["runs"])
    assert "us of CPU per 1 kHz poll" in capsys.readouterr().err


def test_a_non_positive_duration_is_refused(capsys):
    assert main(["bench", "sensor", "--duration", "0"]) == 2
    assert "--duration" in capsys.readouterr().err


def test_a_sensor_that_never_answers_is_a_fault_in_one_line_and_the_exit_code(monkeypatch, tmp_path, capsys):
    from ftsensor import SimulatedSensor

    monkeypatch.setattr(SimulatedSensor, "serve_on", lambda self, loop: None)  # it never answers
    out = tmp_path / "sensor.json"
    assert main(["bench", "sensor", "--duration", "0.2", "--repeat", "1", "--json", str(out)]) == 1
    err = capsys.readouterr().err
    assert "bench sensor: the simulated sensor did not answer at the start" in err and "Traceback" not in err
    d = json.loads(out.read_text())
    assert d["cpu_us_per_poll_median"] is None and len(d["faults"]) == 1 and d["runs"][0]["polls"] == 0
