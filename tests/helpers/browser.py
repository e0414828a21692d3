"""A real browser for the monitor's page tests: Debian's chromium driven by Playwright, and a
``rthshil loopback --monitor`` run beside it."""

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from .roomy import ROOMY_CLI

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage"]


def have_browser() -> bool:
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return False
    return os.path.exists(CHROMIUM)


class MonitoredLoopback:
    """``rthshil loopback --monitor 127.0.0.1:0`` as a process; :attr:`url` and :attr:`token`
    once its monitor is up; :meth:`finish` waits for it and returns (exit code, its JSON)."""

    def __init__(self, tmp: Path, *args: str):
        self.tmp = tmp
        self.json_path = tmp / "run.json"
        self.token_path = tmp / "monitor.token"
        cmd = [sys.executable, "-m", "rthshil", "loopback", "--quiet", "--monitor", "127.0.0.1:0",
               "--monitor-linger-s", "300", *ROOMY_CLI, "--monitor-token-file", str(self.token_path), "--json",
               str(self.json_path), *args]
        self.proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
        self.lines: list[str] = []
        self._url = threading.Event()
        self.url: str | None = None
        threading.Thread(target=self._read, daemon=True).start()
        if not self._url.wait(120):
            self.close()
            raise AssertionError("the monitor did not start: " + "".join(self.lines[-20:]))
        self.token = self.token_path.read_text().strip()

    def _read(self) -> None:
        for line in self.proc.stderr:  # type: ignore[union-attr]
            self.lines.append(line)
            # the launcher's line (with the pid); the monitor process writes its own to the same stderr
            m = re.search(r"monitor: (http://127\.0\.0\.1:\d+/)  \(pid", line)
            if m:
                self.url = m.group(1)
                self._url.set()

    def finish(self, timeout: float = 300) -> tuple[int, dict]:
        code = self.proc.wait(timeout)
        return code, json.loads(self.json_path.read_text())

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
        try:
            pid = json.loads(self.json_path.read_text())["monitor"]["pid"]
        except (OSError, ValueError, KeyError, TypeError):
            pid = None
        if pid:  # the lingering monitor process
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + 5
        while pid and time.monotonic() < deadline:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)


def launch(playwright):
    return playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
