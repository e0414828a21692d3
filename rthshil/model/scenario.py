"""The benchmark scenario: parameters, initial state and base excitation.

The system is the two-mass oscillator with ground contact of Kist et al., "Investigation of
the Use of Commercial Robotic Arms for Real-Time Hybrid Substructuring" (Figs. 2-6, Tables 1
and 2). Vertical axis, upward positive, SI units, the ground at height 0. A prescribed base
at height ``zex(t)`` carries the numerical substructure (mass ``m_num`` on spring ``k_num``
of rest length 0.2 m and damper ``d_num``); its height ``z`` is the interface displacement.
The experimental substructure (the specimen) is the lower mass ``m_exp`` on spring ``k_exp``
(rest length 0.1 m) and damper ``d_exp`` with Hunt-Crossley ground contact below it.

Initial state: static equilibrium with the lower mass ``gap`` above the ground. One trial is
one period of ``zex(t) = zex0 - A/2 (1 - cos(2 pi fex t))`` (:class:`rthshil.substructure.BaseMotion`).
See ``docs/benchmark.md``.

Two scenarios are built in: ``kist-table1`` (the paper's virtual runs) and ``kist-table2``
(its experimental parameters). Any scenario can be written to and read from TOML; every
parameter is a field, and a ``[numerical.matrices]`` table (or ``[numerical.matrices_files]``,
the matrices in ``.npy``/``.mtx``/``.npz`` files) replaces the 1-DOF numerical substructure by a
user's n-DOF linear model.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Literal

from ..base.config import ConfigError, from_mapping, load_toml
from .period import DEFAULT_PERIOD, CommandPeriod
from .settings import CompensatorSettings, IlcSettings, NpcSettings, TouchOffSettings, TransferDefaults
from .sitesettings import SiteSettings

IntegratorName = Literal["ode3", "rk4", "ode8", "exact"]



@dataclass(frozen=True)
class Excitation:
    """Raised-cosine base motion: down by ``amplitude_m`` and back within one period."""

    amplitude_m: float = 0.02
    frequency_hz: float = 0.25

    @property
    def period_s(self) -> float:
        return 1.0 / self.frequency_hz


@dataclass(frozen=True)
class MatrixModel:
    """An n-DOF linear numerical substructure, ``M x'' + C x' + K x = f``.

    ``f = base_stiffness * zex + base_damping * zex' + constant_force - e_i F'ad`` where
    ``e_i`` selects ``interface_dof`` (0-based). Coordinates are absolute heights in m, so
    ``constant_force`` (N) holds gravity and the rest-length terms of the springs.
    """

    mass: list[list[float]]
    damping: list[list[float]]
    stiffness: list[list[float]]
    base_stiffness: list[float]
    base_damping: list[float]
    constant_force: list[float]
    interface_dof: int = 0

    def __post_init__(self) -> None:
        n = len(self.stiffness)
        shapes = {name: (len(getattr(self, name)), {len(r) for r in getattr(self, name)})
                  for name in ("mass", "damping", "stiffness")}
        if any(rows != n or cols != {n} for rows, cols in shapes.values()):
            desc = ", ".join(f"{k} {r}x{'/'.join(map(str, sorted(c)))}" for k, (r, c) in shapes.items())
            raise ConfigError(f"numerical.matrices: mass, damping and stiffness must all be n x n ({desc})")
        for name in ("base_stiffness", "base_damping", "constant_force"):
            if len(getattr(self, name)) != n:
                raise ConfigError(f"numerical.matrices.{name} must have {n} entries")
        if not 0 <= self.interface_dof < n:
            raise ConfigError(f"numerical.matrices.interface_dof must be in 0..{n - 1}")


@dataclass(frozen=True)
class MatrixFiles:
    """The same n-DOF model as :class:`MatrixModel`, its matrices in files (large models).

    Each field is a path, relative to the scenario file's folder: ``.npy`` (``numpy.save``, dense),
    ``.mtx`` (Matrix Market, ``scipy.io.mmwrite``: kept sparse) or ``.npz``
    (``scipy.sparse.save_npz``: kept sparse). The vectors may be ``.npy`` or ``.mtx`` too.
    ``rthshil model shear-building`` writes such a set.
    """

    mass: str
    damping: str
    stiffness: str
    base_stiffness: str
    base_damping: str
    constant_force: str
    interface_dof: int = 0


@dataclass(frozen=True)
class OpenSeesModel:
    """A numerical substructure in OpenSees (``openseespy``; the ``opensees`` extra).

    ``script`` is a Python file (relative to the scenario file) that builds the model with
    ``openseespy.opensees``, given to it as ``ops``: nodes, masses, materials, elements, the
    base node fixed, gravity loads in load patterns. It runs no analysis. ``interface_node`` /
    ``interface_dof`` is where F'ad acts (positive pulling the interface down: the load is
    ``-F'ad`` along a DOF that points up) and where z, z'dot are read; ``base_node`` /
    ``base_dof`` is moved by the base excitation (imposed displacement ``zex(t) - zex(0)``).
    The analysis: OpenSees' own ``integrator`` (e.g. ``"Newmark 0.5 0.25"``, ``"HHT 0.9"``,
    ``"CentralDifference"``), ``algorithm``, ``test`` and ``system``, each as the words of the
    OpenSees command.
    """

    script: str
    interface_node: int
    base_node: int
    interface_dof: int = 1
    base_dof: int = 1
    integrator: str = "Newmark 0.5 0.25"
    algorithm: str = "Newton"
    test: str = "NormDispIncr 1e-10 25"
    system: str = "BandGeneral"

    def __post_init__(self) -> None:
        name = self.integrator.split()[0] if self.integrator.split() else ""
        if name not in OPENSEES_INTEGRATORS:
            raise ConfigError(f"numerical.opensees.integrator '{self.integrator}': not one of OpenSees' transient "
                              f"integrators ({', '.join(OPENSEES_INTEGRATORS)})")
        for what in ("interface_dof", "base_dof"):
            if getattr(self, what) < 1:
                raise ConfigError(f"numerical.opensees.{what} counts from 1, got {getattr(self, what)}")


OPENSEES_INTEGRATORS = ("Newmark", "HHT", "GeneralizedAlpha", "TRBDF2", "TRBDF3", "Houbolt", "BackwardEuler",
                        "CentralDifference", "ExplicitDifference", "NewmarkExplicit", "HHTExplicit", "KRAlphaExplicit",
                        "AlphaOS", "ParkLMS3", "Bathe")


@dataclass(frozen=True)
class Numerical:
    """The numerical substructure (the part the server integrates)."""

    mass_kg: float = 9.6187
    stiffness_n_per_m: float = 10_000.0
    damping_n_s_per_m: float = 500.0
    rest_length_m: float = 0.2
    matrices: MatrixModel | None = None
    matrices_files: MatrixFiles | None = None
    opensees: OpenSeesModel | None = None


@dataclass(frozen=True)
class SpecimenSettings:
    """The experimental substructure's parameters.

    ``model`` chooses what the emulated lab (and ``virtual``) puts under the interface
    (:mod:`rthshil.model.specimen`):

    * ``"contact"`` (default): the paper's lower mass on its spring and damper, Hunt-Crossley
      ground contact (exponent 1) ``gap_m`` below it;
    * ``"spring"``: a linear structural element fixed to the ground, a column as a lab tests it:
      ``F = k u + c u' + m u''`` with ``u`` the interface's displacement from where the run
      started (no gap);
    * ``"bilinear"``: the same with a bilinear, kinematically hardening restoring force (the
      elastic ``stiffness_n_per_m`` up to ``yield_force_n``, ``post_yield_ratio`` of it beyond;
      OpenSees' ``Steel01`` without isotropic hardening).

    For every model the interface also carries the specimen's weight ``m g``, which the sensor's
    tare removes and the loop adds back (``static_interface_force_n``)."""

    model: Literal["contact", "spring", "bilinear"] = "contact"
    mass_kg: float = 0.3813
    stiffness_n_per_m: float = 8650.0
    damping_n_s_per_m: float = 10.0
    rest_length_m: float = 0.1
    gap_m: float = 0.013
    ground_stiffness_n_per_m: float = 1.0e6
    hunt_crossley_alpha_s_per_m: float = 0.2
    yield_force_n: float | None = None  # bilinear: the force where the element yields
    post_yield_ratio: float = 0.0  # bilinear: post-yield stiffness over the elastic one, 0 <= b < 1

    def __post_init__(self) -> None:
        if self.model == "bilinear":
            if self.yield_force_n is None or not (math.isfinite(self.yield_force_n) and self.yield_force_n > 0):
                raise ConfigError(f"specimen.model = 'bilinear' needs a positive 'specimen.yield_force_n', "
                                  f"got {self.yield_force_n!r}")
            if not (0.0 <= self.post_yield_ratio < 1.0):
                raise ConfigError(f"'specimen.post_yield_ratio' must be in [0, 1), got {self.post_yield_ratio!r}")
        if self.model != "contact":
            for key in ("mass_kg", "damping_n_s_per_m"):
                v = getattr(self, key)
                if not (math.isfinite(v) and v >= 0):
                    raise ConfigError(f"'specimen.{key}' must be zero or positive, got {v!r}")

    @property
    def has_contact(self) -> bool:
        """The paper's specimen: a mass that may touch the ground."""
        return self.model == "contact"

    @property
    def ground_damping(self) -> float:
        """Hunt-Crossley lambda = 1.5 alpha kc (N s/m^2)."""
        return 1.5 * self.hunt_crossley_alpha_s_per_m * self.ground_stiffness_n_per_m


@dataclass(frozen=True)
class SolverSettings:
    """Fixed-step integration of the numerical substructure and the command rate."""

    integrator: IntegratorName = "ode3"
    dt_s: float = DEFAULT_PERIOD.dt_s
    command_every: int = DEFAULT_PERIOD.steps
    specimen_substeps: int = 8

    @property
    def command_period_s(self) -> float:
        return self.dt_s * self.command_every


class TrialTiming:
    """A trial's length from the scenario's ``excitation.period_s`` and ``solver`` (one-axis and
    multi-axis scenarios alike: both dataclasses have those fields)."""

    @property
    def trial_cycles(self) -> int:
        """Command cycles in one trial: the excitation period in whole command periods.

        1000 at the paper's 4 ms. When the period is not a whole number of command periods
        (4 s at a 12 ms RSI cycle: 333.3), the trial runs on to the next whole cycle (334,
        4.008 s), so that every command period integrates the same number of steps.
        """
        return math.ceil(self.excitation.period_s / self.solver.command_period_s - 1e-9)

    @property
    def trial_steps(self) -> int:
        """Integrator steps in one trial (4000 at 1 kHz and 4 ms)."""
        return self.trial_cycles * self.solver.command_every

    @property
    def trial_duration_s(self) -> float:
        return self.trial_steps * self.solver.dt_s


@dataclass(frozen=True)
class Scenario(TrialTiming):
    name: str
    g: float = 9.81
    excitation: Excitation = field(default_factory=Excitation)
    numerical: Numerical = field(default_factory=Numerical)
    specimen: SpecimenSettings = field(default_factory=SpecimenSettings)
    ilc: IlcSettings = field(default_factory=IlcSettings)
    kp: float = 0.0
    npc: NpcSettings = field(default_factory=NpcSettings)
    solver: SolverSettings = field(default_factory=SolverSettings)
    transfer: TransferDefaults = field(default_factory=TransferDefaults)
    compensator: CompensatorSettings = field(default_factory=CompensatorSettings)
    touch_off: TouchOffSettings = field(default_factory=TouchOffSettings)
    site: SiteSettings = field(default_factory=SiteSettings)

    def __post_init__(self) -> None:
        positive = {
            "excitation.frequency_hz": self.excitation.frequency_hz,
            "numerical.mass_kg": self.numerical.mass_kg,
            "specimen.stiffness_n_per_m": self.specimen.stiffness_n_per_m,
            "specimen.ground_stiffness_n_per_m": self.specimen.ground_stiffness_n_per_m,
            "solver.dt_s": self.solver.dt_s,
            "npc.t_lp_s": self.npc.t_lp_s,
            "ilc.q_cut_hz": self.ilc.q_cut_hz,
        }
        if self.specimen.has_contact:
            positive["specimen.mass_kg"] = self.specimen.mass_kg
        for key, value in positive.items():
            if not value > 0:
                raise ConfigError(f"'{key}' must be positive, got {value}")
        if self.solver.command_every < 1 or self.solver.specimen_substeps < 1:
            raise ConfigError("'solver.command_every' and 'solver.specimen_substeps' must be >= 1")
        given = [n for n in ("matrices", "matrices_files", "opensees") if getattr(self.numerical, n) is not None]
        if len(given) > 1:
            raise ConfigError(f"numerical: give one of [numerical.matrices], [numerical.matrices_files] and "
                              f"[numerical.opensees], not {' and '.join(given)}")

    # -- derived quantities -------------------------------------------------------------
    @property
    def period(self) -> CommandPeriod:
        """The command period: ``solver.command_every`` steps of ``solver.dt_s``."""
        return CommandPeriod(self.solver.command_period_s, self.solver.dt_s)

    @property
    def has_reference(self) -> bool:
        """A monolithic reference solution exists (:mod:`rthshil.model.reference`): not for an
        OpenSees substructure (its equations are the model's), nor for a structural specimen
        (``spring``, ``bilinear``) on an n-DOF numerical substructure (only on the 1-DOF one)."""
        n_dof = self.numerical.matrices is not None or self.numerical.matrices_files is not None
        return self.numerical.opensees is None and (self.specimen.has_contact or not n_dof)

    @property
    def static_interface_force_n(self) -> float:
        return self.specimen.mass_kg * self.g

    @property
    def y0(self) -> float:
        return self.specimen.gap_m

    @property
    def z0(self) -> float:
        s = self.specimen
        return s.gap_m + s.rest_length_m + self.static_interface_force_n / s.stiffness_n_per_m


def at_command_period(scenario: Scenario, period: CommandPeriod | float) -> Scenario:
    """The scenario with its command period set to ``period`` (the robot's cycle; a
    :class:`~rthshil.model.period.CommandPeriod`, or its length in s).

    The command period is the RSI cycle: 4 ms (``#IPO_FAST``) or 12 ms (``#IPO``). The
    integrator keeps its step; the period must be a whole number of steps.
    """
    cycle_s = period.cycle_s if isinstance(period, CommandPeriod) else float(period)
    every = CommandPeriod(cycle_s, scenario.solver.dt_s).steps
    if every == scenario.solver.command_every:
        return scenario
    return replace(scenario, solver=replace(scenario.solver, command_every=every))


BUILTIN = ("kist-table1", "kist-table2", "kist-table2-experiment")


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name, or a scenario TOML file by path."""
    text = str(name_or_path)
    if text in BUILTIN:
        ref = resources.files("rthshil.model") / "scenarios" / f"{text}.toml"
        with ref.open("rb") as fh:
            return from_mapping(Scenario, tomllib.load(fh))
    path = Path(text)
    if not path.exists():
        raise ConfigError(
            f"no scenario '{text}': not a built-in ({', '.join(BUILTIN)}) and no such file"
        )
    data = load_toml(path)
    data.setdefault("name", path.stem)
    num = data.get("numerical") if isinstance(data.get("numerical"), dict) else {}
    files = num.get("matrices_files")
    if isinstance(files, dict):  # relative to the scenario file, wherever it is run from
        for key, value in files.items():
            if isinstance(value, str) and not Path(value).is_absolute():
                files[key] = str((path.parent / value).resolve())
    ops = num.get("opensees")
    if isinstance(ops, dict) and isinstance(ops.get("script"), str) and not Path(ops["script"]).is_absolute():
        ops["script"] = str((path.parent / ops["script"]).resolve())
    return from_mapping(Scenario, data)

