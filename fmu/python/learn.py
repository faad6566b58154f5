#!/usr/bin/env python3
"""Learning the acrobot's minimum-time swing-up with fmpy driving the loop.

Loads ``BangBangLearner.fmu`` and ``Acrobot.fmu`` (FMI 2.0, fmpy's
``FMU2Slave``; or the FMI 3.0 ones of ``fmi3/``, ``FMU3Slave``) and
co-simulates them trial after trial (Sadegh and Driessen, eq. 12): in
each trial the learner's output ``u`` drives the plant's input, the plant's
state is fed back to the learner's inputs, and the master steps to
``min(next_sample_time, next_switch_time)`` so that the plant sees every
input switch exactly at its instant and the learner measures at every
sample instant. At ``tf`` the learner's outputs hold the learning update;
the master reads ``next_schedule[...]``, ``next_n_intervals``,
``next_trial``, ``next_theta[...]``, ``next_estimates``, resets both FMUs
and sets them as the learner's parameters of the next trial.
``Session.checkpoint()`` serializes both FMUs' states mid-trial (both can
serialize theirs) and ``Session.resume()`` continues from it, bit for bit.

Under FMI 3.0 the master may instead step on a fixed grid (``grid=h``):
the learner is instantiated with ``earlyReturnAllowed`` (and, with
``event_mode=True``, ``eventModeUsed``), its ``fmi3DoStep`` returns early
at every switching and sample instant inside the step, and the plant is
stepped to the learner's ``lastSuccessfulTime``; with event mode the
master enters event mode there, sets the measurement, updates the discrete
states and returns to step mode.

    python fmu/python/learn.py --learner exact --plot learn.png

prints the per-trial table (and with ``--json`` one JSON object) and plots
the last trial (joint angles and torque, the paper's Figs. 3 and 4) and the
learning curve.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import struct
import sys
import time
from ctypes import byref
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

STATES = ["theta1", "theta2", "dtheta1", "dtheta2"]
CAPACITY = 32
THETA = 5
LEARNERS = {"paper": 0, "exact": 1}
CHECKPOINT_MAGIC = b"mtsessn1"
STATUS = {0: "running", 1: "updated", 2: "converged", -1: "failed", -2: "implausible"}

# One logger for every instance of this process: fmpy's native proxy (which
# formats the FMU's printf-style messages) is installed once.
LOG: list[tuple[str, int, str, str]] = []
_ECHO = {"on": True}


def _logger(_env, instance, status, category, message):
    entry = (instance.decode(), status, category.decode(), message.decode(errors="replace"))
    LOG.append(entry)
    if _ECHO["on"] and status > 0:
        label = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"][min(status, 5)]
        print(f"[{label}] {entry[0]}: {entry[3]}", file=sys.stderr)


def _make_callbacks() -> fmi2CallbackFunctions:
    from fmpy import calloc, free
    from fmpy.logging import addLoggerProxy

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(_logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(cb))
    return cb


CALLBACKS = _make_callbacks()


def _logger3(_env, status, category, message):
    # FMI 3.0 passes no instance name: the FMU puts it before the message.
    text = message.decode(errors="replace")
    name, _, rest = text.partition(": ")
    entry = (name, status, category.decode(), rest)
    LOG.append(entry)
    if _ECHO["on"] and status > 0:
        label = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL"][min(status, 4)]
        print(f"[{label}] {entry[0]}: {entry[3]}", file=sys.stderr)


LOGGER3 = fmi3LogMessageCallback(_logger3)


def echo_log(on: bool) -> None:
    """Whether warnings and errors of the FMUs are printed to stderr."""
    _ECHO["on"] = on


def default_fmu_dir() -> Path:
    """Where ``pack`` writes the FMUs: ``$CARGO_TARGET_DIR/fmu`` or ``target/fmu``."""
    target = os.environ.get("CARGO_TARGET_DIR")
    if target:
        return Path(target) / "fmu"
    return Path(__file__).resolve().parents[2] / "target" / "fmu"


class Fmu:
    """An extracted FMU (FMI 2.0 or 3.0): its description, value references
    by name, the number of values of each (an FMI 3.0 array has several),
    slaves."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.md = read_model_description(str(self.path))
        self.version = 3 if self.md.fmiVersion.startswith("3") else 2
        self.dir = extract(str(self.path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.size = {v.valueReference: math.prod(getattr(v, "shape", ()) or (1,)) for v in self.md.modelVariables}
        self.identifier = self.md.coSimulation.modelIdentifier

    def slave(self, name: str, logging_on: bool = False, event_mode: bool = False, early_return: bool = False) -> "Slave":
        """A new instantiated slave (several may exist at once)."""
        if self.version == 2:
            s = FMU2Slave(
                guid=self.md.guid,
                unzipDirectory=self.dir,
                modelIdentifier=self.identifier,
                instanceName=name,
            )
            s.instantiate(callbacks=CALLBACKS, loggingOn=logging_on)
        else:
            s = FMU3Slave(
                guid=self.md.guid,
                unzipDirectory=self.dir,
                modelIdentifier=self.identifier,
                instanceName=name,
            )
            s.instantiate(loggingOn=logging_on, eventModeUsed=event_mode, earlyReturnAllowed=early_return, logMessage=_logger3)
        return Slave(s, self)

    def vrs(self, *names: str) -> list[int]:
        return [self.vr[n] for n in names]

    def cleanup(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)


class Slave:
    """One instance of an FMI 2.0 or 3.0 FMU behind one interface (the
    3.0 typed accessors take the number of values of arrays)."""

    def __init__(self, slave, fmu: Fmu):
        self.s, self.fmu, self.v3 = slave, fmu, fmu.version == 3
        self.size = dict(fmu.size)

    def __getattr__(self, name):
        # Everything else is fmpy's own slave's (FMU2Slave, FMU3Slave).
        return getattr(self.s, name)

    def _n(self, vrs) -> int:
        return sum(self.size[v] for v in vrs)

    def configure(self, structural: dict[str, int]) -> None:
        """FMI 3.0 configuration mode (right after instantiation or reset):
        sets the structural parameters; the arrays they size take their new
        number of values."""
        vrs = {self.fmu.vr[n]: int(k) for n, k in structural.items()}
        self.s.enterConfigurationMode()
        self.s.setUInt64(list(vrs), list(vrs.values()))
        self.s.exitConfigurationMode()
        for v in self.fmu.md.modelVariables:
            if v.dimensions and any(d.valueReference in vrs for d in v.dimensions):
                self.size[v.valueReference] = math.prod(
                    vrs[d.valueReference] if d.valueReference in vrs else int(d.start) for d in v.dimensions
                )

    def get_real(self, vrs):
        return self.s.getFloat64(vrs, self._n(vrs)) if self.v3 else self.s.getReal(vrs)

    def set_real(self, vrs, values):
        return self.s.setFloat64(vrs, values) if self.v3 else self.s.setReal(vrs, values)

    def get_int(self, vrs):
        return self.s.getInt32(vrs, self._n(vrs)) if self.v3 else self.s.getInteger(vrs)

    def set_int(self, vrs, values):
        return self.s.setInt32(vrs, values) if self.v3 else self.s.setInteger(vrs, values)

    def get_bool(self, vrs):
        return self.s.getBoolean(vrs, self._n(vrs)) if self.v3 else self.s.getBoolean(vrs)

    def enter_initialization(self, start: float = 0.0) -> None:
        if self.v3:
            self.s.enterInitializationMode(startTime=start)
        else:
            self.s.setupExperiment(startTime=start)
            self.s.enterInitializationMode()

    def exit_initialization(self) -> None:
        self.s.exitInitializationMode()

    def do_step(self, t: float, h: float) -> tuple[float, bool]:
        """One communication step: where it ended, and whether event
        handling is needed there (FMI 3.0 early return, event mode)."""
        if not self.v3:
            self.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            return t + h, False
        event, _terminate, early, last = self.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        return (last if early else t + h), event

    def leave_event_mode(self) -> None:
        """FMI 3.0 event mode: update the discrete states (the measurement
        set before is taken) and enter step mode."""
        self.s.updateDiscreteStates()
        self.s.enterStepMode()

    def free(self) -> None:
        self.s.freeInstance()

    def serialize(self) -> bytes:
        if self.v3:
            state = self.s.getFMUState()
            data = bytes(self.s.serializeFMUState(state))
            self.s.freeFMUState(state)
        else:
            state = self.s.getFMUstate()
            data = bytes(self.s.serializeFMUstate(state))
            self.s.freeFMUstate(state)
        return data

    def deserialize(self, data: bytes) -> None:
        if self.v3:
            state = self.s.deserializeFMUState(data)
            self.s.setFMUState(state)
            self.s.freeFMUState(state)
        else:
            state = self.s.deSerializeFMUstate(data)
            self.s.setFMUstate(state)
            self.s.freeFMUstate(state)


@dataclass
class Carry:
    """The learner's state between trials (its parameters for the next one)."""

    schedule: list[float] | None = None  # None: the FMU's start values (every input's array, in order)
    n_intervals: list[int] | int | None = None  # one per input
    trial: int = 0
    theta: list[float] | None = None
    estimates: int = 0


@dataclass
class Trial:
    trial: int
    tf: float
    intervals: int
    terminal_error: float
    terminal_error_l1: float
    step: float
    status: int
    converged: bool
    model_fit: int
    fit_ratio: float
    next_tf: float
    n_samples: int
    steps: int
    next_schedule: list[float] = field(repr=False, default_factory=list)


@dataclass
class Trajectory:
    t: list[float] = field(default_factory=list)
    x: list[list[float]] = field(default_factory=list)
    u: list[float] = field(default_factory=list)


def _names(fmu: Fmu, pred) -> list[str]:
    """The variable names matching ``pred``, in value-reference order."""
    return [v.name for v in sorted(fmu.md.modelVariables, key=lambda v: v.valueReference) if pred(v)]


class Session:
    """A learner FMU and a plant FMU, co-simulated trial after trial.

    The variables come from the model descriptions, so any registry
    model's pair works: the learner's inputs are the measured states (the
    plant's outputs, same names), the plant's inputs (``u`` or ``u1``,
    ``u2``, ...) are the learner's outputs of the same names, and the
    schedule arrays are ``schedule[...]`` (one input) or ``schedule_u1[...]``,
    ``schedule_u2[...]``, ... with ``n_intervals`` or ``n_intervals_u1``, ...
    (under FMI 3.0 one array each: ``schedule``, ``schedule_u1``, ...).

    ``grid`` (FMI 3.0 only): step on this fixed grid and let the learner
    return early at its instants; ``event_mode``: and handle each in event
    mode. Without ``grid`` the master steps to the learner's instants.
    ``structural`` (FMI 3.0 only): structural parameters set in
    configuration mode before every trial (``{"schedule_capacity": 16}``).
    """

    def __init__(
        self,
        learner_fmu: Fmu,
        plant_fmu: Fmu,
        learner: str = "exact",
        plant_params: dict[str, float] | None = None,
        period: float = 0.01,
        logging_on: bool = False,
        grid: float | None = None,
        event_mode: bool = False,
        structural: dict[str, int] | None = None,
    ):
        if (grid is not None or event_mode or structural) and learner_fmu.version != 3:
            raise ValueError("grid, event_mode and structural need the FMI 3.0 learner FMU")
        self.grid, self.event_mode, self.structural = grid, event_mode, structural
        self.lf, self.pf = learner_fmu, plant_fmu
        self.kind = LEARNERS[learner]
        self.plant_params = {"m1": 1.4, "m2": 1.4} if plant_params is None else dict(plant_params)
        self.period = period
        self.learner = learner_fmu.slave("learner", logging_on, event_mode=event_mode, early_return=grid is not None)
        self.plant = plant_fmu.slave("plant", logging_on)
        lv, pv = learner_fmu.vrs, plant_fmu.vrs
        self.states = _names(learner_fmu, lambda v: v.causality == "input")
        plant_states = _names(plant_fmu, lambda v: v.causality == "output")
        assert plant_states == self.states, (plant_states, self.states)
        self.inputs = _names(plant_fmu, lambda v: v.causality == "input")
        self.v_inputs = lv(*self.states)
        self.v_states = pv(*self.states)
        self.v_u_in = pv(*self.inputs)
        self.v_u_out = lv(*self.inputs)
        self.v_step_out = lv("next_sample_time", "next_switch_time")
        self.v_done = lv("trial_done")
        self.v_real_results = lv("tf", "terminal_error", "terminal_error_l1", "step", "next_tf")
        self.v_next_schedule = lv(*_names(learner_fmu, lambda v: re.fullmatch(r"next_schedule(_u\d+)?(\[\d+\])?", v.name)))
        self.v_next_theta = lv(*_names(learner_fmu, lambda v: v.name == "next_theta" or v.name.startswith("next_theta[")))
        self.v_next_n = lv(*_names(learner_fmu, lambda v: v.name.startswith("next_n_intervals")))
        self.v_int_results = lv("next_trial", "next_estimates", "status", "n_samples", "intervals")
        self.v_converged = lv("converged")
        self.v_fit = (lv("model_fit"), lv("fit_ratio"))
        self.v_schedule = lv(*_names(learner_fmu, lambda v: re.fullmatch(r"schedule(_u\d+)?(\[\d+\])?", v.name)))
        self.v_n = lv(*_names(learner_fmu, lambda v: v.name.startswith("n_intervals")))
        self.v_theta = lv(*_names(learner_fmu, lambda v: v.name == "theta" or v.name.startswith("theta[")))
        self.fresh = True

    def close(self) -> None:
        for s in (self.learner, self.plant):
            s.free()

    def _start(self, carry: Carry) -> None:
        if not self.fresh:
            for s in (self.learner, self.plant):
                s.reset()
        self.fresh = False
        if self.structural:
            self.learner.configure(self.structural)
        if self.plant_params:
            names = list(self.plant_params)
            self.plant.set_real(self.pf.vrs(*names), [float(self.plant_params[n]) for n in names])
        lv = self.lf.vrs
        self.learner.set_int(lv("learner", "trial", "estimates"), [self.kind, carry.trial, carry.estimates])
        self.learner.set_real(lv("sample_period"), [self.period])
        if carry.schedule is not None:
            n = carry.n_intervals if isinstance(carry.n_intervals, list) else [carry.n_intervals]
            self.learner.set_real(self.v_schedule, carry.schedule)
            self.learner.set_int(self.v_n, n)
        if carry.theta is not None:
            self.learner.set_real(self.v_theta, carry.theta)
        for s in (self.learner, self.plant):
            s.enter_initialization(0.0)
        for s in (self.learner, self.plant):
            s.exit_initialization()
        if self.event_mode:
            # Initialization ends in event mode when it is used.
            self.learner.leave_event_mode()

    def run_trial(self, carry: Carry, trajectory: Trajectory | None = None) -> tuple[Trial, Carry]:
        """One trial; returns its result and the state for the next."""
        self.begin(carry)
        self.advance(trajectory=trajectory)
        return self.finish()

    def begin(self, carry: Carry) -> None:
        """Starts a trial (both FMUs reset and initialized for it)."""
        self._start(carry)
        self.trial, self.t, self.steps = carry.trial, 0.0, 0

    def advance(self, max_steps: int | None = None, trajectory: Trajectory | None = None) -> bool:
        """Steps both FMUs to the learner's next instants until the trial is
        done (True) or ``max_steps`` communication steps were made (False)."""
        learner, plant = self.learner, self.plant
        t = self.t
        x = plant.get_real(self.v_states)
        done = False
        while max_steps is None or max_steps > 0:
            x = plant.get_real(self.v_states)
            learner.set_real(self.v_inputs, x)
            if learner.get_bool(self.v_done)[0]:
                done = True
                break
            u = learner.get_real(self.v_u_out)
            if trajectory is not None:
                trajectory.t.append(t)
                trajectory.x.append(list(x))
                trajectory.u.append(u[0])
            plant.set_real(self.v_u_in, u)
            if self.grid is None:
                next_sample, next_switch = learner.get_real(self.v_step_out)
                h = min(next_sample, next_switch) - t
            else:
                # The next grid point after t (the FMU returns early at its
                # instants on the way).
                k = math.floor(t / self.grid * (1 + 1e-12) + 1e-9) + 1
                h = k * self.grid - t
            t_next, event = learner.do_step(t, h)
            plant.do_step(t, t_next - t)
            t = t_next
            if event:
                learner.s.enterEventMode()
                learner.set_real(self.v_inputs, plant.get_real(self.v_states))
                learner.leave_event_mode()
            self.steps += 1
            if max_steps is not None:
                max_steps -= 1
        self.t = t
        if done and trajectory is not None:
            trajectory.t.append(t)
            trajectory.x.append(list(x))
            trajectory.u.append(trajectory.u[-1] if trajectory.u else 0.0)
        return done

    def checkpoint(self) -> bytes:
        """Both FMUs' serialized states and the loop's position: a trial
        stopped here and resumed by :meth:`resume` (in this session or
        another, in this process or another) continues bit for bit."""
        parts = [s.serialize() for s in (self.learner, self.plant)]
        head = struct.pack("<8sqdqII", CHECKPOINT_MAGIC, self.trial, self.t, self.steps, *map(len, parts))
        return head + b"".join(parts)

    def resume(self, blob: bytes) -> None:
        """Restores a :meth:`checkpoint` into this session's FMUs."""
        head = struct.calcsize("<8sqdqII")
        magic, trial, t, steps, n_learner, n_plant = struct.unpack("<8sqdqII", blob[:head])
        if magic != CHECKPOINT_MAGIC or len(blob) != head + n_learner + n_plant:
            raise ValueError("not a checkpoint of a learn.Session")
        learner_bytes = blob[head:head + n_learner]
        plant_bytes = blob[head + n_learner:]
        for s, data in ((self.learner, learner_bytes), (self.plant, plant_bytes)):
            s.deserialize(data)
        self.trial, self.t, self.steps, self.fresh = trial, t, steps, False

    def finish(self) -> tuple[Trial, Carry]:
        """The finished trial's result and the state for the next."""
        learner, plant = self.learner, self.plant
        tf, e_inf, e_l1, step, next_tf = learner.get_real(self.v_real_results)
        next_schedule = learner.get_real(self.v_next_schedule)
        next_theta = learner.get_real(self.v_next_theta)
        n_next = learner.get_int(self.v_next_n)
        next_trial, next_estimates, status, n_samples, intervals = learner.get_int(self.v_int_results)
        converged = bool(learner.get_bool(self.v_converged)[0])
        model_fit = learner.get_int(self.v_fit[0])[0]
        fit_ratio = learner.get_real(self.v_fit[1])[0]
        for s in (learner, plant):
            s.terminate()
        result = Trial(
            trial=self.trial,
            tf=tf,
            intervals=intervals,
            terminal_error=e_inf,
            terminal_error_l1=e_l1,
            step=step,
            status=status,
            converged=converged,
            model_fit=model_fit,
            fit_ratio=fit_ratio,
            next_tf=next_tf,
            n_samples=n_samples,
            steps=self.steps,
            next_schedule=list(next_schedule),
        )
        nxt = Carry(
            schedule=list(next_schedule),
            n_intervals=list(n_next),
            trial=next_trial,
            theta=list(next_theta),
            estimates=next_estimates,
        )
        return result, nxt


def learn(
    plant_fmu: str | os.PathLike,
    learner_fmu: str | os.PathLike,
    learner: str = "exact",
    trials: int | None = None,
    plant_params: dict[str, float] | None = None,
    period: float = 0.01,
    on_trial=None,
    logging_on: bool = False,
    grid: float | None = None,
    event_mode: bool = False,
) -> dict:
    """Runs the learning loop of a learner FMU on a plant FMU (any registry
    model's pair; by default the acrobot with m1 = m2 = 1.4) until converged
    or ``trials``; returns a report."""
    limit = trials if trials is not None else (100 if learner == "exact" else 5000)
    lf, pf = Fmu(learner_fmu), Fmu(plant_fmu)
    session = Session(lf, pf, learner, plant_params, period, logging_on, grid, event_mode)
    started = time.perf_counter()
    history: list[Trial] = []
    carry = Carry()
    last = Trajectory()
    try:
        for _ in range(limit):
            trajectory = Trajectory()
            result, nxt = session.run_trial(carry, trajectory)
            history.append(result)
            last = trajectory
            if on_trial is not None:
                on_trial(result)
            if result.status == -1:
                raise RuntimeError(f"trial {result.trial}: the learning update failed (see the log)")
            if result.status == -2:
                raise RuntimeError(f"trial {result.trial}: the measurement is implausible (see the log)")
            carry = nxt
            if result.converged:
                break
    finally:
        session.close()
        lf.cleanup()
        pf.cleanup()
    final = history[-1]
    return {
        "learner": learner,
        "converged": final.converged,
        "model_fit": {0: None, 1: "consistent", 2: "structural-mismatch"}[final.model_fit],
        "fit_ratio": final.fit_ratio,
        "trials": len(history),
        "learned_tf": final.next_tf,
        "intervals": [v for v in final.next_schedule if v != 0.0],
        "terminal_error": final.terminal_error,
        "terminal_error_l1": final.terminal_error_l1,
        "wall_time_s": time.perf_counter() - started,
        "history": history,
        "trajectory": last,
    }


def print_header(out=sys.stdout) -> None:
    print(f"{'trial':>5} {'tf [s]':>12} {'n':>3} {'|e|inf':>10} {'|e|1':>10} {'step':>10} {'status':>9}", file=out)


def print_row(r: Trial, out=sys.stdout) -> None:
    print(
        f"{r.trial:>5} {r.tf:>12.8f} {r.intervals:>3} {r.terminal_error:>10.3e} {r.terminal_error_l1:>10.3e} "
        f"{r.step:>10.3e} {STATUS.get(r.status, r.status):>9}",
        file=out,
        flush=True,
    )


def plot(report: dict, path: str | os.PathLike) -> None:
    """The last trial's joint angles and torque, and the learning curve."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr: Trajectory = report["trajectory"]
    hist: list[Trial] = report["history"]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    ax = axes[0][0]
    ax.plot(tr.t, [x[0] for x in tr.x], label="θ1")
    ax.plot(tr.t, [x[1] for x in tr.x], label="θ2")
    ax.axhline(math.pi, color="grey", lw=0.8, ls="--")
    ax.set(xlabel="t [s]", ylabel="angle [rad]", title=f"Joint angles, trial {hist[-1].trial}")
    ax.legend()
    ax = axes[0][1]
    ax.step(tr.t, tr.u, where="post")
    ax.set(xlabel="t [s]", ylabel="u [N·m]", title="Torque (bang-bang)")
    ax = axes[1][0]
    ax.plot([h.trial for h in hist], [h.tf for h in hist], marker="." if len(hist) < 50 else None)
    ax.set(xlabel="trial", ylabel="tf [s]", title="Final time of each trial")
    ax = axes[1][1]
    ax.semilogy([h.trial for h in hist], [max(h.terminal_error_l1, 1e-16) for h in hist])
    ax.set(xlabel="trial", ylabel="‖x(tf) − xf‖₁", title="Measured terminal error")
    fig.suptitle(
        f"{report['learner']} learner: learned tf = {report['learned_tf']:.6f} s in {report['trials']} trials"
        + ("" if report["converged"] else " (not converged)")
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fmu-dir", type=Path, default=None, help="directory with Acrobot.fmu and BangBangLearner.fmu (any registry model's pair works with --acrobot/--learner-fmu)")
    p.add_argument("--acrobot", type=Path, default=None, help="the plant FMU (default: FMU_DIR/Acrobot.fmu)")
    p.add_argument("--learner-fmu", type=Path, default=None, help="the learner FMU (default: FMU_DIR/BangBangLearner.fmu)")
    p.add_argument("--learner", choices=sorted(LEARNERS), default="exact")
    p.add_argument("--trials", type=int, default=None, help="trial limit (default: 100 exact, 5000 paper)")
    p.add_argument("--m1", type=float, default=1.4, help="plant mass of link 1 (default 1.4)")
    p.add_argument("--m2", type=float, default=1.4, help="plant mass of link 2 (default 1.4)")
    p.add_argument("--period", type=float, default=0.01, help="sample period (s)")
    p.add_argument("--plot", type=Path, default=None, help="write a PNG of the last trial and the learning curve")
    p.add_argument("--json", action="store_true", help="print one JSON object at the end")
    p.add_argument("--quiet", action="store_true", help="no per-trial table")
    p.add_argument("--debug-logging", action="store_true", help="turn on the FMUs' debug log (logEvents)")
    p.add_argument("--fmi", choices=["2", "3"], default="2", help="the FMI 2.0 FMUs (FMU_DIR) or the FMI 3.0 ones (FMU_DIR/fmi3)")
    p.add_argument("--grid", type=float, default=None, help="FMI 3.0: step on this fixed grid (s), the learner returning early at its instants")
    p.add_argument("--event-mode", action="store_true", help="FMI 3.0 with --grid: handle every instant in event mode")
    a = p.parse_args(argv)
    fmu_dir = a.fmu_dir or default_fmu_dir()
    if a.fmi == "3":
        fmu_dir = fmu_dir / "fmi3"
    acrobot = a.acrobot or fmu_dir / "Acrobot.fmu"
    learner_fmu = a.learner_fmu or fmu_dir / "BangBangLearner.fmu"
    out = sys.stderr if a.json else sys.stdout
    if not a.quiet:
        print_header(out)
    report = learn(
        acrobot,
        learner_fmu,
        a.learner,
        a.trials,
        {"m1": a.m1, "m2": a.m2},
        a.period,
        on_trial=None if a.quiet else (lambda r: print_row(r, out)),
        logging_on=a.debug_logging,
        grid=a.grid,
        event_mode=a.event_mode,
    )
    if a.debug_logging:
        for name, status, category, message in LOG:
            if status == 0:
                print(f"[{category}] {name}: {message}", file=sys.stderr)
    if a.plot is not None:
        plot(report, a.plot)
    summary = {k: v for k, v in report.items() if k not in ("history", "trajectory")}
    if a.json:
        print(json.dumps(summary))
    else:
        print(
            f"{report['learner']} learner: learned tf = {report['learned_tf']:.10f} s after {report['trials']} trials"
            f" ({'converged' if report['converged'] else 'not converged'}), "
            f"terminal error {report['terminal_error_l1']:.3e} (1-norm), {report['wall_time_s']:.2f} s"
        )
        print("learned intervals:", " ".join(f"{v:+.6f}" for v in report["intervals"]))
    return 0 if report["converged"] else 1


if __name__ == "__main__":
    sys.exit(main())
