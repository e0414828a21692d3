"""Running ``rthshil site`` and OpenSees clients against it, as a lab would: separate processes."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
FRAME = ROOT / "docs" / "examples" / "site_frame.py"
SPRING = ["--set", "specimen.model=spring", "--set", "specimen.stiffness_n_per_m=2e4", "--set", "specimen.mass_kg=0",
          "--set", "specimen.damping_n_s_per_m=0"]
BILINEAR = ["--set", "specimen.model=bilinear", "--set", "specimen.stiffness_n_per_m=2e4",
            "--set", "specimen.yield_force_n=60", "--set", "specimen.post_yield_ratio=0.1",
            "--set", "specimen.mass_kg=0", "--set", "specimen.damping_n_s_per_m=0"]
# faster holds than a lab's defaults (the emulated robot settles in well under these)
QUICK_SLOW = ["--set", "site.slow.max_speed_mm_s=60", "--set", "site.slow.settle_s=0.03",
              "--set", "site.slow.average_s=0.012"]


class Site:
    """``rthshil site`` in its own process; :attr:`port` is where it listens once it says so."""

    def __init__(self, tmp: Path, *args: str, timeout_s: float = 60.0):
        self.json = tmp / f"site-{time.monotonic_ns()}.json"
        self.proc = subprocess.Popen([sys.executable, "-m", "rthshil", "site", "--listen", "127.0.0.1:0",
                                      "--json", str(self.json), *args],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self.lines: list[str] = []
        self.port: int | None = None
        self._seen = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        if not self._seen.wait(timeout_s):
            self.proc.kill()
            raise AssertionError(f"the site did not start listening: {''.join(self.lines)[-2000:]}")

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.append(line)
            m = re.search(r"rthshil site: .* on 127\.0\.0\.1:(\d+)", line)
            if m and self.port is None:
                self.port = int(m.group(1))
                self._seen.set()
        self._seen.set()

    def fault_text(self) -> str:
        """What the site's JSON says went wrong, or the end of what it printed."""
        try:
            return str(json.loads(self.json.read_text())["faults"])
        except (OSError, ValueError, KeyError):
            return "".join(self.lines)[-2000:]

    def finish(self, timeout_s: float = 120.0) -> tuple[int, dict]:
        """The exit code and the JSON summary."""
        code = self.proc.wait(timeout_s)
        self._reader.join(5)
        text = "".join(self.lines)
        assert "Traceback" not in text, text[-3000:]
        return code, json.loads(self.json.read_text())


def frame(tmp: Path, storey1: str, *args: str, timeout_s: float = 150.0, site: Site | None = None,
          client_grace_s: float = 10.0) -> dict:
    """The example frame (docs/examples/site_frame.py) run to its end; its floors' displacements.

    With the ``site`` it is the client of: once that site has exited, the frame has
    ``client_grace_s`` to end, then it is stopped and the site's own fault is the failure
    (OpenSees' genericClient does not notice a closed connection and waits for ever)."""
    out = tmp / f"frame-{storey1}-{time.monotonic_ns()}.json"
    log = out.with_suffix(".log")
    with log.open("w") as fh:  # a file, not a pipe: nobody reads a pipe while the frame runs
        proc = subprocess.Popen([sys.executable, str(FRAME), "--storey1", storey1, "--out", str(out), *args],
                                stdout=fh, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + timeout_s
    site_gone: float | None = None
    while proc.poll() is None:
        now = time.monotonic()
        if site is not None and site_gone is None and site.proc.poll() is not None:
            site_gone = now
        if now > deadline or (site_gone is not None and now - site_gone > client_grace_s):
            proc.kill()
            proc.wait()
            why = (f"the site exited ({site.proc.returncode}) and the frame did not end: {site.fault_text()}"
                   if site_gone is not None and site is not None else f"the frame did not end in {timeout_s:g} s")
            raise AssertionError(why)
        time.sleep(0.1)
    assert proc.returncode == 0, f"the frame exited {proc.returncode}: {log.read_text()[-2000:]}"
    return json.loads(out.read_text())


def errors(run: dict, reference: dict) -> dict[str, tuple[float, float]]:
    """Per floor: (peak error, RMS error), each relative to the reference's peak and RMS."""
    out = {}
    for floor in ("u1", "u2"):
        x, y = np.asarray(run[floor]), np.asarray(reference[floor])
        n = min(len(x), len(y))
        x, y = x[:n], y[:n]
        peak = abs(np.max(np.abs(x)) - np.max(np.abs(y))) / np.max(np.abs(y))
        rms = float(np.sqrt(np.mean((x - y) ** 2)) / np.sqrt(np.mean(y ** 2)))
        out[floor] = (float(peak), rms)
    return out
