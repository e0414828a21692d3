"""The operator's channel: stop, abort, hold and release from the monitor (housekeeping side,
never the hot path).

``stop``: Stop in the next reply, RSI_MOVECORR ends, the robot stops where it is (a trial
running is closed, not learned from). ``abort``: the present trial, not learned from, run again.
``hold`` / ``release``: before the next trial. Each accepted action marks the next record row
(flag 16; 32 on every row while held), is logged and kept for the summary.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from ..control.record import FLAG_HELD, FLAG_OPERATOR
from .tasks import Task

log = logging.getLogger("rthshil.server")


@dataclass(frozen=True)
class Decision:
    accepted: bool
    what: str
    stop: bool  # the server must send Stop from now on


class OperatorChannel:
    def __init__(self, task: Task):
        self.task = task
        self.actions: list[dict] = []  # what the operator did, in order
        self._mark = 0  # record flags for the next row

    def act(self, action: str, source: str, already_stopped: bool, robot_time_s: float,
            ipoc: int | None) -> Decision:
        task = self.task
        stop = False
        if action == "stop":
            stop = True
            task.operator_stop()
            ok, what = True, "Stop sent with every reply from now" + (" (it was already)" if already_stopped else "")
        elif action == "abort":
            ok, what = task.operator_abort()
        elif action in ("hold", "release"):
            ok, what = task.operator_hold(action == "hold")
        else:
            ok, what = False, f"unknown action {action!r}"
        if ok:
            progress = task.progress()
            self._mark = FLAG_OPERATOR | (FLAG_HELD if progress is not None and progress.held else 0)
        self.actions.append({"action": action, "source": source, "accepted": ok, "what": what,
                             "robot_time_s": robot_time_s, "ipoc": ipoc})
        (log.warning if ok else log.info)("operator %s from %s: %s", action, source, what)
        return Decision(ok, what, stop)

    def take_mark(self) -> int:
        """The flags for the row being recorded: the action's bit once, the hold's while it lasts."""
        mark = self._mark
        if mark:
            self._mark &= FLAG_HELD
        return mark
