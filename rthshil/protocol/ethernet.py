"""The RSI Ethernet configuration file, read by the PC exactly as the KR C4 reads it.

``<CONFIG>`` gives the PC's address and port (where the controller sends), ``SENTYPE`` (the
``Type`` of the PC's replies) and ``ONLYSEND``. ``<SEND>`` lists what the controller sends in
each ``<Rob>`` datagram; ``<RECEIVE>`` what it expects back in ``<Sen>``. Tags:

* ``DEF_...`` are the runtime's own groups: ``DEF_RIst`` (actual Cartesian pose, attributes X Y
  Z A B C, mm and deg), ``DEF_RSol`` (set-point pose), ``DEF_AIPos``/``DEF_ASPos`` (axis
  angles A1..A6, deg), ``DEF_EIPos``/``DEF_ESPos`` (external axes E1..E6), ``DEF_MACur``/
  ``DEF_MECur`` (motor currents), ``DEF_Delay`` (``<Delay D="n"/>``, late packets),
  ``DEF_EStr`` (a message string, ``<EStr>``) and the technology parameters ``DEF_Tech.Cn``
  (main run) and ``DEF_Tech.Tn`` (advance run), n = 1..10: group n is ten attributes of one
  ``<Tech>`` element, ``Cn1`` .. ``Cn10`` (group 1: ``C11`` .. ``C110``). KUKA's example config
  has ``DEF_Tech.C1`` in SEND and ``DEF_Tech.T2`` in RECEIVE.
* A dotted user tag ``Name.attr`` is attribute ``attr`` of element ``Name`` (``RKorr.Z``,
  ``Digout.o1``); an undotted user tag is a text element (``<Stop>0</Stop>``).

Types are BOOL, STRING, LONG and DOUBLE; at most 64 channels; ``HOLDON="1"`` makes the
controller keep the last value when a reply lacks the element. IPOC is added by the runtime.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from lxml import etree

from ..base.config import ConfigError

TYPES = ("BOOL", "STRING", "LONG", "DOUBLE")
DEF_GROUPS: dict[str, tuple[str, ...]] = {
    "RIst": ("X", "Y", "Z", "A", "B", "C"),
    "RSol": ("X", "Y", "Z", "A", "B", "C"),
    "AIPos": ("A1", "A2", "A3", "A4", "A5", "A6"),
    "ASPos": ("A1", "A2", "A3", "A4", "A5", "A6"),
    "EIPos": ("E1", "E2", "E3", "E4", "E5", "E6"),
    "ESPos": ("E1", "E2", "E3", "E4", "E5", "E6"),
    "MACur": ("A1", "A2", "A3", "A4", "A5", "A6"),
    "MECur": ("E1", "E2", "E3", "E4", "E5", "E6"),
    "Delay": ("D",),
    "EStr": (),
}
# DEF_Tech.C1 .. C10 and T1 .. T10: ten attributes of <Tech> each
TECH_GROUPS: dict[str, tuple[str, ...]] = {
    f"Tech.{kind}{n}": tuple(f"{kind}{n}{i}" for i in range(1, 11)) for kind in "CT" for n in range(1, 11)
}
MAX_CHANNELS = 64


@dataclass(frozen=True)
class Channel:
    """One ELEMENT of the SEND or RECEIVE part."""

    tag: str  # as written: DEF_RIst, RKorr.Z, Stop
    type: str
    index: str  # INTERNAL or a number
    holdon: bool
    element: str  # XML element in the datagram: RIst, RKorr, Stop
    attributes: tuple[str, ...]  # attributes it fills; () for a text element


@dataclass(frozen=True)
class EthernetConfig:
    path: str
    ip: str
    port: int
    sentype: str
    onlysend: bool
    send: tuple[Channel, ...]
    receive: tuple[Channel, ...]

    def receive_tags(self) -> tuple[str, ...]:
        return tuple(c.tag for c in self.receive)

    def correction_space(self) -> str:
        """``axis`` when RECEIVE has axis corrections (AK) and no Cartesian ones (RKorr), else
        ``cartesian``."""
        tags = self.receive_tags()
        if any(t.startswith("AK.") for t in tags) and not any(t.startswith("RKorr.") for t in tags):
            return "axis"
        return "cartesian"

    def send_elements(self) -> dict[str, Channel]:
        """SEND channels by XML element (dotted user tags of one element merged)."""
        out: dict[str, Channel] = {}
        for c in self.send:
            if c.element in out and c.attributes:
                prev = out[c.element]
                out[c.element] = Channel(prev.tag, prev.type, prev.index, prev.holdon, prev.element,
                                         prev.attributes + c.attributes)
            else:
                out[c.element] = c
        return out


_SAFE = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, huge_tree=False,
                        remove_comments=True, remove_pis=True)


def default_config_path(space: str = "cartesian") -> Path:
    """The Ethernet config shipped with rthshil: Cartesian RKorr (identical to
    deploy/krc4/RTHS_RSI_ETHERNET.xml), or ``space="axis"``: AK axis corrections."""
    name = "RTHS_RSI_ETHERNET_AK.xml" if space == "axis" else "RTHS_RSI_ETHERNET.xml"
    return Path(str(resources.files("rthshil.protocol") / name))


def load_ethernet_config(path: str | Path | None = None) -> EthernetConfig:
    p = Path(path) if path is not None else default_config_path()
    try:
        root = etree.parse(str(p), _SAFE).getroot()
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read the Ethernet config ({exc})") from exc
    except etree.XMLSyntaxError as exc:
        raise ConfigError(f"{p}: not well-formed XML: {exc}") from exc
    return parse_ethernet_config(root, str(p))


def parse_ethernet_config(root: etree._Element, where: str = "<string>") -> EthernetConfig:
    if root.tag != "ROOT":
        raise ConfigError(f"{where}: the root element must be <ROOT>, found <{root.tag}>")
    cfg = root.find("CONFIG")
    if cfg is None:
        raise ConfigError(f"{where}: no <CONFIG> section")

    def text(name: str, default: str | None = None) -> str:
        el = cfg.find(name)
        if el is None or el.text is None or not el.text.strip():
            if default is not None:
                return default
            raise ConfigError(f"{where}: <CONFIG> lacks <{name}>")
        return el.text.strip()

    try:
        port = int(text("PORT"))
    except ValueError:
        raise ConfigError(f"{where}: <PORT> must be a number") from None
    if not 0 < port < 65536:
        raise ConfigError(f"{where}: <PORT> {port} is out of range")
    onlysend = text("ONLYSEND", "FALSE").upper()
    if onlysend not in ("TRUE", "FALSE"):
        raise ConfigError(f"{where}: <ONLYSEND> must be TRUE or FALSE")
    send = _channels(root, "SEND", where)
    receive = _channels(root, "RECEIVE", where)
    if len(send) + len(receive) > MAX_CHANNELS:
        raise ConfigError(f"{where}: {len(send) + len(receive)} channels, RSI allows {MAX_CHANNELS}")
    return EthernetConfig(where, text("IP_NUMBER"), port, text("SENTYPE"), onlysend == "TRUE", send, receive)


def _channels(root: etree._Element, part: str, where: str) -> tuple[Channel, ...]:
    sec = root.find(f"{part}/ELEMENTS")
    if sec is None:
        return ()
    out = []
    seen = set()
    for el in sec.findall("ELEMENT"):
        tag, typ = el.get("TAG"), (el.get("TYPE") or "").upper()
        line = f"{where}:{el.sourceline}"
        if not tag:
            raise ConfigError(f"{line}: an ELEMENT of <{part}> has no TAG")
        if typ not in TYPES:
            raise ConfigError(f"{line}: ELEMENT {tag} has TYPE '{el.get('TYPE')}' (use {', '.join(TYPES)})")
        if tag in seen:
            raise ConfigError(f"{line}: ELEMENT {tag} appears twice in <{part}>")
        seen.add(tag)
        if tag.startswith("DEF_"):
            name = tag[4:]
            if name in TECH_GROUPS:
                element, attrs = "Tech", TECH_GROUPS[name]
            elif name in DEF_GROUPS:
                element, attrs = name, DEF_GROUPS[name]
            else:
                raise ConfigError(f"{line}: unknown runtime tag {tag} (known: DEF_{', DEF_'.join(DEF_GROUPS)}, "
                                  "DEF_Tech.C1..C10, DEF_Tech.T1..T10)")
        elif "." in tag:
            element, _, attr = tag.partition(".")
            attrs = (attr,)
        else:
            element, attrs = tag, ()
        out.append(Channel(tag, typ, el.get("INDX", ""), el.get("HOLDON", "0") == "1", element, attrs))
    return tuple(out)
