"""rthshil: real-time hybrid substructuring with commercial robot arms.

The public API, by what it holds (imported on first use):

* the core (pure, synchronous): :class:`Scenario`, :func:`load_scenario`, :class:`HybridLoop`,
  :class:`TrialDriver`, :class:`TrialResult`, :class:`Plant`, :class:`VerticalMotion`,
  :class:`CartesianMotion`, :func:`make_actuator`, :func:`reference_solution`;
* the harnesses: :class:`VirtualExperiment`, :func:`run_campaign`, :func:`run_loopback`;
* the RSI server: see :mod:`rthshil.rsi`.
"""

from ._lazy import lazy_exports

_EXPORTS = {
    "Scenario": ".scenario", "load_scenario": ".scenario", "at_command_period": ".scenario",
    "apply_overrides": ".overrides",
    "HybridLoop": ".hybrid", "TrialRecord": ".hybrid",
    "TrialDriver": ".trials", "TrialResult": ".trials",
    "Plant": ".plant", "VerticalMotion": ".plant", "CartesianMotion": ".plant", "ForceHistory": ".plant",
    "ACTUATORS": ".actuators", "make_actuator": ".actuators", "register": ".actuators",
    "reference_solution": ".reference",
    "VirtualExperiment": ".virtual", "TransferSettings": ".virtual", "run_campaign": ".virtual",
    "run_loopback": ".loopback",
    "ForceSource": ".forcesource",
    "COLUMNS": ".record", "RecordWriter": ".record", "read_record": ".record",
}
__all__ = sorted(_EXPORTS)
__getattr__ = lazy_exports(__name__, _EXPORTS)
