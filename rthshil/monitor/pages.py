"""Pages that watch a monitor, for the benchmark: headless Chromium where it is installed (the
page's script, charts and event stream run as in an engineer's browser), else a reader of the
event stream in a thread (the monitor's load without the rendering)."""

from __future__ import annotations

import os
import shutil
import subprocess
import threading
import urllib.request
from pathlib import Path

CHROMIUM_ARGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--disable-dev-shm-usage", "--window-size=1400,1000")


class ChromiumPage:
    kind = "chromium"

    def __init__(self, url: str, profile: Path, chromium: str):
        self.proc = subprocess.Popen([chromium, *CHROMIUM_ARGS, f"--user-data-dir={profile}", url],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)

    def cpu_s(self) -> float:
        """CPU seconds (user + system) of this page's browser so far: every process of its
        session (the browser, its renderer, GPU and utility processes)."""
        tick = os.sysconf("SC_CLK_TCK")
        total = 0
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                fields = stat.read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[3]) == self.proc.pid:  # field 6, the session id (after pid and comm)
                total += int(fields[11]) + int(fields[12])
        return total / tick

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()


class StreamReaderPage:
    kind = "sse-reader"

    def __init__(self, url: str):
        self._stop = threading.Event()
        self.bytes = 0
        self._thread = threading.Thread(target=self._read, args=(url + "events",), daemon=True)
        self._thread.start()

    def _read(self, url: str) -> None:
        try:
            with urllib.request.urlopen(url, timeout=30) as resp:
                while not self._stop.is_set():
                    chunk = resp.read1(65536)
                    if not chunk:
                        return
                    self.bytes += len(chunk)
        except OSError:
            return

    def cpu_s(self) -> float:
        return float("nan")  # a thread of this process: not told apart

    def close(self) -> None:
        self._stop.set()


def open_pages(url: str, n: int, tmp: Path, chromium: str | None = None) -> list:
    chromium = chromium or shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium:
        return [ChromiumPage(url, tmp / f"profile-{i}", chromium) for i in range(n)]
    return [StreamReaderPage(url) for _ in range(n)]
