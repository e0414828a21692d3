"""The 1 kHz chain runs in plain Python floats.

A numpy scalar anywhere in the chain (an actuator's coefficient, a filter's constant) spreads:
the actuator's position becomes one, then the specimen's state, its force, the NPC's and the
numerical model's. The results are the same bits, but every step is about twice as slow
(``rthshil bench virtual``). These tests walk the objects of a campaign after it ran and name
any numpy scalar left in their state.
"""

from __future__ import annotations

import numpy as np
import pytest

from rthshil.model.overrides import apply_overrides
from rthshil.model.scenario import load_scenario
from rthshil.studies.virtual import VirtualExperiment
from rthshil.transfer.registry import ACTUATORS
from rthshil.transfer.settings import TransferSettings


def numpy_scalars(root: object, max_depth: int = 5) -> list[str]:
    """Paths of the attributes (also inside tuples and lists) that hold numpy scalars, in the
    project's own objects reachable from ``root``."""
    found: list[str] = []
    seen: set[int] = set()

    def walk(obj: object, path: str, depth: int) -> None:
        if id(obj) in seen or depth > max_depth:
            return
        seen.add(id(obj))
        for name, value in vars(obj).items():
            where = f"{path}.{name}"
            if isinstance(value, np.generic):
                found.append(where)
            elif isinstance(value, (tuple, list)):
                if any(isinstance(v, np.generic) for v in value[:64]):
                    found.append(where + "[...]")
            elif hasattr(value, "__dict__") and not isinstance(value, type) \
                    and type(value).__module__.startswith(("rthshil", "ftsensor", "rsi_emulator")):
                walk(value, where, depth + 1)

    walk(root, "experiment", 0)
    return found


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_a_campaign_leaves_no_numpy_scalar_in_the_loop(table1, actuator):
    ex = VirtualExperiment(table1, TransferSettings.of(table1, actuator, 0.010))
    ex.run(2)
    assert numpy_scalars(ex) == []


@pytest.mark.parametrize("compensator", ["extrapolation", "ats"])
def test_nor_does_the_realistic_kr_c4_with_a_compensator(compensator):
    sc = apply_overrides(load_scenario("kist-table2-experiment"), {"compensator.kind": compensator})
    ex = VirtualExperiment(sc, TransferSettings.of(sc))
    ex.run(2)
    assert numpy_scalars(ex) == []


def test_the_walk_finds_a_numpy_scalar():
    class Holder:
        pass

    h = Holder()
    h.__module__ = "rthshil.test"
    inner = Holder()
    inner.coef = (1.0, np.float64(2.0))
    h.x = 1.0
    type(inner).__module__ = "rthshil.test"
    h.inner = inner
    assert numpy_scalars(h) == ["experiment.inner.coef[...]"]
