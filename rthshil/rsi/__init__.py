"""KUKA RSI: Ethernet config, codec, the server and its tasks, the runner and its listeners."""

from .._lazy import lazy_exports

_EXPORTS = {
    "EthernetConfig": ".ethernet", "load_ethernet_config": ".ethernet",
    "RobDecoder": ".codec", "SenEncoder": ".codec", "Rejected": ".codec",
    "RsiServer": ".server", "Limits": ".server",
    "ServerRunner": ".runner", "Listener": ".listener", "Recorder": ".recorder",
    "HoldTask": ".tasks", "SineTask": ".tasks", "SineSettings": ".tasks", "RthsTask": ".tasks",
    "ForceChannel": ".tasks", "Task": ".tasks",
    "ServeConfig": ".settings", "load_serve_config": ".settings",
    "CYCLES_MS": ".cycle",
}
__all__ = sorted(_EXPORTS)
__getattr__ = lazy_exports(__name__, _EXPORTS)
