"""The real-time set-up's short scheduler slice: applied and read back, reported where it cannot
be, moot under SCHED_FIFO, and its setting validated wherever it is given."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys

import pytest

from rthshil.base.config import ConfigError, from_mapping
from rthshil.cli import main
from rthshil.rsi import realtime
from rthshil.rsi.settings import RealtimeSection

# in a process of its own: the slice would stay on the test process's thread
_APPLY = """
import json, os
from rthshil.rsi import realtime
report = realtime.apply(slice_us=250)
print(json.dumps({"report": report, "policy": os.sched_getscheduler(0)}))
"""


def _kernel_at_least(major: int, minor: int) -> bool:
    release = platform.release().split("-")[0].split(".")
    return (int(release[0]), int(release[1])) >= (major, minor)


def _slice_of(pid: int) -> int | None:
    """The slice (ns) the kernel shows for a thread in /proc (Linux 6.12 and later), or None."""
    try:
        text = open(f"/proc/{pid}/sched").read()
    except OSError:
        return None
    for line in text.splitlines():
        if line.startswith("se.slice"):
            return int(float(line.split(":")[1]))
    return None


def test_a_short_slice_is_applied_and_the_normal_policy_kept():
    out = subprocess.run([sys.executable, "-c", _APPLY], capture_output=True, text=True, timeout=60, check=True)
    d = json.loads(out.stdout)
    assert d["policy"] == os.SCHED_OTHER  # not a real-time policy: no privilege, no starving others
    if _kernel_at_least(6, 12) and platform.machine() in ("x86_64", "aarch64"):
        assert d["report"] == {"sched_slice": "ok, 250 us"}
    else:
        assert d["report"]["sched_slice"].startswith("not applied: ")


@pytest.mark.skipif(not _kernel_at_least(6, 12), reason="custom slices came with Linux 6.12")
def test_the_kernel_keeps_the_slice_for_the_thread_and_the_threads_it_starts():
    code = """
import threading, time
from rthshil.rsi import realtime
realtime.apply(slice_us=300)
t = threading.Thread(target=time.sleep, args=(5,)); t.start()
print(threading.get_native_id(), t.native_id, flush=True); t.join()
"""
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        main_tid, child_tid = map(int, p.stdout.readline().split())
        slices = [_slice_of(main_tid), _slice_of(child_tid)]
    finally:
        p.kill()
        p.wait()
    if None in slices:
        pytest.skip("this kernel shows no se.slice in /proc/PID/sched")
    assert slices == [300_000, 300_000]


def test_an_applied_fifo_priority_makes_the_slice_moot(monkeypatch):
    asked = []
    monkeypatch.setattr(realtime.os, "sched_setscheduler", lambda pid, policy, param: asked.append(policy))
    monkeypatch.setattr(realtime, "short_slice", lambda us: pytest.fail("a slice asked for under SCHED_FIFO"))
    report = realtime.apply(80, slice_us=100)
    assert asked == [os.SCHED_FIFO]
    assert report == {"sched_fifo": "ok, priority 80",
                      "sched_slice": "not applied: SCHED_FIFO is in force (it has no slice)"}


def test_a_fifo_priority_not_permitted_leaves_the_slice_to_be_asked_for(monkeypatch):
    def refuse(pid, policy, param):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(realtime.os, "sched_setscheduler", refuse)
    monkeypatch.setattr(realtime, "short_slice", lambda us: f"asked {us}")
    report = realtime.apply(80, slice_us=100)
    assert report["sched_fifo"].startswith("not applied") and report["sched_slice"] == "asked 100"


@pytest.mark.parametrize("bad", [50, 99, 100_001, -100, 1.5, True, "100"])
def test_a_slice_outside_the_kernels_bounds_is_refused_before_anything_is_asked(bad):
    with pytest.raises(ValueError, match="slice_us"):
        realtime.short_slice(bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("section, match", [
    ({"slice_us": 50}, "realtime.slice_us"), ({"slice_us": -1}, "realtime.slice_us"),
    ({"slice_us": 2.5}, "slice_us"), ({"priority": 0}, "realtime.priority"), ({"priority": 100}, "realtime.priority"),
    ({"cpus": [-1]}, "realtime.cpus"), ({"cpus": []}, "realtime.cpus"), ({"slice_usec": 100}, "did you mean"),
])
def test_the_serve_configs_realtime_section_is_checked_when_loaded(section, match):
    with pytest.raises(ConfigError, match=match):
        from_mapping(RealtimeSection, section, "realtime")


def test_the_serve_config_asks_for_a_short_slice_by_default_and_zero_keeps_the_kernels():
    assert RealtimeSection().slice_us == realtime.DEFAULT_SLICE_US == 100
    assert from_mapping(RealtimeSection, {"slice_us": 0}, "realtime").slice_us == 0
    assert realtime.apply(slice_us=0) == {}  # nothing asked, nothing done


@pytest.mark.parametrize("value", ["50", "-5", "abc", "1e3"])
def test_the_loopbacks_slice_option_is_checked(value, capsys):
    assert main(["loopback", "--trials", "1", "--sched-slice-us", value]) == 2
    assert "argument --sched-slice-us" in capsys.readouterr().err
