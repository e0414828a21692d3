"""The maRTHS benchmark's reference frame: a 29-DOF steel frame whose joint 7 a multi-axial test
drives in translation and rotation (pure).

The model, its damping, ground-motion input and interface are the benchmark's (Condori Uribe et
al., "Experimental benchmark control problem for multi-axial real-time hybrid simulation",
2023; ``rthshil/model/marths/SOURCES.md``). :func:`reference_response` integrates the whole frame
as the benchmark does (Newmark's average acceleration at 1024 Hz, the effective stiffness factored
once; the massless vertical and rotational DOFs are solved with it each step) and returns the
interface's translation ``x = u27`` and rotation ``theta = -u21`` and the floors' displacements:
what a multi-axial RTHS run is judged against. :data:`CONDENSED_SPECIMEN` is the specimen over
the interface's two axes (the robot's ``x`` and its turn ``b``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .coupled import CoupledSpecimenSettings
from .groundmotion import GroundMotion
from .newmark import NewmarkStepper

DATA = Path(__file__).parent / "marths"
DT_S = 1.0 / 1024.0
DAMPING_RATIO = 0.05
DAMPING_AT_RAD_S = (13.493, 165.125)
FLOOR_DOFS = (27, 26, 13)  # 1-based: floors 1, 2, 3 (the influence vector's ones)
INTERFACE_X, INTERFACE_THETA = 27, 21  # joint 7: x = u27, theta = -u21
CONDENSED_SPECIMEN = CoupledSpecimenSettings(
    axes=("x", "b"), stiffness=((2.3241e6, 8.6123e5), (8.6123e5, 1.0860e6)),
    damping=((390.7, 52.3), (52.3, 92.2)), mass=((7.685, 0.0), (0.0, 0.8095)))


@dataclass(frozen=True)
class Frame:
    stiffness: np.ndarray
    mass: np.ndarray
    damping: np.ndarray
    influence: np.ndarray

    @property
    def dofs(self) -> int:
        return len(self.mass)


def rayleigh(mass: np.ndarray, stiffness: np.ndarray, zeta: float = DAMPING_RATIO,
             at: tuple[float, float] = DAMPING_AT_RAD_S) -> np.ndarray:
    """``C = a0 M + a1 K`` with damping ratio ``zeta`` at both circular frequencies ``at``."""
    w1, w2 = at
    a1 = 2.0 * zeta / (w1 + w2)
    return a1 * w1 * w2 * mass + a1 * stiffness


def load_frame() -> Frame:
    """The benchmark's 29-DOF frame with its Rayleigh damping and influence vector."""
    k = np.loadtxt(DATA / "K_matrix.csv", delimiter=",")
    m = np.loadtxt(DATA / "M_matrix.csv", delimiter=",")
    k = 0.5 * (k + k.T)  # the export is symmetric to its last digits (1e-9 of entries of 1e9)
    influence = np.zeros(len(m))
    influence[[d - 1 for d in FLOOR_DOFS]] = 1.0
    return Frame(k, m, rayleigh(m, k), influence)


@dataclass(frozen=True)
class ReferenceResponse:
    t_s: np.ndarray
    x_m: np.ndarray  # the interface's translation, u27
    theta_rad: np.ndarray  # its rotation, -u21
    floors_m: np.ndarray  # (3, n): floors 1, 2, 3

    def summary(self) -> dict[str, float]:
        return {"x_peak_mm": float(np.max(np.abs(self.x_m)) * 1e3),
                "theta_peak_rad": float(np.max(np.abs(self.theta_rad))),
                **{f"floor{i + 1}_peak_mm": float(np.max(np.abs(f)) * 1e3) for i, f in enumerate(self.floors_m)}}


def reference_response(record: GroundMotion, frame: Frame | None = None, dt: float = DT_S) -> ReferenceResponse:
    """The whole frame under ``record`` (already scaled), Newmark's average acceleration at ``dt``."""
    fr = frame or load_frame()
    t = np.arange(0.0, record.duration_s + 0.5 * dt, dt)
    ag = record.at(t)
    stepper = NewmarkStepper(fr.stiffness, fr.damping, fr.mass, dt)
    mr = fr.mass @ fr.influence
    out = np.empty((fr.dofs, len(t)))
    out[:, 0] = stepper.u
    for i in range(1, len(t)):
        out[:, i] = stepper.step(-mr * ag[i])
    floors = out[[d - 1 for d in FLOOR_DOFS]]
    return ReferenceResponse(t, out[INTERFACE_X - 1], -out[INTERFACE_THETA - 1], floors)


__all__ = ["CONDENSED_SPECIMEN", "DT_S", "Frame", "ReferenceResponse", "load_frame", "rayleigh", "reference_response"]
