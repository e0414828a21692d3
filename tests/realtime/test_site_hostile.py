"""The site under an OpenFresco ShadowSite client written here from the protocol (plain sockets and
``struct``, not rthshil's codec), and under hostile clients: each mistake a counted refusal or a
held robot and a clean exit (code 1, one fault in the JSON), never a traceback or a motion past a
limit. The emulated lab runs the ideal actuator here: what is tested is the site, not the robot."""

import math
import socket
import struct
import time

import pytest

from ..helpers.site import SPRING, Site

FAST = ["--actuator", "ideal", "--set", "site.settle_s=0.1", "--set", "site.stiffness_n_per_m=[2e4]",
        "--set", "site.slow.settle_s=0.02", "--set", "site.slow.average_s=0.008", "--wait-s", "20"]
N = 256  # doubles per message


def recv_exactly(sock: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise ConnectionError("closed")
        data += chunk
    return data


def message(*values: float, order: str = "<", size: int = N) -> bytes:
    return struct.pack(f"{order}{size}d", *values, *([0.0] * (size - len(values))))


def setup_ints(n=2, data_size=N) -> bytes:
    return struct.pack("<11i", n, n, n, 0, 1, 0, 0, 0, n, 0, data_size)


def connect(site: Site) -> socket.socket:
    sock = socket.create_connection(("127.0.0.1", site.port), timeout=20)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return sock


@pytest.mark.parametrize("order", ["<", ">"])
def test_an_actor_site_session_from_open_to_die(tmp_path, order):
    """A ShadowSite of one DOF (a spring element) over TCP, in either byte order."""
    site = Site(tmp_path, "--protocol", "actor", "--set", "site.dofs=1", *SPRING, *FAST)
    sock = connect(site)
    sock.sendall(struct.pack(f"{order}i", 1))  # the endianness handshake: echoed
    assert struct.unpack(f"{order}i", recv_exactly(sock, 4)) == (1,)
    sock.sendall(message(1, 7, 3.2, order=order))  # open: tag 7, version 3.2
    assert struct.unpack(f"{order}3d", recv_exactly(sock, 8 * N)[:24]) == (0.0, 7.0, 3.2)
    size = 64
    sock.sendall(message(2, size, order=order))  # setup: 64 doubles from here on
    sock.sendall(struct.pack(f"{order}5i", 1, 1, 1, 0, 1))  # control: disp, vel, accel, time
    sock.sendall(struct.pack(f"{order}5i", 1, 0, 0, 1, 0))  # data acquisition: disp, force
    readings = []
    for i, u in enumerate([0.0, 0.0005, 0.001, 0.002, 0.001]):
        sock.sendall(message(3, u, 0.0, 0.0, 0.01 * i, order=order, size=size))  # setTrialResponse
        sock.sendall(message(6, order=order, size=size))  # getDaqResponse
        disp, force = struct.unpack(f"{order}2d", recv_exactly(sock, 8 * size)[:16])
        readings.append((u, disp, force))
        sock.sendall(message(5, u, order=order, size=size))  # commitState
    sock.sendall(message(12, order=order, size=size))  # getInitialStiff
    assert struct.unpack(f"{order}d", recv_exactly(sock, 8 * size)[:8])[0] == pytest.approx(2e4)
    sock.sendall(message(99, 7, order=order, size=size))  # DIE
    assert struct.unpack(f"{order}2d", recv_exactly(sock, 8 * size)[:16]) == (4.0, 7.0)
    sock.close()
    code, summary = site.finish()
    assert code == 0 and summary["fault"] is None and summary["ended"] == "DIE"
    assert summary["client"]["session"]["byte_order"] == ("little" if order == "<" else "big")
    for u, disp, force in readings:
        assert disp == pytest.approx(u, abs=2e-5)
        assert force == pytest.approx(2e4 * u, abs=0.5)  # the spring's force, zeroed at the start


def generic_session(site: Site) -> socket.socket:
    sock = connect(site)
    sock.sendall(setup_ints())
    return sock


def trial(u2: float) -> bytes:
    return message(3, 0.0, u2, 0.0, 0.0, 0.0, 0.0, 0.01)


def hostile_wrong_setup(site):
    sock = connect(site)
    sock.sendall(setup_ints(n=3))  # an element of 3 DOFs: the site maps 2
    time.sleep(1.0)
    return sock


def hostile_oversize(site):
    sock = connect(site)
    sock.sendall(setup_ints(data_size=10**7))
    time.sleep(1.0)
    return sock


def hostile_truncated(site):
    sock = generic_session(site)
    sock.sendall(trial(0.001)[:1000])  # half a message, then gone
    return sock


def hostile_nan(site):
    sock = generic_session(site)
    sock.sendall(trial(math.nan))
    time.sleep(1.0)
    return sock


def hostile_far(site):
    sock = generic_session(site)
    sock.sendall(trial(10.0))  # 10 m
    time.sleep(1.0)
    return sock


def hostile_vanishes(site):
    sock = generic_session(site)
    sock.sendall(trial(0.002))  # a trial, and gone before its force
    time.sleep(0.3)
    return sock


def hostile_unknown_action(site):
    sock = generic_session(site)
    sock.sendall(message(42))
    time.sleep(1.0)
    return sock


def hostile_silent(site):
    sock = generic_session(site)
    time.sleep(2.0)  # the site gives up after site.silent_after_s = 0.5
    return sock


CASES = {
    "wrong set-up": (hostile_wrong_setup, [], "3 DOFs"),
    "oversize": (hostile_oversize, [], "oversize"),
    "truncated": (hostile_truncated, [], "into a message"),
    "NaN": (hostile_nan, [], "non-finite"),
    "10 m": (hostile_far, [], "beyond_limit"),
    "vanishes mid-step": (hostile_vanishes, [], "closed the connection"),
    "unknown action": (hostile_unknown_action, [], "unknown action"),
    "silent": (hostile_silent, ["--set", "site.silent_after_s=0.5"], "said nothing"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_hostile_client_ends_in_a_held_robot_and_a_clean_exit(tmp_path, case):
    act, extra, why = CASES[case]
    site = Site(tmp_path, *SPRING, *FAST, *extra)
    sock = act(site)
    sock.close()
    code, summary = site.finish()
    assert code == 1 and why in summary["fault"], summary["faults"]
    s = summary["site"]
    assert s["phase"] == "done" and summary["ended"] == "fault"
    assert summary["server"]["clipped"] == 0 and s["max_step_sent_mm"] <= 0.5
    if case in ("NaN", "10 m"):
        assert s["refused_total"] == 1 and s["trials"] == 0 and s["max_step_sent_mm"] == 0.0  # nothing moved
    if case == "vanishes mid-step":
        assert s["trials"] == 1  # the trial within the limits was imposed, then held


def test_a_second_client_is_refused_while_the_first_runs_on(tmp_path):
    site = Site(tmp_path, *SPRING, *FAST)
    first = generic_session(site)
    second = connect(site)
    assert second.recv(10) == b""  # closed at once
    second.close()
    first.sendall(trial(0.001))
    first.sendall(message(10))  # getForce
    forces = struct.unpack("<2d", recv_exactly(first, 8 * N)[:16])
    assert forces == pytest.approx((-20.0, 20.0), abs=0.5)
    first.sendall(message(99))
    first.close()
    code, summary = site.finish()
    assert code == 0 and summary["client"]["refused"] == {"second_client": 1}


def test_a_client_from_another_address_is_refused(tmp_path):
    site = Site(tmp_path, *SPRING, *FAST[:-2], "--client", "127.0.0.2", "--wait-s", "2")
    sock = connect(site)  # from 127.0.0.1
    assert sock.recv(10) == b""
    sock.close()
    code, summary = site.finish()
    assert code == 1 and "no client connected" in summary["fault"]
    assert summary["client"]["refused"] == {"foreign_client": 1}


def test_a_udp_datagram_of_the_wrong_size_ends_the_session(tmp_path):
    site = Site(tmp_path, "--transport", "udp", *SPRING, *FAST)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(20)
    target = ("127.0.0.1", site.port)
    sock.sendto(b"a", target)
    assert sock.recvfrom(16)[0] == b"b"
    sock.sendto(setup_ints(), target)
    sock.sendto(b"\x00" * 100, target)  # not a message of 256 doubles
    code, summary = site.finish()
    sock.close()
    assert code == 1 and "100 bytes" in summary["fault"]


def test_a_non_local_listen_address_needs_the_flag(tmp_path, capsys):
    from rthshil.cli import main

    assert main(["site", "--listen", "0.0.0.0:0"]) == 2
    assert "--allow-remote" in capsys.readouterr().err


def test_the_monitor_shows_a_site_run(tmp_path):
    """``--monitor``: the page's state has the trial targets, the measured displacement and force
    per cycle, and the client's trials in the status."""
    import json
    import urllib.request

    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    page = probe.getsockname()[1]
    probe.close()
    site = Site(tmp_path, *SPRING, *FAST, "--monitor", f"127.0.0.1:{page}", "--monitor-linger-s", "20")
    sock = generic_session(site)
    for u in (0.001, 0.002, 0.003):
        sock.sendall(trial(u))
        sock.sendall(message(10))
        recv_exactly(sock, 8 * N)
        sock.sendall(message(5))
    time.sleep(1.5)  # the status goes out once a second
    state = {}
    for _ in range(40):
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{page}/api/state", timeout=2) as r:
                state = json.loads(r.read())
        except OSError:
            time.sleep(0.25)
            continue
        if state.get("status", {}).get("site_trials") == 3:
            break
        time.sleep(0.25)
    sock.sendall(message(99))
    sock.close()
    code, summary = site.finish()
    assert code == 0
    assert state["status"]["site_trials"] == 3 and state["status"]["site_late_steps"] == 0
    cols = state["rows"]["cols"]
    z0 = next(z for z, ph in zip(cols["z"], cols["phase"]) if ph == 1)  # the start, from the first trial cycle
    targets = {round((z - z0) * 1e3, 3) for z in cols["z"] if z is not None}
    assert {0.0, 1.0, 2.0, 3.0} <= targets  # the trials' targets (mm) as the page's z
    measured = [zm - z0 for zm, ph in zip(cols["zm"], cols["phase"]) if ph == 1 and zm is not None]
    forces = [f for f, ph in zip(cols["f"], cols["phase"]) if ph == 1 and f is not None]
    assert max(measured) == pytest.approx(0.003, abs=5e-5) and max(forces) == pytest.approx(60.0, abs=1.5)


def test_an_interrupt_ends_the_run_with_its_summary(tmp_path):
    """SIGINT (an operator's Ctrl-C) mid-session: the robot held, the JSON written, exit code 1."""
    import signal

    site = Site(tmp_path, *SPRING, *FAST)
    sock = generic_session(site)
    sock.sendall(trial(0.001))
    sock.sendall(message(10))
    recv_exactly(sock, 8 * N)
    site.proc.send_signal(signal.SIGINT)
    code, summary = site.finish()
    sock.close()
    assert code == 1 and "interrupted by the operator" in summary["fault"]
    assert summary["site"]["phase"] == "done" and summary["site"]["trials"] == 1
