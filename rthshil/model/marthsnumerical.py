"""The maRTHS benchmark's numerical substructure on the robot (pure): the frame less its specimen,
driven at joint 7 in translation ``x = u27`` and rotation ``b = theta = -u21``.

The partition: the benchmark's 29-DOF frame (:mod:`rthshil.model.marths`) less the condensed
specimen the lab puts back (its stiffness ``K2`` and damping ``C2`` on (u27, -u21), its mass
``7.685 kg`` on u27; its rotary inertia stays with the specimen alone, the frame having none
there). A perfect transfer system therefore reproduces the whole frame, but for the specimen's
0.81 kg m^2 of rotary inertia: what the RTHS run is judged against is the transfer system's doing.
(The benchmark's own partition subtracts a 3 x 3 specimen on DOFs 27, 29, 21 built from E, I and
L; the condensed specimen it publishes cannot be recovered from those numbers, see
``docs/multiaxis.md``.)

:class:`FrameSubstructure` steps it by Newmark's average acceleration (as the benchmark, here at
the solver's step), the ground motion ``-M l a_g`` and the interface force ``-S F'ad`` as load.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .marths import FLOOR_DOFS, INTERFACE_THETA, INTERFACE_X, load_frame
from .multiscenario import MultiAxisScenario
from .newmark import NewmarkStepper


@dataclass(frozen=True)
class FrameModel:
    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    selector: np.ndarray  # (N, 2): the interface's x and b from the DOFs, u -> S^T u
    influence: np.ndarray  # the ground motion's influence vector


def selector(n: int) -> np.ndarray:
    s = np.zeros((n, 2))
    s[INTERFACE_X - 1, 0] = 1.0
    s[INTERFACE_THETA - 1, 1] = -1.0  # theta = -u21
    return s


def frame_partition(scenario: MultiAxisScenario) -> FrameModel:
    """The numerical substructure: the frame less the scenario's condensed specimen."""
    spec = scenario.specimen.coupled
    assert spec is not None
    k2, c2, m2 = spec.matrices()
    fr = load_frame()
    s = selector(fr.dofs)
    m = fr.mass - s[:, :1] @ np.array([[m2[0, 0]]]) @ s[:, :1].T  # the translation's mass only
    return FrameModel(m, fr.damping - s @ c2 @ s.T, fr.stiffness - s @ k2 @ s.T, s, fr.influence)


def hybrid_partition(scenario: MultiAxisScenario) -> FrameModel:
    """Numerical substructure and specimen as one model (the hybrid run's monolithic equivalent)."""
    num = frame_partition(scenario)
    spec = scenario.specimen.coupled
    assert spec is not None
    k2, c2, m2 = spec.matrices()
    s = num.selector
    return FrameModel(num.mass + s @ m2 @ s.T, num.damping + s @ c2 @ s.T, num.stiffness + s @ k2 @ s.T, s,
                      num.influence)


class FrameSubstructure:
    """Steps the frame less its specimen through one trial (the record), one call per solver step."""

    def __init__(self, scenario: MultiAxisScenario):
        self.scenario = scenario
        self.model = frame_partition(scenario)
        self.dt = scenario.solver.dt_s
        self.stepper = NewmarkStepper(self.model.stiffness, self.model.damping, self.model.mass, self.dt)
        self._steps = scenario.trial_steps
        t = np.arange(self._steps + 1) * self.dt
        self._ground = np.outer(scenario.excitation.ground_motion().at(t), -(self.model.mass @ self.model.influence))
        self._st = self.model.selector.T.copy()
        self._s = self.model.selector.copy()
        self._floors = [d - 1 for d in FLOOR_DOFS[1:]]  # floors 2 and 3
        self.reset()

    def reset(self) -> None:
        self.stepper.reset()
        self.k = 0

    @property
    def z(self) -> np.ndarray:
        return self._st @ self.stepper.u

    @property
    def zdot(self) -> np.ndarray:
        return self._st @ self.stepper.v

    def values(self) -> tuple[list[float], list[float]]:
        """The joint's position and velocity as floats (what the loop's per-step arithmetic uses)."""
        return (self._st @ self.stepper.u).tolist(), (self._st @ self.stepper.v).tolist()

    @property
    def observed(self) -> np.ndarray:
        """Floors 2 and 3 (m): what the benchmark's J8 and J10 judge."""
        return self.stepper.u[self._floors]

    def save(self) -> tuple:
        """The state now, for :meth:`restore` (the stepper makes new arrays each step: no copy)."""
        st = self.stepper
        return self.k, st.u, st.v, st.a

    def restore(self, saved: tuple) -> None:
        st = self.stepper
        self.k, st.u, st.v, st.a = saved

    def step(self, force_ad: Sequence[float] | np.ndarray) -> None:
        k = self.k
        if k >= self._steps:
            raise IndexError("the trial is over: reset() before stepping again")
        self.stepper.step(self._ground[k + 1] - self._s @ force_ad)
        self.k = k + 1


def frame_receptance(scenario: MultiAxisScenario, freqs_hz: np.ndarray) -> np.ndarray:
    """``S^T (K - w^2 M + j w C)^-1 S`` of the frame less its specimen, shape (len(f), 2, 2)."""
    fm = frame_partition(scenario)
    w = 2.0 * np.pi * np.asarray(freqs_hz, dtype=float)
    out = np.empty((len(w), 2, 2), dtype=complex)
    for i, wi in enumerate(w):
        out[i] = fm.selector.T @ np.linalg.solve(fm.stiffness - wi * wi * fm.mass + 1j * wi * fm.damping, fm.selector)
    return out
