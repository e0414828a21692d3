"""The monitor page in a real browser (headless Chromium) beside a real ``rthshil loopback``."""

import json
import urllib.request

import pytest

from ..helpers.browser import MonitoredLoopback, have_browser, launch

pytestmark = [
    pytest.mark.skipif(not have_browser(), reason="needs Debian's chromium (apt-get install chromium) and "
                                                  "playwright (pip install '.[browser]'): .ci/run installs both"),
]


@pytest.fixture()
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = launch(p)
        yield b
        b.close()


def _page(browser, url):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("dialog", lambda d: d.accept())  # the page confirms each action
    page.goto(url)
    return page, errors


def test_the_page_shows_the_loopback_run_and_its_numbers_equal_the_json(browser, tmp_path):
    run = MonitoredLoopback(tmp_path, "--trials", "2")
    try:
        page, errors = _page(browser, run.url)
        # live: samples arrive while the run goes on
        page.wait_for_function("() => Number(document.getElementById('samples').dataset.value) > 100", timeout=120_000)
        assert run.proc.poll() is None
        assert page.evaluate("() => window.rthshilMonitor.charts.z.data[0].length") > 0
        code, out = run.finish()
        assert code == 0, out.get("fault")
        n = len(out["trials"])
        page.wait_for_function(f"() => document.querySelectorAll('#trial-table tbody tr').length === {n} && "
                               "document.getElementById('mode').textContent === 'ENDED'", timeout=60_000)
        # the convergence plot has a point per trial of the campaign
        kept = [t for t in out["trials"] if not t["repeated"]]
        points = page.evaluate("() => window.rthshilMonitor.charts.conv.data[1].filter(v => v !== null).length")
        assert points == len(kept) == 2
        # the numbers on the page are the loopback's, to the last digit
        shown = page.eval_on_selector_all("#trial-table tbody tr", "rs => rs.map(r => [r.dataset.trial, "
                                          "r.dataset.eRmsRel, r.dataset.npcEnergyJ])")
        assert [(int(a), float(b), float(c)) for a, b, c in shown] == \
            [(t["trial"], t["e_rms_rel"], t["npc_energy_j"]) for t in out["trials"]]
        lat = out["server"]["latency"]
        for el, key in (("lat-p50", "p50_us"), ("lat-p99", "p99_us"), ("lat-max", "max_us")):
            assert float(page.eval_on_selector(f"#{el}", "e => e.dataset.value")) == lat[key], el
        assert int(float(page.eval_on_selector("#replies", "e => e.dataset.value"))) == out["server"]["replies"]
        assert int(float(page.eval_on_selector("#samples", "e => e.dataset.value"))) == out["server"]["replies"]
        assert not errors, errors
    finally:
        run.close()


def test_stop_from_the_page_needs_the_token_and_stops_the_emulator(browser, tmp_path):
    run = MonitoredLoopback(tmp_path, "--trials", "10")
    try:
        page, errors = _page(browser, run.url)
        page.wait_for_function("() => document.getElementById('phase').textContent === 'trial'", timeout=120_000)
        # without the token: refused, and the run goes on
        page.click("#btn-stop")
        page.wait_for_function("() => document.getElementById('action-result').dataset.accepted === 'false'",
                               timeout=30_000)
        assert page.eval_on_selector("#action-result", "e => e.dataset.status") == "403"
        assert run.proc.poll() is None
        health = json.loads(urllib.request.urlopen(run.url + "api/health", timeout=10).read())
        assert health["http_rejected"].get("bad_token", 0) >= 1
        # with it: the robot is stopped with the reply's Stop flag
        page.fill("#token", run.token)
        page.click("#btn-stop")
        page.wait_for_function("() => document.getElementById('action-result').dataset.accepted === 'true'",
                               timeout=30_000)
        code, out = run.finish(120)
        assert code == 1 and out["fault"] == "stopped by the operator (monitor)"
        assert "Stop" in out["emulator"]["stop"]
        assert [a["action"] for a in out["server"]["operator_actions"] if a["accepted"]] == ["stop"]
        assert len(out["trials"]) < 10
        page.wait_for_function("() => [...document.querySelectorAll('#events li.stop')].length > 0", timeout=30_000)
        assert not errors, errors
    finally:
        run.close()


def test_the_replay_page_moves_its_charts_with_the_slider(browser, tmp_path, table1):
    import signal
    import subprocess
    import sys

    from ..helpers.records import virtual_record

    path, results = virtual_record(table1, tmp_path, trials=3)
    p = subprocess.Popen([sys.executable, "-m", "rthshil", "monitor", "--replay", str(path), "--listen", "127.0.0.1:0",
                          "--scenario", "kist-table1"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        port = int(p.stdout.readline().split("http=")[1].split()[0])
        page, errors = _page(browser, f"http://127.0.0.1:{port}/")
        page.wait_for_function("() => document.getElementById('mode').textContent === 'REPLAY' && "
                               "document.querySelectorAll('#trial-table tbody tr').length === 3", timeout=60_000)
        shown = page.eval_on_selector_all("#trial-table tbody tr", "rs => rs.map(r => Number(r.dataset.eRmsRel))")
        assert shown == pytest.approx([r.e_rms_rel for r in results], rel=1e-6)
        # the page opens on the record's last 10 s, the slider at the end
        t_min = float(page.eval_on_selector("#slider", "e => e.min"))
        t_max = float(page.eval_on_selector("#slider", "e => e.max"))
        assert float(page.eval_on_selector("#slider", "e => e.value")) == pytest.approx(t_max)
        page.wait_for_function(f"() => {{ const t = window.rthshilMonitor.charts.z.data[0]; "
                               f"return t.length > 0 && Math.abs(t[t.length - 1] - {t_max}) < 0.01; }}", timeout=30_000)
        first = page.evaluate("() => window.rthshilMonitor.charts.z.data[0][0]")
        # moved to the start: the charts show [t_min, t_min + 10 s]
        target = t_min + 10.0
        page.eval_on_selector("#slider", f"e => {{ e.value = '{target}'; e.dispatchEvent(new Event('input')); }}")
        page.wait_for_function(f"() => window.rthshilMonitor.charts.z.data[0][0] < {first - 1.0}", timeout=30_000)
        last = page.evaluate("() => { const t = window.rthshilMonitor.charts.z.data[0]; return t[t.length - 1]; }")
        assert last == pytest.approx(target, abs=0.01)
        # the reference is drawn in the replay too (--scenario)
        assert page.evaluate("() => window.rthshilMonitor.charts.z.data[1].some(v => v !== null)")
        assert not errors, errors
    finally:
        p.send_signal(signal.SIGTERM)
        p.wait(20)


def test_a_multi_axis_run_shows_every_axis(browser, tmp_path):
    # two trials: a loopback may run as many spoiled trials again as it has trials, and beside the
    # suite and a 3-D loopback one trial's allowance ran out (the force 150 ms stale, twice)
    run = MonitoredLoopback(tmp_path, "--scenario", "kist-table1-3d", "--trials", "2")
    try:
        page, errors = _page(browser, run.url)
        page.wait_for_function("() => { const c = window.rthshilMonitor.axisCharts(); return c.x && c.y && c.z && "
                               "c.x.z.data[0].length > 100; }", timeout=120_000)
        shown = page.eval_on_selector_all("#axes-panels .panel", "ps => ps.map(p => p.dataset.axis)")
        assert shown == ["x", "y", "z"]
        assert page.eval_on_selector("#panel-z", "e => e.hidden") is True
        code, out = run.finish()
        assert code == 0, out.get("fault")
        page.wait_for_function("() => document.getElementById('mode').textContent === 'ENDED'", timeout=60_000)
        # the lateral axis really moved on the page: its 10 mm raised cosine, in mm
        moved = page.evaluate("() => { const d = window.rthshilMonitor.axisCharts().x.z.data[2].filter(v => v !== null);"
                              " return Math.max(...d) - Math.min(...d); }")
        assert moved > 1.0
        rows = page.eval_on_selector_all("#trial-table tbody tr", "rs => rs.map(r => Number(r.dataset.eRmsRel))")
        assert rows == [t["e_rms_rel"] for t in out["trials"]]
        assert not errors, errors
    finally:
        run.close()
