"""The monitor without a browser: the wire, the feed from a server run, the operator's actions,
the HTTP rules, slow pages, replay, and the command line."""

import asyncio
import json
import math
import os
import socket
import stat
import subprocess
import sys

import numpy as np
import pytest

from rthshil.control.record import COL, COLUMNS, FLAG_HELD, FLAG_OPERATOR, FLAG_STOP, RecordWriter
from rthshil.control.trials import TrialDriver
from rthshil.monitor import wire
from rthshil.monitor.app import MonitorApp
from rthshil.monitor.feed import MonitorFeed
from rthshil.monitor.replay import Replay, trials_from_rows
from rthshil.monitor.state import MonitorState
from rthshil.monitor.token import new_token, read_token, same_token, write_token
from rthshil.rsi.rths import RthsTask
from rthshil.rsi.settings import ForceChannel

from ..helpers.cellrobot import CellSensor, server_trial
from ..helpers.records import virtual_record


# -- the wire ------------------------------------------------------------------------------------
def test_every_kind_survives_the_wire():
    rows = np.arange(24, dtype=float).reshape(2, 12)
    rows[1, 5] = np.nan
    m = wire.decode(wire.rows(7, rows))
    assert (m.kind, m.seq) == (wire.ROWS, 7) and np.array_equal(m.body, rows, equal_nan=True)
    counts = np.arange(len(wire.LATENCY_EDGES_US) - 1)
    st = wire.decode(wire.status(8, {"replies": 123, "latency_p99_us": 456.0}, counts)).body
    assert st["replies"] == 123 and st["latency_p99_us"] == 456 and math.isnan(st["datagrams"])
    assert st["latency_counts"] == counts.tolist()
    tr = wire.decode(wire.trial(9, {"trial": 3, "e_rms_rel": 0.0012345678901234}, "link lost")).body
    assert tr["trial"] == 3 and tr["e_rms_rel"] == 0.0012345678901234 and tr["reason"] == "link lost"
    assert wire.decode(wire.event(10, "fault", "Überlast")).body == ("fault", "Überlast")
    me = wire.decode(wire.meta(11, "kist-table1", 0.004, 20, 1001, np.array([0.1, 0.2]), np.array([1.0, 2.0]))).body
    assert me["trial_cycles"] == 1001 and me["z_ref"].tolist() == [0.1, 0.2] and me["scenario"] == "kist-table1"
    ack = wire.decode(wire.ack(12, 5, True, "held")).body
    assert ack == {"request": 5, "accepted": True, "what": "held"}
    act = wire.decode(wire.action(1, "abort", 77, "tok"), wire.MAGIC_CONTROL).body
    assert act == {"action": "abort", "request": 77, "token": "tok"}


@pytest.mark.parametrize("data", [
    b"", b"RTM1", b"XXXX\x01\x00\x00\x00\x01\x00\x00\x00", b"RTM1\x63\x00\x00\x00\x01\x00\x00\x00",
    wire.rows(1, np.zeros((3, 12)))[:-5], wire.meta(1, "x", 0.004, 1, 1, np.zeros(4), np.zeros(4))[:-8],
    wire.status(1, {}, np.zeros(5)), wire.event(1, "info", "x")[:-1] + b"\xff", b"RTM1" + b"\x01" * 70_000,
])
def test_a_datagram_that_is_not_the_wire_is_a_wire_error(data):
    with pytest.raises(wire.WireError):
        wire.decode(data)


def test_random_bytes_never_raise_anything_but_a_wire_error():
    rng = np.random.default_rng(3)
    refused = decoded = 0
    for _ in range(3000):  # any other exception fails the test
        kind = int(rng.integers(0, 9))
        data = wire.header(wire.MAGIC_FEED, kind, 1) + rng.bytes(int(rng.integers(0, 200)))
        try:
            wire.decode(data)
            decoded += 1
        except wire.WireError:
            refused += 1
    assert refused + decoded == 3000 and refused > 2500  # garbage under a valid header is refused, not read


def test_the_latency_histogram_bins_sum_to_the_replies():
    counts = np.zeros(100_000, dtype=int)
    counts[[10, 49, 50, 999, 1000, 5000, 99_999]] = [1, 2, 3, 4, 5, 6, 7]
    bins = wire.latency_bins(counts)
    assert len(bins) == len(wire.LATENCY_EDGES_US) - 1 and bins.sum() == counts.sum()
    assert bins[0] == 3 and bins[1] == 3 and bins[-1] == 7


# -- the token -----------------------------------------------------------------------------------
def test_the_token_file_is_readable_by_its_user_only(tmp_path):
    token = new_token()
    path = write_token(token, tmp_path / "t" / "run.token")
    assert read_token(path) == token and len(token) >= 32
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    assert same_token(token, token) and not same_token("", token) and not same_token(None, token)
    assert not same_token(token[:-1] + ("A" if token[-1] != "A" else "B"), token)


# -- the feed of a server run --------------------------------------------------------------------
class _Monitor:
    """The monitor's end of the feed, read by the test: a real UDP socket pair on 127.0.0.1."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.setblocking(False)
        self.state = MonitorState()
        self.acks = []

    def read(self):
        while True:
            try:
                msg = self.state.datagram(self.sock.recv(1 << 16))
            except BlockingIOError:
                return
            if msg is not None and msg.kind == wire.ACK:
                self.acks.append(msg.body)


def _feed_run(table1, token, actions=None, trials=2, every=12, raw=None):
    """A deterministic rths run through the real server with a feed drained every ``every``
    cycles; ``actions``: {k: (action, token)} sent from the monitor's socket before cycle k."""
    mon = _Monitor()
    rt = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rt.bind(("127.0.0.1", 0))
    mon.sock.connect(rt.getsockname())
    ref = (np.linspace(0.1, 0.09, table1.trial_cycles + 1), np.linspace(-30, 0, table1.trial_cycles + 1))
    feed_box, rows_seen = {}, []

    def hook(k, server):
        if "feed" not in feed_box:
            feed_box["feed"] = MonitorFeed(server, rt, mon.sock.getsockname(), token, ref, table1.name,
                                           clock=lambda: k * 0.004)
        feed = feed_box["feed"]
        for a, tok in (actions or {}).get(k, []):
            mon.sock.send(wire.action(k, a, k, tok))
        for data in (raw or {}).get(k, []):
            mon.sock.send(data)
        if k % every == 0 or k == -1:
            rows = server.ring.drain()
            rows_seen.append(rows)
            feed.on_rows(rows)
            feed.on_tick()
            if k % 250 == 0:
                feed.on_second(server.summary())
            mon.read()

    _, task, server = server_trial(table1, 0.008, trials=trials, hook=hook)
    feed = feed_box["feed"]
    feed.stop()
    mon.read()
    return mon, task, server, feed, np.vstack(rows_seen)


def test_the_monitor_gets_every_row_and_trial_of_a_server_run_exactly(table1):
    token = new_token()
    mon, task, server, feed, rows = _feed_run(table1, token)
    st = mon.state
    assert feed.dropped == 0 and st.feed["lost"] == 0 and st.feed["malformed"] == 0
    assert st.rows_received == len(rows) == server.counters.replies
    # the trials are the task's own figures, bit for bit
    assert [t["e_rms_rel"] for t in st.trials] == [r.e_rms_rel for r in task.results]
    assert [t["npc_energy_j"] for t in st.trials] == [r.npc_energy_j for r in task.results]
    assert [t["learned"] for t in st.trials] == [True, True]
    # the status at the end is the server's summary
    summary = server.summary()
    assert st.status["replies"] == summary["replies"]
    assert st.status["latency_p99_us"] == summary["latency"]["p99_us"]
    assert sum(st.status["latency_counts"]) == summary["replies"]
    assert st.ended and st.meta["scenario"] == table1.name and st.meta["trial_cycles"] == table1.trial_cycles + 1
    # the page's columns: e_track and F'ad derived from the row, the reference at cycle k
    snap = st.snapshot()
    cols = snap["rows"]["cols"]
    i = next(j for j, (p, k) in enumerate(zip(cols["phase"], cols["k"])) if p == 1 and k == 100)
    assert cols["e"][i] == pytest.approx(cols["z"][i] - cols["zm"][i], abs=1e-15)
    assert cols["fad"][i] == pytest.approx(cols["f"][i] + cols["fd"][i], abs=1e-12)
    assert cols["zref"][i] == pytest.approx(np.linspace(0.1, 0.09, table1.trial_cycles + 1)[100])
    json.dumps(snap, allow_nan=False)  # the page's JSON has no NaN


def test_actions_need_the_token_and_take_effect_at_the_next_row(table1):
    token = new_token()
    n = table1.trial_cycles + 1
    actions = {120: [("hold", "wrong-token"), ("hold", token)], n + 120: [("release", token)],
               n + 480: [("abort", token)], 2 * n + 300: [("stop", token)]}
    mon, task, server, feed, rows = _feed_run(table1, token, actions, trials=3)
    assert feed.rejected == {"bad token": 1}
    refused = [a for a in mon.acks if not a["accepted"]]
    assert refused and refused[0]["what"] == "refused: wrong token"
    done = [e["action"] for e in server.operator_actions]
    assert done == ["hold", "release", "abort", "stop"]
    flags = rows[:, COL["flags"]].astype(int)
    marked = np.flatnonzero(flags & FLAG_OPERATOR)
    assert len(marked) == 4
    # held: the trial running ends, the next waits at the start pose (settle) until released
    held = flags & FLAG_HELD != 0
    assert held.any() and set(rows[held, COL["phase"]].astype(int)) <= {0, 1, 2}
    first_held_settle = np.flatnonzero(held & (rows[:, COL["phase"]] == 0))
    assert len(first_held_settle) > 50  # it waited
    # the aborted trial is not learned from and is run again
    aborted = [r for r in task.results if r.reason == "aborted by the operator"]
    assert len(aborted) == 1 and aborted[0].repeated and not aborted[0].learned
    # Stop in every reply after the stop, and the run's fault says who stopped it
    stop_row = marked[-1]
    assert np.all(flags[stop_row:] & FLAG_STOP)
    assert server.any_fault == "stopped by the operator (monitor)"
    stopped = task.results[-1]  # the trial the stop cut short is closed, not learned from
    assert stopped.reason == "stopped by the operator" and not stopped.learned and not stopped.completed
    assert any(e["kind"] == "fault" and "operator" in e["text"] for e in mon.state.events)


def test_hostile_control_datagrams_are_counted_and_change_nothing(table1):
    token = new_token()
    junk = [b"", b"\x00" * 3, b"RTC1" + b"\xff" * 40, wire.rows(1, np.zeros((2, 12))).replace(b"RTM1", b"RTC1"),
            wire.action(1, "stop", 1, token)[:13], b"RTC1\x07\x00\x00\x00" + b"\x09" * 65_000]
    mon, task, server, feed, rows = _feed_run(table1, token, raw={60: junk * 3}, trials=1)
    assert sum(feed.rejected.values()) >= len(junk)  # 8 a tick at most: the rest in the next ticks
    assert server.operator_actions == []
    assert task.results[0].completed and task.results[0].learned and server.any_fault is None


def _run_feeding(table1, rt, monitor_addr):
    """One deterministic trial with a feed on ``rt`` to ``monitor_addr``, drained every 12 cycles."""
    seen = {}

    def hook(k, server):
        feed = seen.setdefault("feed", MonitorFeed(server, rt, monitor_addr, "t", None, "x"))
        if k % 12 == 0:
            feed.on_rows(server.ring.drain())
            feed.on_tick()

    _, task, _ = server_trial(table1, 0.008, trials=1, hook=hook)
    seen["feed"].stop()
    return task, seen["feed"]


def test_a_stalled_monitor_costs_the_run_nothing_but_dropped_datagrams(table1):
    rt = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rt.bind(("127.0.0.1", 0))
    rt.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4096)
    stalled = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # alive, never reads
    stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    stalled.bind(("127.0.0.1", 0))
    task, feed = _run_feeding(table1, rt, stalled.getsockname())
    stalled.setblocking(False)
    received = 0
    while True:
        try:
            stalled.recv(1 << 16)
            received += 1
        except BlockingIOError:
            break
    stalled.close()
    # the feed never waited: every datagram left it (or was counted dropped), the kernel threw
    # away what the stalled monitor's full buffer could not hold, and the run was the run
    assert task.results[0].completed and task.results[0].learned
    assert feed.sent + feed.dropped == feed.seq and received < feed.seq


def test_the_hold_keeps_the_driver_in_settle_until_released(table1):
    from rthshil.control.hybrid import HybridLoop

    d = TrialDriver(HybridLoop(table1), trials=2, settle_cycles=3)
    d.held = True
    for _ in range(50):
        d.cycle(0.1)
    assert d.phase == "settle" and d.trial == 0
    d.held = False
    for _ in range(4):
        d.cycle(0.1)
    assert d.phase == "trial" and d.trial == 1


def test_a_feed_without_a_monitor_counts_drops_and_never_raises(table1):
    rt = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rt.bind(("127.0.0.1", 0))
    gone = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gone.bind(("127.0.0.1", 0))
    addr = gone.getsockname()
    gone.close()  # nobody listens there: ICMP port unreachable, ECONNREFUSED on the next send
    task, feed = _run_feeding(table1, rt, addr)
    assert task.results[0].completed and feed.sent + feed.dropped == feed.seq and feed.dropped > 0


# -- the HTTP rules --------------------------------------------------------------------------------
async def _http(port, raw: bytes, read=True) -> tuple[int, bytes]:
    r, w = await asyncio.open_connection("127.0.0.1", port)
    w.write(raw)
    await w.drain()
    data = await asyncio.wait_for(r.read(), 10) if read else b""
    w.close()
    status = int(data.split(b" ", 2)[1]) if data else 0
    return status, data


def _req(method, path, port, body=b"", headers=()):
    head = [f"{method} {path} HTTP/1.1", f"Host: 127.0.0.1:{port}"] + list(headers)
    if body or method == "POST":
        head.append(f"Content-Length: {len(body)}")
    return ("\r\n".join(head) + "\r\n\r\n").encode() + body


async def test_the_http_server_refuses_and_counts_what_it_must():
    token = new_token()
    fake_rt = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    fake_rt.bind(("127.0.0.1", 0))
    app = MonitorApp("127.0.0.1", 0, token, fake_rt.getsockname())
    port = await app.start()
    try:
        assert (await _http(port, _req("GET", "/", port)))[0] == 200
        st, body = await _http(port, _req("GET", "/static/uPlot.iife.min.js", port))
        assert st == 200 and b"uPlot" in body
        assert (await _http(port, _req("GET", "/api/state", port)))[0] == 200
        cases = [
            (_req("GET", "/nope", port), 404, "not_found"),
            (_req("DELETE", "/api/state", port), 405, "method"),
            (_req("GET", "/", port).replace(f"127.0.0.1:{port}".encode(), b"evil.example:80"), 421, "foreign_host"),
            (_req("POST", "/api/action", port, b'{"action":"stop","token":"' + token.encode() + b'"}',
                  ["Origin: http://evil.example"]), 403, "foreign_origin"),
            (_req("POST", "/api/action", port, b'{"action":"stop"}'), 403, "bad_token"),
            (_req("POST", "/api/action", port, b'{"action":"stop","token":"nope"}'), 403, "bad_token"),
            (_req("POST", "/api/action", port, b'{"action":"explode","token":"x"}'), 400, "bad_action"),
            (_req("POST", "/api/action", port, b"[1,2]"), 400, "bad_json"),
            (_req("POST", "/api/action", port, b"x" * 5000), 413, "oversize_body"),
            (b"GET / HTTP/1.1\r\nHost: x\r\nX: " + b"a" * 9000 + b"\r\n\r\n", 431, "oversize_head"),
            (b"BLAH\r\n\r\n", 400, "bad_request"),
            (b"POST /api/action HTTP/1.1\r\nHost: 127.0.0.1:%d\r\n\r\n" % port, 411, "no_length"),
        ]
        for raw, want, _ in cases:
            got, body = await _http(port, raw)
            assert got == want, (raw[:60], body[:200])
        rejected = app.health()["http_rejected"]
        for _, _, reason in cases:
            assert rejected.get(reason, 0) >= 1, reason
        assert rejected["bad_token"] == 2
        # a valid token is forwarded to the real-time process as an ACTION datagram
        fake_rt.settimeout(5)
        task = asyncio.create_task(_http(port, _req("POST", "/api/action", port,
                                                    json.dumps({"action": "hold", "token": token}).encode())))
        data, addr = await asyncio.get_running_loop().run_in_executor(None, fake_rt.recvfrom, 65536)
        msg = wire.decode(data, wire.MAGIC_CONTROL)
        assert msg.body["action"] == "hold" and msg.body["token"] == token
        fake_rt.sendto(wire.ack(1, msg.body["request"], True, "held"), addr)
        st, body = await task
        assert st == 200 and json.loads(body.split(b"\r\n\r\n", 1)[1])["what"] == "held"
    finally:
        await app.close()
        fake_rt.close()


async def test_a_stalled_page_loses_frames_and_holds_up_nothing(monkeypatch):
    import rthshil.monitor.app as app_mod

    monkeypatch.setattr(app_mod, "CLIENT_QUEUE", 5)
    app = MonitorApp("127.0.0.1", 0, None, None)
    port = await app.start()
    try:
        r, w = await asyncio.open_connection("127.0.0.1", port)
        w.transport.get_extra_info("socket").setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        w.write(_req("GET", "/events", port))
        await w.drain()
        for _ in range(500):
            await asyncio.sleep(0.01)
            if app.clients:
                break
        assert app.clients
        # the page never reads: big frames pile up in its queue and are dropped, counted
        rows = np.random.default_rng(1).normal(size=(wire.MAX_ROWS, len(COLUMNS)))
        for i in range(60):
            app.state.add_rows(rows)
            await asyncio.sleep(app_mod.TICK_S)
        assert app.frames_dropped > 0
        # the monitor still answers everyone else at once
        st, _ = await asyncio.wait_for(_http(port, _req("GET", "/api/health", port)), 5)
        assert st == 200
        w.close()
    finally:
        await app.close()


# -- replay --------------------------------------------------------------------------------------
def test_replay_rebuilds_the_trials_from_the_record(table1, tmp_path):
    path, results = virtual_record(table1, tmp_path)
    rep = Replay(str(path))
    got = [t["e_rms_rel"] for t in rep.state.trials]
    assert got == pytest.approx([r.e_rms_rel for r in results], rel=1e-6)  # the CSV's 9 digits
    t0, t1 = rep.span
    w = rep.window(t0 + 2.0, 1.0)
    assert all(t0 + 1.0 - 1e-9 <= t <= t0 + 2.0 + 0.004 for t in w["cols"]["t"]) and 240 <= w["total"] <= 260
    with pytest.raises(ValueError):
        rep.window(float("nan"), 1.0)
    snap = rep.snapshot()
    assert snap["replay"]["t_min"] == t0 and snap["mode"] == "replay"
    json.dumps(snap, allow_nan=False)


def test_replay_marks_a_repeated_trial_and_takes_the_run_json_when_given(tmp_path):
    rows = np.zeros((30, len(COLUMNS)))
    rows[:, COL["t_s"]] = np.arange(30) * 0.004
    rows[:, COL["phase"]] = [1] * 10 + [2] * 5 + [1] * 10 + [3] * 5
    rows[:, COL["trial"]] = [1] * 15 + [1] * 10 + [1] * 5
    rows[:, COL["z_m"]] = 0.1
    rows[:, COL["z_meas_m"]] = 0.099
    trials = trials_from_rows(rows)
    assert [(t["trial"], t["repeated"]) for t in trials] == [(1, True), (1, False)]
    assert trials[1]["e_rms_rel"] == pytest.approx(0.001 / 0.1)
    w = RecordWriter(tmp_path / "r.csv")
    w.write(rows)
    w.close()
    (tmp_path / "run.json").write_text(json.dumps({"trials": [{"trial": 1, "e_rms_rel": 0.5, "npc_energy_j": 0.25}]}))
    rep = Replay(str(tmp_path / "r.csv"), str(tmp_path / "run.json"))
    assert rep.state.trials[0]["npc_energy_j"] == 0.25


def test_replay_of_something_else_is_a_clear_error(tmp_path):
    from rthshil.base.config import ConfigError

    (tmp_path / "x.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ConfigError, match="not an rthshil record"):
        Replay(str(tmp_path / "x.csv"))
    with pytest.raises(ConfigError, match="not a readable record"):
        Replay(str(tmp_path / "missing.csv"))


# -- the command line ------------------------------------------------------------------------------
@pytest.mark.parametrize("argv, message", [
    (["monitor"], "give --replay"),
    (["monitor", "--replay", __file__, "--listen", "0.0.0.0:0"], "--allow-remote"),
    (["loopback", "--trials", "1", "--monitor", "10.1.2.3:8080"], "--monitor-allow-remote"),
    (["loopback", "--trials", "1", "--monitor", "127.0.0.1:8080", "--monitor-linger-s", "-1"], "linger"),
    (["monitor", "--server", "127.0.0.1:5", "--token-file", "/nonexistent/t"], "token-file"),
])
def test_monitor_options_are_checked_before_anything_starts(argv, message):
    p = subprocess.run([sys.executable, "-m", "rthshil", *argv], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and message in p.stderr and "Traceback" not in p.stderr, p.stderr


def test_the_task_without_trials_refuses_abort_and_hold(table1):
    from rthshil.rsi.tasks import HoldTask

    _, _, server = server_trial(table1, 0.008, task=HoldTask(0.1))
    assert server.operator("abort") == (False, "the hold task has no trials to abort")
    assert server.operator("explode")[0] is False
    assert server.operator("stop")[0] and server.stop
    assert [a["accepted"] for a in server.operator_actions] == [False, False, True]


def test_rths_task_abort_outside_a_trial_says_so(table1):
    task = RthsTask(table1, CellSensor(None), trials=1, force=ForceChannel())
    ok, what = task.operator_abort()
    assert not ok and what.startswith("no trial running")
    ok, what = task.operator_hold(True)
    assert ok and "held" in what and task.driver.held


def test_the_monitor_process_steps_aside_from_a_real_time_parent():
    # as root (CI here) the parent really is SCHED_FIFO; where that is not permitted the child
    # still checks the niceness and the CPUs, and says that it ran without the policy to undo
    code = ("import os, json\n"
            "try:\n"
            "    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))\n"
            "    fifo = True\n"
            "except PermissionError:\n"
            "    fifo = False\n"
            "from rthshil.monitor.process import step_aside\n"
            "r = step_aside('0', 10)\n"
            "print(json.dumps([fifo, os.sched_getscheduler(0) == os.SCHED_OTHER, os.nice(0),"
            " sorted(os.sched_getaffinity(0)), r]))\n")
    fifo, other, nice, cpus, report = json.loads(
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60).stdout)
    assert other and nice == 10
    if fifo:
        assert report["sched"].startswith("SCHED_OTHER")
    if (os.cpu_count() or 1) > 1:
        assert 0 not in cpus


def test_monitor_replay_serves_the_record_until_terminated(table1, tmp_path):
    import signal
    import urllib.request

    path, results = virtual_record(table1, tmp_path, trials=2)
    p = subprocess.Popen([sys.executable, "-m", "rthshil", "monitor", "--replay", str(path), "--listen", "127.0.0.1:0"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = p.stdout.readline()
        assert line.startswith("rthshil-monitor ready"), p.stderr.read()
        port = int(line.split("http=")[1].split()[0])
        state = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/api/state", timeout=10).read())
        assert state["mode"] == "replay" and len(state["trials"]) == 2
        t1 = state["replay"]["t_max"]
        w = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/api/window?t={t1}&span=1", timeout=10).read())
        assert 240 <= w["total"] <= 260
        req = urllib.request.Request(f"http://127.0.0.1:{port}/api/action", method="POST",
                                     data=b'{"action":"stop","token":"x"}', headers={"Content-Type": "application/json"})
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(req, timeout=10)
        assert e.value.code == 409  # a replay has no robot
    finally:
        p.send_signal(signal.SIGTERM)
        assert p.wait(20) == 0


def test_a_multi_axis_run_reaches_the_page_by_axis():
    from rthshil.control.multirecord import server_columns
    from rthshil.monitor.state import MonitorState

    state = MonitorState()
    state.apply(wire.decode(wire.meta(1, "kist-table1-3d", 0.004, 2, 1001, None, None, ("x", "y", "z"))))
    assert state.meta["axes"] == ["x", "y", "z"]
    cols = server_columns(("x", "y", "z"))
    rows = np.zeros((3, len(cols)))
    rows[:, cols.index("phase")] = 1
    rows[:, cols.index("t_s")] = [0.0, 0.004, 0.008]
    rows[:, cols.index("y_m")] = [0.001, 0.002, 0.003]
    rows[:, cols.index("y_meas_m")] = [0.0005, 0.0015, 0.0025]
    rows[:, cols.index("fz_meas_n")] = 3.74
    for i in range(0, 3, wire.rows_per_datagram(len(cols))):
        state.apply(wire.decode(wire.rows(2 + i, rows[i:])))
    (name, doc), = [u for u in state.take_updates() if u[0] == "rows"]
    page = doc["cols"]
    assert page["z.y"] == [0.001, 0.002, 0.003] and page["e.y"] == pytest.approx([0.0005] * 3)
    assert page["f.z"] == [3.74] * 3 and "z" not in page
    # a one-axis row (12 columns) in a multi-axis run is malformed, counted, not shown
    state.apply(wire.decode(wire.rows(9, np.zeros((1, 12)))))
    assert state.feed["malformed"] == 1 and state.rows_received == 3
    assert wire.rows_per_datagram(len(cols)) * len(cols) * 8 <= wire.MAX_DATAGRAM
