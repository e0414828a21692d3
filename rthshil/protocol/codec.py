"""Encoding and decoding RSI datagrams, configured by the Ethernet config file.

:class:`RobDecoder` parses the controller's ``<Rob>`` datagrams safely: a size cap, no DTD,
no entity expansion, no network access, and every number checked to be finite. Whatever is
wrong raises :class:`Rejected` with a short reason the server counts. The root's type may be
spelled ``Type`` (controller) or ``TYPE`` (some simulators); whitespace, CR/LF and elements the
config does not list are accepted. Elements the config lists but a datagram lacks are left
out of the result (the task decides whether it can do without them).

:class:`SenEncoder` builds ``<Sen Type="SENTYPE">`` replies with the RECEIVE elements of the
config in their order. Its template is made once; a reply costs one string format.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from xml.sax.saxutils import escape

from lxml import etree

from .ethernet import EthernetConfig

MAX_DATAGRAM = 4096

_PARSER = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, huge_tree=False,
                          remove_comments=True, remove_pis=True, collect_ids=False)


class Rejected(ValueError):
    """A datagram the server does not act on; ``reason`` is a counter name."""

    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


@dataclass(slots=True)
class RobMessage:
    ipoc: int
    type: str | None
    values: dict[str, tuple[float, ...] | float | str] = field(default_factory=dict)

    def pose(self, element: str = "RIst") -> tuple[float, ...] | None:
        v = self.values.get(element)
        return v if isinstance(v, tuple) else None


def parse_safely(data: bytes, root_tag: str, max_size: int) -> etree._Element:
    """Parse one datagram: size cap, no DTD or entities, no network; the root must be ``root_tag``."""
    if len(data) > max_size:
        raise Rejected("oversize", f"{len(data)} bytes")
    if b"<!" in data:  # DOCTYPE, ENTITY, CDATA: never sent by a controller or a server
        raise Rejected("dtd_or_entity")
    try:
        root = etree.fromstring(data, _PARSER)
    except (etree.XMLSyntaxError, ValueError) as exc:
        raise Rejected("malformed", str(exc)[:80]) from None
    if root.tag != root_tag:
        raise Rejected(f"not_{root_tag.lower()}", f"<{root.tag}>")
    return root


class RobDecoder:
    """Parses ``<Rob>`` datagrams by the SEND part of an Ethernet config."""

    def __init__(self, config: EthernetConfig, max_size: int = MAX_DATAGRAM):
        self.max_size = max_size
        self.elements = config.send_elements()

    def decode(self, data: bytes) -> RobMessage:
        root = parse_safely(data, "Rob", self.max_size)
        ipoc_el = root.find("IPOC")
        if ipoc_el is None or ipoc_el.text is None:
            raise Rejected("empty" if len(root) == 0 else "no_ipoc")
        text = ipoc_el.text.strip()
        if len(text) > 19:  # beyond a 63-bit counter (and no 4300-digit int parse on the hot path)
            raise Rejected("bad_ipoc", text[:20])
        try:
            ipoc = int(text)
        except ValueError:
            raise Rejected("bad_ipoc", text[:20]) from None
        if not 0 <= ipoc < 1 << 63:
            raise Rejected("bad_ipoc", str(ipoc))
        msg = RobMessage(ipoc, root.get("Type") or root.get("TYPE"))
        for name, ch in self.elements.items():
            el = root.find(name)
            if el is None:
                continue
            if ch.attributes:
                vals = []
                for a in ch.attributes:
                    raw = el.get(a)
                    if raw is None:
                        raise Rejected("missing_attribute", f"{name}.{a}")
                    vals.append(_number(raw, ch.type, f"{name}.{a}"))
                msg.values[name] = tuple(vals) if len(vals) > 1 or name != "Delay" else vals[0]
            else:
                text = (el.text or "").strip()
                msg.values[name] = text if ch.type == "STRING" else _number(text, ch.type, name)
        return msg


def _number(raw: str, typ: str, where: str) -> float:
    try:
        v = float(raw)
    except ValueError:
        raise Rejected("bad_number", f"{where}={raw[:20]}") from None
    if not math.isfinite(v):
        raise Rejected("non_finite", where)
    if typ == "LONG" or typ == "BOOL":
        return int(v)
    return v


class Encoder:
    """Builds a datagram ``<root Type="...">`` from a list of channels, in their order.

    One value per *slot*: a channel with several attributes (``DEF_RIst``: X..C) takes one value
    per attribute, every other channel one value. :meth:`encode` takes them as a sequence. The
    template is made once; a datagram costs one string format.
    """

    def __init__(self, root: str, type_value: str, channels, precision: int = 4):
        slots: list[str] = []
        kinds: list[str] = []
        parts = [f'<{root} Type="{escape(type_value, {chr(34): "&quot;"})}">']
        groups: dict[str, list[tuple[int, str]]] = {}
        order: list[str] = []
        for ch in channels:
            if ch.element not in groups:
                order.append(ch.element)
                groups[ch.element] = []
            if ch.attributes:
                for a in ch.attributes:
                    groups[ch.element].append((len(slots), a))
                    slots.append(f"{ch.element}.{a}" if ch.tag.startswith("DEF_") else ch.tag)
                    kinds.append(ch.type)
            else:
                groups[ch.element].append((len(slots), ""))
                slots.append(ch.tag)
                kinds.append(ch.type)
        for element in order:
            entries = groups[element]
            if entries[0][1]:  # attributes of one element
                attrs = " ".join(f'{a}="{{{i}}}"' for i, a in entries)
                parts.append(f"<{element} {attrs}/>")
            else:
                (i, _), = entries
                parts.append(f"<{element}>{{{i}}}</{element}>")
        parts.append(f"<IPOC>{{ipoc}}</IPOC></{root}>")
        self.slots: tuple[str, ...] = tuple(slots)
        self._kinds = tuple(kinds)
        self._template = "".join(parts)
        self._fmt = f"{{:.{precision}f}}"

    def format_values(self, values) -> list[str]:
        out = []
        for k, v in zip(self._kinds, values):
            if k == "DOUBLE":
                out.append(self._fmt.format(v))
            elif k == "BOOL":
                out.append("1" if v else "0")
            elif k == "LONG":
                out.append(str(int(v)))
            else:
                out.append(escape(str(v)))
        return out

    def encode(self, ipoc: int, values) -> bytes:
        return self._template.format(*self.format_values(values), ipoc=ipoc).encode()


class SenEncoder(Encoder):
    """``<Sen Type="SENTYPE">`` replies by the RECEIVE part (slots ``DEF_EStr``, ``RKorr.X`` ..., ``Stop``)."""

    def __init__(self, config: EthernetConfig, precision: int = 4):
        super().__init__("Sen", config.sentype, config.receive, precision)
        self.sentype = config.sentype


class RobEncoder(Encoder):
    """``<Rob Type="KUKA">`` datagrams by the SEND part (slots ``RIst.X`` ..., ``Delay.D``)."""

    def __init__(self, config: EthernetConfig, precision: int = 5):
        super().__init__("Rob", "KUKA", config.send, precision)


class SenDecoder:
    """Parses ``<Sen>`` replies by the RECEIVE part: {tag: value} for every tag present.

    A tag the reply lacks is absent from the result (the controller then applies HOLDON).
    The same safety rules as for ``<Rob>``: size cap, no DTD, no entities, finite numbers.
    """

    def __init__(self, config: EthernetConfig, max_size: int = MAX_DATAGRAM):
        self.max_size = max_size
        self.sentype = config.sentype
        self.channels = config.receive

    def decode(self, data: bytes) -> tuple[int, str | None, dict[str, float | str]]:
        root = parse_safely(data, "Sen", self.max_size)
        ipoc_el = root.find("IPOC")
        try:
            ipoc = int((ipoc_el.text or "").strip()) if ipoc_el is not None else -1
        except ValueError:
            raise Rejected("bad_ipoc") from None
        if ipoc < 0:
            raise Rejected("no_ipoc")
        values: dict[str, float | str] = {}
        for ch in self.channels:
            el = root.find(ch.element)
            if el is None:
                continue
            if ch.attributes:
                if ch.tag.startswith("DEF_Tech."):  # technology parameters sent to the controller
                    raws = [el.get(a) for a in ch.attributes]
                    if all(r is not None for r in raws):
                        values[ch.tag] = tuple(_number(r, ch.type, f"{ch.tag}.{a}")  # type: ignore[misc]
                                               for r, a in zip(raws, ch.attributes))
                    continue
                if ch.tag.startswith("DEF_"):
                    continue  # the other runtime groups are never received
                raw = el.get(ch.attributes[0])
                if raw is not None:
                    values[ch.tag] = _number(raw, ch.type, ch.tag)
            else:
                text = (el.text or "").strip()
                values[ch.tag] = text if ch.type == "STRING" else _number(text, ch.type, ch.tag)
        return ipoc, root.get("Type") or root.get("TYPE"), values
