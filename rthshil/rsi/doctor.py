"""``rthshil doctor``: do the cell's files agree with each other, and is this host ready?

Files (always checked):

* the cell TOML loads (unknown keys, types);
* the Ethernet config XML loads, and its port and SENTYPE are the ones the TOML says the
  controller is set up for;
* RECEIVE has what the server sends: ``RKorr.X``, ``RKorr.Y``, ``RKorr.Z`` as DOUBLE and
  ``Stop`` as BOOL; SEND has ``DEF_RIst`` (the rths and sine tasks need the actual pose);
* the signal flow (``.rsix`` or ``.rsi.xml``) reads this Ethernet config file, wires the
  outputs of the RKorr channels to POSCORR's CorrX/Y/Z and Stop to STOP at the channels'
  INDX (0-based in RSI 4+, 1-based in RSI 3), and its POSCORR limits and POSCORRMON bound are
  no tighter than the server's own bounds; its ETHERNET Timeout allows the server's watchdog;
* the KRL program creates that signal flow, switches RSI on in the TOML's correction mode and
  at the TOML's cycle (``#IPO_FAST`` 4 ms, ``#IPO`` 12 ms), and calls RSI_MOVECORR and RSI_OFF.

Host (skipped with ``--offline``): PREEMPT_RT kernel, permission for SCHED_FIFO and the
memlock limit the TOML asks for, the clock source, and the CAN interface being up.
Each problem is printed with its fix; the exit code is 1 when there is any.
"""

from __future__ import annotations

import os
import re
import resource
from dataclasses import dataclass
from pathlib import Path

from lxml import etree

from ..base.config import ConfigError
from ..protocol.cycle import CYCLES_MS
from ..protocol.ethernet import EthernetConfig, load_ethernet_config
from .settings import ServeConfig, load_serve_config


@dataclass
class Finding:
    ok: bool
    what: str
    fix: str = ""


class Doctor:
    def __init__(self) -> None:
        self.findings: list[Finding] = []

    def ok(self, what: str) -> None:
        self.findings.append(Finding(True, what))

    def problem(self, what: str, fix: str) -> None:
        self.findings.append(Finding(False, what, fix))

    @property
    def problems(self) -> list[Finding]:
        return [f for f in self.findings if not f.ok]

    # -- files ------------------------------------------------------------------------------------
    def check_files(self, config_path: str) -> None:
        try:
            cfg = load_serve_config(config_path)
        except ConfigError as exc:
            self.problem(f"{config_path}: {exc}", "correct the key or value named")
            return
        self.ok(f"{config_path} loads")
        srv = cfg.server
        try:
            eth = load_ethernet_config(cfg.path(srv.ethernet_config) if srv.ethernet_config else None)
        except ConfigError as exc:
            self.problem(str(exc), "repair the Ethernet config XML (the same file goes to the controller)")
            return
        self.ok(f"Ethernet config {eth.path} loads")
        self._check_ethernet(cfg, eth)
        if srv.signal_flow:
            self._check_signal_flow(cfg, eth, cfg.path(srv.signal_flow))
        else:
            self.problem("the TOML names no signal flow ([server] signal_flow)",
                         "set signal_flow = \"krc4/RTHS_RSI.rsix\" (RSI 3: krc4/RTHS_RSI.rsi.xml)")
        if srv.krl_program:
            self._check_krl(cfg, cfg.path(srv.krl_program), Path(srv.signal_flow).name if srv.signal_flow else "")
        else:
            self.problem("the TOML names no KRL program ([server] krl_program)", "set krl_program = \"krc4/RTHS_RSI.src\"")

    def _check_ethernet(self, cfg: ServeConfig, eth: EthernetConfig) -> None:
        srv = cfg.server
        if srv.port and srv.port != eth.port:
            self.problem(f"port: the TOML says the controller sends to {srv.port}, the Ethernet config has <PORT>{eth.port}",
                         "make [server] port and <PORT> the same (the controller uses the XML's)")
        else:
            self.ok(f"port {eth.port}")
        if srv.sentype and srv.sentype != eth.sentype:
            self.problem(f"SENTYPE: the TOML expects '{srv.sentype}', the Ethernet config has <SENTYPE>{eth.sentype}",
                         "make [server] sentype and <SENTYPE> the same; the controller drops replies of another Type")
        else:
            self.ok(f"SENTYPE {eth.sentype}")
        if eth.onlysend:
            self.problem("<ONLYSEND> is TRUE: the controller would not read the server's corrections",
                         "set <ONLYSEND>FALSE</ONLYSEND>")
        receive = {c.tag: c for c in eth.receive}
        for tag, typ in (("RKorr.X", "DOUBLE"), ("RKorr.Y", "DOUBLE"), ("RKorr.Z", "DOUBLE"), ("Stop", "BOOL")):
            ch = receive.get(tag)
            if ch is None:
                self.problem(f"RECEIVE has no element {tag}: the server cannot send it",
                             f"add <ELEMENT TAG=\"{tag}\" TYPE=\"{typ}\" INDX=\"..\" HOLDON=\"1\" /> to RECEIVE")
            elif ch.type != typ:
                self.problem(f"RECEIVE element {tag} has TYPE {ch.type}, the server sends {typ}", f"set TYPE=\"{typ}\"")
            else:
                self.ok(f"RECEIVE {tag} ({typ}, INDX {ch.index})")
        if not any(c.tag == "DEF_RIst" for c in eth.send):
            self.problem("SEND has no DEF_RIst: the tasks need the robot's actual pose",
                         "add <ELEMENT TAG=\"DEF_RIst\" TYPE=\"DOUBLE\" INDX=\"INTERNAL\" /> to SEND")
        else:
            self.ok("SEND DEF_RIst")

    def _check_signal_flow(self, cfg: ServeConfig, eth: EthernetConfig, path: Path) -> None:
        try:
            root = etree.parse(str(path), etree.XMLParser(resolve_entities=False, no_network=True)).getroot()
        except (OSError, etree.XMLSyntaxError) as exc:
            self.problem(f"signal flow {path}: {exc}", "put the .rsix (or .rsi.xml) beside the Ethernet config")
            return
        base = int(root.get("Indexing", "0"))
        objs = {o.get("Name"): o for o in root.findall("Object")}

        def param(obj: str, name: str) -> str | None:
            o = objs.get(obj)
            el = o.find(f"Parameter[@Name='{name}']") if o is not None else None
            return el.get("Value") if el is not None else None

        eth_obj = next((n for n, o in objs.items() if o.get("Type") == "ETHERNET"), None)
        if eth_obj is None:
            self.problem(f"{path.name}: no ETHERNET object", "add ETHERNET1 reading the Ethernet config")
            return
        conf = param(eth_obj, "ConfigFile")
        if conf != Path(eth.path).name:
            self.problem(f"{path.name}: {eth_obj} reads ConfigFile '{conf}', the server reads '{Path(eth.path).name}'",
                         "make both name the same Ethernet config file")
        else:
            self.ok(f"{path.name}: {eth_obj} reads {conf}")
        timeout = int(param(eth_obj, "Timeout") or 0)
        if timeout * cfg.server.cycle_ms <= cfg.server.watchdog_ms:
            self.problem(f"{path.name}: Timeout {timeout} cycles ({timeout * cfg.server.cycle_ms:g} ms) is not longer "
                         f"than the server's watchdog ({cfg.server.watchdog_ms:g} ms)",
                         "raise Timeout (100 is usual) or shorten [server] watchdog_ms")
        links = [(lk.get("From"), lk.get("FromPort"), lk.get("To"), lk.get("ToPort")) for lk in root.findall("Link")]
        receive = {c.tag: c for c in eth.receive}
        for tag, target in (("RKorr.X", "CorrX"), ("RKorr.Y", "CorrY"), ("RKorr.Z", "CorrZ"), ("Stop", "In")):
            ch = receive.get(tag)
            if ch is None or not ch.index.isdigit():
                continue  # reported with the Ethernet config
            port = str(int(ch.index) - 1 + base)
            want_to = "STOP" if tag == "Stop" else "POSCORR"
            wired = [lk for lk in links if lk[0] == eth_obj and lk[1] == port and lk[3] == target
                     and objs.get(lk[2]) is not None and objs[lk[2]].get("Type") == want_to]
            if not wired:
                self.problem(f"{path.name}: {tag} (INDX {ch.index}) is not wired from {eth_obj} output {port} to "
                             f"{want_to}.{target}", f"link {eth_obj} output {port} to {want_to}.{target}")
            else:
                self.ok(f"{path.name}: {tag} -> {want_to}.{target}")
        pc = next((n for n, o in objs.items() if o.get("Type") == "POSCORR"), None)
        lim = cfg.limits
        if pc is None:
            self.problem(f"{path.name}: no POSCORR object", "add POSCORR (RefCorrSys Base) with limits")
        else:
            lo, hi = float(param(pc, "LowerLimZ") or 0), float(param(pc, "UpperLimZ") or 0)
            if -lo < lim.max_translation_mm or hi < lim.max_translation_mm:
                self.problem(f"{path.name}: POSCORR Z limits [{lo:g}, {hi:g}] mm are tighter than the server's "
                             f"+-{lim.max_translation_mm:g} mm: corrections would be cut by the controller",
                             "widen LowerLimZ/UpperLimZ or lower [limits] max_translation_mm")
            else:
                self.ok(f"{path.name}: POSCORR Z [{lo:g}, {hi:g}] mm")
            if (param(pc, "RefCorrSys") or "Base") != "Base":
                self.problem(f"{path.name}: POSCORR RefCorrSys is {param(pc, 'RefCorrSys')}", "set RefCorrSys to Base")
        mon = next((n for n, o in objs.items() if o.get("Type") == "POSCORRMON"), None)
        if mon is None:
            self.problem(f"{path.name}: no POSCORRMON object", "add POSCORRMON (MaxTrans, MaxRotAngle)")
        elif float(param(mon, "MaxTrans") or 0) < lim.max_translation_mm:
            self.problem(f"{path.name}: POSCORRMON MaxTrans {param(mon, 'MaxTrans')} mm is below the server's bound",
                         "raise MaxTrans above [limits] max_translation_mm")
        else:
            self.ok(f"{path.name}: POSCORRMON MaxTrans {param(mon, 'MaxTrans')} mm")
        if not any(o.get("Type") == "STOP" for o in objs.values()):
            self.problem(f"{path.name}: no STOP object: the server's Stop would not end RSI_MOVECORR", "add STOP")

    def _check_krl(self, cfg: ServeConfig, path: Path, flow_name: str) -> None:
        try:
            text = path.read_text(errors="replace")
        except OSError as exc:
            self.problem(f"KRL program {path}: {exc}", "put RTHS_RSI.src beside the other controller files")
            return
        code = "\n".join(line.split(";", 1)[0] for line in text.splitlines())  # KRL comments start with ;
        m = re.search(r'RSI_CREATE\(\s*"([^"]+)"', code, re.I)
        expected = Path(flow_name).name.replace(".rsi.xml", ".rsi")
        if m is None:
            self.problem(f"{path.name}: no RSI_CREATE", "create the signal flow with RSI_CREATE(\"RTHS_RSI.rsix\", ...)")
        elif expected and m.group(1) not in (flow_name, expected):
            self.problem(f"{path.name}: RSI_CREATE(\"{m.group(1)}\") but the TOML's signal flow is {flow_name}",
                         "make the KRL and [server] signal_flow name the same file")
        else:
            self.ok(f"{path.name}: RSI_CREATE(\"{m.group(1)}\")")
        m = re.search(r"RSI_ON\(\s*#(\w+)\s*(?:,\s*#(\w+))?", code, re.I)
        if m is None:
            self.problem(f"{path.name}: no RSI_ON", "add RSI_ON(#ABSOLUTE, #IPO_FAST)")
        else:
            mode, ipo = m.group(1).lower(), (m.group(2) or "IPO").upper()
            if mode != cfg.server.correction:
                self.problem(f"{path.name}: RSI_ON(#{m.group(1)}) but the TOML's correction mode is {cfg.server.correction}",
                             "the server's corrections are absolute: use RSI_ON(#ABSOLUTE, #IPO_FAST)")
            else:
                self.ok(f"{path.name}: RSI_ON(#{m.group(1)})")
            cycle = CYCLES_MS.get(ipo)
            if cycle is None:
                self.problem(f"{path.name}: RSI_ON(..., #{ipo}) is not an RSI cycle", "use #IPO_FAST (4 ms) or #IPO (12 ms)")
            elif cycle != cfg.server.cycle_ms:
                self.problem(f"{path.name}: RSI_ON(..., #{ipo}) runs a {cycle:g} ms cycle, the TOML says "
                             f"{cfg.server.cycle_ms:g} ms: the rths task would integrate "
                             f"{cfg.server.cycle_ms:g} ms of model per {cycle:g} ms of robot",
                             "make [server] cycle_ms and the RSI_ON cycle agree")
            else:
                self.ok(f"{path.name}: RSI_ON cycle #{ipo} = [server] cycle_ms {cycle:g} ms")
        for call in ("RSI_MOVECORR", "RSI_OFF"):
            if not re.search(call + r"\s*\(", code, re.I):
                self.problem(f"{path.name}: no {call}()", f"add {call}() after RSI_ON")

    # -- host -------------------------------------------------------------------------------------
    def check_host(self, config_path: str) -> None:
        try:
            cfg = load_serve_config(config_path)
        except ConfigError:
            return
        uname = os.uname()
        flag = Path("/sys/kernel/realtime")
        rt = "PREEMPT_RT" in uname.version or (flag.exists() and flag.read_text().strip() == "1")
        if rt:
            self.ok(f"kernel {uname.release} is PREEMPT_RT")
        else:
            self.problem(f"kernel {uname.release} is not PREEMPT_RT", "install a PREEMPT_RT kernel (see deploy/linux/rt-tune.sh)")
        if cfg.realtime.priority is not None:
            soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
            if os.geteuid() != 0 and soft < cfg.realtime.priority:
                self.problem(f"SCHED_FIFO priority {cfg.realtime.priority} not permitted (rtprio limit {soft})",
                             "install deploy/linux/rthshil.service (LimitRTPRIO) or the limits.d entry of rt-tune.sh")
            else:
                self.ok(f"SCHED_FIFO priority {cfg.realtime.priority} permitted")
        if cfg.realtime.lock_memory:
            soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
            if os.geteuid() != 0 and soft != resource.RLIM_INFINITY and soft < 512 * 2 ** 20:
                self.problem(f"memlock limit {soft} bytes is too small for mlockall", "set LimitMEMLOCK=infinity")
            else:
                self.ok("memory locking permitted")
        cs = Path("/sys/devices/system/clocksource/clocksource0/current_clocksource")
        source = cs.read_text().strip() if cs.exists() else "unknown"
        if source != "tsc":
            self.problem(f"clock source is {source}, not tsc", "check the BIOS/VM; echo tsc > .../current_clocksource")
        else:
            self.ok("clock source tsc")
        if cfg.sensor.interface == "socketcan":
            state = Path(f"/sys/class/net/{cfg.sensor.channel}/operstate")
            if not state.exists():
                self.problem(f"CAN interface {cfg.sensor.channel} does not exist", f"deploy/linux/can-setup.sh {cfg.sensor.channel}")
            elif state.read_text().strip() not in ("up", "unknown"):
                self.problem(f"CAN interface {cfg.sensor.channel} is {state.read_text().strip()}",
                             f"deploy/linux/can-setup.sh {cfg.sensor.channel}")
            else:
                self.ok(f"CAN interface {cfg.sensor.channel} is up")


def run_doctor(config_path: str, offline: bool) -> Doctor:
    d = Doctor()
    d.check_files(config_path)
    if not offline:
        d.check_host(config_path)
    return d
