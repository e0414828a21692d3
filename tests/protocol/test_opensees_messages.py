"""The genericClient and ActorSite messages: set-ups that fit are read, everything else is refused.

The set-ups here are packed with ``struct`` as the OpenSees and OpenFresco sources lay them out
(docs/opensees-site.md), not with the codec under test."""

import math
import struct

import numpy as np
import pytest

from rthshil.protocol import opensees as p


def generic_setup(n=2, data_size=256, ctrl=None, daq=None) -> bytes:
    ctrl = ctrl or (n, n, n, 0, 1)
    daq = daq or (0, 0, 0, n, 0)
    return struct.pack("<11i", *ctrl, *daq, data_size)


def test_a_generic_client_setup_gives_its_layout():
    lay = p.generic_client_layout(generic_setup(), dofs=2)
    assert lay.data_size == 256 and lay.message_bytes == 2048 and lay.dofs == 2
    msg = np.zeros(256)
    msg[:8] = [3, 0.0, 0.01, 0.0, 0.5, 0.0, -2.0, 0.25]  # action, disp, vel, accel, time
    t = lay.trial(lay.decode(msg.tobytes()))
    assert t.disp.tolist() == [0.0, 0.01] and t.vel.tolist() == [0.0, 0.5] and t.accel.tolist() == [0.0, -2.0]
    assert t.time == 0.25 and t.finite
    assert lay.action(lay.decode(msg.tobytes())) == p.SET_TRIAL
    reply = np.frombuffer(lay.encode([1.0, -1.0], [7.0]), "<f8")
    assert reply.size == 256 and reply[:3].tolist() == [1.0, -1.0, 7.0] and not reply[3:].any()


@pytest.mark.parametrize("data, why", [
    (generic_setup()[:40], "set-up of 40 bytes"),
    (generic_setup(n=3), "3 DOFs, this site maps 2"),
    (generic_setup(data_size=5), "too small"),
    (generic_setup(data_size=10**6), "oversize"),
    (generic_setup(ctrl=(2, 2, 2, 0, 7)), "time size"),
    (generic_setup(ctrl=(2, -1, 2, 0, 1)), "is not a size"),
    (generic_setup(ctrl=(2, 5, 2, 0, 1)), "velocity and acceleration"),
])
def test_a_setup_that_does_not_fit_is_refused(data, why):
    with pytest.raises(p.ProtocolError, match=why):
        p.generic_client_layout(data, dofs=2)


def test_a_message_of_the_wrong_length_or_an_unknown_action_is_refused():
    lay = p.generic_client_layout(generic_setup(), dofs=2)
    with pytest.raises(p.ProtocolError, match="2040 bytes"):
        lay.decode(bytes(2040))
    for action in (42.0, 3.5, math.nan):
        msg = np.zeros(256)
        msg[0] = action
        with pytest.raises(p.ProtocolError, match="unknown action"):
            lay.action(lay.decode(msg.tobytes()))


def test_a_non_finite_trial_is_seen():
    lay = p.generic_client_layout(generic_setup(n=1, data_size=8), dofs=1)
    msg = np.zeros(8)
    msg[:5] = [3, math.nan, 0.0, 0.0, 0.1]
    assert not lay.trial(lay.decode(msg.tobytes())).finite


def test_actor_handshake_reads_either_byte_order_and_its_sizes():
    assert p.actor_byte_order(struct.pack("<i", 1)) == "<"
    assert p.actor_byte_order(struct.pack(">i", 1)) == ">"
    with pytest.raises(p.ProtocolError):
        p.actor_byte_order(struct.pack("<i", 7))
    ctrl = p.actor_sizes(struct.pack(">5i", 1, 1, 1, 0, 1), ">")
    daq = p.actor_sizes(struct.pack(">5i", 1, 0, 0, 1, 0), ">")
    lay = p.actor_layout(64.0, ctrl, daq, ">", dofs=1)
    assert lay.data_size == 64 and lay.order == ">"
    msg = np.zeros(64, dtype=">f8")
    msg[:5] = [3, 0.002, 0.1, 0.0, 1.5]
    t = lay.trial(lay.decode(msg.tobytes()))
    assert t.disp.tolist() == [0.002] and t.time == 1.5
    assert np.frombuffer(lay.encode([4.0]), ">f8")[0] == 4.0
    with pytest.raises(p.ProtocolError, match="whole number"):
        p.actor_layout(64.5, ctrl, daq, ">", dofs=1)
