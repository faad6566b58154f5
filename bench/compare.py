"""mintime against CasADi + IPOPT on the same acrobot problem, one table.

Runs mintime's benchmark example (`host/examples/bench.rs`, JSON) and the
CasADi script (`casadi_acrobot.py`) in the same process run, re-simulates
mintime's schedules with the same independent integrator as CasADi's
answers (scipy DOP853, rtol = atol = 1e-12), and prints one table with the
ratio of every method's solve time to mintime's default strategy, then
mintime's scaling figures. Medians over `--repeats` runs, with min–max.
"""
import argparse
import json
import os
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import casadi_acrobot as ca_bench  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
U_MAX = 3.0


def run_mintime(repeats: int) -> dict:
    out = subprocess.run(
        ["cargo", "run", "--release", "-q", "-p", "mintime-host", "--example", "bench",
         "--", "--repeats", str(repeats)],
        cwd=ROOT, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def resimulated_error(signed) -> float:
    p = ca_bench.AcrobotParams()
    u = [U_MAX if d > 0 else -U_MAX for d in signed]
    return ca_bench.terminal_error(p, u, [abs(d) for d in signed])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    mt = run_mintime(args.repeats)
    ca = ca_bench.run(build_args(args.repeats))
    # tf*: the tightest mintime solve (rtol 1e-12), which agrees with
    # CasADi's switching-time refinement to about 1e-10 s.
    tf_star = mt["methods"][1]["tf"]
    rows = []
    for m in mt["methods"]:
        rows.append({
            "method": m["method"], "tf": m["tf"], "tf_minus_tf_star": m["tf"] - tf_star,
            "terminal_error": resimulated_error(m["intervals"]),
            "solve_s": m["solve_s"], "setup_s": m["setup_s"],
            "iterations": m["iterations"],
        })
    for r in ca:
        rows.append({
            "method": "casadi " + r["method"], "tf": r["tf"], "tf_minus_tf_star": r["tf"] - tf_star,
            "terminal_error": r["terminal_error_inf"], "solve_s": r["solve_time_s"],
            "setup_s": r["setup_time_s"], "iterations": r["iters"],
        })
    base = rows[0]["solve_s"]["median"]
    for r in rows:
        r["ratio_to_mintime"] = r["solve_s"]["median"] / base
    # Cold-start pipelines only: the refinement stage alone starts from the
    # N = 100 solution's arcs, so it is a stage of the two-step pipeline.
    reached = [r for r in rows[3:] if abs(r["tf_minus_tf_star"]) <= 1e-6 and r["terminal_error"] <= 1e-9
               and "refinement" not in r["method"]]
    best_peer = min(reached, key=lambda r: r["solve_s"]["median"]) if reached else None
    goal = [r for r in rows[:3] if abs(r["tf_minus_tf_star"]) <= 1e-6 and r["terminal_error"] <= 1e-9]
    fastest = min(goal, key=lambda r: r["solve_s"]["median"]) if goal else None
    summary = {
        "tf_star": tf_star,
        "mintime_fastest_reaching_goal": fastest and fastest["method"],
        "best_peer_reaching_tf_star": best_peer and best_peer["method"],
        "speedup_vs_best_peer": best_peer and fastest and best_peer["solve_s"]["median"] / fastest["solve_s"]["median"],
        "loadavg": list(os.getloadavg()),
    }
    if args.json:
        json.dump({"rows": rows, "summary": summary, "mintime": mt}, sys.stdout, indent=2)
        print()
        return 0
    print(f"acrobot minimum time, actual plant (m1 = m2 = 1.4), cold start from the paper's 13-interval guess;"
          f" medians of {args.repeats} runs [min–max]; terminal error = DOP853 re-simulation (1e-12)")
    print(f"tf* = {tf_star:.10f} s (mintime default); load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores\n")
    head = f"{'method':<44} {'tf (s)':>13} {'tf − tf*':>10} {'|e|∞':>9} {'solve (s)':>24} {'set-up (s)':>10} {'ratio':>7}"
    print(head)
    print("-" * len(head))
    for r in rows:
        s = r["solve_s"]
        print(f"{r['method']:<44} {r['tf']:>13.10f} {r['tf_minus_tf_star']:>10.2e} {r['terminal_error']:>9.1e} "
              f"{s['median']:>9.4f} [{s['min']:.4f}–{s['max']:.4f}] {r['setup_s']['median']:>10.4f} {r['ratio_to_mintime']:>7.1f}")
    if best_peer and fastest:
        print(f"\ngoal (|tf − tf*| ≤ 1e-6 s, re-simulated |e|∞ ≤ 1e-9): fastest mintime: {fastest['method']}; "
              f"best CasADi: {best_peer['method']}; ratio of their solve times (medians): "
              f"{summary['speedup_vs_best_peer']:.2f}")
    else:
        print(f"\ngoal reached by mintime: {bool(fastest)}; by CasADi: {bool(best_peer)}")
    print("\nmintime scaling: integrator tolerance (default strategy)")
    for t in mt["tolerance"]:
        print(f"  rtol = atol = {t['tol']:.0e}: tf {t['tf']:.10f}, {t['iterations']} iterations, "
              f"{t['passes']} passes, solve {t['solve_s']['median']:.4f} s")
    print("mintime scaling: number of intervals (weaker motor, u_max)")
    for t in mt["intervals"]:
        if "error" in t:
            print(f"  u_max = {t['u_max']}: {t['error']}")
        else:
            print(f"  u_max = {t['u_max']}: {t['intervals']} intervals (from {t['initial_intervals']}), tf {t['tf']:.6f}, "
                  f"{t['status']}, {t['iterations']} iterations, {t['passes']} passes, solve {t['solve_s']['median']:.4f} s")
    print("one learning trial (simulated plant at 100 Hz, then the update)")
    for t in mt["learning_trial"]:
        print(f"  {t['learner']}: plant run {t['plant_run_s']['median'] * 1e3:.2f} ms, update {t['update_s']['median'] * 1e3:.2f} ms")
    return 0


def build_args(repeats: int):
    ns = argparse.Namespace(
        repeats=repeats, json=True, tf_star=ca_bench.TF_STAR, N=[100, 200, 400], substeps=4,
        guess="paper", expand=True, ms_tol=1e-8, two_step=True, refine="gbs8", refine_steps=32,
        refine_tol=1e-12)
    return ns


if __name__ == "__main__":
    sys.exit(main())
