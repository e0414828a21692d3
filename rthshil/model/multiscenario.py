"""A multi-axis scenario (pure data): the interface in several of the flange's axes.

The paper's benchmark (Kist et al., "Investigation of the Use of Commercial Robotic Arms for
Real-Time Hybrid Substructuring") moves one vertical axis. A multi-axis scenario keeps its
structure with the interface in ``axes`` (a subset of x, y, z, a, b, c; :mod:`rthshil.model.axes`):

* ``[numerical]``: the interface body (``mass_kg`` on the translations, ``inertia_kg_m2`` on the
  rotations) on a coupled spring and damper to the moving base, ``stiffness`` and ``damping``
  matrices over the axes (N/m, N m/rad; the paper's 1-DOF k_num and d_num is the 1 x 1 case),
  the spring's rest length ``rest_length_m`` along z, gravity along -z;
* ``[excitation]``: the base's raised cosine of the paper on every axis, ``amplitude`` per axis
  (m, rad; down, i.e. toward negative, by that much and back within one period);
* ``[specimen]``: the paper's specimen in three dimensions (``model = "contact"``: its mass on an
  isotropic spring and damper, Hunt-Crossley contact with a frictionless ground below it along z;
  only translations), or a coupled linear specimen (``model = "coupled"``,
  :class:`~rthshil.model.coupled.CoupledSpecimenSettings` in ``[specimen.coupled]``);
* ``[ilc]``, ``[npc]`` as in the one-axis scenario for every axis, ``[axis.NAME]`` an axis' own
  ``lp``, ``q_cut_hz``, ``lead_s``, ``gd_kg_per_s``, ``t_lp_s``; ``ilc_coupling``:
  ``"decentralised"`` (Eq. 1 per axis) or ``"mimo"`` (Eq. 1 through the identified coupling
  between the axes, :mod:`rthshil.control.mimo`);
* ``[compensator]``: a delay compensator of the field on every axis, as in one axis;
* ``[solver]``, ``[transfer]`` (the delays and the 1-D actuator model of every axis) as in the
  one-axis scenario.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Literal

import numpy as np

from ..base.config import ConfigError, from_mapping, load_toml
from .axes import checked_axes, is_rotation
from .coupled import CoupledSpecimenSettings, checked_matrix
from .groundmotion import GroundMotion, load_ground_motion
from .scenario import SolverSettings, SpecimenSettings, TrialTiming
from .settings import CompensatorSettings, IlcSettings, NpcSettings, TransferDefaults


@dataclass(frozen=True)
class AxisTuning:
    """One axis' own values; a field left out takes ``[ilc]``'s or ``[npc]``'s."""

    lp: float | None = None
    q_cut_hz: float | None = None
    lead_s: float | None = None
    gd_kg_per_s: float | None = None
    t_lp_s: float | None = None

    def ilc(self, base: IlcSettings) -> IlcSettings:
        given = {k: v for k, v in (("lp", self.lp), ("q_cut_hz", self.q_cut_hz), ("lead_s", self.lead_s))
                 if v is not None}
        return replace(base, **given) if given else base

    def npc(self, base: NpcSettings) -> NpcSettings:
        given = {k: v for k, v in (("gd_kg_per_s", self.gd_kg_per_s), ("t_lp_s", self.t_lp_s)) if v is not None}
        return replace(base, **given) if given else base


@dataclass(frozen=True)
class PerAxis:
    """``[axis.x]`` ... ``[axis.c]``: the axes' own tuning."""

    x: AxisTuning | None = None
    y: AxisTuning | None = None
    z: AxisTuning | None = None
    a: AxisTuning | None = None
    b: AxisTuning | None = None
    c: AxisTuning | None = None

    def of(self, axis: str) -> AxisTuning:
        return getattr(self, axis) or AxisTuning()


@dataclass(frozen=True)
class MultiExcitation:
    """``kind = "base"``: the base's raised cosine on every axis (``amplitude`` per axis), one
    trial one period. ``kind = "ground"``: a ground-acceleration ``record``
    (:mod:`rthshil.model.groundmotion`) scaled by ``intensity``, one trial the record (or its
    first ``duration_s``)."""

    kind: Literal["base", "ground"] = "base"
    frequency_hz: float = 0.25
    amplitude: tuple[float, ...] = ()
    record: str = "elcentro"
    intensity: float = 0.4
    duration_s: float | None = None

    @property
    def period_s(self) -> float:
        if self.kind == "base":
            return 1.0 / self.frequency_hz
        if self.duration_s is not None:
            return self.duration_s
        return self.ground_motion().duration_s

    def ground_motion(self) -> GroundMotion:
        """The record, scaled."""
        return load_ground_motion(self.record).scaled(self.intensity)


@dataclass(frozen=True)
class MultiNumerical:
    """``model = "body"``: the interface body on a coupled spring and damper to the base (SI).
    ``model = "frame"``: the maRTHS benchmark's frame less its condensed specimen
    (:mod:`rthshil.model.marthsnumerical`; its matrices are the benchmark's, none given here)."""

    model: Literal["body", "frame"] = "body"
    mass_kg: float = 9.6187
    inertia_kg_m2: float = 0.0
    stiffness: tuple[tuple[float, ...], ...] = ()
    damping: tuple[tuple[float, ...], ...] = ()
    rest_length_m: float = 0.2


@dataclass(frozen=True)
class MultiSpecimen:
    """The paper's specimen in 3-D (``contact``), or a coupled linear one (``coupled``)."""

    model: Literal["contact", "coupled"] = "contact"
    contact: SpecimenSettings = field(default_factory=SpecimenSettings)
    coupled: CoupledSpecimenSettings | None = None


@dataclass(frozen=True)
class MultiAxisScenario(TrialTiming):
    name: str
    axes: tuple[str, ...] = ("x", "y", "z")
    g: float = 9.81
    kp: float = 0.0
    excitation: MultiExcitation = field(default_factory=MultiExcitation)
    numerical: MultiNumerical = field(default_factory=MultiNumerical)
    specimen: MultiSpecimen = field(default_factory=MultiSpecimen)
    ilc: IlcSettings = field(default_factory=IlcSettings)
    ilc_coupling: Literal["decentralised", "mimo"] = "decentralised"
    npc: NpcSettings = field(default_factory=NpcSettings)
    axis: PerAxis = field(default_factory=PerAxis)
    compensator: CompensatorSettings = field(default_factory=CompensatorSettings)
    solver: SolverSettings = field(default_factory=SolverSettings)
    transfer: TransferDefaults = field(default_factory=TransferDefaults)

    def __post_init__(self) -> None:
        axes = checked_axes(self.axes, "axes")
        object.__setattr__(self, "axes", axes)
        n = len(axes)
        ex, num = self.excitation, self.numerical
        if ex.kind == "base":
            if len(ex.amplitude) != n:
                raise ConfigError(f"excitation.amplitude needs one value per axis ({n}: {', '.join(axes)}), "
                                  f"got {len(ex.amplitude)}")
            if not ex.frequency_hz > 0:
                raise ConfigError(f"'excitation.frequency_hz' must be positive, got {ex.frequency_hz}")
        else:
            if ex.duration_s is not None and not (math.isfinite(ex.duration_s) and ex.duration_s > 0):
                raise ConfigError(f"'excitation.duration_s' must be positive, got {ex.duration_s}")
            ex.ground_motion()  # the record exists and the intensity is a positive number
        if num.model == "frame":
            if axes != FRAME_AXES:
                raise ConfigError(f"numerical.model = 'frame' drives the frame's joint in x and b (its rotation), "
                                  f"got axes {list(axes)}")
            if ex.kind != "ground":
                raise ConfigError("numerical.model = 'frame' is excited by a ground motion: excitation.kind = 'ground'")
            if self.specimen.model != "coupled":
                raise ConfigError("numerical.model = 'frame' needs a coupled specimen over x and b")
        else:
            if ex.kind != "base":
                raise ConfigError("a ground motion excites the frame: numerical.model = 'frame'")
            if not num.mass_kg > 0:
                raise ConfigError(f"'numerical.mass_kg' must be positive, got {num.mass_kg}")
            if any(is_rotation(a) for a in axes) and not num.inertia_kg_m2 > 0:
                raise ConfigError("'numerical.inertia_kg_m2' must be positive when the interface turns")
            for name, definite in (("stiffness", True), ("damping", False)):
                checked_matrix(f"numerical.{name}", getattr(num, name), n, definite)
        sp = self.specimen
        if sp.model == "contact" and any(is_rotation(a) for a in axes):
            raise ConfigError("specimen.model = 'contact' moves in translations only: drop a, b, c from axes "
                              "or use a coupled specimen")
        if sp.model == "contact" and "z" not in axes:
            raise ConfigError("specimen.model = 'contact' hangs along z: the axes must include z")
        if sp.model == "coupled":
            if sp.coupled is None:
                raise ConfigError("specimen.model = 'coupled' needs [specimen.coupled] (axes, stiffness, ...)")
            if sp.coupled.axes != axes:
                raise ConfigError(f"specimen.coupled.axes {list(sp.coupled.axes)} must be the scenario's axes "
                                  f"{list(axes)}")
        if not self.solver.dt_s > 0 or self.solver.command_every < 1:
            raise ConfigError("'solver.dt_s' must be positive and 'solver.command_every' at least 1")
        for a in axes:
            tuning = self.axis.of(a)
            self.axis_ilc(a)  # each axis' values checked as [ilc]'s and [npc]'s are
            if tuning.lp is not None and not (math.isfinite(tuning.lp) and tuning.lp > 0):
                raise ConfigError(f"axis.{a}.lp must be positive, got {tuning.lp}")
            npc = self.axis_npc(a)
            if not npc.t_lp_s > 0 or not npc.gd_kg_per_s >= 0:
                raise ConfigError(f"axis.{a}: t_lp_s must be positive and gd_kg_per_s zero or more")
        unused = [a for a in ("x", "y", "z", "a", "b", "c") if getattr(self.axis, a) is not None and a not in axes]
        if unused:
            raise ConfigError(f"[axis.{unused[0]}]: not an axis of this scenario ({', '.join(axes)})")

    # -- per axis -----------------------------------------------------------------------
    def axis_ilc(self, axis: str) -> IlcSettings:
        return self.axis.of(axis).ilc(self.ilc)

    def axis_npc(self, axis: str) -> NpcSettings:
        return self.axis.of(axis).npc(self.npc)

    # -- derived ------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return len(self.axes)

    @property
    def z_index(self) -> int | None:
        return self.axes.index("z") if "z" in self.axes else None

    @property
    def static_interface_force_n(self) -> np.ndarray:
        """The interface force at rest per axis (N): the hanging specimen's weight along z."""
        f = np.zeros(self.n)
        if self.z_index is not None:
            m = self.specimen.contact.mass_kg if self.specimen.model == "contact" else _coupled_z_mass(self)
            f[self.z_index] = m * self.g
        return f

    @property
    def z0(self) -> np.ndarray:
        """The interface's start per axis (m, rad): the contact specimen's height along z (as in the
        one-axis scenario), 0 on every other axis."""
        x = np.zeros(self.n)
        if self.z_index is not None and self.specimen.model == "contact":
            s = self.specimen.contact
            x[self.z_index] = s.gap_m + s.rest_length_m + s.mass_kg * self.g / s.stiffness_n_per_m
        return x

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The interface body's M, C, K over the axes (``numerical.model = "body"``)."""
        num = self.numerical
        m = np.diag([num.inertia_kg_m2 if is_rotation(a) else num.mass_kg for a in self.axes])
        return m, np.asarray(num.damping, dtype=float), np.asarray(num.stiffness, dtype=float)


def _coupled_z_mass(scenario: MultiAxisScenario) -> float:
    c = scenario.specimen.coupled
    assert c is not None and scenario.z_index is not None
    _, _, m = c.matrices()
    return float(m[scenario.z_index, scenario.z_index])


FRAME_AXES = ("x", "b")
MULTI_BUILTIN = ("kist-table1-3d", "marths-elcentro", "marths-kobe", "marths-morganhill")


def is_multi_axis(name_or_path: str | Path) -> bool:
    """Whether a scenario name or file is a multi-axis one (its file names ``axes``)."""
    text = str(name_or_path)
    if text in MULTI_BUILTIN:
        return True
    path = Path(text)
    if path.suffix == ".toml" and path.is_file():
        try:
            return "axes" in tomllib.loads(path.read_text())
        except (tomllib.TOMLDecodeError, OSError, UnicodeDecodeError):
            return False
    return False


def load_multi_axis_scenario(name_or_path: str | Path) -> MultiAxisScenario:
    """A built-in multi-axis scenario by name, or a file by path."""
    text = str(name_or_path)
    if text in MULTI_BUILTIN:
        ref = resources.files("rthshil.model") / "scenarios" / f"{text}.toml"
        with ref.open("rb") as fh:
            return from_mapping(MultiAxisScenario, tomllib.load(fh))
    path = Path(text)
    if not path.exists():
        raise ConfigError(f"no scenario '{text}': not a built-in ({', '.join(MULTI_BUILTIN)}) and no such file")
    data = load_toml(path)
    data.setdefault("name", path.stem)
    return from_mapping(MultiAxisScenario, data)


def load_any_scenario(name_or_path: str | Path):
    """A one-axis scenario (:func:`rthshil.model.scenario.load_scenario`) or a multi-axis one,
    whichever the name or file is."""
    if is_multi_axis(name_or_path):
        return load_multi_axis_scenario(name_or_path)
    from .scenario import load_scenario

    return load_scenario(name_or_path)
