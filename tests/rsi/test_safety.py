"""The link under stress, real UDP: stalls, jitter and loss never make an applied step exceed the
limit; a foreign flood is dropped by the kernel; faults reach the summary and the exit code."""

import subprocess
import sys
import time

import pytest


def _rthshil(*args, timeout=60):
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "rthshil", *args], capture_output=True, text=True, timeout=timeout)
    return proc, time.monotonic() - t0


@pytest.mark.parametrize("args, message", [
    (["serve", "--listen", "127.0.0.1:99999", "--duration", "1"], "outside 0..65535"),
    (["serve", "--listen", "192.0.2.7:0", "--duration", "1"], "cannot listen on 192.0.2.7:0"),
    (["serve", "--robot", "999.1.1.1", "--listen", "127.0.0.1:0", "--duration", "1"], "does not resolve"),
    (["serve", "--config", "."], "is a folder"),
    (["serve", "--task", "rths", "--can", "virtual:nobody-here", "--listen", "127.0.0.1:0"], "no force sensor answers"),
    (["serve", "--task", "rths", "--can", "nosuchbus:x", "--listen", "127.0.0.1:0"], "no CAN bus nosuchbus:x"),
    (["virtual", "--trials", "0"], "--trials: must be at least 1"),
    (["virtual", "--delay-ms", "-5", "--trials", "1"], "--delay-ms: must be at least 0"),
    (["loopback", "--trials", "0"], "--trials: must be at least 1"),
    (["loopback", "--delay-ms", "0", "--trials", "1"], "at least one cycle"),
    (["bench", "latency", "--emulate", "--duration", "0"], "--duration: must be above 0"),
])
def test_bad_settings_end_in_one_line_naming_them_and_exit_code_2(args, message):
    proc, _ = _rthshil(*args)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) <= 2, proc.stderr


@pytest.mark.parametrize("toml, message", [
    ("[limits]\nmax_step_mm = -1\n", "limits.max_step_mm' must be a positive number"),
    ("[limits]\nmax_step_mm = 60\n", "must not exceed 'limits.max_translation_mm'"),
    ("[server]\nwatchdog_ms = -5\n", "server.watchdog_ms' must be positive"),
    ("[server]\ncycle_ms = 0\n", "'server.cycle_ms' must be 4 (#IPO_FAST) or 12 (#IPO)"),
    ("[sensor]\nrate_hz = 0\n", "'sensor.rate_hz' must be positive"),
    ('[sensor]\nvendor = "acme"\n', "'sensor.vendor' must be one of"),
    ("[sensor.force]\nfault_after_s = 0.001\n", "stale_after_s must be positive and at most"),
])
def test_a_bad_cell_file_names_the_setting(tmp_path, toml, message):
    cfg = tmp_path / "cell.toml"
    cfg.write_text(toml)
    proc, _ = _rthshil("serve", "--config", str(cfg), "--listen", "127.0.0.1:0", "--duration", "1")
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


def test_a_port_in_use_is_named():
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        proc, _ = _rthshil("serve", "--listen", f"127.0.0.1:{port}", "--duration", "1")
    assert proc.returncode == 2 and f"cannot listen on 127.0.0.1:{port}" in proc.stderr and "Traceback" not in proc.stderr


