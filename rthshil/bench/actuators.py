"""``rthshil bench actuators``: the cost of one 1 kHz step of each actuator model (us)."""

from __future__ import annotations

import math
import time
from typing import Any

from ..transfer.registry import REGISTRY, make_actuator


def run(steps: int = 4000) -> dict[str, Any]:
    """Cost (us) of one 1 kHz actuator step, per actuator and motion model, on a 0.25 Hz heave."""
    cases = [(name, {"motion_model": m} if m else {}) for name, kind in REGISTRY.items()
             for m in (kind.motion_models or (None,))]
    out = []
    for name, opts in cases:
        act = make_actuator(name, 0.001, **opts)
        act.reset(0.1)
        refs = [0.1 - 0.005 * (1.0 - math.cos(2.0 * math.pi * 0.25 * k * 0.001)) for k in range(1, steps + 1)]
        t0 = time.perf_counter()
        for r in refs:
            act.step(0.001, r)
        out.append({"actuator": name, **opts, "us_per_step": (time.perf_counter() - t0) / steps * 1e6})
    return {"benchmark": f"one 1 kHz actuator step (us), {steps} steps of a 0.25 Hz heave", "results": out}
