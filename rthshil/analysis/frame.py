"""A simulated three-storey frame like the Los Alamos structure (report LA-14393).

Base and three floors on rails (4 DOF, horizontal), a shaker force on the base, band-limited
random excitation, 320 Hz sampling, 8192 samples per record. Lumped model: masses 6.422 kg
(base), 6.565, 6.565 and 6.675 kg; storey stiffness 4 x 68.167 kN/m (four columns); the base
sits on a soft support; modal damping 6.3 %, 2.0 % and 0.97 % on the three structural modes.

States:

* linear: baseline, added masses (1.2 kg on the base, on floor 1), stiffness reductions (one
  column of a storey at 87.5 % or 75 %);
* column-bumper states: a bumper between the top floor and the floor below closes when their
  relative displacement reaches the gap (0.20, 0.15, 0.13, 0.10, 0.05 mm), modelled as a
  one-sided penalty spring of 50 x the storey stiffness (the usual 10-100 x; no measured
  value is published).

Excitation: 12 N RMS, 20-150 Hz. The level sets where the bumper's effect saturates; at 12 N the
top floor touches the bumper from 0.01 % of the time (0.20 mm gap) to 4 % (0.05 mm), the range
in which the gaps can be told apart (at 30 N every gap is in frequent contact).

Integration: 32 steps per sample (10.24 kHz), exact in each regime: free and in contact the frame
is linear, and each sub-step uses the state-transition matrix of the regime it starts in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal
from scipy.linalg import eigh, expm

MASSES = (6.422, 6.565, 6.565, 6.675)
STOREY_K = 4 * 68_167.0
DAMPING = (0.063, 0.020, 0.0097)
FS = 320.0
SAMPLES = 8192
SUBSTEPS = 32


@dataclass(frozen=True)
class State:
    name: str
    gap_mm: float | None = None  # None: no bumper (linear)
    added_mass: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    storey_factor: tuple[float, float, float] = (1.0, 1.0, 1.0)


STATES = (
    State("baseline"),
    State("added mass 1.2 kg, base", added_mass=(1.2, 0, 0, 0)),
    State("added mass 1.2 kg, floor 1", added_mass=(0, 1.2, 0, 0)),
    State("storey 1 at 87.5 %", storey_factor=(0.875, 1, 1)),
    State("storey 1 at 75 %", storey_factor=(0.75, 1, 1)),
    State("storey 2 at 87.5 %", storey_factor=(1, 0.875, 1)),
    State("bumper gap 0.20 mm", gap_mm=0.20),
    State("bumper gap 0.15 mm", gap_mm=0.15),
    State("bumper gap 0.13 mm", gap_mm=0.13),
    State("bumper gap 0.10 mm", gap_mm=0.10),
    State("bumper gap 0.05 mm", gap_mm=0.05),
)


def matrices(state: State) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    m = np.diag(np.array(MASSES) + np.array(state.added_mass))
    k_s = [STOREY_K * f for f in state.storey_factor]
    k_base = 0.05 * STOREY_K  # the rails and the stinger: a soft support
    k = np.zeros((4, 4))
    k[0, 0] = k_base
    for i, ks in enumerate(k_s):
        a, b = i, i + 1
        k[a, a] += ks
        k[b, b] += ks
        k[a, b] -= ks
        k[b, a] -= ks
    w2, phi = eigh(k, m)
    w = np.sqrt(np.maximum(w2, 0.0))
    zeta = np.array([0.05, *DAMPING])  # the support mode gets 5 %
    mphi = m @ phi
    c = mphi @ np.diag(2.0 * zeta * w) @ mphi.T  # modal damping: phi^T C phi = diag(2 zeta w)
    return m, c, k


def excitation(seed: int, n: int, rms_n: float = 12.0) -> np.ndarray:
    """Band-limited (20-150 Hz) random shaker force at the integration rate (N)."""
    rng = np.random.default_rng(seed)
    fs = FS * SUBSTEPS
    sos = signal.butter(4, (20.0, 150.0), btype="bandpass", fs=fs, output="sos")
    u = signal.sosfilt(sos, rng.normal(size=n + 4096))[4096:]
    return u * (rms_n / np.std(u))


def _regime(m: np.ndarray, c: np.ndarray, k: np.ndarray, f0: np.ndarray, h: float):
    """Exact step of M x'' + C x' + K x = e0 u + f0 with u held: (Phi, Gamma_u, Gamma_const)."""
    minv = np.linalg.inv(m)
    big = np.zeros((10, 10))
    big[:4, 4:8] = np.eye(4)
    big[4:8, :4] = -minv @ k
    big[4:8, 4:8] = -minv @ c
    big[4:8, 8] = minv[:, 0]  # the shaker acts on the base
    big[4:8, 9] = minv @ f0
    e = expm(big * h)
    return e[:8, :8], e[:8, 8], e[:8, 9]


def simulate(state: State, seed: int = 0, rms_n: float = 12.0, noise: float = 0.002) -> dict[str, np.ndarray]:
    """Shaker force and the four accelerations (m/s^2) at 320 Hz, 8192 samples.

    Free and in contact the frame is linear; each sub-step uses the exact transition of the
    regime its starting state is in (the switching instants are resolved to one sub-step).
    """
    m, c, k = matrices(state)
    h = 1.0 / (FS * SUBSTEPS)
    bump = np.array([0.0, 0.0, -1.0, 1.0])  # relative displacement x3 - x2
    free = _regime(m, c, k, np.zeros(4), h)
    kb = 50.0 * STOREY_K
    gap = None if state.gap_mm is None else state.gap_mm * 1e-3
    if gap is not None:
        # in contact the bumper pushes back: f = -kb (x3 - x2 + gap) on floor 3, the opposite on floor 2
        contact = _regime(m, c, k + kb * np.outer(bump, bump), -kb * gap * bump, h)
    n = SAMPLES * SUBSTEPS
    u = excitation(seed, n, rms_n)
    minv = np.linalg.inv(m)
    x = np.zeros(8)
    acc = np.empty((SAMPLES, 4))
    force = np.empty(SAMPLES)
    contacts = 0
    for i in range(n):
        if gap is not None and x[3] - x[2] < -gap:
            phi, gu, g1 = contact
            contacts += 1
        else:
            phi, gu, g1 = free
        x = phi @ x + gu * u[i] + g1
        if i % SUBSTEPS == SUBSTEPS - 1:
            j = i // SUBSTEPS
            rel = x[3] - x[2]
            fb = kb * max(0.0, -gap - rel) if gap is not None else 0.0
            acc[j] = minv @ (np.array([u[i], 0.0, 0.0, 0.0]) + bump * fb - k @ x[:4] - c @ x[4:])
            force[j] = u[i]
    rng = np.random.default_rng(seed + 1000)
    acc += noise * acc.std(axis=0) * rng.normal(size=acc.shape)
    return {"force": force, "acc_base": acc[:, 0], "acc_1": acc[:, 1], "acc_2": acc[:, 2], "acc_3": acc[:, 3],
            "contact_fraction": np.array([contacts / n])}
