"""``rthshil bench rsi --axes 6``: two real servers, one axis and six, answered alternately."""

import json

from rthshil.cli import main


def test_the_six_axis_bench_answers_both_lanes_and_reports_the_ratio_and_the_realtime_setting(tmp_path):
    """A short run (timing is the benchmark's, not this test's): both servers answer every
    datagram, the ratio is the servers' p99s divided, and --realtime-priority reaches both
    servers and the client (applied, or why not)."""
    out = tmp_path / "axes.json"
    assert main(["bench", "rsi", "--axes", "6", "--datagrams", "150", "--realtime-priority", "1",
                 "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    server = d["server_measured"]
    assert d["faults"] == {"one": None, "six": None}
    assert min(d["replies"].values()) >= 150  # each lane's datagrams (and the readiness probes) answered
    assert d["p99_ratio_six_to_one"] == server["six"]["p99_us"] / server["one"]["p99_us"]
    assert d["pass"] == (d["p99_ratio_six_to_one"] <= 1.2)
    assert all("sched_fifo" in d["server_realtime"][lane] for lane in ("one", "six"))
    assert "client_realtime" in d
