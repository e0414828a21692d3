"""All six RKorr corrections reach the emulated KR16: the flange turns by A, B, C (Pinocchio's
inverse kinematics of the whole pose) while its position holds, RIst reports the turned pose, and
the server bounds a rotation step against the correction the robot reports it applied."""

import asyncio
import math

import numpy as np
import pytest

from rsi_emulator.emulator import Emulator, EmulatorSettings
from rthshil.model.rotations import abc_rotation, kuka_abc_deg
from rthshil.protocol.ethernet import default_config_path, load_ethernet_config
from rthshil.rsi.runner import ServerRunner
from rthshil.rsi.server import RsiServer
from rthshil.rsi.tasks import TrialFreeTask

ETH = load_ethernet_config(default_config_path("cartesian"))
TURN_DEG = (2.0, -1.5, 1.0)


class TurnTask(TrialFreeTask):
    """Turn the flange by TURN_DEG (A, B, C) over 1 s, hold for 1 s; or, with ``jump``, ask for
    the whole turn of C at once."""

    name = "turn"

    def __init__(self, jump: bool = False):
        self.jump = jump
        self.finished = False
        self.fault = None
        self.ist: list[tuple[float, ...]] = []

    def on_cycle(self, msg, t_robot, cycles, t_arrival, late=0):
        self.ist.append(msg.pose("RIst"))
        if t_robot >= 2.0:
            self.finished = True
        if self.jump:
            return (0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
        w = min(1.0, t_robot / 1.0)
        return (0.0, 0.0, 0.0, *(w * a for a in TURN_DEG))

    def summary(self):
        return {"task": self.name}


def run(task, actuator="kr16"):
    async def main():
        server = RsiServer(ETH, task, "127.0.0.1")
        runner = ServerRunner(server, "127.0.0.1", 0, status_log=False)
        port = await runner.start()
        emu = Emulator(ETH, EmulatorSettings(server=("127.0.0.1", port), actuator=actuator, pre_delay_s=0.008,
                                             post_delay_s=0.008), None, status_stream=None)
        job = asyncio.ensure_future(emu.run(("127.0.0.1", port)))
        summary = await runner.run(stop_grace_s=0.1)
        emu.stop_requested = True
        await asyncio.wait_for(job, 10)
        runner.close()
        return summary, emu

    return asyncio.run(main())


def test_the_flange_turns_by_a_b_c_and_holds_its_position():
    task = TurnTask()
    summary, emu = run(task)
    assert summary["clipped"] == 0 and summary["rejected"] == {}, summary["rejected"]
    start = task.ist[0]
    end = task.ist[-1]
    r_start = abc_rotation(*(math.radians(v) for v in start[3:]))
    want = kuka_abc_deg(abc_rotation(*(math.radians(v) for v in TURN_DEG)) @ r_start)
    turned = [((e - w + 180.0) % 360.0) - 180.0 for e, w in zip(end[3:], want)]
    assert max(map(abs, turned)) < 0.01  # RIst's A, B, C: the start turned by the correction
    assert max(abs(e - s) for e, s in zip(end[:3], start[:3])) < 0.05  # mm: the position held
    arm = emu.robot.arm
    actual = arm.flange_rotation @ arm.pose_start.rotation.T  # the Pinocchio model's own flange
    np.testing.assert_allclose(actual, abc_rotation(*(math.radians(v) for v in TURN_DEG)), atol=2e-4)


def test_a_rotation_step_is_bounded_against_what_the_robot_applied():
    task = TurnTask(jump=True)
    summary, _ = run(task, actuator="ideal")
    assert summary["clipped"] > 0
    rs = [abc_rotation(*(math.radians(v) for v in p[3:])) for p in task.ist]

    def angle(r0, r1):  # deg between two orientations (whatever A, B, C spell them)
        return math.degrees(math.acos(min(1.0, max(-1.0, (np.trace(r1 @ r0.T) - 1.0) / 2.0))))

    steps = [angle(r0, r1) for r0, r1 in zip(rs, rs[1:])]
    assert max(steps) <= 0.05 + 1e-6  # limits.max_step_deg per cycle, never the whole degree at once
    assert angle(rs[0], rs[-1]) == pytest.approx(1.0, abs=1e-3)  # it got there, bounded
