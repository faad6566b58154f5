#!/usr/bin/env python3
"""CasADi + IPOPT peer benchmark: minimum-time acrobot swing-up (issue 8).

Plant: the acrobot in the general DeJong-Spong form of docs/paper.md, with the
paper's "actual" parameters (m1 = m2 = 1.4, everything else nominal),
|u| <= 3, x0 = [0, 0, 0, 0] -> xf = [pi, 0, 0, 0], minimise tf.

Methods timed here:

* ``ms-N{100,200,400}``: direct multiple shooting with free final time.
  Decision variables X (4 x N+1), U (N), tf; piecewise-constant input on a
  uniform grid of N intervals of length tf/N; each interval integrated by RK4
  with a few substeps (default 4); boundary states fixed through the variable
  bounds; IPOPT (MUMPS) at its default tolerance.
* ``two-step``: the pipeline that reaches the switching-time optimum.  Take the
  ms-N100 solution, read off the sign pattern of u, merge it into bang-bang
  arcs, then solve the switching-time NLP: arc durations d_i >= 0 with fixed
  signs, minimise sum(d_i) s.t. x(tf) = xf, each arc integrated by a
  fixed-step explicit 8th-order method (Gragg-Bulirsch-Stoer, 32 steps per
  arc, step scaled by the arc's duration; RK4 x 1000 and CVODES are options),
  IPOPT tol 1e-12.

Every returned input is re-simulated with an independent integrator (scipy's
DOP853, rtol = atol = 1e-12, restarted at each control interval / arc) and the
max-norm terminal error |x(tf) - xf|_inf is reported.  Set-up time (building
the symbolic NLP and the nlpsol object) is timed separately from solve time;
both are repeated ``--repeats`` times with a fresh build each time.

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
import json
import math
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy
from scipy.integrate import solve_ivp

# --------------------------------------------------------------------------
# Problem data
# --------------------------------------------------------------------------

# True minimum time of the actual plant (paper.md, rounded); the switching-time
# refinement here converges to 7.5512339504 (gbs8 and RK4 x 1000/2000 agree).
TF_STAR = 7.551234
U_MAX = 3.0
X0 = np.array([0.0, 0.0, 0.0, 0.0])
XF = np.array([math.pi, 0.0, 0.0, 0.0])

# The paper's 13-interval bang-bang initial guess (signed durations, 7.8 s).
PAPER_GUESS = 1.95 * np.array(
    [-0.5, 1, -1, 1, -1, 1, -1, 1, -1, 1, -1, 1, -0.5]) / U_MAX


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


@dataclass
class MSProblem:
    N: int
    solver: ca.Function
    w0: np.ndarray
    lbw: np.ndarray
    ubw: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray


def build_ms(p: AcrobotParams, N: int, substeps: int, guess: str,
             expand: bool, tol: float) -> MSProblem:
    """Build the multiple-shooting NLP and its IPOPT solver object.

    w = [vec(X) (4(N+1)); U (N); tf].  The shooting defects
    X[:, k+1] - F(X[:, k], U[k], tf/N) are the only constraints; x0 and xf are
    imposed by fixing X[:, 0] and X[:, N] through the bounds.
    """
    f = casadi_ode(p)
    F = rk4_function(f, substeps)
    X = ca.MX.sym("X", 4, N + 1)
    U = ca.MX.sym("U", 1, N)
    T = ca.MX.sym("T")
    Xn = F.map(N)(X[:, :N], U, ca.repmat(T / N, 1, N))
    g = ca.vec(Xn - X[:, 1:])
    w = ca.vertcat(ca.vec(X), ca.vec(U), T)
    nlp = {"x": w, "f": T, "g": g}
    opts = {
        "expand": expand,          # MX -> SX: faster function evaluations
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.linear_solver": "mumps",
        "ipopt.tol": tol,
        "ipopt.max_iter": 3000,
    }
    solver = ca.nlpsol("ms", "ipopt", nlp, opts)

    # Bounds: |u| <= 3, 0.5 <= tf <= 30, states free except the two ends.
    inf = np.inf
    lbX = np.full((4, N + 1), -inf)
    ubX = np.full((4, N + 1), inf)
    lbX[:, 0] = ubX[:, 0] = X0
    lbX[:, N] = ubX[:, N] = XF
    lbw = np.concatenate([lbX.ravel(order="F"), np.full(N, -U_MAX), [0.5]])
    ubw = np.concatenate([ubX.ravel(order="F"), np.full(N, U_MAX), [30.0]])

    # Initial guess.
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
    w0 = np.concatenate([Xg.ravel(order="F"), u0, [tf0]])
    return MSProblem(N, solver, w0, lbw, ubw,
                     np.zeros(4 * N), np.zeros(4 * N))


def solve_ms(prob: MSProblem):
    sol = prob.solver(x0=prob.w0, lbx=prob.lbw, ubx=prob.ubw,
                      lbg=prob.lbg, ubg=prob.ubg)
    st = prob.solver.stats()
    w = np.asarray(sol["x"]).ravel()
    N = prob.N
    u = w[4 * (N + 1):4 * (N + 1) + N]
    tf = float(w[-1])
    return {"tf": tf, "u": u, "iters": int(st["iter_count"]),
            "success": bool(st["success"]), "status": st["return_status"]}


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
                    steps: int, tol: float, expand: bool) -> SwitchProblem:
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
    opts = {
        "expand": expand,
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.linear_solver": "mumps",
        "ipopt.tol": tol,
        "ipopt.constr_viol_tol": tol,
        "ipopt.max_iter": 500,
    }
    solver = ca.nlpsol("sw", "ipopt", nlp, opts)
    return SwitchProblem(np.asarray(signs), solver, np.asarray(d0))


def solve_switching(prob: SwitchProblem):
    n = len(prob.signs)
    sol = prob.solver(x0=prob.d0, lbx=np.zeros(n), ubx=np.full(n, 30.0),
                      lbg=np.zeros(4), ubg=np.zeros(4))
    st = prob.solver.stats()
    d = np.asarray(sol["x"]).ravel()
    return {"tf": float(np.sum(d)), "d": d, "iters": int(st["iter_count"]),
            "success": bool(st["success"]), "status": st["return_status"]}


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


def make_record(name, N, res, err, setup, solve, args) -> dict:
    return {
        "method": name,
        "N": N,
        "tf": res["tf"],
        "tf_minus_tf_star": res["tf"] - args.tf_star,
        "terminal_error_inf": err,
        "solve_time_s": summary(solve),
        "setup_time_s": summary(setup),
        "iters": res["iters"],
        "success": res["success"],
        "status": res["status"],
    }


def run(args) -> list[dict]:
    p = AcrobotParams()
    records = []

    # Multiple shooting at each N: fresh build + solve per repeat.
    for N in args.N:
        setup, solve, cpu = [], [], []
        for _ in range(args.repeats):
            prob, ts, _ = timed(build_ms, p, N, args.substeps, args.guess,
                                args.expand, args.ms_tol)
            res, tv, tc = timed(solve_ms, prob)
            setup.append(ts)
            solve.append(tv)
            cpu.append(tc)
        err = terminal_error(p, res["u"], np.full(N, res["tf"] / N))
        rec = make_record(f"ms-N{N}", N, res, err, setup, solve, args)
        rec["solve_cpu_s"] = summary(cpu)
        records.append(rec)

    if not args.two_step:
        return records

    # Two-step pipeline, end to end per repeat: ms-N100, arcs, switching NLP.
    st1, sv1, st2, sv2, cpu1, cpu2 = [], [], [], [], [], []
    for _ in range(args.repeats):
        prob, ts, _ = timed(build_ms, p, 100, args.substeps, args.guess,
                            args.expand, args.ms_tol)
        res1, tv, tc = timed(solve_ms, prob)
        cpu1.append(tc)
        st1.append(ts)
        t0 = time.perf_counter()
        signs, d0 = arcs_from_grid(res1["u"], res1["tf"])
        sv1.append(tv + time.perf_counter() - t0)  # arc extraction: solve side
        prob2, ts, _ = timed(build_switching, p, signs, d0, args.refine,
                             args.refine_steps, args.refine_tol, args.expand)
        res2, tv, tc = timed(solve_switching, prob2)
        cpu2.append(tc)
        st2.append(ts)
        sv2.append(tv)
    err = terminal_error(p, signs * U_MAX, res2["d"])
    integ = (f"{args.refine} x {args.refine_steps} steps/arc"
             if args.refine != "cvodes" else "cvodes")
    refine = make_record("switching-time refinement", len(signs), res2, err,
                         st2, sv2, args)
    refine["integrator"] = integ
    refine["solve_cpu_s"] = summary(cpu2)
    refine["arcs_initial"] = [float(s * t) for s, t in zip(signs, d0)]
    refine["arcs"] = [float(s * t) for s, t in zip(signs, res2["d"])]
    pipe = make_record("two-step (ms-N100 + switching-time)", len(signs),
                       res2, err, [a + b for a, b in zip(st1, st2)],
                       [a + b for a, b in zip(sv1, sv2)], args)
    pipe["iters"] = res1["iters"] + res2["iters"]
    pipe["iters_per_stage"] = [res1["iters"], res2["iters"]]
    pipe["success"] = res1["success"] and res2["success"]
    pipe["status"] = [res1["status"], res2["status"]]
    pipe["integrator"] = integ
    pipe["solve_cpu_s"] = summary([a + b for a, b in zip(cpu1, cpu2)])
    pipe["arcs"] = refine["arcs"]
    return records + [refine, pipe]


def print_table(records, args, file=sys.stdout):
    hdr = (f"{'method':<36} {'N':>4} {'tf [s]':>12} {'tf-tf* [s]':>10} "
           f"{'|ef|inf':>8} {'solve med [s]':>13} {'(min-max)':>17} "
           f"{'cpu med [s]':>11} {'setup med [s]':>13} {'iters':>6} ok")
    print(hdr, file=file)
    print("-" * len(hdr), file=file)
    for r in records:
        s, su = r["solve_time_s"], r["setup_time_s"]
        mm = f"({s['min']:.4f}-{s['max']:.4f})"
        print(f"{r['method']:<36} {r['N']:>4} {r['tf']:>12.8f} "
              f"{r['tf_minus_tf_star']:>10.2e} {r['terminal_error_inf']:>8.1e} "
              f"{s['median']:>13.4f} {mm:>17} "
              f"{r['solve_cpu_s']['median']:>11.4f} {su['median']:>13.4f} "
              f"{r['iters']:>6} {'y' if r['success'] else 'n'}", file=file)
    for r in records:
        if r["method"].startswith("switching"):
            print(f"\narcs from ms-N100 ({len(r['arcs'])}): "
                  + " ".join(f"{a:+.4f}" for a in r["arcs_initial"]), file=file)
            print("arcs refined          : "
                  + " ".join(f"{a:+.6f}" for a in r["arcs"]), file=file)
            print(f"refinement integrator : {r['integrator']}", file=file)
    print(f"\ntf* = {args.tf_star}; repeats = {args.repeats}; "
          f"guess = {args.guess}; RK4 substeps/interval = {args.substeps}; "
          f"expand = {args.expand}; |ef|inf = DOP853 re-simulation "
          f"(rtol = atol = 1e-12); load average at start "
          f"{LOADAVG_AT_START[0]:.2f}", file=file)


def main(argv=None):
    ap = argparse.ArgumentParser(
        description="CasADi + IPOPT minimum-time acrobot benchmark (issue 8).")
    ap.add_argument("--repeats", type=int, default=5,
                    help="runs per method, fresh build each run (default 5)")
    ap.add_argument("--json", action="store_true",
                    help="print a JSON document instead of the table")
    ap.add_argument("--tf-star", type=float, default=TF_STAR,
                    help=f"reference minimum time (default {TF_STAR})")
    ap.add_argument("-N", type=int, nargs="*", default=[100, 200, 400],
                    help="multiple-shooting grid sizes (default 100 200 400)")
    ap.add_argument("--substeps", type=int, default=4,
                    help="RK4 substeps per control interval (default 4)")
    ap.add_argument("--guess", choices=["paper", "linear"], default="paper",
                    help="multiple-shooting initial guess (default paper)")
    ap.add_argument("--no-expand", dest="expand", action="store_false",
                    help="evaluate the MX graphs as they are instead of "
                         "expanding them to SX (cheaper set-up, slower solve)")
    ap.add_argument("--ms-tol", type=float, default=1e-8,
                    help="IPOPT tol for multiple shooting (default 1e-8)")
    ap.add_argument("--no-two-step", dest="two_step", action="store_false",
                    help="skip the two-step pipeline")
    ap.add_argument("--refine", choices=["gbs8", "rk4", "cvodes"],
                    default="gbs8",
                    help="integrator inside the switching-time NLP "
                         "(default gbs8)")
    ap.add_argument("--refine-steps", type=int, default=None,
                    help="fixed steps per arc in the refinement "
                         "(default 32 for gbs8, 1000 for rk4)")
    ap.add_argument("--refine-tol", type=float, default=1e-12,
                    help="IPOPT tol for the refinement (default 1e-12)")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be >= 1")
    if args.refine_steps is None:
        args.refine_steps = 1000 if args.refine == "rk4" else 32

    global LOADAVG_AT_START
    LOADAVG_AT_START = os.getloadavg()
    records = run(args)
    if args.json:
        doc = {
            "benchmark": "acrobot minimum time, CasADi + IPOPT (issue 8)",
            "plant": {**vars(AcrobotParams()), "u_max": U_MAX,
                      "x0": X0.tolist(), "xf": XF.tolist()},
            "tf_star": args.tf_star,
            "settings": {k: v for k, v in vars(args).items() if k != "json"},
            "versions": {"python": platform.python_version(),
                         "casadi": ca.__version__,
                         "numpy": np.__version__,
                         "scipy": scipy.__version__},
            "resimulation": "scipy solve_ivp DOP853 rtol=atol=1e-12, "
                            "restarted at every control interval / arc; "
                            "terminal_error_inf = max|x(tf) - xf|",
            "timing": "wall clock (time.perf_counter); setup = build "
                      "symbolic NLP + nlpsol object (incl. initial guess); "
                      "solve = solver call; solve_cpu_s = process CPU time "
                      "of the solve; two-step = sum of both stages per run",
            "machine": {"cpus": os.cpu_count(),
                        "loadavg_at_start": list(LOADAVG_AT_START),
                        "loadavg_at_end": list(os.getloadavg()),
                        "platform": platform.platform()},
            "records": records,
        }
        json.dump(doc, sys.stdout, indent=2)
        print()
    else:
        print_table(records, args)
    return 0 if all(r["success"] for r in records) else 1


if __name__ == "__main__":
    sys.exit(main())
