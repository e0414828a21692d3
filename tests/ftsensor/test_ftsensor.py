"""ftsensor: codec, an independent client against the simulated sensor, driver flags and counters."""


import numpy as np
import pytest

from ftsensor import protocol as p


def test_ids_status_bits_units_and_frame_bits():
    assert p.can_id(0x20, p.Op.GAUGES) == 0x200 and p.can_id(0x20, p.Op.FIRMWARE) == 0x20F
    assert p.split_id(0x207) == (0x20, 7)
    with pytest.raises(p.ProtocolError):
        p.can_id(0x80, 0)
    # bit 0 is the least significant bit of the big-endian word
    assert p.decode_status(0x0001) == ["watchdog_reset"]
    assert p.decode_status(0x8040) == ["bad_active_calibration", "any_error"]
    assert p.unit_factors(1, 2) == pytest.approx((4.4482216, 1.3558179))
    with pytest.raises(p.ProtocolError):
        p.unit_factors(9, 3)
    assert p.frame_bits(0) == 47 + 8 and p.frame_bits(8) > 111


def test_codec_round_trips_and_rejects_wrong_lengths():
    g = [1, -2, 32767, -32768, 5, 6]
    a, b = p.encode_gauges(0x8001, g)
    assert len(a) == 8 and len(b) == 6
    assert a[:2] == b"\x80\x01"  # status first, big-endian
    assert p.decode_gauges(a, b) == (0x8001, tuple(g))
    row = np.array([1.5, -2.25, 3.0, 4.0, -5.5, 6.125])
    assert p.decode_matrix_row(*p.encode_matrix_row(row)) == pytest.approx(tuple(row))
    assert p.decode_counts(p.encode_counts(1_000_000, 2_000)) == (1_000_000, 2_000)
    assert p.decode_firmware(p.encode_firmware(2, 1, 1503)) == (2, 1, 1503)
    assert p.decode_serial(p.encode_serial("FT1234")) == "FT1234"
    assert p.decode_units(p.encode_units(2, 3)) == (2, 3)
    with pytest.raises(p.ProtocolError, match="expected 8"):
        p.decode_gauges(a[:7], b)
    with pytest.raises(p.ProtocolError):
        p.request(p.Op.MATRIX_ROW, 6)
    with pytest.raises(p.ProtocolError):
        p.request(p.Op.SET_BAUD, 2)
    assert p.request(p.Op.MATRIX_ROW, 5) == b"\x05" and p.request(p.Op.GAUGES) == b""




