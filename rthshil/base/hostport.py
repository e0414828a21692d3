"""``HOST:PORT`` on the command lines, parsed once, with errors that name the option."""

from __future__ import annotations

import ipaddress

from .config import ConfigError


def is_loopback(host: str) -> bool:
    """``host`` is this computer only: ``localhost`` or a loopback address (127.0.0.0/8, ::1)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def parse_host_port(text: str, default_port: int | None = None, option: str = "address") -> tuple[str, int]:
    """``"10.0.0.2:49152"`` -> ``("10.0.0.2", 49152)``; ``"10.0.0.2"`` takes ``default_port``.

    IPv6 literals go in brackets (``[::1]:49152``). The port must be 0..65535.
    """
    host, sep, port = text.rpartition(":")
    if not sep or (host.count(":") and not host.startswith("[")):  # no port (or a bare IPv6 address)
        if default_port is None:
            raise ConfigError(f"{option} takes HOST:PORT, got '{text}'")
        host, port = text, str(default_port)
    host = host.strip("[]")
    if not host:
        raise ConfigError(f"{option}: no host in '{text}'")
    try:
        number = int(port)
    except ValueError:
        raise ConfigError(f"{option}: '{port}' in '{text}' is not a port number") from None
    if not 0 <= number <= 65535:
        raise ConfigError(f"{option}: port {number} is outside 0..65535")
    return host, number
