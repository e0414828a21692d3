"""The KR C4 and robot stand-in (RSI client emulator). Built on the rthshil core."""

from rthshil.base.lazy import lazy_exports

_EXPORTS = {
    "Emulator": ".emulator", "EmulatorSettings": ".emulator",
    "Cell": ".cell",
    "RsiController": ".controller", "RsiStopped": ".controller", "PosCorr": ".controller",
    "PosCorrMon": ".controller",
}
__all__ = sorted(_EXPORTS)
__getattr__ = lazy_exports(__name__, _EXPORTS)
