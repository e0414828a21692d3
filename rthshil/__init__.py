"""rthshil: real-time hybrid substructuring with commercial robot arms.

The public API, by what it holds (imported on first use):

* the core (pure, synchronous): :class:`Scenario`, :func:`load_scenario`, :class:`HybridLoop`,
  :class:`TrialDriver`, :class:`TrialResult`, :class:`Plant`, :class:`VerticalMotion`,
  :class:`CartesianMotion`, :func:`make_actuator`, :func:`reference_solution`;
* the harnesses: :class:`VirtualExperiment`, :func:`run_campaign`, :func:`run_loopback`;
* several axes: :class:`MultiAxisScenario`, :func:`load_multi_axis_scenario`,
  :class:`MultiAxisLoop`, :class:`MultiAxisExperiment`, :func:`run_multi_axis_campaign`,
  :func:`run_multi_axis_loopback`;
* the RSI server: see :mod:`rthshil.rsi`.

The package's folders are its layers, lowest first: ``base``, ``model``, ``control`` and
``transfer``, ``protocol``, ``studies``, ``rsi``, ``lab``, ``monitor``, ``analysis``, ``bench``,
``cli`` (``docs/architecture.md``).
"""

from .base.lazy import lazy_exports

_EXPORTS = {
    "Scenario": ".model.scenario", "load_scenario": ".model.scenario", "at_command_period": ".model.scenario",
    "CommandPeriod": ".model.period", "apply_overrides": ".model.overrides",
    "reference_solution": ".model.reference",
    "HybridLoop": ".control.hybrid", "TrialRecord": ".control.record",
    "TrialDriver": ".control.trials", "TrialResult": ".control.trials",
    "COLUMNS": ".control.record", "RecordWriter": ".control.record", "read_record": ".control.record",
    "Plant": ".transfer.plant", "VerticalMotion": ".transfer.plant", "CartesianMotion": ".transfer.plant",
    "ForceHistory": ".transfer.plant",
    "ACTUATORS": ".transfer.registry", "make_actuator": ".transfer.registry", "register": ".transfer.registry",
    "TransferSettings": ".transfer.settings",
    "VirtualExperiment": ".studies.virtual", "run_campaign": ".studies.virtual",
    "run_loopback": ".lab.loopback",
    "ForceSource": ".rsi.forcesource",
    # several axes (docs/multiaxis.md)
    "MultiAxisScenario": ".model.multiscenario", "load_multi_axis_scenario": ".model.multiscenario",
    "MultiAxisLoop": ".control.multiaxis", "MultiAxisExperiment": ".studies.multivirtual",
    "run_multi_axis_campaign": ".studies.multivirtual", "run_multi_axis_loopback": ".lab.multiloopback",
}
__all__ = sorted(_EXPORTS)
__getattr__ = lazy_exports(__name__, _EXPORTS)
