"""OpenSees drives the emulated lab through ``rthshil site``: the real OpenSees client (openseespy's
``genericClient`` element) against the site, floor by floor against the all-numerical frame.

The frame is docs/examples/site_frame.py: two floors of 100 kg on 20 kN/m storeys under El Centro
at 0.2, AlphaOS; storey 1 is the robot-tested element (``--storey1 generic``) or, for the
reference, an elastic spring or OpenSees' Steel01 (``elastic``, ``steel01``)."""

import socket
import threading
import time

import pytest

from ..helpers.opensees import needs_openseespy
from ..helpers.site import BILINEAR, QUICK_SLOW, SPRING, Site, errors, frame

pytestmark = needs_openseespy


def run_hybrid(tmp_path, site_args, frame_args, port_of=lambda site: site.port):
    site = Site(tmp_path, *site_args)
    hybrid = frame(tmp_path, "generic", "--port", str(port_of(site)), *frame_args, site=site)
    code, summary = site.finish()
    return hybrid, code, summary


def assert_clean(code, summary):
    assert code == 0 and summary["fault"] is None and summary["ended"] == "DIE", summary["faults"]
    assert summary["server"]["clipped"] == 0  # no correction the server had to bound
    assert summary["site"]["max_step_sent_mm"] <= 0.5  # limits.max_step_mm


def test_slow_mode_with_a_spring_gives_the_elastic_frame_within_1_percent(tmp_path):
    args = ["--duration", "2.0"]
    hybrid, code, summary = run_hybrid(tmp_path, SPRING + QUICK_SLOW, args)
    assert_clean(code, summary)
    site = summary["site"]
    assert site["stiffness_source"] == "identified"
    assert site["stiffness_n_per_m"][0] == pytest.approx(2e4, rel=0.03)
    assert site["trials"] >= 200 and site["commits"] == 200 and site["unsettled_holds"] == 0
    for floor, (peak, rms) in errors(hybrid, frame(tmp_path, "elastic", *args)).items():
        assert peak <= 0.01 and rms <= 0.01, (floor, peak, rms)


def test_slow_mode_with_a_bilinear_specimen_gives_the_steel01_frame_within_3_percent(tmp_path):
    args = ["--duration", "2.0"]
    hybrid, code, summary = run_hybrid(tmp_path, BILINEAR + QUICK_SLOW + ["--set", "site.stiffness_n_per_m=[2e4]"],
                                       args)
    assert_clean(code, summary)
    reference = frame(tmp_path, "steel01", *args)
    assert max(abs(v) for v in reference["u1"]) > 2 * 60.0 / 2e4  # the storey yields: past twice its yield drift
    for floor, (peak, rms) in errors(hybrid, reference).items():
        assert peak <= 0.03 and rms <= 0.03, (floor, peak, rms)


def test_real_time_mode_at_1_ms_steps_is_within_5_percent_rms(tmp_path):
    """The emulated lab's ideal robot (exactly its 10 ms delay each side): with the KR16's model in
    the same process as well, a 2-core machine keeps the client's 1 ms steps less well, and the
    result depends on how busy the machine is (docs/opensees-site.md, "Measured").

    The 5 % holds where the host kept the analysis near real time: its clock waited for the client
    less than the record's 3 s (0.5-1.7 s on the 2-core machine idle or beside one busy process,
    RMS 0.7-1.7 %) and its steps came at most 5 ms apart at p99 (2.8-3.6 ms idle). Without the lead
    the error is 22 %. A host so busy that the clock waited longer did not run the test at real
    time (7-14 % RMS with the clock waiting 4.6-5.5 s, beside two busy processes), nor did one
    whose steps came irregularly (beside a multi-axis loopback: p99 4.6-6.6 ms, RMS 1.4-5.9 %, the
    clock waiting only 1.7-2.6 s): there the run is held to 18 %, still below what no compensation
    gives."""
    args = ["--dt", "0.001", "--duration", "3.0"]
    hybrid, code, summary = run_hybrid(tmp_path, SPRING + ["--mode", "realtime", "--actuator", "ideal",
                                                           "--set", "site.stiffness_n_per_m=[2e4]"], args)
    assert_clean(code, summary)
    site = summary["site"]
    assert site["steps"] == 3001 and summary["late_steps"] == site["late_steps"] >= 0
    assert site["clipped_steps"] == 0 or site["max_step_sent_mm"] <= 0.45 + 1e-9
    rms = {floor: e[1] for floor, e in errors(hybrid, frame(tmp_path, "elastic", *args)).items()}
    interval = site["step_interval_us"]
    kept = site["clock_waited_ms"] <= 3000.0 and interval["p99_us"] <= 5000.0
    how = ("the host kept real time" if kept else f"the host did not keep real time (the clock waited "
           f"{site['clock_waited_ms']:.0f} ms in 3 s; step interval p50 {interval['p50_us']:.0f} us, "
           f"p99 {interval['p99_us']:.0f} us)")
    for floor, e in rms.items():
        assert e <= (0.05 if kept else 0.18), (floor, e, how, site)


class DelayingProxy:
    """A TCP relay on 127.0.0.1 that holds every chunk ``delay_s`` before passing it on, both ways:
    a link to another continent."""

    def __init__(self, target_port: int, delay_s: float):
        self.target, self.delay = target_port, delay_s
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port = self.server.getsockname()[1]
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        client, _ = self.server.accept()
        upstream = socket.create_connection(("127.0.0.1", self.target))
        for a, b in ((client, upstream), (upstream, client)):
            threading.Thread(target=self._pipe, args=(a, b), daemon=True).start()

    def _pipe(self, src: socket.socket, dst: socket.socket) -> None:
        import queue

        q: queue.Queue = queue.Queue()

        def later():
            while True:
                due, data = q.get()
                time.sleep(max(0.0, due - time.monotonic()))
                if data is None:
                    dst.shutdown(socket.SHUT_WR)
                    return
                dst.sendall(data)

        threading.Thread(target=later, daemon=True).start()
        while True:
            try:
                data = src.recv(65536)
            except OSError:
                data = b""
            q.put((time.monotonic() + self.delay, data or None))
            if not data:
                return


def test_slow_mode_over_a_link_with_50_ms_of_latency_gives_the_same_floors(tmp_path):
    args = ["--duration", "0.5"]
    proxies = []

    def via_proxy(site):
        proxies.append(DelayingProxy(site.port, 0.050))
        return proxies[-1].port

    t0 = time.monotonic()
    hybrid, code, summary = run_hybrid(tmp_path, SPRING + QUICK_SLOW + ["--set", "site.stiffness_n_per_m=[2e4]"], args,
                                       port_of=via_proxy)
    assert_clean(code, summary)
    assert time.monotonic() - t0 > 50 * 0.1  # the latency was there: 50 steps, 2 x 50 ms each at least
    for floor, (peak, rms) in errors(hybrid, frame(tmp_path, "elastic", *args)).items():
        assert peak <= 0.01 and rms <= 0.01, (floor, peak, rms)


def test_generic_client_over_udp(tmp_path):
    args = ["--duration", "0.5", "--udp"]
    hybrid, code, summary = run_hybrid(tmp_path, SPRING + QUICK_SLOW + ["--transport", "udp", "--set",
                                                                        "site.stiffness_n_per_m=[2e4]"], args)
    assert_clean(code, summary)
    assert summary["transport"] == "udp" and summary["client"]["session"]["messages"]["DIE"] == 1
    for floor, (peak, rms) in errors(hybrid, frame(tmp_path, "elastic", "--duration", "0.5")).items():
        assert peak <= 0.01 and rms <= 0.01, (floor, peak, rms)
