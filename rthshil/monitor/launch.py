"""Starting the monitor process beside a run (``serve --monitor``, ``loopback --monitor``).

:class:`MonitorLauncher` makes the run's token (printed, and written to a file only this user
can read), binds the feed's socket on 127.0.0.1, starts ``python -m rthshil monitor`` as its own
process (so that HTTP, JSON and the browsers' load never share the real-time interpreter), waits
for its ``ready`` line (before the run's first datagram, never during it) and returns the
:class:`~rthshil.monitor.feed.MonitorFeed` listener to attach to the runner.

The monitor process steps aside first: normal scheduling and niceness 10 (a SCHED_FIFO run's
policy is not inherited), and off the CPUs the run is pinned to.

After the run the monitor stays up for ``linger_s`` (the page shows the final state), then
exits by itself; it also exits when the feed has been silent for a minute (a killed server).
"""

from __future__ import annotations

import os
import select
import socket
import subprocess
import sys
import time
from pathlib import Path

from ..base.config import ConfigError
from ..base.hostport import is_loopback, parse_host_port
from .feed import MonitorFeed
from .token import new_token, write_token

READY_TIMEOUT_S = 30.0


def check_listen(listen: str, allow_remote: bool, option: str = "--monitor",
                 flag: str = "--monitor-allow-remote") -> tuple[str, int]:
    """``HOST:PORT`` of the page; a non-local address needs ``allow_remote`` (and a token)."""
    host, port = parse_host_port(listen, 8080, option)
    if not is_loopback(host) and not allow_remote:
        raise ConfigError(f"{option} {listen}: the monitor binds a non-local address only with "
                          f"{flag} (the page is then visible on that network; actions still "
                          "need the token)")
    return host, port


class MonitorLauncher:
    def __init__(self, listen: str = "127.0.0.1:8080", allow_remote: bool = False, linger_s: float = 30.0,
                 token_file: str | None = None):
        self.host, self.port = check_listen(listen, allow_remote)
        self.allow_remote = allow_remote
        if not (linger_s >= 0):
            raise ConfigError(f"--monitor-linger-s must be zero or more seconds, got {linger_s}")
        self.linger_s = linger_s
        self.token_file = token_file
        self.proc: subprocess.Popen | None = None
        self.url: str | None = None
        self.token_path: Path | None = None
        self.feed: MonitorFeed | None = None

    def start(self, server, scenario_name: str = "", reference=None) -> MonitorFeed:
        token = new_token()
        self.token_path = write_token(token, self.token_file)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", 0))
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
        feed_port_here = sock.getsockname()[1]
        cmd = [sys.executable, "-m", "rthshil", "monitor", "--listen", f"{self._host_text()}:{self.port}",
               "--server", f"127.0.0.1:{feed_port_here}", "--token-file", str(self.token_path),
               "--linger-s", f"{self.linger_s:g}"] + (["--allow-remote"] if self.allow_remote else [])
        pinned = os.sched_getaffinity(0)
        if len(pinned) < (os.cpu_count() or 1):  # the run is pinned (deploy's real-time tuning): not there
            cmd += ["--avoid-cpus", ",".join(str(c) for c in sorted(pinned))]
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, env=env,
                                     start_new_session=True)  # the terminal's Ctrl-C goes to the run, which ends it
        http_port, feed_port = self._ready()
        self.url = f"http://{self._host_text()}:{http_port}/"
        sys.stderr.write(f"monitor: {self.url}  (pid {self.proc.pid})\n"
                         f"monitor token: {token}  (for stop/abort/hold; also in {self.token_path}, readable by you "
                         "only)\n")  # one write: the monitor process shares this stderr
        sys.stderr.flush()
        self.feed = MonitorFeed(server, sock, ("127.0.0.1", feed_port), token, reference, scenario_name)
        return self.feed

    def _host_text(self) -> str:
        return f"[{self.host}]" if ":" in self.host else self.host

    def _ready(self) -> tuple[int, int]:
        assert self.proc is not None and self.proc.stdout is not None
        deadline = time.monotonic() + READY_TIMEOUT_S
        line = b""
        while time.monotonic() < deadline:
            r, _, _ = select.select([self.proc.stdout], [], [], 0.2)
            if r:
                line = self.proc.stdout.readline()
                break
            if self.proc.poll() is not None:
                break
        words = dict(w.split("=", 1) for w in line.decode(errors="replace").split()[1:] if "=" in w)
        if not line.startswith(b"rthshil-monitor ready") or "http" not in words:
            code = self.proc.poll()
            if code is None:
                self.proc.kill()
            raise ConfigError(f"the monitor did not start (exit code {code}): see its message above; "
                              f"is {self.host}:{self.port} in use?")
        return int(words["http"]), int(words["feed"])

    def summary(self) -> dict:
        return {"url": self.url, "pid": self.proc.pid if self.proc else None,
                "token_file": str(self.token_path) if self.token_path else None, "linger_s": self.linger_s,
                **(self.feed.summary() if self.feed else {})}

    def close(self) -> None:
        """After the run: with no linger, end the monitor now; otherwise it ends itself."""
        if self.proc is not None and self.linger_s == 0 and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
