"""mintime against CasADi (IPOPT, fatrop, with and without JIT) on the same
acrobot problem, one table (issues 8 and 13).

Runs mintime's benchmark example (`host/examples/bench.rs`, JSON) and the
CasADi script (`casadi_acrobot.py`) in the same run, re-simulates mintime's
schedules with the same independent integrator as CasADi's answers (scipy
DOP853, rtol = atol = 1e-12), and prints one table (or, with --json, one JSON
object) with every row's tf error against tf*, re-simulated terminal error,
solve and set-up times (medians over --repeats runs, with min-max), and the
goal ratio:

  goal_ratio = solve_s of the fastest CasADi pipeline that reaches the goal
             / solve_s of the fastest mintime configuration that does,

where reaching the goal means, from the cold guess (the paper's 13-interval
schedule), |tf - tf*| <= 1e-6 s and re-simulated max|x(tf) - xf| <= 1e-9.
tf* is CasADi's switching-time refinement at IPOPT tol 1e-12 from this run
(independent of mintime; about 7.5512339504 s).

Options not listed here are passed on to casadi_acrobot.py (e.g. --jit off,
--solvers fatrop, --jit-rebuild, --no-expand).
"""
import argparse
import json
import os
import platform
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import casadi_acrobot as ca_bench  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
U_MAX = ca_bench.U_MAX
GOAL_DEFINITION = (
    "a row reaches the goal when it starts from the cold guess (the paper's "
    "13-interval schedule; stage-only rows such as the switching-time "
    "refinement alone do not count) and its answer has |tf - tf*| <= "
    f"{ca_bench.GOAL_TF_TOL:g} s and re-simulated max|x(tf) - xf| <= "
    f"{ca_bench.GOAL_TERMINAL_TOL:g}; goal_ratio = median solve_s of the "
    "fastest CasADi row that reaches it / median solve_s of the fastest "
    "mintime row that reaches it")


def run_mintime(repeats: int) -> dict:
    out = subprocess.run(
        ["cargo", "run", "--release", "-q", "-p", "mintime-host", "--example",
         "bench", "--", "--repeats", str(repeats)],
        cwd=ROOT, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def resimulated_error(signed) -> float:
    p = ca_bench.AcrobotParams()
    u = [U_MAX if d > 0 else -U_MAX for d in signed]
    return ca_bench.terminal_error(p, u, [abs(d) for d in signed])


def stats(s):
    """{median, min, max, samples} from either side's timing summary."""
    if s is None:
        return None
    return {"median": s["median"], "min": s["min"], "max": s["max"],
            "samples": s.get("samples", s.get("all"))}


def mintime_rows(mt: dict) -> list[dict]:
    rows = []
    for m in mt.get("methods", []):
        status = m.get("status")
        rows.append({
            "method": m["method"], "side": "mintime", "cold_start": True,
            "tf": m["tf"], "tf_error": None,
            "terminal_error": resimulated_error(m["intervals"]),
            "solve_s": m["solve_s"]["median"],
            "setup_s": m["setup_s"]["median"],
            "solve_s_stats": stats(m["solve_s"]),
            "setup_s_stats": stats(m["setup_s"]),
            "iterations": m.get("iterations"),
            "trajectory_passes": m.get("trajectory_passes"),
            "status": status,
            "success": status == "converged" if status is not None else None,
            "terminal_error_self": m.get("terminal_error_self"),
            "intervals": m["intervals"],
            "error": None,
        })
    return rows


CASADI_EXTRAS = ("N", "solver", "jit", "expand", "builds", "iters_per_stage",
                 "stage_solve_s", "stage_of", "setup_note", "integrator",
                 "tol", "fatrop_structure", "arcs", "arcs_initial")


def casadi_rows(records: list[dict]) -> list[dict]:
    rows = []
    for r in records:
        ok = r["error"] is None
        row = {
            "method": "casadi " + r["method"], "side": "casadi",
            "cold_start": r["cold_start"], "tf": r["tf"], "tf_error": None,
            "terminal_error": r["terminal_error_inf"],
            "solve_s": r["solve_time_s"]["median"] if ok else None,
            "setup_s": r["setup_time_s"]["median"] if ok else None,
            "solve_s_stats": stats(r["solve_time_s"]),
            "setup_s_stats": stats(r["setup_time_s"]),
            "solve_cpu_s": r["solve_cpu_s"]["median"] if ok else None,
            "iterations": r["iters"], "status": r["status"],
            "success": r["success"], "error": r["error"],
        }
        row.update({k: r[k] for k in CASADI_EXTRAS if k in r})
        rows.append(row)
    return rows


def reaches_goal(r: dict) -> bool:
    return (r["cold_start"] and r["tf"] is not None
            and r["solve_s"] is not None
            and abs(r["tf_error"]) <= ca_bench.GOAL_TF_TOL
            and r["terminal_error"] is not None
            and r["terminal_error"] <= ca_bench.GOAL_TERMINAL_TOL)


def goal(rows: list[dict], mintime_error: str | None) -> dict:
    mt = [r for r in rows if r["side"] == "mintime" and reaches_goal(r)]
    ca = [r for r in rows if r["side"] == "casadi" and reaches_goal(r)]
    best_mt = min(mt, key=lambda r: r["solve_s"]) if mt else None
    best_ca = min(ca, key=lambda r: r["solve_s"]) if ca else None
    why = None
    if best_mt is None:
        why = ("no mintime row reaches the goal"
               + (f" (mintime did not run: {mintime_error})"
                  if mintime_error else ""))
    if best_ca is None:
        why = (why + "; " if why else "") + "no CasADi row reaches the goal"
    return {
        "goal_ratio": (best_ca["solve_s"] / best_mt["solve_s"]
                       if best_mt and best_ca else None),
        "goal_ratio_note": why,
        "goal": {
            "definition": GOAL_DEFINITION,
            "tf_tol_s": ca_bench.GOAL_TF_TOL,
            "terminal_error_tol": ca_bench.GOAL_TERMINAL_TOL,
            "mintime_fastest": best_mt and best_mt["method"],
            "mintime_solve_s": best_mt and best_mt["solve_s"],
            "casadi_fastest": best_ca and best_ca["method"],
            "casadi_solve_s": best_ca and best_ca["solve_s"],
            "mintime_reaching": [r["method"] for r in mt],
            "casadi_reaching": [r["method"] for r in ca],
        },
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter,
        allow_abbrev=False)
    ap.add_argument("--repeats", type=int, default=5,
                    help="runs per method on both sides (default 5)")
    ap.add_argument("--json", action="store_true",
                    help="print one JSON object instead of the table")
    ap.add_argument("--n400", action="store_true",
                    help="add the N = 400 multiple-shooting rows (slow)")
    args, rest = ap.parse_known_args(argv)
    ca_argv = ["--repeats", str(args.repeats)] + rest
    if args.n400:
        ca_argv += ["-N", "100", "200", "400"]
    ca_args = ca_bench.parse_args(ca_argv)

    t_start = time.perf_counter()
    load_start = os.getloadavg()
    ca_bench.LOADAVG_AT_START = load_start
    mintime_error = None
    try:
        mt = run_mintime(args.repeats)
    except (subprocess.CalledProcessError, OSError, ValueError) as exc:
        detail = getattr(exc, "stderr", None) or str(exc)
        mintime_error = f"{type(exc).__name__}: {detail.strip()[-600:]}"
        mt = {}
    records = ca_bench.run(ca_args)
    ref = ca_bench.reference(records, ca_args)
    tf_star = ref["tf_star"]
    ca_bench.apply_reference(records, tf_star)

    rows = mintime_rows(mt) + casadi_rows(records)
    for r in rows:
        if r["tf"] is not None:
            r["tf_error"] = r["tf"] - tf_star
    g = goal(rows, mintime_error)
    base = g["goal"]["mintime_solve_s"]
    for r in rows:
        r["ratio_to_mintime"] = (r["solve_s"] / base
                                 if base and r["solve_s"] is not None
                                 else None)
    load_end = os.getloadavg()

    if args.json:
        doc = {
            "benchmark": "acrobot minimum time, mintime vs CasADi + IPOPT / "
                         "fatrop, with and without JIT (issues 8 and 13)",
            "repeats": args.repeats,
            "tf_star": tf_star,
            "tf_star_source": ref["source"],
            "tf_star_reference": ref,
            "goal_ratio": g["goal_ratio"],
            "goal_ratio_note": g["goal_ratio_note"],
            "goal": g["goal"],
            "rows": rows,
            "row_fields": {
                "tf_error": "tf - tf* [s]",
                "terminal_error": "max|x(tf) - xf|, re-simulated (DOP853, "
                                  "rtol = atol = 1e-12)",
                "solve_s": "median wall seconds of the solve "
                           "(solve_s_stats: median, min, max, samples)",
                "setup_s": "median wall seconds of the set-up (CasADi: "
                           "symbolic NLP + nlpsol object, incl. the JIT "
                           "compilation)",
                "cold_start": "the row produces the answer from the cold "
                              "guess (false: a stage that starts from "
                              "another row's answer)",
                "ratio_to_mintime": "solve_s / solve_s of the fastest "
                                    "mintime row that reaches the goal",
            },
            "fatrop_vs_ipopt": ca_bench.solver_agreement(records),
            "mintime_error": mintime_error,
            "mintime_scaling": {k: v for k, v in mt.items()
                                if k not in ("methods",)},
            "casadi": {"settings": ca_bench.settings(ca_args),
                       "jit": ca_args.jit_obj.describe(),
                       "versions": ca_bench.versions(),
                       "timing": ca_bench.TIMING_NOTE},
            "machine": {"cpus": os.cpu_count(),
                        "loadavg_at_start": list(load_start),
                        "loadavg_at_end": list(load_end),
                        "platform": platform.platform()},
            "wall_time_s": time.perf_counter() - t_start,
        }
        json.dump(doc, sys.stdout, indent=2)
        print()
        return 0
    print_table(rows, g, ref, mt, mintime_error, args, load_start, load_end,
                time.perf_counter() - t_start,
                ca_bench.solver_agreement(records))
    return 0


def fmt(x, spec, width):
    if x is None:
        return f"{'-':>{width}}"
    if spec == ".4f" and 0 < abs(x) < 1e-3:
        spec = ".1e"  # mintime's set-up is microseconds
    return f"{x:>{width}{spec}}"


def print_table(rows, g, ref, mt, mintime_error, args, load_start, load_end,
                wall, agreement):
    print("acrobot minimum time, actual plant (m1 = m2 = 1.4), cold start "
          "from the paper's 13-interval guess; medians of "
          f"{args.repeats} runs [min–max]; terminal error = DOP853 "
          "re-simulation (1e-12)")
    print(f"tf* = {ref['tf_star']:.10f} s ({ref['source']})")
    c = ref.get("tf_star_check", {})
    if "difference" in c:
        print(f"tf* check: {c['integrator']}: difference {c['difference']:.1e} s")
    print(f"load average {load_start[0]:.2f} at start, {load_end[0]:.2f} at "
          f"end, on {os.cpu_count()} cores; run time {wall:.0f} s\n")
    w = max(len(r["method"]) for r in rows) if rows else 40
    head = (f"{'method':<{w}} {'tf (s)':>13} {'tf − tf*':>10} {'|e|∞':>8} "
            f"{'solve (s)':>26} {'set-up (s)':>10} {'ratio':>7} goal")
    print(head)
    print("-" * len(head))
    for r in rows:
        if r["error"] is not None:
            print(f"{r['method']:<{w}} FAILED: {r['error'][-160:]}")
            continue
        s = r["solve_s_stats"]
        span = f"{s['median']:.4f} [{s['min']:.4f}–{s['max']:.4f}]"
        mark = "yes" if reaches_goal(r) else ("stage" if not r["cold_start"]
                                              else "no")
        if r.get("success") is False:
            mark += f" (status {r['status']})"
        print(f"{r['method']:<{w}} {r['tf']:>13.10f} {r['tf_error']:>10.2e} "
              f"{fmt(r['terminal_error'], '.1e', 8)} {span:>26} "
              f"{fmt(r['setup_s'], '.4f', 10)} "
              f"{fmt(r['ratio_to_mintime'], '.1f', 7)} {mark}")
    gg = g["goal"]
    print(f"\ngoal: |tf − tf*| ≤ {gg['tf_tol_s']:g} s and re-simulated |e|∞ ≤ "
          f"{gg['terminal_error_tol']:g}, from the cold guess")
    if g["goal_ratio"] is not None:
        print(f"goal_ratio = {g['goal_ratio']:.2f}  (fastest CasADi: "
              f"{gg['casadi_fastest']}, {gg['casadi_solve_s']:.4f} s; fastest "
              f"mintime: {gg['mintime_fastest']}, {gg['mintime_solve_s']:.4f} s)")
    else:
        print(f"goal_ratio = null: {g['goal_ratio_note']}")
    for a in agreement:
        print(f"fatrop vs IPOPT, ms-N{a['N']}{' jit' if a['jit'] else ''}: "
              f"tf difference {a['difference']:.1e} s")
    if mintime_error:
        print(f"\nmintime did not run: {mintime_error}")
        return
    print("\nmintime scaling: integrator tolerance (default strategy)")
    for t in mt.get("tolerance", []):
        print(f"  rtol = atol = {t['tol']:.0e}: tf {t['tf']:.10f}, "
              f"{t['iterations']} iterations, {t['passes']} passes, "
              f"solve {t['solve_s']['median']:.4f} s")
    print("mintime scaling: number of intervals (weaker motor, u_max)")
    for t in mt.get("intervals", []):
        if "error" in t:
            print(f"  u_max = {t['u_max']}: {t['error']}")
        else:
            print(f"  u_max = {t['u_max']}: {t['intervals']} intervals (from "
                  f"{t['initial_intervals']}), tf {t['tf']:.6f}, "
                  f"{t['status']}, {t['iterations']} iterations, "
                  f"{t['passes']} passes, solve {t['solve_s']['median']:.4f} s")
    print("one learning trial (simulated plant at 100 Hz, then the update)")
    for t in mt.get("learning_trial", []):
        print(f"  {t['learner']}: plant run "
              f"{t['plant_run_s']['median'] * 1e3:.2f} ms, update "
              f"{t['update_s']['median'] * 1e3:.2f} ms")


if __name__ == "__main__":
    sys.exit(main())
