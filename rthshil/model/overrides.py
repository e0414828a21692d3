"""Scenario tools: dotted-key overrides (``--set ilc.lp=0.4``) and a TOML writer for scenarios.

:func:`apply_overrides` rebuilds the scenario from its mapping, so an overridden value is
checked exactly as if it were in a file (unknown key, wrong type, a limit out of range).
"""

from __future__ import annotations

import json
import tomllib
from typing import Any, TypeVar

from ..base.config import ConfigError, from_mapping, to_mapping
from .multiscenario import MultiAxisScenario
from .scenario import Scenario

S = TypeVar("S", Scenario, MultiAxisScenario)


def parse_value(text: str) -> Any:
    """A ``--set`` value as TOML would read it (``0.5``, ``true``, ``"lowpass"``), else the text."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_assignments(items: list[str] | None) -> dict[str, Any]:
    """``["ilc.lp=0.4", ...]`` as ``{"ilc.lp": 0.4, ...}``."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"--set takes KEY=VALUE, got '{item}'")
        out[key.strip()] = parse_value(value.strip())
    return out


def apply_overrides(scenario: S, overrides: dict[str, Any]) -> S:
    """Set dotted keys (``ilc.lp``) and rebuild, so every value is checked as in a file (a
    one-axis or a multi-axis scenario)."""
    data = to_mapping(scenario)
    for key, value in overrides.items():
        node = data
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"'{key}': '{part}' is not a table")
        node[parts[-1]] = value
    return from_mapping(type(scenario), data)


def dump_toml(data: dict[str, Any], prefix: str = "") -> str:
    """A small TOML writer for scenario tables (scalars, strings, arrays, sub-tables)."""
    lines, tables = [], []
    for key, value in data.items():
        if isinstance(value, dict):
            tables.append((key, value))
        else:
            lines.append(f"{key} = {json.dumps(value)}")
    text = "\n".join(lines) + ("\n" if lines else "")
    for key, value in tables:
        name = f"{prefix}{key}"
        text += f"\n[{name}]\n" + dump_toml(value, name + ".")
    return text
