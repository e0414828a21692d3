"""The experimental site's core: a client's trials in, robot commands and readings out (pure).

:class:`ElementMap` turns an OpenSees element's DOF vectors into the robot's interface axes and
back (``[site]`` of the scenario, :mod:`rthshil.model.sitesettings`). :class:`SiteCore` is what
``rthshil site`` runs in each robot cycle, fed by the RSI task (measured positions and forces of
the axes, relative to where the robot stood at the start) and by the client's session (trials):

1. ``settle``: the robot at rest for ``settle_s``; the mean force then is the element's zero;
2. ``probe`` (only if no stiffness is given): ramp and hold ``+probe_mm``, ``-probe_mm`` and back
   to zero, the stiffness the secant of the two readings;
3. ``ready``: trials are imposed, by :class:`~rthshil.control.ramphold.RampHold` (``slow``) or
   :class:`~rthshil.control.predictor.PredictorCorrector` (``realtime``);
4. ``held`` (the client lost, a refusal): the command stays where it is; ``done``.

A trial further than ``max_displacement_mm`` from the start on any axis, or with a non-finite
value, is refused and counted; it never reaches the robot.
"""

from __future__ import annotations

import math
from typing import Callable, Literal

import numpy as np

from ..model.sitesettings import SiteSettings
from .predictor import PredictorCorrector
from .ramphold import RampHold, Reading

Mode = Literal["slow", "realtime"]


class ElementMap:
    """``x = T u L`` (axes, m, from the element's DOFs in the client's length unit ``L``) and
    ``f = T^T r / F`` (the element's DOF forces in the client's force unit ``F``)."""

    def __init__(self, settings: SiteSettings):
        self.t = np.array(settings.matrix, dtype=float)
        self.length = settings.length_unit_m
        self.force = settings.force_unit_n
        self.pinv = np.linalg.pinv(self.t)

    @property
    def dofs(self) -> int:
        return self.t.shape[1]

    @property
    def axes(self) -> int:
        return self.t.shape[0]

    def axes_m(self, u: np.ndarray) -> np.ndarray:
        return self.t @ u * self.length

    def dof_forces(self, r_n: np.ndarray) -> np.ndarray:
        return self.t.T @ r_n / self.force

    def dof_displacements(self, trial_u: np.ndarray, x_target_m: np.ndarray, x_measured_m: np.ndarray) -> np.ndarray:
        """The element's displacement as measured: the trial's, moved by the axes' error."""
        return trial_u + self.pinv @ (x_measured_m - x_target_m) / self.length

    def matrix(self, per_axis: np.ndarray) -> np.ndarray:
        """A DOF matrix ``T^T diag(k) T`` in the client's units (force per length, per velocity, per
        acceleration: all scale with L / F)."""
        return self.t.T @ np.diag(per_axis) @ self.t * (self.length / self.force)


class SiteCore:
    """One site run's state, advanced by :meth:`cycle` once per robot cycle."""

    def __init__(self, settings: SiteSettings, mode: Mode, cycle_s: float, max_step_m: float, lead_s: float = 0.0,
                 stiffness_n_per_m: tuple[float, ...] | None = None):
        self.settings = settings
        self.mode = mode
        self.map = ElementMap(settings)
        n = self.map.axes
        self.cycle_s = cycle_s
        self.ramp = RampHold(settings.slow, cycle_s, n, max_step_m)
        self.predictor = PredictorCorrector(settings.realtime, cycle_s, n, lead_s) if mode == "realtime" else None
        given = settings.stiffness_n_per_m or stiffness_n_per_m
        self.stiffness = np.array(given, dtype=float) if given is not None else None
        self.stiffness_source = ("configured" if settings.stiffness_n_per_m else "specimen") if given else "identified"
        self.damping = np.array(settings.damping_n_s_per_m or (0.0,) * n, dtype=float)
        self.mass = np.array(settings.mass_kg or (0.0,) * n, dtype=float)
        self.limit_m = settings.max_displacement_mm * 1e-3
        self.phase = "settle"
        self.fault: str | None = None
        self.f_home = np.zeros(n)
        self.refused: dict[str, int] = {}
        self.trials = 0
        self.commits = 0
        self.last_disp = np.zeros(self.map.dofs)  # the last trial's, client units
        # realtime commands keep 10 % under the server's per-cycle limit (as the ramps do): the
        # server bounds against what the robot reports it applied, which may lag our last command
        self.max_step_m = 0.9 * max_step_m
        self.clipped_steps = 0  # realtime: cycles whose command moved further than the step limit (clipped)
        self.x_target = np.zeros(n)
        self.measured = np.zeros(n)  # the newest (m per axis, from the start)
        self.force = np.zeros(n)  # the newest, less the start's (N per axis)
        self.on_ready: Callable[[], None] | None = None  # called when a reading (or readiness) is there
        self._settle_left = max(1, math.ceil(settings.settle_s / cycle_s - 1e-9))
        self._settle_sum = np.zeros(n)
        self._settle_n = 0
        self._probe: list[Reading] = []
        self._probe_targets: list[np.ndarray] = []

    # -- what the session asks -------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        return self.phase == "ready"

    def refuse(self, reason: str) -> str:
        self.refused[reason] = self.refused.get(reason, 0) + 1
        return reason

    @property
    def measuring(self) -> bool:
        """A reading depends on the sensor now: the probe, a slow hold in progress, real-time steps."""
        if self.phase == "probe":
            return True
        if self.phase != "ready":
            return False
        if self.predictor is not None:
            return self.predictor.steps > 0
        return self.ramp.phase in ("ramp", "settle", "average")

    @property
    def dead_sensor_after_s(self) -> float | None:
        """How long the sensor may give no valid force while a hold is read (the probe, a slow
        hold: it waits for fresh samples, ``site.slow.sensor_dead_s``); None in real time, whose
        steps cannot wait (the force channel's ``fault_after_s`` rules there)."""
        if self.phase == "probe" or (self.phase == "ready" and self.predictor is None):
            return self.settings.slow.sensor_dead_s
        return None

    def submit(self, disp: np.ndarray, vel: np.ndarray, accel: np.ndarray, time_s: float,
               now_s: float) -> str | None:
        """A client's trial (its element DOFs' displacement, velocity, acceleration in its units, and
        its analysis time): None if it is imposed, else why it was refused (counted; nothing moves)."""
        if disp.shape != (self.map.dofs,) or vel.shape != disp.shape or accel.shape != disp.shape:
            return self.refuse("size")
        if not (np.isfinite(disp).all() and np.isfinite(vel).all() and np.isfinite(accel).all()):
            return self.refuse("non-finite")
        x = self.map.axes_m(disp)
        if float(np.max(np.abs(x))) > self.limit_m:
            return self.refuse("beyond_limit")
        if self.phase != "ready":
            return self.refuse(f"not_ready_{self.phase}")
        self.trials += 1
        self.last_disp = disp.copy()
        self.x_target = x
        if self.predictor is not None:
            t = time_s if math.isfinite(time_s) else self.trials * self.cycle_s
            self.predictor.target(t, x, self.map.axes_m(vel), self.map.axes_m(accel), now_s)
        elif not self.ramp.impose(x) and self.on_ready is not None:
            self.on_ready()  # the same target again: its reading stands
        return None

    def commit(self) -> None:
        self.commits += 1

    def reading(self, force_n: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray] | None:
        """The element's (DOF forces, DOF displacements) in client units for the last trial; None
        while a slow hold has not been read. In real time: the newest, or ``force_n`` (the axis
        forces less the start's, read at the reply's instant) where it is finite."""
        if self.predictor is None:
            r = self.ramp.reading
            if r is None:
                return None
            force, measured = r.force_n, r.position_m
        else:
            force, measured = self.force, self.measured
            if force_n is not None and np.all(np.isfinite(force_n)):
                force = force_n
        return self.map.dof_forces(force), self.map.dof_displacements(self.last_disp, self.x_target, measured)

    def stiffness_matrix(self) -> np.ndarray:
        assert self.stiffness is not None
        return self.map.matrix(self.stiffness)

    def damping_matrix(self) -> np.ndarray:
        return self.map.matrix(self.damping)

    def mass_matrix(self) -> np.ndarray:
        return self.map.matrix(self.mass)

    def hold(self, why: str) -> None:
        """The client is gone or refused: the robot stays where it is commanded now."""
        if self.phase in ("ready", "probe"):
            self.phase = "held"
            self.ramp.hold()
            if self.predictor is not None:
                self.predictor.hold()
        if why and self.fault is None and why != "DIE":
            self.fault = why

    def finish(self) -> None:
        self.hold("")
        self.phase = "done"

    # -- the robot cycle --------------------------------------------------------------------------
    def cycle(self, now_s: float, measured_m: np.ndarray, force_n: np.ndarray) -> np.ndarray:
        """Measured positions (m) and forces (N, F' less nothing) of the axes; the command (m)."""
        if np.all(np.isfinite(measured_m)):
            self.measured = np.asarray(measured_m, dtype=float)
        fresh = bool(np.all(np.isfinite(force_n)))
        if self.phase == "settle":
            if not fresh:  # a stale force: not in the start's mean, one more cycle of rest
                return self.ramp.command
            self._settle_sum += force_n
            self._settle_n += 1
            self._settle_left -= 1
            if self._settle_left <= 0 and self._settle_n:
                self.f_home = self._settle_sum / self._settle_n
                self._start_probe_or_ready()
            return self.ramp.command
        relative = np.asarray(force_n, dtype=float) - self.f_home  # NaN where stale: a hold's average restarts
        if fresh:
            self.force = relative
        if self.phase == "probe":
            cmd = self.ramp.cycle(self.measured, relative)
            if self.ramp.reading is not None:
                self._probe.append(self.ramp.reading)
                if self._probe_targets:
                    self.ramp.impose(self._probe_targets.pop(0))
                else:
                    self._identified()
            return cmd
        if self.phase == "ready":
            if self.predictor is not None:
                return self._bounded(self.predictor.cycle(now_s, self.measured))
            had = self.ramp.reading is not None
            cmd = self.ramp.cycle(self.measured, relative)
            if not had and self.ramp.reading is not None and self.on_ready is not None:
                self.on_ready()
            return cmd
        return self.ramp.command  # held, done

    def _bounded(self, cmd: np.ndarray) -> np.ndarray:
        """The command moved at most the step limit from the last (the excess counted)."""
        last = self.ramp.command
        step = cmd - last
        big = float(np.max(np.abs(step)))
        if big > self.max_step_m:
            self.clipped_steps += 1
            cmd = last + np.clip(step, -self.max_step_m, self.max_step_m)
            big = self.max_step_m
        self.ramp.max_step_sent_m = max(self.ramp.max_step_sent_m, big)
        self.ramp.command = cmd
        if self.predictor is not None:
            self.predictor.command = cmd
        return cmd

    def _start_probe_or_ready(self) -> None:
        if self.stiffness is not None:
            self._set_ready()
            return
        a = self.settings.slow.probe_mm * 1e-3
        n = self.map.axes
        self.phase = "probe"
        self.ramp.impose(np.full(n, a))
        self._probe_targets = [np.full(n, -a), np.zeros(n)]

    def _identified(self) -> None:
        plus, minus = self._probe[0], self._probe[1]
        dx = plus.position_m - minus.position_m
        k = (plus.force_n - minus.force_n) / np.where(np.abs(dx) > 0, dx, np.nan)
        if not np.all(np.isfinite(k)) or np.any(k <= 0):
            self.fault = (f"the stiffness probe found no positive stiffness ({k.tolist()} N/m): is a specimen "
                          "attached? Give site.stiffness_n_per_m")
            self.phase = "held"
            if self.on_ready is not None:
                self.on_ready()
            return
        self.stiffness = k
        self._set_ready()

    def _set_ready(self) -> None:
        self.phase = "ready"
        if self.on_ready is not None:
            self.on_ready()

    def summary(self) -> dict:
        out = {
            "mode": self.mode, "phase": self.phase, "fault": self.fault, "trials": self.trials,
            "commits": self.commits, "refused": dict(self.refused), "refused_total": sum(self.refused.values()),
            "stiffness_n_per_m": None if self.stiffness is None else self.stiffness.tolist(),
            "stiffness_source": self.stiffness_source, "force_home_n": self.f_home.tolist(),
            "probe": [{"force_n": r.force_n.tolist(), "position_m": r.position_m.tolist()} for r in self._probe],
            "max_step_sent_mm": self.ramp.max_step_sent_m * 1e3,
        }
        if self.predictor is None:
            out.update(unsettled_holds=self.ramp.unsettled, corrections=self.ramp.corrections_total,
                       stale_skipped=self.ramp.stale_skipped)
        else:
            out.update(self.predictor.summary(), clipped_steps=self.clipped_steps)
        return out


__all__ = ["ElementMap", "Mode", "SiteCore"]
