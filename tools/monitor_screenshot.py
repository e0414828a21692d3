"""Make docs/figures/monitor_live.png: the monitor page during an emulated run.

    .venv/bin/python tools/monitor_screenshot.py [OUT.png]

Runs ``rthshil loopback --trials 4 --monitor 127.0.0.1:0``, opens the page in headless Chromium
(Debian's chromium, driven by Playwright: ``pip install '.[browser]'``), waits for the middle
of trial 3 and saves a screenshot of the whole page.
"""

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from playwright.sync_api import sync_playwright  # noqa: E402
from tests.browser import MonitoredLoopback, launch  # noqa: E402


def main(out: str = "docs/figures/monitor_live.png") -> None:
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        run = MonitoredLoopback(Path(tmp), "--trials", "4")
        try:
            browser = launch(p)
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.goto(run.url)
            page.wait_for_function("() => document.getElementById('trial').dataset.value === '3' && "
                                   "document.getElementById('progress').value > 0.7", timeout=180_000)
            page.screenshot(path=out, full_page=True)
            browser.close()
            print(out)
        finally:
            run.close()


if __name__ == "__main__":
    main(*sys.argv[1:])
