"""An OpenSees model as the numerical substructure (``openseespy``; ``pip install '.[opensees]'``).

:class:`OpenSeesSubstructure` steps like :class:`~rthshil.substructure.NumericalSubstructure`
(one :meth:`step` per 1 kHz tick with F'ad held over it; ``z``, ``zdot``, ``k``,
:meth:`reset`), with OpenSees' own integrator and nonlinear materials inside. Per trial
(:meth:`reset`) it builds the model from the user's script, then:

1. a static analysis (load control, one step) with the script's own load patterns (gravity)
   and the specimen's static weight m_exp g at the interface, then ``loadConst``: the start is
   the static equilibrium, as the built-in core's;
2. the trial's base excitation as an imposed motion of the base node (a ``MultipleSupport``
   pattern on ``Path`` series of ``zex(t) - zex(0)``, its velocity and acceleration, at the step);
3. the interface force as a load whose value is an OpenSees ``parameter`` (``loadAtNode``),
   set to ``-(F'ad - m_exp g)`` before each step: no pattern is rebuilt per step;
4. a transient analysis with the scenario's ``integrator``, ``algorithm``, ``test`` and ``system``.

The interface height is ``z = z0 + (u - u_static)``: the scenario's start height plus the
interface node's displacement from its static one, so everything outside the substructure (the
specimen, the command bound, the record) is as with the built-in core. A step that does not
converge makes z NaN from there on (:attr:`failed` says where): the trial's divergence check
aborts it, and it is never learned from.

openseespy holds one model per process: one :class:`OpenSeesSubstructure` may step at a time
in a process (each rebuilds the model at :meth:`reset`), which the harnesses (one hybrid loop
each) respect; a second one that steps raises.
"""

from __future__ import annotations

import math
import runpy
from pathlib import Path

import numpy as np

from ..base.config import ConfigError
from .scenario import OpenSeesModel, Scenario

_active: list[object] = []  # the instance whose model is the process's OpenSees domain


def _words(text: str) -> list:
    out: list = []
    for w in text.split():
        try:
            out.append(int(w))
        except ValueError:
            try:
                out.append(float(w))
            except ValueError:
                out.append(w)
    return out


def _ops():
    try:
        import openseespy.opensees as ops
    except ImportError as exc:
        raise ConfigError("[numerical.opensees] needs openseespy: pip install 'rthshil[opensees]' (on Debian also "
                          f"apt-get install libblas3 liblapack3): {exc}") from None
    except RuntimeError as exc:  # openseespy's own message when its shared libraries are missing
        raise ConfigError(f"openseespy does not load ({exc}): on Debian apt-get install libblas3 liblapack3") from None
    return ops


class OpenSeesSubstructure:
    PATTERN_BASE, PATTERN_FORCE, PARAM = 9001, 9002, 9001
    SERIES_BASE, SERIES_FORCE = 9001, 9002

    def __init__(self, scenario: Scenario):
        model = scenario.numerical.opensees
        if model is None:
            raise ValueError("the scenario has no [numerical.opensees]")
        self.cfg: OpenSeesModel = model
        self.ops = _ops()
        self.scenario = scenario
        self.dt = scenario.solver.dt_s
        self.z0 = scenario.z0
        self.f_static = scenario.static_interface_force_n
        steps = scenario.trial_steps
        ex = scenario.excitation
        t = np.arange(steps + 2) * self.dt
        w, half = 2.0 * math.pi * ex.frequency_hz, 0.5 * ex.amplitude_m
        # the base's displacement from its start, velocity and acceleration (the dashpot below
        # storey 1 sees the base's velocity: OpenSees takes all three of an imposed motion)
        self._base = (-half * (1.0 - np.cos(w * t))).tolist()
        self._base_v = (-half * w * np.sin(w * t)).tolist()
        self._base_a = (-half * w * w * np.cos(w * t)).tolist()
        self._steps = steps
        self.method = f"opensees {model.integrator}"
        self.spectral_radius = math.nan  # OpenSees' integrators are its own to keep stable
        self.reset()

    # -- the model -----------------------------------------------------------------------------
    def _build(self) -> None:
        ops, cfg = self.ops, self.cfg
        ops.wipe()
        try:
            runpy.run_path(cfg.script, init_globals={"ops": ops}, run_name="rthshil_opensees_model")
        except FileNotFoundError:
            raise ConfigError(f"numerical.opensees.script: no such file {cfg.script}") from None
        except Exception as exc:
            raise ConfigError(f"numerical.opensees.script {cfg.script} failed: {exc!r}") from None
        nodes = set(ops.getNodeTags())
        for what, node in (("interface_node", cfg.interface_node), ("base_node", cfg.base_node)):
            if node not in nodes:
                raise ConfigError(f"numerical.opensees.{what} = {node}: the model has no such node")
        # 1. static: the script's patterns and the specimen's weight at the interface
        ops.timeSeries("Constant", self.SERIES_FORCE)
        ops.pattern("Plain", self.PATTERN_FORCE, self.SERIES_FORCE)
        ndf = len(ops.nodeDisp(cfg.interface_node))
        load = [0.0] * ndf
        load[cfg.interface_dof - 1] = -self.f_static
        ops.load(cfg.interface_node, *load)
        ops.system(*_words(cfg.system))
        ops.numberer("RCM")
        ops.constraints("Transformation")
        ops.test(*_words(cfg.test))
        ops.algorithm("Newton")
        ops.integrator("LoadControl", 1.0)
        ops.analysis("Static")
        if ops.analyze(1) != 0:
            raise ConfigError("the OpenSees model's static analysis (gravity and the specimen's weight) failed")
        ops.loadConst("-time", 0.0)
        self.u_static = ops.nodeDisp(cfg.interface_node, cfg.interface_dof)
        # 2. the base excitation, 3. the interface force as a parameter
        ops.timeSeries("Path", self.SERIES_BASE, "-dt", self.dt, "-values", *self._base)
        ops.timeSeries("Path", self.SERIES_BASE + 10, "-dt", self.dt, "-values", *self._base_v)
        ops.timeSeries("Path", self.SERIES_BASE + 20, "-dt", self.dt, "-values", *self._base_a)
        ops.pattern("MultipleSupport", self.PATTERN_BASE)
        ops.groundMotion(1, "Plain", "-disp", self.SERIES_BASE, "-vel", self.SERIES_BASE + 10,
                         "-accel", self.SERIES_BASE + 20)
        ops.imposedMotion(cfg.base_node, cfg.base_dof, 1)
        ops.timeSeries("Constant", self.SERIES_FORCE + 1)
        ops.pattern("Plain", self.PATTERN_FORCE + 1, self.SERIES_FORCE + 1)
        ops.load(cfg.interface_node, *([0.0] * ndf))
        ops.parameter(self.PARAM, "loadPattern", self.PATTERN_FORCE + 1, "loadAtNode", cfg.interface_node,
                      cfg.interface_dof)
        # 4. the transient analysis
        ops.wipeAnalysis()
        ops.system(*_words(cfg.system))
        ops.numberer("RCM")
        ops.constraints("Transformation")
        ops.test(*_words(cfg.test))
        ops.algorithm(*_words(cfg.algorithm))
        try:
            ops.integrator(*_words(cfg.integrator))
        except Exception as exc:
            raise ConfigError(f"numerical.opensees.integrator '{cfg.integrator}': {exc!r}") from None
        ops.analysis("Transient")
        self._node, self._dof = cfg.interface_node, cfg.interface_dof

    def reset(self) -> None:
        """Build the model again, at its static equilibrium, step 0."""
        _active[:] = [self]
        self._build()
        self.k = 0
        self._z = self.z0
        self._zdot = 0.0
        self.failed: str | None = None

    # -- stepping ------------------------------------------------------------------------------
    @property
    def z(self) -> float:
        return self._z

    @property
    def zdot(self) -> float:
        return self._zdot

    @property
    def state(self) -> np.ndarray:
        return np.array([self._z, self._zdot])

    @property
    def steps_left(self) -> int:
        return self._steps - self.k

    def step(self, force_ad: float) -> None:
        """Advance one step with the interface force ``force_ad`` (N) held over it."""
        if self.k >= self._steps:
            raise IndexError("the trial is over: reset() before stepping again")
        if not _active or _active[0] is not self:
            raise RuntimeError("another OpenSees substructure owns this process's model: one at a time")
        ops = self.ops
        self.k += 1
        if self.failed is not None:
            return
        ops.updateParameter(self.PARAM, -(force_ad - self.f_static))
        if not math.isfinite(force_ad) or ops.analyze(1, self.dt) != 0:
            # the trial's divergence check takes the NaN: the trial is aborted, never learned from
            self.failed = f"OpenSees did not converge at step {self.k - 1} (t = {(self.k - 1) * self.dt:.3f} s)"
            self._z = self._zdot = math.nan
            return
        self._z = self.z0 + ops.nodeDisp(self._node, self._dof) - self.u_static
        self._zdot = ops.nodeVel(self._node, self._dof)


def shear_building_script(n: int, storey_mass_kg: float = 9.6187, storey_stiffness_n_per_m: float = 10_000.0,
                          storey_damping_n_s_per_m: float = 500.0, storey_height_m: float = 0.2, g: float = 9.81,
                          yield_force_n: float | None = None, hardening: float = 0.02) -> str:
    """An OpenSees script of :func:`rthshil.models.shear_building` (1-D, truss storeys), linear;
    with ``yield_force_n``, each storey spring is bilinear (Steel01: yield force, hardening
    ratio) beside its linear dashpot: a nonlinear shear frame. Node 0 is the base, node n the
    interface."""
    k, c, L = storey_stiffness_n_per_m, storey_damping_n_s_per_m, storey_height_m
    lines = ["# written by rthshil: an n-storey shear building hung from its base (node 0), interface node n",
             "ops.model('basic', '-ndm', 1, '-ndf', 1)",
             f"n, L, m, g = {n}, {L!r}, {storey_mass_kg!r}, {g!r}",
             "for i in range(n + 1):",
             "    ops.node(i, -i * L)",
             "ops.fix(0, 1)",
             "for i in range(1, n + 1):",
             "    ops.mass(i, m)"]
    if yield_force_n is None:
        lines.append(f"ops.uniaxialMaterial('Elastic', 1, {k * L!r}, {c * L!r})  # E = k L, eta = c L (A = 1)")
    else:
        lines += [f"ops.uniaxialMaterial('Steel01', 2, {yield_force_n!r}, {k * L!r}, {hardening!r})",
                  f"ops.uniaxialMaterial('Viscous', 3, {c * L!r}, 1.0)",
                  "ops.uniaxialMaterial('Parallel', 1, 2, 3)"]
    lines += ["for i in range(1, n + 1):",
              "    ops.element('Truss', i, i - 1, i, 1.0, 1)",
              "ops.timeSeries('Constant', 1)",
              "ops.pattern('Plain', 1, 1)",
              "for i in range(1, n + 1):",
              "    ops.load(i, -m * g)"]
    return "\n".join(lines) + "\n"


def write_opensees_model(n: int, folder, name: str, base_scenario: str = "kist-table1",
                         integrator: str = "Newmark 0.5 0.25", **kwargs) -> Path:
    """Write :func:`shear_building_script` and a scenario using it into ``folder``; returns the
    scenario TOML's path."""
    from .matrix_files import write_scenario

    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    (d / "model.py").write_text(shear_building_script(n, **kwargs))
    table = {"script": "model.py", "interface_node": n, "base_node": 0, "interface_dof": 1, "base_dof": 1,
             "integrator": integrator, "algorithm": "Newton", "test": "NormDispIncr 1e-10 25", "system": "BandGeneral"}
    return write_scenario(d, name, base_scenario, "opensees", table)
