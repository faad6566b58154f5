#!/usr/bin/env python3
"""Learning the acrobot's minimum-time swing-up with fmpy driving the loop.

Loads ``BangBangLearner.fmu`` and ``Acrobot.fmu`` with fmpy's ``FMU2Slave``
and co-simulates them trial after trial (Sadegh and Driessen, eq. 12): in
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
import shutil
import struct
import sys
import time
from ctypes import byref
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import extract, read_model_description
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
    """An extracted FMU: its description, value references by name, slaves."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.md = read_model_description(str(self.path))
        self.dir = extract(str(self.path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.identifier = self.md.coSimulation.modelIdentifier

    def slave(self, name: str, logging_on: bool = False) -> FMU2Slave:
        """A new instantiated slave (several may exist at once)."""
        s = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.identifier,
            instanceName=name,
        )
        s.instantiate(callbacks=CALLBACKS, loggingOn=logging_on)
        return s

    def vrs(self, *names: str) -> list[int]:
        return [self.vr[n] for n in names]

    def cleanup(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)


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
    ``schedule_u2[...]``, ... with ``n_intervals`` or ``n_intervals_u1``, ....
    """

    def __init__(
        self,
        learner_fmu: Fmu,
        plant_fmu: Fmu,
        learner: str = "exact",
        plant_params: dict[str, float] | None = None,
        period: float = 0.01,
        logging_on: bool = False,
    ):
        self.lf, self.pf = learner_fmu, plant_fmu
        self.kind = LEARNERS[learner]
        self.plant_params = {"m1": 1.4, "m2": 1.4} if plant_params is None else dict(plant_params)
        self.period = period
        self.learner = learner_fmu.slave("learner", logging_on)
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
        self.v_next_schedule = lv(*_names(learner_fmu, lambda v: v.name.startswith("next_schedule")))
        self.v_next_theta = lv(*_names(learner_fmu, lambda v: v.name.startswith("next_theta[")))
        self.v_next_n = lv(*_names(learner_fmu, lambda v: v.name.startswith("next_n_intervals")))
        self.v_int_results = lv("next_trial", "next_estimates", "status", "n_samples", "intervals")
        self.v_converged = lv("converged")
        self.v_schedule = lv(*_names(learner_fmu, lambda v: v.name.startswith("schedule")))
        self.v_n = lv(*_names(learner_fmu, lambda v: v.name.startswith("n_intervals")))
        self.v_theta = lv(*_names(learner_fmu, lambda v: v.name.startswith("theta[")))
        self.fresh = True

    def close(self) -> None:
        for s in (self.learner, self.plant):
            s.freeInstance()

    def _start(self, carry: Carry) -> None:
        if not self.fresh:
            for s in (self.learner, self.plant):
                s.reset()
        self.fresh = False
        for s in (self.learner, self.plant):
            s.setupExperiment(startTime=0.0)
        if self.plant_params:
            names = list(self.plant_params)
            self.plant.setReal(self.pf.vrs(*names), [float(self.plant_params[n]) for n in names])
        lv = self.lf.vrs
        self.learner.setInteger(lv("learner", "trial", "estimates"), [self.kind, carry.trial, carry.estimates])
        self.learner.setReal(lv("sample_period"), [self.period])
        if carry.schedule is not None:
            n = carry.n_intervals if isinstance(carry.n_intervals, list) else [carry.n_intervals]
            self.learner.setReal(self.v_schedule, carry.schedule)
            self.learner.setInteger(self.v_n, n)
        if carry.theta is not None:
            self.learner.setReal(self.v_theta, carry.theta)
        for s in (self.learner, self.plant):
            s.enterInitializationMode()
        for s in (self.learner, self.plant):
            s.exitInitializationMode()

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
        x = plant.getReal(self.v_states)
        done = False
        while max_steps is None or max_steps > 0:
            x = plant.getReal(self.v_states)
            learner.setReal(self.v_inputs, x)
            if learner.getBoolean(self.v_done)[0]:
                done = True
                break
            u = learner.getReal(self.v_u_out)
            next_sample, next_switch = learner.getReal(self.v_step_out)
            if trajectory is not None:
                trajectory.t.append(t)
                trajectory.x.append(list(x))
                trajectory.u.append(u[0])
            plant.setReal(self.v_u_in, u)
            t_next = min(next_sample, next_switch)
            h = t_next - t
            learner.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            plant.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            t = t_next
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
        parts = []
        for s in (self.learner, self.plant):
            state = s.getFMUstate()
            parts.append(bytes(s.serializeFMUstate(state)))
            s.freeFMUstate(state)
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
            state = s.deSerializeFMUstate(data)
            s.setFMUstate(state)
            s.freeFMUstate(state)
        self.trial, self.t, self.steps, self.fresh = trial, t, steps, False

    def finish(self) -> tuple[Trial, Carry]:
        """The finished trial's result and the state for the next."""
        learner, plant = self.learner, self.plant
        tf, e_inf, e_l1, step, next_tf = learner.getReal(self.v_real_results)
        next_schedule = learner.getReal(self.v_next_schedule)
        next_theta = learner.getReal(self.v_next_theta)
        n_next = learner.getInteger(self.v_next_n)
        next_trial, next_estimates, status, n_samples, intervals = learner.getInteger(self.v_int_results)
        converged = bool(learner.getBoolean(self.v_converged)[0])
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
) -> dict:
    """Runs the learning loop of a learner FMU on a plant FMU (any registry
    model's pair; by default the acrobot with m1 = m2 = 1.4) until converged
    or ``trials``; returns a report."""
    limit = trials if trials is not None else (100 if learner == "exact" else 5000)
    lf, pf = Fmu(learner_fmu), Fmu(plant_fmu)
    session = Session(lf, pf, learner, plant_params, period, logging_on)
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
    a = p.parse_args(argv)
    fmu_dir = a.fmu_dir or default_fmu_dir()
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
