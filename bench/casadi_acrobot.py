#!/usr/bin/env python3
"""CasADi peer benchmark: minimum-time acrobot swing-up (issues 8 and 13).

Plant: the acrobot in the general DeJong-Spong form of docs/paper.md, with the
paper's "actual" parameters (m1 = m2 = 1.4, everything else nominal),
|u| <= 3, x0 = [0, 0, 0, 0] -> xf = [pi, 0, 0, 0], minimise tf.

Methods timed here, each with IPOPT (MUMPS) or fatrop as the
multiple-shooting solver, and each with or without CasADi's JIT code
generation (``jit: True``, ``compiler: 'shell'``, the system gcc):

* ``ms-N{100,200}`` (N = 400 with ``-N 100 200 400``): direct multiple
  shooting with free final time.  Piecewise-constant input on a uniform grid
  of N intervals of length tf/N; each interval integrated by RK4 with a few
  substeps (default 4); boundary states fixed through the variable bounds;
  solver tolerance 1e-8.
  - IPOPT: decision variables X (4 x N+1), U (N), tf, in that order.
  - fatrop: stage-ordered variables x_0, T_0, u_0, x_1, T_1, u_1, ..., x_N,
    T_N, with the free final time carried as a fifth state, T_{k+1} = T_k a
    dynamics constraint, and the constraints stage-ordered as
    [x_{k+1} - F(x_k, u_k, T_k/N); T_{k+1} - T_k], so that each stage depends
    only on its neighbours and CasADi's ``structure_detection: 'auto'``
    recovers N stages of nx = 5, nu = 1.  Same dynamics, integrator and cold
    guess as the IPOPT rows.
* ``two-step``: the pipeline that reaches the switching-time optimum.  Take the
  ms-N100 solution (IPOPT or fatrop), read off the sign pattern of u, merge it
  into bang-bang arcs, then solve the switching-time NLP with IPOPT: arc
  durations d_i >= 0 with fixed signs, minimise sum(d_i) s.t. x(tf) = xf,
  each arc integrated by a fixed-step explicit 8th-order method
  (Gragg-Bulirsch-Stoer, 32 steps per arc, step scaled by the arc's duration;
  RK4 x 1000 and CVODES are options), IPOPT tol 1e-12.  Timed end to end.

Every returned input is re-simulated with an independent integrator (scipy's
DOP853, rtol = atol = 1e-12, restarted at each control interval / arc) and the
max-norm terminal error |x(tf) - xf|_inf is reported.  Set-up time (building
the symbolic NLP and the nlpsol object, including the JIT compilation) is timed
separately from solve time.  Without JIT every repeat is a fresh build + solve;
with JIT the solver is compiled once per method and solved ``--repeats`` times
(``--jit-rebuild``: compile on every repeat too), because one gcc -O3 run of
the switching-time NLP takes 10-20 s.

Reference time tf*: the switching-time refinement of this run (IPOPT without
JIT, tol 1e-12, gbs8 x 32 steps per arc), independent of mintime; it converges
to 7.5512339504 s.  A second solve of the same NLP at gbs8 x 64 steps per arc
bounds its discretisation error (``tf_star_check``).  ``--tf-star T`` overrides.

Initial guess for multiple shooting (``--guess paper``, the default): the
paper's 13-interval bang-bang schedule (7.8 s) sampled onto the grid, states
from simulating it.  It is the information the Sadegh-Driessen solver starts
from, so both sides of the benchmark get the same prior.  The textbook
alternative (``--guess linear``: straight line x0 -> xf, u = 0, tf = 8) is
kept as an option; on this swing-up IPOPT fails from it (restoration failure
/ infeasible point at N = 100, 200, 400), since the straight line passes
through no feasible swing.
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import json
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy
from scipy.integrate import solve_ivp

# --------------------------------------------------------------------------
# Problem data
# --------------------------------------------------------------------------

# What the switching-time refinement here converges to (gbs8 x 32 and x 64
# steps per arc, RK4 x 1000/2000 agree to about 1e-11 s); paper.md rounds it
# to 7.5512.  Used as tf* only when this run has no refinement result.
TF_STAR_REF = 7.5512339504
U_MAX = 3.0
X0 = np.array([0.0, 0.0, 0.0, 0.0])
XF = np.array([math.pi, 0.0, 0.0, 0.0])

# The paper's 13-interval bang-bang initial guess (signed durations, 7.8 s).
PAPER_GUESS = 1.95 * np.array(
    [-0.5, 1, -1, 1, -1, 1, -1, 1, -1, 1, -1, 1, -0.5]) / U_MAX

# The goal both sides are measured against (compare.py's goal_ratio).
GOAL_TF_TOL = 1e-6        # |tf - tf*| [s]
GOAL_TERMINAL_TOL = 1e-9  # re-simulated max-norm terminal error


@dataclass(frozen=True)
class AcrobotParams:
    """Physical parameters (SI). Defaults: the paper's *actual* plant."""
    m1: float = 1.4
    m2: float = 1.4
    l1: float = 1.0
    l2: float = 1.0   # does not enter the dynamics; kept for completeness
    lc1: float = 0.5
    lc2: float = 0.0
    I1: float = 1.0 / 6.0
    I2: float = 0.5
    g: float = 9.81


def acrobot_rhs(x, u, p: AcrobotParams, sin, cos):
    """Right-hand side of the acrobot ODE, general DeJong-Spong form.

    ``x = [th1, th2, dth1, dth2]`` (th1 from straight down, th2 relative).
    ``sin``/``cos`` are passed in so the same code builds a CasADi expression
    (casadi.sin/cos on SX) and evaluates plain floats (math.sin/cos) for the
    independent scipy re-simulation.  Returns a list of the 4 derivatives.

        [d11 d12; d12 d22] [dd1; dd2] + [h1; h2] + [phi1; phi2] = [0; u]
    """
    th1, th2, dth1, dth2 = x[0], x[1], x[2], x[3]
    c2, s2 = cos(th2), sin(th2)
    d11 = (p.m1 * p.lc1**2
           + p.m2 * (p.l1**2 + p.lc2**2 + 2 * p.l1 * p.lc2 * c2)
           + p.I1 + p.I2)
    d12 = p.m2 * (p.lc2**2 + p.l1 * p.lc2 * c2) + p.I2
    d22 = p.m2 * p.lc2**2 + p.I2
    h1 = -p.m2 * p.l1 * p.lc2 * s2 * (dth2**2 + 2 * dth1 * dth2)
    h2 = p.m2 * p.l1 * p.lc2 * s2 * dth1**2
    phi2 = p.m2 * p.lc2 * p.g * sin(th1 + th2)
    phi1 = (p.m1 * p.lc1 + p.m2 * p.l1) * p.g * sin(th1) + phi2
    # Solve the 2x2 mass-matrix system by Cramer's rule (M is SPD).
    r1 = -h1 - phi1
    r2 = u - h2 - phi2
    det = d11 * d22 - d12 * d12
    dd1 = (d22 * r1 - d12 * r2) / det
    dd2 = (d11 * r2 - d12 * r1) / det
    return [dth1, dth2, dd1, dd2]


def casadi_ode(p: AcrobotParams) -> ca.Function:
    """f(x, u) -> xdot as an SX CasADi Function."""
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u")
    xdot = ca.vertcat(*acrobot_rhs(x, u, p, ca.sin, ca.cos))
    return ca.Function("f", [x, u], [xdot], ["x", "u"], ["xdot"])


def rk4_function(f: ca.Function, substeps: int) -> ca.Function:
    """F(x, u, h) -> x after ``substeps`` classical RK4 steps of size h/substeps
    with u held constant.  Built in SX so that it is cheap to evaluate and
    differentiate; used inside MX graphs through map/mapaccum."""
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u")
    h = ca.SX.sym("h")
    dt = h / substeps
    xk = x
    for _ in range(substeps):
        k1 = f(xk, u)
        k2 = f(xk + dt / 2 * k1, u)
        k3 = f(xk + dt / 2 * k2, u)
        k4 = f(xk + dt * k3, u)
        xk = xk + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("F", [x, u, h], [xk], ["x", "u", "h"], ["xn"])


# --------------------------------------------------------------------------
# Independent re-simulation (scipy DOP853)
# --------------------------------------------------------------------------

def resimulate(p: AcrobotParams, u_values, durations, rtol=1e-12, atol=1e-12):
    """Integrate the plant under a piecewise-constant input with DOP853,
    restarting at each piece (so no step straddles a discontinuity).
    Returns the final state."""
    def rhs(_t, x, u):
        return acrobot_rhs(x, u, p, math.sin, math.cos)

    x = X0.copy()
    for u, d in zip(u_values, durations):
        if d <= 0.0:
            continue
        sol = solve_ivp(rhs, (0.0, float(d)), x, method="DOP853",
                        rtol=rtol, atol=atol, args=(float(u),))
        if not sol.success:
            raise RuntimeError(f"DOP853 failed: {sol.message}")
        x = sol.y[:, -1]
    return x


def terminal_error(p, u_values, durations) -> float:
    return float(np.max(np.abs(resimulate(p, u_values, durations) - XF)))


# --------------------------------------------------------------------------
# Solver construction: plugin options and JIT
# --------------------------------------------------------------------------

SOLVERS = ("ipopt", "fatrop")


@dataclass(frozen=True)
class Variant:
    """How a method is solved: the multiple-shooting NLP solver and whether
    CasADi JIT-compiles the NLP functions.  (The switching-time refinement
    is always IPOPT; it is JIT-compiled when the variant is.)"""
    solver: str
    jit: bool

    @property
    def label(self) -> str:
        return self.solver + ("+jit" if self.jit else "")


class Jit:
    """CasADi JIT code generation through the system C compiler.

    nlpsol options: ``jit: True``, ``compiler: 'shell'``, ``jit_options:
    {compiler: 'gcc', flags: [...], directory: <tmp>/}``; ``jit_cleanup`` and
    ``jit_temp_suffix`` stay at their defaults (True).  CasADi writes the
    generated source into the current directory, so the solver is built with
    a private temporary directory as the working directory (removed at
    exit); the object files go there too (``directory``).  JIT rows are built
    with ``expand: False``: the MX graph with ``map``/``mapaccum`` keeps the
    generated code independent of N (expanded to SX, the fatrop N = 100 NLP
    took gcc -O1 about 2 minutes).
    """

    def __init__(self, compiler: str, flags: list[str]):
        self.compiler = compiler
        self.flags = list(flags)
        self._dir = None

    @property
    def dir(self) -> str:
        if self._dir is None:
            self._dir = tempfile.mkdtemp(prefix="casadi-jit-")
            atexit.register(shutil.rmtree, self._dir, True)
        return self._dir

    def options(self) -> dict:
        return {"jit": True, "compiler": "shell",
                "jit_options": {"compiler": self.compiler,
                                "flags": self.flags,
                                "directory": self.dir + os.sep}}

    def describe(self) -> dict:
        return {"nlpsol_options": {"jit": True, "compiler": "shell",
                                   "expand": False,
                                   "jit_options": {"compiler": self.compiler,
                                                   "flags": self.flags,
                                                   "directory": "<tmp>/"}},
                "compiler_version": compiler_version(self.compiler)}


def compiler_version(cc: str) -> str | None:
    try:
        out = subprocess.run([cc, "--version"], capture_output=True,
                             text=True, check=True).stdout
        return out.splitlines()[0]
    except (OSError, subprocess.CalledProcessError, IndexError):
        return None


@contextlib.contextmanager
def working_dir(path):
    old = os.getcwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(old)


def make_nlpsol(name: str, plugin: str, nlp: dict, opts: dict,
                jit: Jit | None) -> ca.Function:
    if jit is None:
        return ca.nlpsol(name, plugin, nlp, opts)
    if shutil.which(jit.compiler) is None:
        raise RuntimeError(f"JIT compiler {jit.compiler!r} not found")
    opts = {**opts, **jit.options(), "expand": False}
    with working_dir(jit.dir):
        return ca.nlpsol(name, plugin, nlp, opts)


def ipopt_options(tol: float, max_iter: int, expand: bool,
                  constr_viol_tol: float | None = None) -> dict:
    opts = {
        "expand": expand,          # MX -> SX: faster function evaluations
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.linear_solver": "mumps",
        "ipopt.tol": tol,
        "ipopt.max_iter": max_iter,
    }
    if constr_viol_tol is not None:
        opts["ipopt.constr_viol_tol"] = constr_viol_tol
    return opts


def fatrop_options(tol: float, n_constraints: int, expand: bool) -> dict:
    """CasADi's fatrop plugin: ``structure_detection: 'auto'`` reads the
    stage structure off the sparsity of the constraint Jacobian; it needs the
    ``equality`` flag of every constraint (all true here: the shooting gaps
    and the T_{k+1} = T_k links).  Solver options go in the ``fatrop`` dict."""
    return {
        "expand": expand,
        "print_time": False,
        "structure_detection": "auto",
        "equality": [True] * n_constraints,
        "fatrop": {"print_level": 0, "tol": tol, "max_iter": 3000},
    }


def solver_status(st: dict) -> tuple[bool, str]:
    """(success, status text) from nlpsol stats, IPOPT or fatrop."""
    status = st.get("return_status")
    if not isinstance(status, str):  # fatrop: an integer return flag
        status = f"{st.get('unified_return_status')} (fatrop {status})"
    return bool(st["success"]), status


# --------------------------------------------------------------------------
# Direct multiple shooting with free final time
# --------------------------------------------------------------------------

def paper_guess_on_grid(N: int):
    """Sample the paper's 13-interval bang-bang guess onto a uniform N-grid
    (value at each interval's midpoint); tf guess = its length, 7.8 s."""
    tf = float(np.sum(np.abs(PAPER_GUESS)))
    edges = np.concatenate([[0.0], np.cumsum(np.abs(PAPER_GUESS))])
    mids = (np.arange(N) + 0.5) * tf / N
    idx = np.clip(np.searchsorted(edges, mids, side="right") - 1,
                  0, len(PAPER_GUESS) - 1)
    return tf, U_MAX * np.sign(PAPER_GUESS[idx])


def ms_guess(F: ca.Function, N: int, guess: str):
    """Cold initial guess (tf0, u0 (N), X (4 x N+1)) shared by both layouts."""
    if guess == "paper":
        # The same information the Sadegh-Driessen solver starts from: the
        # paper's bang-bang schedule on the grid, states from simulating it
        # with the same RK4 map (zero defects at the start; only the fixed
        # end state is violated).
        tf0, u0 = paper_guess_on_grid(N)
        Xg = np.zeros((4, N + 1))
        Xg[:, 0] = X0
        for k in range(N):
            Xg[:, k + 1] = np.asarray(F(Xg[:, k], u0[k], tf0 / N)).ravel()
        Xg[:, N] = XF  # consistent with the bounds
    elif guess == "linear":
        # The textbook default: straight line from x0 to xf, u = 0, tf = 8.
        tf0, u0 = 8.0, np.zeros(N)
        s = np.linspace(0.0, 1.0, N + 1)
        Xg = X0[:, None] + (XF - X0)[:, None] * s[None, :]
    else:
        raise ValueError(guess)
    return tf0, u0, Xg


@dataclass
class MSProblem:
    N: int
    solver: ca.Function
    w0: np.ndarray
    lbw: np.ndarray
    ubw: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    u_idx: np.ndarray   # positions of u_0..u_{N-1} in w
    tf_idx: int         # position of tf (T_N for fatrop) in w
    plugin: str = "ipopt"


def build_ms(p: AcrobotParams, N: int, substeps: int, guess: str,
             expand: bool, tol: float, solver: str = "ipopt",
             jit: Jit | None = None) -> MSProblem:
    """Build the multiple-shooting NLP and its solver object.

    IPOPT layout: w = [vec(X) (4(N+1)); U (N); tf].  The shooting defects
    X[:, k+1] - F(X[:, k], U[k], tf/N) are the only constraints; x0 and xf are
    imposed by fixing X[:, 0] and X[:, N] through the bounds.

    fatrop layout (stage-ordered, what structure detection needs):
    w = [x_0; T_0; u_0; x_1; T_1; u_1; ...; x_N; T_N], constraints per stage
    [x_{k+1} - F(x_k, u_k, T_k/N); T_{k+1} - T_k] (the coefficient of the
    next state must be +1), objective T_N.  Built with one ``map`` over the
    stages, like the IPOPT layout, so the graph stays small.
    """
    f = casadi_ode(p)
    F = rk4_function(f, substeps)
    tf0, u0, Xg = ms_guess(F, N, guess)
    inf = np.inf
    if solver == "ipopt":
        X = ca.MX.sym("X", 4, N + 1)
        U = ca.MX.sym("U", 1, N)
        T = ca.MX.sym("T")
        Xn = F.map(N)(X[:, :N], U, ca.repmat(T / N, 1, N))
        g = ca.vec(Xn - X[:, 1:])
        w = ca.vertcat(ca.vec(X), ca.vec(U), T)
        nlp = {"x": w, "f": T, "g": g}
        opts = ipopt_options(tol, 3000, expand)
        # Bounds: |u| <= 3, 0.5 <= tf <= 30, states free except the ends.
        lbX = np.full((4, N + 1), -inf)
        ubX = np.full((4, N + 1), inf)
        lbX[:, 0] = ubX[:, 0] = X0
        lbX[:, N] = ubX[:, N] = XF
        lbw = np.concatenate([lbX.ravel(order="F"), np.full(N, -U_MAX),
                              [0.5]])
        ubw = np.concatenate([ubX.ravel(order="F"), np.full(N, U_MAX),
                              [30.0]])
        w0 = np.concatenate([Xg.ravel(order="F"), u0, [tf0]])
        u_idx = 4 * (N + 1) + np.arange(N)
        tf_idx = len(w0) - 1
    elif solver == "fatrop":
        ns = 6  # per stage: x (4), T, u
        w = ca.MX.sym("w", ns * N + 5)
        W = ca.reshape(w[:ns * N], ns, N)
        last = w[ns * N:]
        X = ca.horzcat(W[0:4, :], last[0:4])
        T = ca.horzcat(W[4, :], last[4])
        U = W[5, :]
        Xn = F.map(N)(X[:, :N], U, T[:, :N] / N)
        g = ca.vec(ca.vertcat(X[:, 1:] - Xn, T[:, 1:] - T[:, :N]))
        nlp = {"x": w, "f": T[N], "g": g}
        opts = fatrop_options(tol, 5 * N, expand)
        lb = np.full((ns, N), -inf)
        ub = np.full((ns, N), inf)
        lb[0:4, 0] = ub[0:4, 0] = X0
        lb[4, :], ub[4, :] = 0.5, 30.0
        lb[5, :], ub[5, :] = -U_MAX, U_MAX
        lbw = np.concatenate([lb.ravel(order="F"), XF, [0.5]])
        ubw = np.concatenate([ub.ravel(order="F"), XF, [30.0]])
        stages = np.vstack([Xg[:, :N], np.full((1, N), tf0), u0[None, :]])
        w0 = np.concatenate([stages.ravel(order="F"), Xg[:, N], [tf0]])
        u_idx = ns * np.arange(N) + 5
        tf_idx = len(w0) - 1
    else:
        raise ValueError(solver)
    nlpsol = make_nlpsol(f"ms_{solver}_N{N}", solver, nlp, opts, jit)
    ng = nlp["g"].shape[0]
    return MSProblem(N, nlpsol, w0, lbw, ubw, np.zeros(ng), np.zeros(ng),
                     u_idx, tf_idx, solver)


def solve_ms(prob: MSProblem):
    sol = prob.solver(x0=prob.w0, lbx=prob.lbw, ubx=prob.ubw,
                      lbg=prob.lbg, ubg=prob.ubg)
    st = prob.solver.stats()
    w = np.asarray(sol["x"]).ravel()
    success, status = solver_status(st)
    out = {"tf": float(w[prob.tf_idx]), "u": w[prob.u_idx],
           "iters": int(st["iter_count"]), "success": success,
           "status": status}
    if prob.plugin == "fatrop":
        # What structure detection found: N stages, nx / nu per stage.
        out["fatrop_structure"] = {
            "N": int(st["N"]),
            "nx": sorted(set(int(v) for v in st["nx"])),
            "nu": sorted(set(int(v) for v in st["nu"])),
            "ng": sorted(set(int(v) for v in st["ng"]))}
    return out


# --------------------------------------------------------------------------
# Two-step pipeline: arcs from the ms-N100 solution, switching-time NLP
# --------------------------------------------------------------------------

def arcs_from_grid(u: np.ndarray, tf: float, sat_tol: float = 1e-3):
    """Merge a piecewise-constant grid input into bang-bang arcs.

    Consecutive intervals with the same sign of u form an arc.  An interval
    with an intermediate value (|u| < u_max - sat_tol: in a uniform-grid
    solution, the interval that straddles a switch) is split between the
    signs in proportion (u_max + u) : (u_max - u), which keeps the integral of
    u over the interval; the part with the previous arc's sign continues that
    arc, the other part opens the next.  Returns (signs, durations), signs in
    {-1, +1}.
    """
    dt = tf / len(u)
    signs: list[float] = []
    durs: list[float] = []

    def add(sign, d):
        if d <= 0.0:
            return
        if signs and signs[-1] == sign:
            durs[-1] += d
        else:
            signs.append(sign)
            durs.append(d)

    for k, uk in enumerate(u):
        if abs(uk) >= U_MAX - sat_tol:
            add(math.copysign(1.0, uk), dt)
            continue
        part = {1.0: (U_MAX + uk) / (2 * U_MAX) * dt,
                -1.0: (U_MAX - uk) / (2 * U_MAX) * dt}
        if signs:
            first = signs[-1]
        else:  # first interval: lead with the sign opposite the next one
            first = -math.copysign(1.0, u[k + 1]) if len(u) > 1 else 1.0
        add(first, part[first])
        add(-first, part[-first])
    return np.array(signs), np.array(durs)


def gbs8_function(f: ca.Function) -> ca.Function:
    """G(x, u, H) -> x after one step of size H of an explicit 8th-order
    method: Gragg's modified midpoint rule with 2, 4, 6, 8 substeps,
    extrapolated to h -> 0 by Aitken-Neville in h^2 (Gragg-Bulirsch-Stoer
    with a fixed order and step, i.e. an explicit Runge-Kutta method with
    17 stages).  For a fixed accuracy it needs roughly 6x fewer function
    evaluations than RK4 here, which keeps the refinement NLP small."""
    seq = (2, 4, 6, 8)
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u")
    H = ca.SX.sym("H")
    f0 = f(x, u)
    table = []  # table[j][k]: k-times extrapolated value from sequence j
    for n in seq:
        h = H / n
        z_prev, z = x, x + h * f0
        for _ in range(n - 1):
            z_prev, z = z, z_prev + 2 * h * f(z, u)
        row = [z]
        for k in range(1, len(table) + 1):
            ratio = (n / seq[len(table) - k]) ** 2
            row.append(row[k - 1] + (row[k - 1] - table[-1][k - 1]) / (ratio - 1))
        table.append(row)
    return ca.Function("G", [x, u, H], [table[-1][-1]], ["x", "u", "h"], ["xn"])


@dataclass
class SwitchProblem:
    signs: np.ndarray
    solver: ca.Function
    d0: np.ndarray


def build_switching(p: AcrobotParams, signs, d0, integrator: str,
                    steps: int, tol: float, expand: bool,
                    jit: Jit | None = None) -> SwitchProblem:
    """Switching-time NLP: minimise sum(d) s.t. x(sum d) = xf, d >= 0.

    Arc i has the fixed input signs[i]*u_max and duration d_i.  For the
    fixed-step integrators each arc is ``steps`` steps of size d_i/steps, so
    the step scales with the duration and the discrete map is an exactly
    differentiable function of d (IPOPT gets exact first and second
    derivatives of what it is solving, and can converge to tol = 1e-12).
    """
    f = casadi_ode(p)
    n = len(signs)
    d = ca.MX.sym("d", n)
    xk = ca.DM(X0)
    if integrator in ("gbs8", "rk4"):
        step = gbs8_function(f) if integrator == "gbs8" else rk4_function(f, 1)
        # mapaccum chains `steps` calls of one step: a small MX graph that
        # is either evaluated as is or expanded to SX (``expand``).
        arc = step.mapaccum("arc", steps)
        for i in range(n):
            xs = arc(xk, ca.repmat(signs[i] * U_MAX, 1, steps),
                     ca.repmat(d[i] / steps, 1, steps))
            xk = xs[:, -1]
    elif integrator == "cvodes":
        # Adaptive BDF, tight tolerances, CVODES sensitivities.  Kept for
        # comparison: slower, and IPOPT stops at "acceptable" because the
        # adaptive map is not smooth in d at the 1e-12 level.
        x = ca.SX.sym("x", 4)
        pu = ca.SX.sym("pu", 2)  # [u, duration]; time normalised to [0, 1]
        dae = {"x": x, "p": pu, "ode": pu[1] * f(x, pu[0])}
        I = ca.integrator("I", "cvodes", dae, 0.0, 1.0,
                          {"abstol": 1e-13, "reltol": 1e-13,
                           "max_num_steps": 100000})
        for i in range(n):
            xk = I(x0=xk, p=ca.vertcat(signs[i] * U_MAX, d[i]))["xf"]
        expand = False  # an integrator node cannot be expanded to SX
    else:
        raise ValueError(integrator)
    nlp = {"x": d, "f": ca.sum1(d), "g": xk - ca.DM(XF)}
    opts = ipopt_options(tol, 500, expand, constr_viol_tol=tol)
    solver = make_nlpsol("sw", "ipopt", nlp, opts, jit)
    return SwitchProblem(np.asarray(signs), solver, np.asarray(d0))


def solve_switching(prob: SwitchProblem, d0=None):
    n = len(prob.signs)
    sol = prob.solver(x0=prob.d0 if d0 is None else d0, lbx=np.zeros(n),
                      ubx=np.full(n, 30.0), lbg=np.zeros(4), ubg=np.zeros(4))
    st = prob.solver.stats()
    d = np.asarray(sol["x"]).ravel()
    success, status = solver_status(st)
    return {"tf": float(np.sum(d)), "d": d, "iters": int(st["iter_count"]),
            "success": success, "status": status}


# --------------------------------------------------------------------------
# Benchmark harness
# --------------------------------------------------------------------------

def summary(xs):
    xs = sorted(float(x) for x in xs)
    q25, q75 = np.percentile(xs, [25, 75])
    return {"median": statistics.median(xs), "min": xs[0], "max": xs[-1],
            "iqr": [float(q25), float(q75)], "all": xs}


def timed(fn, *a, **kw):
    """Return (result, wall seconds, process CPU seconds) of one call.  CPU
    time is reported next to wall time because on a shared, loaded machine
    it is the steadier of the two."""
    c0, t0 = time.process_time(), time.perf_counter()
    out = fn(*a, **kw)
    t1, c1 = time.perf_counter(), time.process_time()
    return out, t1 - t0, c1 - c0


LOADAVG_AT_START = (0.0, 0.0, 0.0)


@dataclass
class Samples:
    """Timings of one method over the repeats."""
    setup: list = field(default_factory=list)
    solve: list = field(default_factory=list)
    cpu: list = field(default_factory=list)


def make_record(name, variant: Variant | None, N, res, err, t: Samples,
                cold_start: bool, args) -> dict:
    rec = {
        "method": name,
        "solver": variant.solver if variant else None,
        "jit": variant.jit if variant else None,
        "cold_start": cold_start,
        "N": N,
        "tf": res["tf"],
        "tf_minus_tf_star": None,  # set by apply_reference()
        "terminal_error_inf": err,
        "solve_time_s": summary(t.solve),
        "setup_time_s": summary(t.setup),
        "solve_cpu_s": summary(t.cpu),
        "iters": res["iters"],
        "success": res["success"],
        "status": res["status"],
        "error": None,
    }
    if variant is not None:
        rec["expand"] = False if variant.jit else args.expand
        rec["builds"] = len(t.setup)
    if "fatrop_structure" in res:
        rec["fatrop_structure"] = res["fatrop_structure"]
    return rec


def error_record(name, variant: Variant | None, N, cold_start, exc) -> dict:
    """A method that raised (a failed JIT compile, a solver exception): it is
    reported as a row with the error instead of ending the run."""
    return {
        "method": name,
        "solver": variant.solver if variant else None,
        "jit": variant.jit if variant else None,
        "cold_start": cold_start, "N": N, "tf": None,
        "tf_minus_tf_star": None, "terminal_error_inf": None,
        "solve_time_s": None, "setup_time_s": None, "solve_cpu_s": None,
        "iters": None, "success": False, "status": "error",
        "error": f"{type(exc).__name__}: "
                 + " | ".join(ln.strip() for ln in str(exc).splitlines()
                              if ln.strip())[-600:],
    }


def ms_name(N, v: Variant):
    return f"ms-N{N} {v.label}"


def refine_name(v: Variant):
    jit = "+jit" if v.jit else ""
    return f"switching-time refinement ipopt{jit} (after ms-N100 {v.label})"


def pipe_name(v: Variant):
    return f"two-step {v.label} (ms-N100 {v.solver} + switching-time ipopt)"


def jit_for(v: Variant, args) -> Jit | None:
    return args.jit_obj if v.jit else None


def run_ms(p, N, v: Variant, args) -> dict:
    """Multiple shooting alone at grid N: build + solve per repeat (with JIT
    and without --jit-rebuild: one build, ``repeats`` solves)."""
    jit = jit_for(v, args)
    expand = False if v.jit else args.expand
    rebuild = not v.jit or args.jit_rebuild
    t = Samples()
    prob = None
    for _ in range(args.repeats):
        if prob is None or rebuild:
            prob, ts, _ = timed(build_ms, p, N, args.substeps, args.guess,
                                expand, args.ms_tol, v.solver, jit)
            t.setup.append(ts)
        res, tv, tc = timed(solve_ms, prob)
        t.solve.append(tv)
        t.cpu.append(tc)
    err = terminal_error(p, res["u"], np.full(N, res["tf"] / N))
    return make_record(ms_name(N, v), v, N, res, err, t, True, args)


def run_two_step(p, v: Variant, args) -> list[dict]:
    """The pipeline end to end per repeat: ms-N100 (IPOPT or fatrop), arcs,
    switching-time NLP (IPOPT).  Returns the stage-1 row (ms-N100), the
    stage-2 row (refinement alone; not a cold-start method) and the pipeline
    row (sum of both stages per repeat)."""
    jit = jit_for(v, args)
    expand = False if v.jit else args.expand
    rebuild = not v.jit or args.jit_rebuild
    t1, t2 = Samples(), Samples()
    prob1 = prob2 = None
    setup_pipe, arcs_wall, arcs_cpu = [], [], []
    for _ in range(args.repeats):
        built, s = False, 0.0
        if prob1 is None or rebuild:
            prob1, ts, _ = timed(build_ms, p, 100, args.substeps, args.guess,
                                 expand, args.ms_tol, v.solver, jit)
            t1.setup.append(ts)
            built, s = True, s + ts
        res1, tv, tc = timed(solve_ms, prob1)
        t1.solve.append(tv)
        t1.cpu.append(tc)
        # Arc extraction counts on the solve side of the pipeline.
        (signs, d0), ta, tca = timed(arcs_from_grid, res1["u"], res1["tf"])
        arcs_wall.append(ta)
        arcs_cpu.append(tca)
        if (prob2 is None or rebuild or len(signs) != len(prob2.signs)
                or np.any(signs != prob2.signs)):
            prob2, ts, _ = timed(build_switching, p, signs, d0, args.refine,
                                 args.refine_steps, args.refine_tol, expand,
                                 jit)
            t2.setup.append(ts)
            built, s = True, s + ts
        res2, tv, tc = timed(solve_switching, prob2, d0)
        t2.solve.append(tv)
        t2.cpu.append(tc)
        if built:
            setup_pipe.append(s)
    err1 = terminal_error(p, res1["u"], np.full(100, res1["tf"] / 100))
    ms = make_record(ms_name(100, v), v, 100, res1, err1, t1, True, args)
    ms["stage_of"] = pipe_name(v)
    err = terminal_error(p, signs * U_MAX, res2["d"])
    integ = (f"{args.refine} x {args.refine_steps} steps/arc"
             if args.refine != "cvodes" else "cvodes")
    refine = make_record(refine_name(v), v, len(signs), res2, err, t2, False,
                         args)
    refine["integrator"] = integ
    refine["tol"] = args.refine_tol
    refine["arcs_initial"] = [float(s * x) for s, x in zip(signs, d0)]
    refine["arcs"] = [float(s * x) for s, x in zip(signs, res2["d"])]
    refine["stage_of"] = pipe_name(v)
    tp = Samples(
        setup=setup_pipe,
        solve=[a + b + c for a, b, c in zip(t1.solve, arcs_wall, t2.solve)],
        cpu=[a + b + c for a, b, c in zip(t1.cpu, arcs_cpu, t2.cpu)])
    pipe = make_record(pipe_name(v), v, len(signs), res2, err, tp, True, args)
    pipe["iters"] = res1["iters"] + res2["iters"]
    pipe["iters_per_stage"] = [res1["iters"], res2["iters"]]
    pipe["success"] = res1["success"] and res2["success"]
    pipe["status"] = [res1["status"], res2["status"]]
    pipe["integrator"] = integ
    pipe["arcs"] = refine["arcs"]
    pipe["stage_solve_s"] = [ms["solve_time_s"]["median"],
                             refine["solve_time_s"]["median"]]
    if v.jit and not args.jit_rebuild:
        pipe["setup_note"] = ("compiled once (both stages), then solved "
                              f"{args.repeats} times end to end")
    return [ms, refine, pipe]


def variants(args) -> list[Variant]:
    return [Variant(s, j) for s in args.solvers for j in args.jit_modes]


def run(args) -> list[dict]:
    """Every method of every variant; a method that raises is reported as an
    error row.  tf - tf* is filled in by apply_reference()."""
    p = AcrobotParams()
    records = []
    for v in variants(args):
        for N in args.N:
            if N == 100 and args.two_step:
                continue  # ms-N100 is the first stage of the pipeline below
            try:
                records.append(run_ms(p, N, v, args))
            except Exception as exc:  # noqa: BLE001 (reported in the row)
                records.append(error_record(ms_name(N, v), v, N, True, exc))
                if args.verbose:
                    traceback.print_exc()
        if args.two_step:
            try:
                records.extend(run_two_step(p, v, args))
            except Exception as exc:  # noqa: BLE001 (reported in the row)
                records.append(error_record(pipe_name(v), v, None, True, exc))
                if args.verbose:
                    traceback.print_exc()
    order = {ms_name(N, v): (0, N, i) for i, v in enumerate(variants(args))
             for N in args.N}
    records.sort(key=lambda r: order.get(r["method"], (1, 0, 0)))
    return records


def reference(records, args) -> dict:
    """tf*: ``--tf-star`` if given, else the switching-time refinement of
    this run (IPOPT without JIT, tol 1e-12) -- independent of mintime -- with
    a check at twice the steps per arc; else the constant TF_STAR_REF."""
    if args.tf_star is not None:
        return {"tf_star": args.tf_star, "source": "--tf-star"}
    pref = [r for r in records if r["method"].startswith("switching-time")
            and r["success"] and r["tf"] is not None]
    pref.sort(key=lambda r: (r["jit"], r["solver"] != "ipopt"))
    if not pref:
        return {"tf_star": TF_STAR_REF,
                "source": "constant TF_STAR_REF (no successful switching-"
                          "time refinement in this run): the value the "
                          "CasADi refinement converges to"}
    r = pref[0]
    out = {"tf_star": r["tf"],
           "source": f"CasADi {r['method']}: IPOPT tol {r['tol']:g}, "
                     f"{r['integrator']}; independent of mintime",
           "terminal_error_inf": r["terminal_error_inf"]}
    if args.refine in ("gbs8", "rk4"):
        # Same arcs, twice the steps per arc, starting from the solution:
        # the change bounds the discretisation error of tf*.
        try:
            p = AcrobotParams()
            signs = np.sign(r["arcs"])
            d = np.abs(r["arcs"])
            steps = 2 * args.refine_steps
            prob = build_switching(p, signs, d, args.refine, steps,
                                   args.refine_tol, False)
            res = solve_switching(prob)
            out["tf_star_check"] = {
                "integrator": f"{args.refine} x {steps} steps/arc",
                "tf": res["tf"], "difference": res["tf"] - r["tf"],
                "success": res["success"]}
        except Exception as exc:  # noqa: BLE001
            out["tf_star_check"] = {"error": str(exc)[-300:]}
    return out


def solver_agreement(records) -> list[dict]:
    """fatrop's multiple-shooting tf against IPOPT's on the same grid (the
    same NLP up to the variable order, both at tol --ms-tol)."""
    by = {(r["N"], r["solver"], r["jit"]): r for r in records
          if r["method"].startswith("ms-") and r["tf"] is not None}
    out = []
    for (N, solver, jit), r in sorted(by.items()):
        ip = by.get((N, "ipopt", jit))
        if solver == "fatrop" and ip is not None:
            out.append({"N": N, "jit": jit, "tf_ipopt": ip["tf"],
                        "tf_fatrop": r["tf"],
                        "difference": r["tf"] - ip["tf"],
                        "both_success": ip["success"] and r["success"]})
    return out


def apply_reference(records, tf_star: float) -> None:
    for r in records:
        if r["tf"] is not None:
            r["tf_minus_tf_star"] = r["tf"] - tf_star


def print_table(records, ref, args, file=sys.stdout):
    hdr = (f"{'method':<62} {'N':>4} {'tf [s]':>13} {'tf-tf* [s]':>10} "
           f"{'|ef|inf':>8} {'solve med [s]':>13} {'(min-max)':>17} "
           f"{'cpu med [s]':>11} {'setup med [s]':>13} {'iters':>6} ok")
    print(hdr, file=file)
    print("-" * len(hdr), file=file)
    for r in records:
        if r["error"] is not None:
            print(f"{r['method']:<62} FAILED: {r['error'][-200:]}", file=file)
            continue
        s, su = r["solve_time_s"], r["setup_time_s"]
        mm = f"({s['min']:.4f}-{s['max']:.4f})"
        print(f"{r['method']:<62} {r['N']:>4} {r['tf']:>13.10f} "
              f"{r['tf_minus_tf_star']:>10.2e} {r['terminal_error_inf']:>8.1e} "
              f"{s['median']:>13.4f} {mm:>17} "
              f"{r['solve_cpu_s']['median']:>11.4f} {su['median']:>13.4f} "
              f"{r['iters']:>6} {'y' if r['success'] else 'n'}", file=file)
    for r in records:
        if (r["method"].startswith("switching") and r["error"] is None
                and not r["jit"] and r["solver"] == "ipopt"):
            print(f"\narcs from ms-N100 ({len(r['arcs'])}): "
                  + " ".join(f"{a:+.4f}" for a in r["arcs_initial"]), file=file)
            print("arcs refined          : "
                  + " ".join(f"{a:+.6f}" for a in r["arcs"]), file=file)
            print(f"refinement integrator : {r['integrator']}", file=file)
    print(f"\ntf* = {ref['tf_star']:.10f} s ({ref['source']})", file=file)
    if "tf_star_check" in ref and "difference" in ref["tf_star_check"]:
        c = ref["tf_star_check"]
        print(f"tf* check: {c['integrator']}: tf {c['tf']:.12f}, difference "
              f"{c['difference']:.1e} s", file=file)
    for a in solver_agreement(records):
        print(f"fatrop vs IPOPT, ms-N{a['N']}{' jit' if a['jit'] else ''}: "
              f"tf difference {a['difference']:.1e} s", file=file)
    print(f"repeats = {args.repeats}; guess = {args.guess}; RK4 "
          f"substeps/interval = {args.substeps}; expand = {args.expand} "
          f"(JIT rows: False); JIT: gcc {' '.join(args.jit_flags)}, "
          f"{'rebuilt every repeat' if args.jit_rebuild else 'compiled once per method'}; "
          f"|ef|inf = DOP853 re-simulation (rtol = atol = 1e-12); load "
          f"average at start {LOADAVG_AT_START[0]:.2f}", file=file)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(
        description="CasADi (IPOPT, fatrop, with and without JIT) "
                    "minimum-time acrobot benchmark (issues 8 and 13).")
    ap.add_argument("--repeats", type=int, default=5,
                    help="runs per method (default 5)")
    ap.add_argument("--json", action="store_true",
                    help="print a JSON document instead of the table")
    ap.add_argument("--tf-star", type=float, default=None,
                    help="reference minimum time (default: this run's "
                         "switching-time refinement, IPOPT tol 1e-12)")
    ap.add_argument("-N", type=int, nargs="*", default=[100, 200],
                    help="multiple-shooting grid sizes (default 100 200; "
                         "add 400 for the finest grid)")
    ap.add_argument("--solvers", nargs="+", choices=SOLVERS,
                    default=list(SOLVERS),
                    help="multiple-shooting solvers (default ipopt fatrop)")
    ap.add_argument("--jit", dest="jit_modes", default="both",
                    choices=["both", "off", "only"],
                    help="rows without JIT, with JIT, or both (default)")
    ap.add_argument("--jit-flags", nargs="+", default=["-O3"],
                    help="C compiler flags for the JIT (default -O3)")
    ap.add_argument("--jit-compiler", default="gcc",
                    help="C compiler command for the JIT (default gcc)")
    ap.add_argument("--jit-rebuild", action="store_true",
                    help="compile the JIT rows on every repeat too (default: "
                         "once per method; one -O3 compile of the "
                         "switching-time NLP takes 10-20 s)")
    ap.add_argument("--substeps", type=int, default=4,
                    help="RK4 substeps per control interval (default 4)")
    ap.add_argument("--guess", choices=["paper", "linear"], default="paper",
                    help="multiple-shooting initial guess (default paper)")
    ap.add_argument("--no-expand", dest="expand", action="store_false",
                    help="evaluate the MX graphs as they are instead of "
                         "expanding them to SX (cheaper set-up, slower solve)")
    ap.add_argument("--ms-tol", type=float, default=1e-8,
                    help="IPOPT / fatrop tol for multiple shooting "
                         "(default 1e-8)")
    ap.add_argument("--no-two-step", dest="two_step", action="store_false",
                    help="skip the two-step pipelines")
    ap.add_argument("--refine", choices=["gbs8", "rk4", "cvodes"],
                    default="gbs8",
                    help="integrator inside the switching-time NLP "
                         "(default gbs8)")
    ap.add_argument("--refine-steps", type=int, default=None,
                    help="fixed steps per arc in the refinement "
                         "(default 32 for gbs8, 1000 for rk4)")
    ap.add_argument("--refine-tol", type=float, default=1e-12,
                    help="IPOPT tol for the refinement (default 1e-12)")
    ap.add_argument("-v", "--verbose", action="store_true",
                    help="print the traceback of a method that fails")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be >= 1")
    if args.refine_steps is None:
        args.refine_steps = 1000 if args.refine == "rk4" else 32
    args.jit_modes = {"both": [False, True], "off": [False],
                      "only": [True]}[args.jit_modes]
    args.jit_obj = Jit(args.jit_compiler, args.jit_flags)
    return args


def settings(args) -> dict:
    return {k: v for k, v in vars(args).items()
            if k not in ("json", "jit_obj", "verbose")}


def versions() -> dict:
    return {"python": platform.python_version(), "casadi": ca.__version__,
            "numpy": np.__version__, "scipy": scipy.__version__}


TIMING_NOTE = ("wall clock (time.perf_counter); setup = build symbolic NLP + "
               "nlpsol object (incl. initial guess and, for JIT rows, code "
               "generation + C compilation); solve = solver call; "
               "solve_cpu_s = process CPU time of the solve; two-step = "
               "both stages + arc extraction per run; without JIT every "
               "repeat is a fresh build, with JIT one build per method "
               "unless --jit-rebuild")


def main(argv=None):
    args = parse_args(argv)
    global LOADAVG_AT_START
    LOADAVG_AT_START = os.getloadavg()
    records = run(args)
    ref = reference(records, args)
    apply_reference(records, ref["tf_star"])
    if args.json:
        doc = {
            "benchmark": "acrobot minimum time, CasADi + IPOPT / fatrop "
                         "(issues 8 and 13)",
            "plant": {**vars(AcrobotParams()), "u_max": U_MAX,
                      "x0": X0.tolist(), "xf": XF.tolist()},
            "tf_star": ref["tf_star"],
            "tf_star_reference": ref,
            "settings": settings(args),
            "jit": args.jit_obj.describe(),
            "versions": versions(),
            "resimulation": "scipy solve_ivp DOP853 rtol=atol=1e-12, "
                            "restarted at every control interval / arc; "
                            "terminal_error_inf = max|x(tf) - xf|",
            "timing": TIMING_NOTE,
            "machine": {"cpus": os.cpu_count(),
                        "loadavg_at_start": list(LOADAVG_AT_START),
                        "loadavg_at_end": list(os.getloadavg()),
                        "platform": platform.platform()},
            "fatrop_vs_ipopt": solver_agreement(records),
            "records": records,
        }
        json.dump(doc, sys.stdout, indent=2)
        print()
    else:
        print_table(records, ref, args)
    return 0 if all(r["success"] for r in records) else 1


if __name__ == "__main__":
    sys.exit(main())
