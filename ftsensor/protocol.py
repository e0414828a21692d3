"""The ATI Net CAN OEM protocol (also spoken by SCHUNK's CAN force/torque sensors).

Standard 11-bit identifiers ``(base_id << 4) | opcode``, base_id 0..0x7F (0x20 by default,
IDs 0x200-0x20F). A request and its response share the ID and differ by direction and data
length. Every multi-byte field is big-endian. Opcodes:

==== ======================= ============== ===================================================
op   name                    request data   response
==== ======================= ============== ===================================================
0x0  read gauges             none           op 0x0: status u16, SG0, SG2, SG4 (i16);
                                            op 0x1: SG1, SG3, SG5 (i16)
0x2  read matrix row         row 0..5 (u8)  ops 0x2, 0x3, 0x4: two float32 each (cols 0-1, 2-3, 4-5)
0x5  serial number           none           8 bytes ASCII
0x6  set active calibration  index 0..15    echo (u8)
0x7  counts per unit         none           counts per force u32, counts per torque u32
0x8  unit codes              none           force code u8, torque code u8
0x9  ADC diagnostics         index (u8)     u16
0xC  reset                   none           none (the sensor restarts in about 10 ms)
0xD  set base ID             new id (u8)    echo
0xE  set baud rate           divisor (u8)   echo (takes effect after a power cycle)
0xF  firmware version        none           major u8, minor u8, build u16
==== ======================= ============== ===================================================

Conversion: ``FT = C (SG - SG_bias) / [CPF, CPF, CPF, CPT, CPT, CPT]`` with the 6x6
calibration matrix ``C`` read row by row; there is no bias opcode (tare is host-side). A gauge
at -32768 or +32767 is saturated and the sample unusable.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum

import numpy as np


class Op(IntEnum):
    GAUGES = 0x0
    GAUGES_2 = 0x1
    MATRIX_ROW = 0x2
    MATRIX_COLS_23 = 0x3
    MATRIX_COLS_45 = 0x4
    SERIAL = 0x5
    SET_CALIBRATION = 0x6
    COUNTS_PER_UNIT = 0x7
    UNIT_CODES = 0x8
    ADC_DIAGNOSTICS = 0x9
    RESET = 0xC
    SET_BASE_ID = 0xD
    SET_BAUD = 0xE
    FIRMWARE = 0xF


class ProtocolError(ValueError):
    """A frame that does not fit the protocol (wrong length, ID, value)."""


GAUGE_MIN, GAUGE_MAX = -32768, 32767

# Status word bits (bit 0 is the least significant bit of the big-endian u16).
STATUS_BITS: dict[int, str] = {
    0: "watchdog_reset",
    1: "dac_adc_check_high",
    2: "dac_adc_check_low",
    3: "analog_ground_out_of_range",
    4: "supply_voltage_high",
    5: "supply_voltage_low",
    6: "bad_active_calibration",
    7: "eeprom_failure",
    8: "invalid_configuration",
    11: "temperature_high",
    12: "temperature_low",
    14: "can_bus_error",
    15: "any_error",
}

# Unit codes and their factors to SI (N, N m).
FORCE_UNITS: dict[int, tuple[str, float]] = {
    1: ("lbf", 4.4482216152605),
    2: ("N", 1.0),
    3: ("klbf", 4448.2216152605),
    4: ("kN", 1000.0),
    5: ("kgf", 9.80665),
    6: ("gf", 0.00980665),
}
TORQUE_UNITS: dict[int, tuple[str, float]] = {
    1: ("lbf-in", 0.1129848290276167),
    2: ("lbf-ft", 1.3558179483314004),
    3: ("N m", 1.0),
    4: ("N mm", 0.001),
    5: ("kgf cm", 0.0980665),
    6: ("kN m", 1000.0),
}

# Baud-rate divisors of op 0xE.
BAUD_DIVISORS: dict[int, int] = {0: 2_000_000, 1: 1_000_000, 3: 500_000, 7: 250_000}


def can_id(base_id: int, op: int) -> int:
    if not 0 <= base_id <= 0x7F:
        raise ProtocolError(f"base ID must be 0..0x7F, got {base_id:#x}")
    return (base_id << 4) | (op & 0xF)


def split_id(arbitration_id: int) -> tuple[int, int]:
    """(base_id, opcode) of a frame ID."""
    return (arbitration_id >> 4) & 0x7F, arbitration_id & 0xF


def decode_status(word: int) -> list[str]:
    """Names of the bits set in a status word."""
    return [name for bit, name in STATUS_BITS.items() if word & (1 << bit)]


def unit_factors(force_code: int, torque_code: int) -> tuple[float, float]:
    """SI factors for the sensor's unit codes (raises on an unknown code)."""
    try:
        return FORCE_UNITS[force_code][1], TORQUE_UNITS[torque_code][1]
    except KeyError:
        raise ProtocolError(f"unknown unit codes force={force_code} torque={torque_code}") from None


# -- requests: (opcode, data) ---------------------------------------------------------------
def request(op: Op, arg: int | None = None) -> bytes:
    """The data bytes of a request (an 8-bit argument where the opcode takes one)."""
    takes_arg = {Op.MATRIX_ROW, Op.SET_CALIBRATION, Op.ADC_DIAGNOSTICS, Op.SET_BASE_ID, Op.SET_BAUD}
    if op in takes_arg:
        if arg is None or not 0 <= arg <= 0xFF:
            raise ProtocolError(f"{op.name} takes one byte argument")
        if op is Op.MATRIX_ROW and arg > 5:
            raise ProtocolError("matrix row must be 0..5")
        if op is Op.SET_CALIBRATION and arg > 15:
            raise ProtocolError("calibration index must be 0..15")
        if op is Op.SET_BASE_ID and arg > 0x7F:
            raise ProtocolError("base ID must be 0..0x7F")
        if op is Op.SET_BAUD and arg not in BAUD_DIVISORS:
            raise ProtocolError(f"baud divisor must be one of {sorted(BAUD_DIVISORS)}")
        return bytes([arg])
    if arg is not None:
        raise ProtocolError(f"{op.name} takes no argument")
    return b""


# -- responses ------------------------------------------------------------------------------
def _need(data: bytes, n: int, what: str) -> None:
    if len(data) != n:
        raise ProtocolError(f"{what}: expected {n} data bytes, got {len(data)}")


def encode_gauges(status: int, gauges: np.ndarray | list[int]) -> tuple[bytes, bytes]:
    g = [int(x) for x in gauges]
    return struct.pack(">Hhhh", status, g[0], g[2], g[4]), struct.pack(">hhh", g[1], g[3], g[5])


def decode_gauges(first: bytes, second: bytes) -> tuple[int, tuple[int, ...]]:
    """(status word, SG0..SG5) from the op 0x0 and op 0x1 responses."""
    _need(first, 8, "gauges (op 0x0)")
    _need(second, 6, "gauges (op 0x1)")
    status, g0, g2, g4 = struct.unpack(">Hhhh", first)
    g1, g3, g5 = struct.unpack(">hhh", second)
    return status, (g0, g1, g2, g3, g4, g5)


def encode_matrix_row(row: np.ndarray) -> tuple[bytes, bytes, bytes]:
    r = [float(x) for x in row]
    return struct.pack(">ff", r[0], r[1]), struct.pack(">ff", r[2], r[3]), struct.pack(">ff", r[4], r[5])


def decode_matrix_row(a: bytes, b: bytes, c: bytes) -> tuple[float, ...]:
    for d, op in ((a, 2), (b, 3), (c, 4)):
        _need(d, 8, f"matrix row (op {op:#x})")
    return struct.unpack(">ff", a) + struct.unpack(">ff", b) + struct.unpack(">ff", c)


def encode_serial(serial: str) -> bytes:
    raw = serial.encode("ascii")[:8]
    return raw.ljust(8, b"\x00")


def decode_serial(data: bytes) -> str:
    _need(data, 8, "serial number")
    return data.rstrip(b"\x00 ").decode("ascii", errors="replace")


def encode_counts(cpf: int, cpt: int) -> bytes:
    return struct.pack(">II", cpf, cpt)


def decode_counts(data: bytes) -> tuple[int, int]:
    _need(data, 8, "counts per unit")
    cpf, cpt = struct.unpack(">II", data)
    if cpf == 0 or cpt == 0:
        raise ProtocolError("counts per unit of zero")
    return cpf, cpt


def encode_units(force_code: int, torque_code: int) -> bytes:
    return bytes([force_code, torque_code])


def decode_units(data: bytes) -> tuple[int, int]:
    _need(data, 2, "unit codes")
    return data[0], data[1]


def encode_firmware(major: int, minor: int, build: int) -> bytes:
    return struct.pack(">BBH", major, minor, build)


def decode_firmware(data: bytes) -> tuple[int, int, int]:
    _need(data, 4, "firmware version")
    return struct.unpack(">BBH", data)


def encode_u16(value: int) -> bytes:
    return struct.pack(">H", value)


def decode_u16(data: bytes) -> int:
    _need(data, 2, "ADC diagnostics")
    return struct.unpack(">H", data)[0]


def decode_echo(data: bytes) -> int:
    _need(data, 1, "echo")
    return data[0]


@dataclass(frozen=True)
class Identity:
    """What the driver reads from a sensor at start."""

    serial: str
    firmware: tuple[int, int, int]
    counts_per_force: int
    counts_per_torque: int
    force_unit: int
    torque_unit: int
    matrix: tuple[tuple[float, ...], ...]

    def as_dict(self) -> dict:
        return {
            "serial": self.serial,
            "firmware": ".".join(map(str, self.firmware)),
            "counts_per_force": self.counts_per_force,
            "counts_per_torque": self.counts_per_torque,
            "force_unit": FORCE_UNITS.get(self.force_unit, ("?", 0))[0],
            "torque_unit": TORQUE_UNITS.get(self.torque_unit, ("?", 0))[0],
            "matrix": [list(r) for r in self.matrix],
        }


def frame_bits(dlc: int) -> int:
    """Bits on the wire of a standard data frame with ``dlc`` bytes, with worst-case stuffing.

    44 fixed bits + 8 DLC, of which 34 + 8 DLC are subject to stuffing (one stuff bit per 4
    after the first), plus 3 bits of interframe space.
    """
    stuffable = 34 + 8 * dlc
    return 47 + 8 * dlc + (stuffable - 1) // 4
