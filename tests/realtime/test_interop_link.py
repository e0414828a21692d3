"""Interoperability with the RSI configs and peers labs already run (test peers written here from
the RSI formats, not with rthshil's codec)."""

import asyncio
import json
import re
import threading

import pytest

from rthshil.protocol.ethernet import load_ethernet_config
from rthshil.rsi.runner import ServerRunner
from rthshil.rsi.server import RsiServer
from rthshil.rsi.tasks import HoldTask

from ..conftest import DATA
from ..helpers.udppeers import answer_emulator, send_robot

KUKA = DATA / "kuka_example_ethernet.xml"


def _tech(kind, n, value="0.0", spacing=" "):
    return "<Tech" + "".join(f'{spacing}{kind}{n}{i}="{value}"' for i in range(1, 11)) + "/>"


def _controller(port, n, stop, replies):
    """A KR C4 as the RSI manual shows its datagram: every SEND group, Tech with odd spacing."""

    def message(k):
        ipoc = 4000 + 4 * k
        return ipoc, ('<Rob Type="KUKA">\r\n<RIst X="1200.0" Y="0.0" Z="900.0" A="0.0" B="180.0" C="0.0"/>'
                      '<RSol X="1200.0" Y="0.0" Z="900.0" A="0.0" B="180.0" C="0.0"/>'
                      '<AIPos A1="0.0" A2="-90.0" A3="90.0" A4="0.0" A5="0.0" A6="0.0"/>'
                      '<ASPos A1="0.0" A2="-90.0" A3="90.0" A4="0.0" A5="0.0" A6="0.0"/>'
                      '<EIPos E1="0.0" E2="0.0" E3="0.0" E4="0.0" E5="0.0" E6="0.0"/>'
                      '<ESPos E1="0.0" E2="0.0" E3="0.0" E4="0.0" E5="0.0" E6="0.0"/>'
                      '<MACur A1="0.1" A2="0.2" A3="0.3" A4="0.0" A5="0.0" A6="0.0"/>'
                      '<MECur E1="0.0" E2="0.0" E3="0.0" E4="0.0" E5="0.0" E6="0.0"/>'
                      '<Delay D="0"/>' + _tech("C", 1, "0.00000", "  ") +
                      '<DiL>0</DiL><Digout o1="0" o2="0" o3="0"/><Source1>0.0</Source1><OvPro R="100"/>'
                      f'<IPOC>{ipoc}</IPOC></Rob>')

    send_robot(port, n, stop, message, replies)


async def test_serve_answers_kukas_example_datagram_with_its_tech_group():
    cfg = load_ethernet_config(KUKA)
    runner = ServerRunner(RsiServer(cfg, HoldTask(), "127.0.0.1"), "127.0.0.1", 0, status_log=False)
    port = await runner.start()
    stop, replies = threading.Event(), []
    robot = asyncio.create_task(asyncio.to_thread(_controller, port, 100, stop, replies))
    summary = await runner.run(stop_when=lambda: robot.done(), stop_when_finished=False)
    assert summary["rejected"] == {} and summary["replies"] == 100 == len(replies)
    ipoc, reply = replies[-1]
    assert re.fullmatch(r'<Sen Type="ImFree">.*<IPOC>(\d+)</IPOC></Sen>', reply).group(1) == str(ipoc)
    tech = re.search(r"<Tech ([^/]*)/>", reply).group(1)
    assert re.findall(r'(T2\d+)="', tech) == [f"T2{i}" for i in range(1, 11)]
    assert re.search(r'<RKorr X="0.0000" Y="0.0000" Z="0.0000"', reply)


def test_the_emulator_speaks_kukas_example_config_and_reports_a_running_program():
    # a peer written from the formats: reads the emulator's <Rob>, answers with every RECEIVE element
    out, seen = answer_emulator(["--ethernet-config", str(KUKA), "--duration", "1", "--signal", "ProgStatus.R=3"],
                                '<EStr>peer</EStr><RKorr X="0.0" Y="0.0" Z="0.5" A="0.0" B="0.0" C="0.0"/>'
                                f'<DiO>0</DiO><FREE>0.0</FREE>{_tech("T", 2)}<Stop>0</Stop>', 5.0)
    summary = json.loads(out)
    # every reply accepted (timing is not the point here: the machine may be busy)
    assert summary["counters"]["rejected_replies"] == 0 and summary["counters"]["matched"] >= 0.5 * summary["cycles"]
    last = seen[-1]
    tech = re.search(r"<Tech ([^/]*)/>", last).group(1)
    assert re.findall(r'(C1\d+)="', tech) == [f"C1{i}" for i in range(1, 11)]
    assert re.search(r'<OvPro R="100', last)  # a program in RSI_MOVECORR runs at 100 % override
    for element in ("RIst", "RSol", "AIPos", "ASPos", "EIPos", "ESPos", "MACur", "MECur", "Delay"):
        assert f"<{element} " in last, element
    z = float(re.search(r'<RSol [^>]*Z="([-0-9.]+)"', last).group(1))
    assert z == pytest.approx(900.5, abs=1e-3)  # the peer's RKorr Z 0.5 mm is in force


