"""The per-run action token: made by the real-time process, printed at start, kept in a file only
its user can read. Viewing the monitor needs nothing; every action (stop, abort, hold, release)
needs the token, checked by the monitor process and again by the real-time process."""

from __future__ import annotations

import hmac
import os
import secrets
import tempfile
from pathlib import Path

from ..base.config import ConfigError


def new_token() -> str:
    return secrets.token_urlsafe(24)  # 192 bits, URL-safe ASCII


def default_token_path() -> Path:
    """``$XDG_RUNTIME_DIR/rthshil/monitor-PID.token``, else a per-user folder in the temp dir."""
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    base = Path(runtime) / "rthshil" if runtime else Path(tempfile.gettempdir()) / f"rthshil-{os.getuid()}"
    return base / f"monitor-{os.getpid()}.token"


def write_token(token: str, path: str | Path | None = None) -> Path:
    """Write the token to ``path`` (mode 0600, its folder 0700 when made here); returns the path."""
    p = Path(path) if path else default_token_path()
    p.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    if p.parent.stat().st_uid != os.getuid():
        raise ConfigError(f"the token's folder {p.parent} belongs to another user: choose another --monitor-token-file")
    if p.exists():
        p.unlink()
    fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(token + "\n")
    return p


def read_token(path: str | Path) -> str:
    return Path(path).read_text().strip()


def same_token(given: str | None, token: str) -> bool:
    """Constant-time comparison; an absent token never matches."""
    return bool(given) and hmac.compare_digest(given.encode("utf-8", "replace"), token.encode())
