"""``rthshil site --lab rsi``: the site's RSI server for a KR C4 and the cell's sensor, here the KR C4
emulator over UDP and a simulated sensor on python-can's virtual bus (its own "cell"), driven by
openseespy's genericClient: the same floors as the all-numerical frame."""

import asyncio
import itertools
import json
import re
import sys

import can

from ftsensor import SimulatedSensor
from rsi_emulator.emulator import Emulator, EmulatorSettings
from rthshil.model.overrides import apply_overrides
from rthshil.model.scenario import load_scenario
from rthshil.protocol.ethernet import default_config_path, load_ethernet_config
from rthshil.rsi.settings import load_serve_config
from rthshil.site.run import SiteRun, run_rsi_site

from ..helpers.opensees import needs_openseespy
from ..helpers.site import FRAME, errors, frame

pytestmark = needs_openseespy
_n = itertools.count()


def test_the_rsi_lab_behind_the_site_gives_the_elastic_frame(tmp_path):
    sc = apply_overrides(load_scenario("kist-table1"), {
        "specimen.model": "spring", "specimen.stiffness_n_per_m": 2e4, "specimen.mass_kg": 0.0,
        "specimen.damping_n_s_per_m": 0.0, "site.stiffness_n_per_m": [2e4], "site.slow.settle_s": 0.03,
        "site.slow.average_s": 0.012, "site.slow.max_speed_mm_s": 60.0, "site.settle_s": 0.2})
    out = tmp_path / "hybrid.json"
    args = ["--duration", "0.5"]

    async def main():
        channel = f"site-rsi-lab-{next(_n)}"
        eth = load_ethernet_config(default_config_path("cartesian"))
        emu = Emulator(eth, EmulatorSettings(server=("127.0.0.1", 0), actuator="kr16", pre_delay_s=0.010,
                                             post_delay_s=0.010), sc, status_stream=None)
        dev = can.Bus(interface="virtual", channel=channel)
        sim = SimulatedSensor(dev, wrench=emu.wrench)
        sim.start()
        jobs = []

        def announce(text):
            m = re.search(r"RSI server on 127\.0\.0\.1:(\d+)", text)
            if m:  # the controller's side: the KR C4 starts RSI
                jobs.append(asyncio.ensure_future(emu.run(("127.0.0.1", int(m.group(1))))))
            m = re.search(r"generic-client over TCP on 127\.0\.0\.1:(\d+)", text)
            if m:
                jobs.append(asyncio.ensure_future(asyncio.create_subprocess_exec(
                    sys.executable, str(FRAME), "--storey1", "generic", "--port", m.group(1), "--out", str(out),
                    *args)))

        try:
            summary = await run_rsi_site(sc, load_serve_config(None), eth, "127.0.0.1", "127.0.0.1", 0,
                                         SiteRun("generic-client", "tcp", "127.0.0.1", 0, "127.0.0.1", "slow", 60.0),
                                         can=f"virtual:{channel}", announce=announce)
            client = await jobs[1]
            await asyncio.wait_for(client.wait(), 30)
            emu.stop_requested = True
            await asyncio.wait_for(jobs[0], 30)
        finally:
            sim.stop()
            dev.shutdown()
        return summary

    summary = asyncio.run(main())
    assert summary["lab"] == "rsi" and summary["fault"] is None and summary["ended"] == "DIE", summary["faults"]
    assert summary["server"]["clipped"] == 0
    for floor, (peak, rms) in errors(json.loads(out.read_text()), frame(tmp_path, "elastic", *args)).items():
        assert peak <= 0.01 and rms <= 0.01, (floor, peak, rms)
