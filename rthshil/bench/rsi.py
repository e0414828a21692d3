"""``rthshil bench rsi``: the server's reply latency beside a minimal C UDP echo.

Both run as their own processes on 127.0.0.1. One client process sends controller-style
``<Rob>`` datagrams every 4 ms, alternating between the server (task ``hold``) and the C echo,
and measures each round trip (``perf_counter_ns``). The server reports its own arrival-to-
``sendto`` latency. Every 10th datagram to the server is garbage or hostile XML; every reply
must echo its IPOC. Target: client-measured p99 of the server at most 4x the echo's.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..base.stats import percentiles
from ..model.period import DEFAULT_PERIOD, CommandPeriod

C_ECHO = r"""
#include <arpa/inet.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <unistd.h>
int main(int argc, char **argv) {
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    struct sockaddr_in a = {0};
    a.sin_family = AF_INET; a.sin_port = htons(atoi(argv[1])); a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (bind(fd, (struct sockaddr *)&a, sizeof a) != 0) return 1;
    alarm(atoi(argv[2]));
    char buf[4096]; struct sockaddr_in from; socklen_t len;
    for (;;) {
        len = sizeof from;
        ssize_t n = recvfrom(fd, buf, sizeof buf, 0, (struct sockaddr *)&from, &len);
        if (n > 0) sendto(fd, buf, (size_t)n, 0, (struct sockaddr *)&from, len);
    }
}
"""

ROB = ('<Rob Type="KUKA">\r\n<RIst X="1200.00000" Y="0.00000" Z="{z:.5f}" A="0.00000" B="180.00000" C="0.00000"/>\r\n'
       '<RSol X="1200.00000" Y="0.00000" Z="900.00000" A="0.00000" B="180.00000" C="0.00000"/>\r\n'
       '<Delay D="0"/>\r\n<IPOC>{ipoc}</IPOC>\r\n</Rob>\r\n')
GARBAGE = [b"\x00garbage", b'<!DOCTYPE r [<!ENTITY x "y">]><Rob>&x;</Rob>', b"<Rob><RIst X='nan'/></Rob>",
           b"<Rob" + b" " * 5000 + b"/>"]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _pct(x: list[float]) -> dict[str, float]:
    return percentiles(x, scale=1e-3)  # ns -> us


def run(datagrams: int = 2500, period: CommandPeriod = DEFAULT_PERIOD, monitor_pages: int | None = None,
        echo: bool = True, priority: int | None = None) -> dict:
    """The bench; with ``monitor_pages`` the server runs with ``--monitor`` and that many pages
    (headless Chromium where installed, else Server-Sent Events readers) watch it throughout."""
    tmp = Path(tempfile.mkdtemp(prefix="rthshil-bench-"))
    procs: list[subprocess.Popen] = []
    pages: list = []
    try:
        echo_port = server_port = None
        echo_note = None
        gcc = shutil.which("gcc") or shutil.which("cc")
        seconds = int(datagrams * period.cycle_s * 2 + 20)
        if gcc and echo:
            (tmp / "echo.c").write_text(C_ECHO)
            build = subprocess.run([gcc, "-O2", "-o", str(tmp / "echo"), str(tmp / "echo.c")], capture_output=True, text=True)
            if build.returncode == 0:
                echo_port = _free_port()
                procs.append(subprocess.Popen([str(tmp / "echo"), str(echo_port), str(seconds)]))
            else:
                echo_note = f"C echo did not build: {build.stderr.strip()[:200]}"
        elif echo:
            echo_note = "no C compiler: the echo baseline is skipped"
        server_port = _free_port()
        summary_path = tmp / "server.json"
        watch = ["--monitor", "127.0.0.1:0", "--monitor-linger-s", "0"] if monitor_pages is not None else []
        if priority is not None:  # the deployed real-time tuning ([realtime] priority)
            (tmp / "rt.toml").write_text(f"[realtime]\npriority = {int(priority)}\n")
            watch += ["--config", str(tmp / "rt.toml")]
        stderr_path = tmp / "server.err"
        with open(stderr_path, "w") as err:
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "rthshil", "serve", "--task", "hold", "--listen", f"127.0.0.1:{server_port}",
                 "--duration", str(datagrams * period.cycle_s + 3.0), "--json", str(summary_path), *watch], stderr=err))
        server_proc = procs[-1]
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(0.5)
        watching = None
        if monitor_pages is not None:
            from ..monitor.pages import open_pages

            url = _monitor_url(stderr_path)
            pages = open_pages(url, monitor_pages, tmp)
            watching = {"url": url, "pages": [p.kind for p in pages], "connected": _wait_clients(url, len(pages))}
        _wait_ready(sock, server_port)
        rtt_server: list[float] = []
        rtt_echo: list[float] = []
        matched = garbage = 0
        ipoc = 115859599
        client_rt = client_priority(priority)  # the robot's stand-in as well, for the loop only
        pages_cpu0 = [pg.cpu_s() for pg in pages]
        t_next = time.perf_counter()
        t_loop = t_next
        for i in range(datagrams):
            if i % 10 == 9:
                sock.sendto(GARBAGE[garbage % len(GARBAGE)], ("127.0.0.1", server_port))
                garbage += 1
            ipoc += period.ipoc_step
            data = ROB.format(ipoc=ipoc, z=900.0).encode()
            t0 = time.perf_counter_ns()
            sock.sendto(data, ("127.0.0.1", server_port))
            try:
                reply = sock.recv(4096)
                rtt_server.append(time.perf_counter_ns() - t0)
                m = re.search(rb'^<Sen Type="ImFree">.*<IPOC>(\d+)</IPOC></Sen>$', reply)
                matched += bool(m and int(m.group(1)) == ipoc)
            except socket.timeout:
                pass
            if echo_port:
                t0 = time.perf_counter_ns()
                sock.sendto(data, ("127.0.0.1", echo_port))
                try:
                    sock.recv(4096)
                    rtt_echo.append(time.perf_counter_ns() - t0)
                except socket.timeout:
                    pass
            t_next += period.cycle_s
            time.sleep(max(0.0, t_next - time.perf_counter()))
        if client_rt is not None:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        if watching is not None:  # each page's share of one CPU while the datagrams went
            loop_s = time.perf_counter() - t_loop
            watching["page_cpu_percent"] = [round(100 * (pg.cpu_s() - c0) / loop_s, 1)
                                            for pg, c0 in zip(pages, pages_cpu0)]
        health = _health(watching["url"]) if watching else None
        server_proc.wait(timeout=30)
        server = json.loads(summary_path.read_text())
        client_server, client_echo = _pct(rtt_server), _pct(rtt_echo)
        ratio = (client_server["p99_us"] / client_echo["p99_us"]) if client_echo else None
        return {
            "benchmark": "RSI reply latency, 127.0.0.1, 4 ms cycle",
            "datagrams": datagrams, "garbage_sent": garbage, "matching_replies": matched,
            "server_measured": server["latency"], "client_measured_server": client_server,
            "client_measured_c_echo": client_echo, "c_echo_note": echo_note,
            "p99_ratio_server_to_echo": ratio, "target_ratio": 4.0,
            "pass": bool(ratio is not None and ratio <= 4.0 and matched == datagrams),
            "server_rejected": server["rejected"], "server_replies": server["replies"],
            "cpu_count": os.cpu_count(),
            "monitor": None if watching is None else watching | {"health_at_end": health,
                                                                 "feed": server.get("monitor")},
            "rtt_server_ns": rtt_server, "server_realtime": server.get("realtime"),
            "client_realtime": client_rt,
        }
    finally:
        for page in pages:
            page.close()
        for p in procs:
            if p.poll() is None:
                p.kill()
        shutil.rmtree(tmp, ignore_errors=True)


def client_priority(priority: int | None) -> str | None:
    """SCHED_FIFO one below the server's for the client's send/receive loop (started after the
    pages, which must not inherit it); None when not asked for or not permitted."""
    if priority is None:
        return None
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(max(1, priority - 1)))
        return f"ok, priority {max(1, priority - 1)}"
    except (OSError, AttributeError):
        return None


def _monitor_url(stderr_path: Path, timeout_s: float = 60.0) -> str:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        m = re.search(r"monitor: (http://127\.0\.0\.1:\d+/)", stderr_path.read_text())
        if m:
            return m.group(1)
        time.sleep(0.1)
    raise TimeoutError(f"the server's monitor did not start: {stderr_path.read_text()[-500:]}")


def _health(url: str) -> dict | None:
    import urllib.request

    try:
        return json.loads(urllib.request.urlopen(url + "api/health", timeout=5).read())
    except OSError:
        return None


def _wait_clients(url: str, n: int, timeout_s: float = 60.0) -> int:
    """Wait until ``n`` pages hold the event stream open; returns how many do."""
    end = time.monotonic() + timeout_s
    clients = 0
    while time.monotonic() < end:
        clients = (_health(url) or {}).get("clients", 0)
        if clients >= n:
            break
        time.sleep(0.2)
    return clients


def run_with_monitor(datagrams: int = 2500, pages: int = 2, rounds: int = 2, priority: int | None = None) -> dict:
    """The server's reply latency without and with the monitor attached and ``pages`` pages
    open, in alternating runs (so that a change of the machine's load hits both alike);
    ``priority``: the server at SCHED_FIFO, as deployed (``deploy/rthshil.toml``)."""
    runs: dict[str, list[dict]] = {"without": [], "with": []}
    for _ in range(rounds):
        runs["without"].append(run(datagrams, echo=False, priority=priority))
        runs["with"].append(run(datagrams, monitor_pages=pages, echo=False, priority=priority))

    def pooled(kind: str) -> dict:
        rtt = [x for r in runs[kind] for x in r.pop("rtt_server_ns")]
        server_p99 = [r["server_measured"]["p99_us"] for r in runs[kind]]
        return {"server_measured_p99_us": server_p99, "server_measured_p99_mean_us": sum(server_p99) / len(server_p99),
                "server_measured_max_us": max(r["server_measured"]["max_us"] for r in runs[kind]),
                "client_measured": _pct(rtt), "matching_replies": sum(r["matching_replies"] for r in runs[kind]),
                "datagrams": datagrams * len(runs[kind])}

    without, with_ = pooled("without"), pooled("with")
    ratio = with_["server_measured_p99_mean_us"] / without["server_measured_p99_mean_us"]
    client_ratio = with_["client_measured"]["p99_us"] / without["client_measured"]["p99_us"]
    monitors = [r["monitor"] for r in runs["with"]]
    seconds = datagrams * DEFAULT_PERIOD.cycle_s
    for m in monitors:  # frames each page got per second (the page's update rate)
        sent = (m.get("health_at_end") or {}).get("frames_sent")
        m["updates_per_s_per_page"] = sent / seconds / max(1, len(m["pages"])) if sent else None
    return {
        "benchmark": f"RSI reply latency without / with the monitor and {pages} pages open, 127.0.0.1, 4 ms",
        "rounds": rounds, "without_monitor": without, "with_monitor": with_,
        "p99_ratio_server_measured": ratio, "p99_ratio_client_measured": client_ratio, "target_ratio": 1.2,
        "pass": bool(ratio <= 1.2 and all(m["connected"] >= pages for m in monitors)),
        "monitor_runs": monitors, "cpu_count": os.cpu_count(),
        "server_realtime": runs["with"][0].get("server_realtime"),
        "client_realtime": runs["with"][0].get("client_realtime"),
    }


def _wait_ready(sock: socket.socket, port: int, timeout_s: float = 20.0) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        sock.sendto(ROB.format(ipoc=1, z=900.0).encode(), ("127.0.0.1", port))
        try:
            sock.recv(4096)
        except (socket.timeout, ConnectionRefusedError):
            continue
        # answered: drain the replies to earlier probes so that none is taken for a later one
        sock.settimeout(0.2)
        try:
            while True:
                sock.recv(4096)
        except socket.timeout:
            pass
        sock.settimeout(0.5)
        return
    raise TimeoutError("the server did not answer within 20 s")
