"""The offline virtual RTHS experiment: the hybrid loop with a simulated plant.

Deterministic and faster than real time. Per 1 kHz step: the force sensor (ideal, F' = F)
samples the specimen, and the plant (:class:`~rthshil.plant.Plant`: pre-delay, actuator,
specimen, post-delay, the same chain as the emulator's cell) advances; every command period
the post-delayed actuator position is the measurement handed to the trial driver
(:class:`~rthshil.trials.TrialDriver`), whose command enters the pre-processing delay. Every
trial starts from the same initial state (the robot "returns to the start pose").
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Callable, Sequence

import numpy as np

from ..base.config import ConfigError
from ..control.alignment import contact_onset
from ..control.hybrid import HybridLoop
from ..control.record import TrialRecord
from ..control.trials import TrialDriver, TrialResult
from ..model.overrides import apply_overrides
from ..model.refcache import cached_reference
from ..model.reference import ReferenceSolution
from ..model.scenario import Scenario
from ..model.specimen import make_specimen
from ..transfer.actuators import LimitViolation
from ..transfer.krc4 import ForceSampling
from ..transfer.plant import Plant, VerticalMotion
from ..transfer.settings import TransferSettings


@dataclass
class CampaignResult:
    scenario: str
    transfer: TransferSettings
    trials: list[TrialResult]
    last: TrialRecord
    first: TrialRecord
    reference: ReferenceSolution | None
    simulated_s: float
    wall_s: float
    diverged: bool
    fault: str | None = None
    limit_violations: int = 0
    compensator: dict | None = None  # its summary (identified coefficients, ...)
    ilc_decisions: list | None = None  # ilc.tuning = "auto": what the tuner did, trial by trial
    datagrams_lost: dict | None = None  # virtual: transfer.controller.datagram_loss's count
    touch_off: dict | None = None  # what the touch-off before the first trial found

    def fidelity(self) -> dict[str, float]:
        """The final trial against the reference (:mod:`rthshil.control.fidelity`): z'meas vs
        z_ref (the cycles the PC saw), F'ad vs F_ref (RMS); empty without a reference."""
        last = self.trials[-1]
        if self.reference is None or last.force_vs_ref_rms_n is None:
            return {}
        return {"z_meas_vs_ref_rms_m": last.z_meas_vs_ref_rms_m, "force_vs_ref_rms_n": last.force_vs_ref_rms_n}

    def as_dict(self) -> dict:
        out = {
            "scenario": self.scenario,
            "actuator": self.transfer.actuator,
            "pre_delay_ms": self.transfer.pre_delay_s * 1e3,
            "post_delay_ms": self.transfer.post_delay_s * 1e3,
            "trials": [t.as_dict() for t in self.trials],
            "diverged": self.diverged,
            "fault": self.fault,
            "actuator_limit_violations": self.limit_violations,
            "controller": None if self.transfer.controller.ideal else asdict(self.transfer.controller),
            "compensator": self.compensator,
            "ilc_decisions": self.ilc_decisions,
            "datagrams_lost": self.datagrams_lost,
            "touch_off": self.touch_off,
            "simulated_s": self.simulated_s,
            "wall_s": self.wall_s,
        }
        out.update(self.fidelity())
        onset = self.reference_contact_onset_s()
        if onset is not None:
            out["reference_contact_onset_s"] = onset
        return out

    def reference_contact_onset_s(self) -> float | None:
        """When the reference's specimen first touches the ground, found from its force as the
        trials' onsets are from F' (:func:`rthshil.alignment.contact_onset`)."""
        if self.reference is None:
            return None
        return contact_onset(self.reference.t, self.reference.force, self.first.force_start)


class TouchOffRefused(Exception):
    """The touch-off before the first trial was refused: no trial ran. ``summary`` is its record."""

    def __init__(self, reason: str, summary: dict):
        super().__init__(reason, summary)  # both in args: it crosses process boundaries (sweeps) whole
        self.summary = summary

    def __str__(self) -> str:
        return str(self.args[0])


def _one_cycle(spec, step, forces: list[float], sample) -> None:
    """One command period of the plant: each 1 ms step's force sampled at its start (ideal, or
    as old and noisy as the controller says) into ``forces``, then the step."""
    for j in range(len(forces)):
        forces[j] = spec.force if sample is None else sample(spec.force)
        step()


class VirtualExperiment:
    """Runs trials of the hybrid loop against a simulated plant (delays, actuator, specimen);
    with ``touch_off`` the plant is probed first and every trial starts from the corrected start."""

    def __init__(self, scenario: Scenario, transfer: TransferSettings, divergence_limit_m: float = 0.05,
                 touch_off: bool = False):
        scenario = transfer.applied_to(scenario)
        self.scenario = scenario
        self.transfer = transfer
        self.loop = HybridLoop(scenario)
        self.dt = scenario.solver.dt_s
        c = transfer.controller
        plant_dt = c.plant_dt(self.dt)  # the controller's clock sets the plant's pace
        self.motion = VerticalMotion(transfer.actuator, plant_dt, self.loop.z0, transfer.actuator_options,
                                     scenario.period.steps)
        self.plant = Plant(self.motion, transfer.pre_delay_s, transfer.post_delay_s, plant_dt, make_specimen(scenario),
                           controller=c)
        seeds = np.random.SeedSequence(c.seed).spawn(4)  # the first three as without a touch-off
        self.sensor = ForceSampling(c, self.dt, np.random.default_rng(seeds[1]))
        self._loss_rng = np.random.default_rng(seeds[2])
        self.touch_off = touch_off
        self._touch_sensor = ForceSampling(c, self.dt, np.random.default_rng(seeds[3])) if touch_off else None
        self.lost = {"to_pc": 0, "to_robot": 0}  # datagrams lost (transfer.controller.datagram_loss)
        self.divergence_limit = divergence_limit_m
        self.driver: TrialDriver | None = None
        self.fault: str | None = None

    def run_trial(self, driver: TrialDriver) -> TrialRecord:
        """One trial from rest at the start: the driver's next trial against the reset plant."""
        plant, every = self.plant, self.scenario.solver.command_every
        plant.reset(driver.offset)
        spec, step = plant.specimen, plant.step
        forces = [0.0] * every
        sensor = self.sensor
        sensor.reset(spec.force, self.scenario.trial_steps)
        sample = sensor.sample if (sensor.w or sensor.sigma) else None
        loss, rng = self.transfer.controller.datagram_loss, self._loss_rng
        pending: list[float] = []  # the force samples of cycles whose datagram was lost
        zad = driver.cycle(plant.measured(0.0)[0], ())
        plant.command(0.0, (zad,))
        while driver.phase == "trial":
            try:
                _one_cycle(spec, step, forces, sample)
            except LimitViolation as exc:  # the robot cannot go there: end the trial, say why
                self.fault = str(exc)
                driver.abort_trial(self.fault)
                break
            t = plant.t
            if loss:
                pending.extend(forces)
                if rng.random() < loss:  # the robot's datagram is lost: no cycle on the PC, the robot holds
                    self.lost["to_pc"] += 1
                    plant.command(t, (zad,))
                    continue
                new, pending = driver.cycle(plant.measured(t)[0], pending), []
                if rng.random() < loss:  # the reply is lost: the robot holds its last correction
                    self.lost["to_robot"] += 1
                else:
                    zad = new
            else:
                zad = driver.cycle(plant.measured(t)[0], forces)
            plant.command(t, (zad,))
        assert driver.last_record is not None
        return driver.last_record

    def run_touch_off(self, driver: TrialDriver) -> None:
        """The driver's touch-off against the plant, from rest at the start (its force sampled as
        a trial's, with noise of its own); raises :class:`TouchOffRefused` if it is refused."""
        plant, every = self.plant, self.scenario.solver.command_every
        plant.reset()
        spec, step = plant.specimen, plant.step
        sensor = self._touch_sensor
        assert sensor is not None
        sensor.reset(spec.force, 0)
        sample = sensor.sample if (sensor.w or sensor.sigma) else None
        forces = [0.0] * every
        cmd = driver.cycle(plant.measured(0.0)[0], ())
        plant.command(0.0, (cmd,))
        while driver.phase == "touch-off":
            try:
                _one_cycle(spec, step, forces, sample)
            except LimitViolation as exc:
                self.fault = str(exc)
                driver.stop()
                break
            cmd = driver.cycle(plant.measured(plant.t)[0], forces)
            plant.command(plant.t, (cmd,))
        assert driver.touch_off is not None
        if driver.fault is not None or self.fault is not None:
            raise TouchOffRefused(driver.fault or f"touch-off: {self.fault}", driver.touch_off.summary())

    def run(self, trials: int, reference: ReferenceSolution | None = None,
            progress: Callable[[TrialResult], None] | None = None,
            on_trial: Callable[[TrialResult, TrialRecord], None] | None = None,
            on_touch_off: Callable[[dict], None] | None = None) -> CampaignResult:
        t_wall = time.perf_counter()
        driver = self.driver = TrialDriver(self.loop, trials, divergence_limit_m=self.divergence_limit,
                                           reference=reference, touch_off=self.touch_off)
        if self.touch_off:
            self.run_touch_off(driver)
            if on_touch_off is not None and driver.touch_off is not None:
                on_touch_off(driver.touch_off.summary())
        steps = 0
        while not driver.finished:
            rec = self.run_trial(driver)
            steps += rec.steps_done
            result = driver.results[-1]
            if on_trial:
                on_trial(result, rec)
            if progress:
                progress(result)
            if not result.stable:
                break
        assert driver.first_record is not None and driver.last_record is not None
        return CampaignResult(
            self.scenario.name, self.transfer, driver.results, driver.last_record, driver.first_record, reference,
            simulated_s=steps * self.dt, wall_s=time.perf_counter() - t_wall,
            diverged=any(not r.stable for r in driver.results), fault=self.fault,
            limit_violations=self.motion.limit_violations, compensator=self.loop.compensator.summary(),
            datagrams_lost=dict(self.lost),
            ilc_decisions=None if self.loop.tuner is None else list(self.loop.tuner.decisions),
            touch_off=None if driver.touch_off is None else driver.touch_off.summary(),
        )


def run_campaign(scenario: Scenario, transfer: TransferSettings, trials: int, with_reference: bool = True,
                 progress=None, on_trial=None, touch_off: bool = False, on_touch_off=None) -> CampaignResult:
    with_reference = with_reference and scenario.has_reference  # no monolithic model to solve
    ref = cached_reference(scenario) if with_reference else None
    return VirtualExperiment(scenario, transfer, touch_off=touch_off).run(trials, ref, progress, on_trial, on_touch_off)


@dataclass(frozen=True)
class VirtualRun:
    """One campaign of ``rthshil virtual``: a scenario on a transfer system, and its label."""

    label: str
    scenario: Scenario
    transfer: TransferSettings


def virtual_runs(scenario: Scenario, actuators: Sequence[str], delays: Sequence[tuple[float | None, float | None]],
                 motion_model: str | None, options: Callable[[str], dict]) -> list[VirtualRun]:
    """A campaign per actuator and per ``(tau_s, q_cut_hz)`` of ``delays`` (None: the scenario's
    ``[transfer]`` delays, its own Q); ``options(actuator)`` gives a 1-D actuator's options."""
    runs = []
    for actuator in actuators:
        for delay_s, cut in delays:
            if delay_s is not None and not delay_s >= 0:
                raise ConfigError(f"a delay must be zero or more ms, got {delay_s * 1e3:g}")
            transfer = TransferSettings.of(scenario, actuator, delay_s, motion_model, options(actuator))
            label = (f"tau = {delay_s * 1e3:g} ms" if delay_s is not None else
                     f"tau = {transfer.pre_delay_s * 1e3:g} + {transfer.post_delay_s * 1e3:g} ms")
            sc = scenario
            if cut is not None:
                sc = apply_overrides(scenario, {"ilc.q": "lowpass", "ilc.q_cut_hz": cut})
                label += f", fQ,cut = {cut:g} Hz"
            elif sc.ilc.q == "lowpass":
                label += f", fQ,cut = {sc.ilc.q_cut_hz:g} Hz"
            if len(actuators) > 1:
                label = f"{actuator}, {label}"
            runs.append(VirtualRun(label, sc, transfer))
    return runs


def run_virtual(runs: Sequence[VirtualRun], trials: int, record: str | None = None,
                progress: Callable[[TrialResult], None] | None = None,
                announce: Callable[[str], None] | None = None, touch_off: bool = False) -> list[tuple[str, CampaignResult]]:
    """Every run's campaign, one after the other in this process (through the grid runner);
    ``record``: every trial of every run in the server's record format (CSV); ``touch_off``: each
    campaign starts with the touch-off (announced as a line)."""
    from ..control.record import RecordWriter, trial_rows
    from ..control.touchoff import describe
    from .grid import run_points

    writer = RecordWriter(record) if record else None

    def campaign(run: VirtualRun) -> CampaignResult:
        if announce is not None and len(runs) > 1:
            announce(f"-- {run.label}")
        on_trial = None
        if writer is not None:  # every trial, in the server's record format
            def on_trial(result: TrialResult, rec: TrialRecord, sc: Scenario = run.scenario) -> None:
                t0 = (result.trial - 1) * sc.trial_duration_s
                writer.write(trial_rows(rec, result.trial, t0, (result.trial - 1) * sc.trial_cycles))
                writer.sync()
        return run_campaign(run.scenario, run.transfer, trials, progress=progress, on_trial=on_trial,
                            touch_off=touch_off,
                            on_touch_off=None if announce is None else (lambda summary: announce(describe(summary))))

    try:
        return [(run.label, result) for _, run, result in run_points([(r.label, r) for r in runs], campaign, workers=1)]
    finally:
        if writer is not None:
            writer.close()


def virtual_summary(scenario: Scenario, results: Sequence[tuple[str, CampaignResult]], motion_model: str | None,
                    wall_s: float) -> dict:
    """The JSON of ``rthshil virtual``: one campaign's, or ``{"scenario", "sweep": [...]}`` for
    several, with the command period, the simulated and the wall time."""
    docs = [r.as_dict() | {"label": label} for label, r in results]
    simulated = sum(d["simulated_s"] for d in docs)
    out = docs[0] if len(docs) == 1 else {"scenario": scenario.name, "sweep": docs}
    if motion_model is not None:
        out["motion_model"] = motion_model
    out["command_period_s"] = scenario.solver.command_period_s
    out["simulated_s"] = simulated
    out["wall_s"] = wall_s
    out["trials_wall_s"] = sum(r.wall_s for _, r in results)  # the trials alone, without the set-up
    out["realtime_factor"] = simulated / wall_s if wall_s > 0 else None
    return out
