"""The RSI server side: the server and its parts, its tasks, the runner and its listeners, the force
source, the cell's settings and ``rthshil doctor`` (the protocol itself is :mod:`rthshil.protocol`)."""

from ..base.lazy import lazy_exports

_EXPORTS = {
    "EthernetConfig": "..protocol.ethernet", "load_ethernet_config": "..protocol.ethernet",
    "RobDecoder": "..protocol.codec", "SenEncoder": "..protocol.codec", "Rejected": "..protocol.codec",
    "CYCLES_MS": "..protocol.cycle",
    "RsiServer": ".server", "ServerRunner": ".runner", "Listener": ".listener", "Recorder": ".listener",
    "HoldTask": ".tasks", "SineTask": ".tasks", "Task": ".tasks", "RthsTask": ".rths", "SiteTask": ".site",
    "Limits": ".settings", "SineSettings": ".settings", "ForceChannel": ".settings",
    "ServeConfig": ".settings", "load_serve_config": ".settings",
}
__all__ = sorted(_EXPORTS)
__getattr__ = lazy_exports(__name__, _EXPORTS)
