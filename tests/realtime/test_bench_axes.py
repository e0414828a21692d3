"""``rthshil bench rsi --axes 6``: two real servers, one axis and six, answered alternately."""

import json

import pytest

from rthshil.cli import main


def test_the_six_axis_bench_answers_both_lanes_and_reports_the_ratio(tmp_path):
    """A short run (timing is the benchmark's, not this test's): both servers answer every
    datagram and the ratio is the servers' p99s divided; no real-time setting unless asked."""
    out = tmp_path / "axes.json"
    assert main(["bench", "rsi", "--axes", "6", "--datagrams", "150", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    server = d["server_measured"]
    assert d["faults"] == {"one": None, "six": None}
    assert min(d["replies"].values()) >= 150  # each lane's datagrams (and the readiness probes) answered
    assert d["p99_ratio_six_to_one"] == server["six"]["p99_us"] / server["one"]["p99_us"]
    assert d["pass"] == (d["p99_ratio_six_to_one"] <= 1.2)
    assert d["server_realtime"] == {"one": {}, "six": {}} and d["client_realtime"] is None
    # the one-axis task integrates at its datagram; the six-axis one says what its work ahead came to
    assert d["steps_ahead"]["one"] is None and set(d["steps_ahead"]["six"]) == {"taken", "partly", "redone", "undone"}


class _Started(Exception):
    pass


def test_the_six_axis_bench_asks_both_servers_for_the_realtime_priority(monkeypatch, tmp_path):
    """--realtime-priority N reaches both server processes' command lines (not run here: a test
    must not put processes at SCHED_FIFO on a shared machine)."""
    import rthshil.bench.rsiaxes as bench

    started: list[list[str]] = []

    def popen(args, **kwargs):
        started.append(list(args))
        if len(started) == 2:
            raise _Started
        return type("P", (), {"poll": lambda self: 0, "kill": lambda self: None})()

    monkeypatch.setattr(bench.subprocess, "Popen", popen)
    with pytest.raises(_Started):
        bench.run(100, 6, priority=80)
    assert [a[-1] for a in started] == ["80", "80"]
    assert started[0][3] == "kist-table1" and started[1][3].endswith("six.toml")  # one lane each


def test_a_multi_axis_loopback_applies_its_realtime_priority_before_it_runs(monkeypatch):
    """``rthshil loopback --scenario kist-table1-3d --realtime-priority N`` takes the option (it
    was ignored on several axes): the priority is applied before the lab starts (not applied
    here, for the same reason as above)."""
    import rthshil.cli.multiaxis as cli

    asked = []

    def apply(args):
        asked.append(args.realtime_priority)
        raise _Started

    monkeypatch.setattr(cli, "apply_realtime", apply)
    with pytest.raises(_Started):
        main(["loopback", "--scenario", "kist-table1-3d", "--trials", "1", "--realtime-priority", "50"])
    assert asked == [50]
