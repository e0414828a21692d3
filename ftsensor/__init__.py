"""Force/torque sensor on CAN: protocol codec, asyncio driver and a simulated sensor.

    from ftsensor import FTSensor, SimulatedSensor
"""

from .driver import FTSensor, PollingStopped, Sample, SampleFlag, SensorTimeout
from .protocol import Identity, Op, ProtocolError
from .simulated import Faults, SimulatedSensor

__all__ = ["FTSensor", "Sample", "SampleFlag", "SensorTimeout", "PollingStopped", "Identity", "Op", "ProtocolError",
           "Faults", "SimulatedSensor"]
