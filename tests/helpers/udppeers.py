"""UDP peers for the RSI tests: a robot that sends ``<Rob>`` datagrams, and a server that
answers the emulator's."""

import re
import socket
import subprocess
import sys
import time


def send_robot(port, n, stop, message, replies=None, pause_s=0.0):
    """Send ``message(k)`` (returns ``(ipoc, text)``) to 127.0.0.1:``port`` n times, each
    waiting up to 0.5 s for the reply (kept in ``replies`` as ``(ipoc, text)`` if given), until
    ``stop`` is set."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(0.5)
    for k in range(n):
        if stop.is_set():
            break
        ipoc, text = message(k)
        s.sendto(text.encode(), ("127.0.0.1", port))
        try:
            reply = s.recv(4096).decode()
            if replies is not None:
                replies.append((ipoc, reply))
        except socket.timeout:
            pass
        if pause_s:
            time.sleep(pause_s)
    s.close()


def answer_emulator(emulator_args, reply_body, timeout_s):
    """Run ``rsi_emulator`` against a server written from the formats: every ``<Rob>`` it sends
    is answered with ``<Sen Type="ImFree">`` + ``reply_body`` + its IPOC, until it ends or is
    silent for ``timeout_s``. Returns (the emulator's JSON summary text, every datagram it sent)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(timeout_s)
    port = s.getsockname()[1]
    emu = subprocess.Popen([sys.executable, "-m", "rsi_emulator", "--server", f"127.0.0.1:{port}", *emulator_args,
                            "--json", "-"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    seen = []
    try:
        while emu.poll() is None:
            try:
                data, addr = s.recvfrom(4096)
            except socket.timeout:
                break
            text = data.decode()
            seen.append(text)
            ipoc = re.search(r"<IPOC>(\d+)</IPOC>", text).group(1)
            s.sendto(f'<Sen Type="ImFree">{reply_body}<IPOC>{ipoc}</IPOC></Sen>'.encode(), addr)
    finally:
        s.close()
    return emu.communicate(timeout=20)[0], seen
