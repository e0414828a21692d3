"""The KR C4 as a lab meets it: the controller's imperfections, each a named setting (pure).

Kist et al. ("Investigation of the Use of Commercial Robotic Arms for Real-Time Hybrid
Substructuring") list what may have kept ILC from converging on their KR16: the PC and the
KR C4 are not synchronised, the KR C4's internal processing time may vary, the start pose may
have been slightly wrong. :class:`~rthshil.model.settings.ControllerImperfections` makes each of them a setting of the
plant (``[transfer.controller]`` in a scenario), all off by default (an ideal controller);
:data:`REALISTIC` holds plausible values for a KR16 on a KR C4 (reasons in ``docs/kuka-experiment.md``):

* ``processing_jitter_s``: the pre-processing delay varies from cycle to cycle, normally
  distributed with this standard deviation (a correction is taken up at the next tick of the
  controller's interpolator, which the PC does not see);
* ``processing_walk_s`` / ``processing_walk_tau_s``: and drifts slowly, a first-order
  (Ornstein-Uhlenbeck) random walk of this standard deviation and correlation time;
  the sum of both is bounded to ``+- processing_spread_max_s`` and the delay never below one
  integrator step; commands never overtake each other;
* ``clock_drift_ppm``: the KR C4's clock runs this much faster than the PC's: the PC integrates
  4 ms per datagram while 4 ms (1 + drift) pass in the plant;
* ``clock_phase_s``: the force sample each of the PC's 1 kHz steps takes is this much older
  than the step's start on the plant's clock, in [0, dt) (the sensor's newest sample, not one
  taken at the robot's cycle instant);
* ``sensor_noise_n``: white noise on each force sample (the simulated CAN sensor's 2 counts);
* ``start_pose_error_m``: the physical interface is this much higher than the start pose the
  PC assumes; the robot reports its own (uncorrected) pose, so only the specimen sees it;
* ``gravity_compensation``: the share of the arm's gravity torque that the ``pd`` joint loops
  compensate (payload data of the tool not entered exactly; 1 = exact);
* ``datagram_loss``: the probability that an RSI datagram is lost, each direction. A lost
  datagram to the PC is a cycle the PC does not run (the next one integrates the missed steps);
  a lost reply leaves the robot holding its last correction. (In the loopback it is the
  emulator's own ``loss`` on the UDP link.)
* ``seed``: of every random number above, so that a run repeats exactly.
"""

from __future__ import annotations

import math

import numpy as np

from ..base.config import ConfigError
from ..model.settings import ControllerImperfections
from .delays import TransportDelay


class VaryingDelay(TransportDelay):
    """A transport delay whose value is drawn anew for each pushed sample.

    Sample ``x`` pushed at ``t`` arrives at ``t + tau + v``: ``v`` is the jitter plus the random
    walk of :class:`ControllerImperfections`, bounded, and no sample arrives before the one
    pushed before it. Between arrivals the output is linear, as for :class:`TransportDelay`.
    """

    def __init__(self, tau_s: float, settings: ControllerImperfections, rng: np.random.Generator,
                 capacity: int = 4096, floor_s: float = 0.001):
        super().__init__(0.0, capacity)
        if tau_s < 0.0 or not math.isfinite(tau_s):
            raise ValueError("a delay must be finite and non-negative")
        self.nominal = tau_s
        self.settings = settings
        self.rng = rng
        self.floor = min(floor_s, tau_s)
        self.reset(0.0)

    @property
    def earliest_s(self) -> float:
        """The shortest delay a sample can have (s): how far a plant may run ahead of its commands."""
        return max(self.floor, self.nominal - self.settings.processing_spread_max_s)

    def reset(self, x0: float) -> None:
        super().reset(x0)
        self._walk = 0.0
        self._t_push = None
        self._arrival = -math.inf
        self.count, self.sum_s, self.min_s, self.max_s = 0, 0.0, math.inf, 0.0  # delays since the reset

    def push(self, t: float, x: float) -> None:
        s = self.settings
        if self._t_push is not None and s.processing_walk_s > 0.0:
            a = math.exp(-(t - self._t_push) / s.processing_walk_tau_s)
            self._walk = a * self._walk + s.processing_walk_s * math.sqrt(max(0.0, 1.0 - a * a)) * float(
                self.rng.standard_normal())
        self._t_push = t
        v = self._walk + (s.processing_jitter_s * float(self.rng.standard_normal()) if s.processing_jitter_s else 0.0)
        v = max(-s.processing_spread_max_s, min(s.processing_spread_max_s, v))
        arrival = max(t + max(self.floor, self.nominal + v), self._arrival)
        self._arrival = arrival
        d = arrival - t
        self.count += 1
        self.sum_s += d
        self.min_s, self.max_s = min(self.min_s, d), max(self.max_s, d)
        super().push(arrival, x)  # with tau 0: value(t) interpolates the samples at their arrivals

    def summary(self) -> dict:
        """The delays the samples had since the reset (ms)."""
        if not self.count:
            return {"samples": 0}
        return {"samples": self.count, "mean_ms": self.sum_s / self.count * 1e3, "min_ms": self.min_s * 1e3,
                "max_ms": self.max_s * 1e3}


class ForceSampling:
    """The force samples the PC's steps get: the specimen's force ``clock_phase_s`` old (linear
    between the plant's steps) plus white noise of ``sensor_noise_n``."""

    def __init__(self, settings: ControllerImperfections, dt: float, rng: np.random.Generator):
        if not settings.clock_phase_s < dt:
            raise ConfigError(f"transfer.controller.clock_phase_s must be below the step of {dt * 1e3:g} ms, got "
                              f"{settings.clock_phase_s * 1e3:g} ms")
        self.w = settings.clock_phase_s / dt
        self.sigma = settings.sensor_noise_n
        self.rng = rng
        self.reset(0.0, 0)

    def reset(self, f0: float, steps: int) -> None:
        """A new trial from force ``f0`` (N) of ``steps`` samples (their noise drawn at once)."""
        self._prev = f0
        self._noise = (self.sigma * self.rng.standard_normal(steps + 1)).tolist() if self.sigma else None
        self._k = 0

    def sample(self, f_now: float) -> float:
        """The sample for the step that starts now, the specimen's force now being ``f_now``."""
        f = f_now + self.w * (self._prev - f_now) if self.w else f_now
        self._prev = f_now
        if self._noise is not None:
            k = self._k
            f += self._noise[k] if k < len(self._noise) else self.sigma * float(self.rng.standard_normal())
            self._k = k + 1
        return f
