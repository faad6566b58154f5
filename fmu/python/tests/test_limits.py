"""Bounded work at the learner's boundary (issue 14), through the packed
binary: parameters that would need more than 4096 samples per trial are
refused by fmi2ExitInitializationMode in well under a second, with the limit
in the log; an absurd measurement gets status -2 (implausible) and a logged
reason instead of an update; an update that could not be run gets -1.

Each case runs in a child Python process with a timeout and 4 GiB of
address space, so that a hang or an abort (the old learner's 8 GiB
allocation) fails that case only."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent

CHILD = r"""
import json, resource, sys, time
# A regression must not take the machine's memory: 4 GiB of address space,
# then an allocation fails (the old learner asked for 4 and 8 GiB).
resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))
sys.path.insert(0, sys.argv[1])
import learn
from fmpy.fmi1 import FMICallException
learn.echo_log(False)
path, case = sys.argv[2], json.loads(sys.argv[3])
fmu = learn.Fmu(path)
s = fmu.slave("limits")
out = {}

def init(reals, integers):
    s.setupExperiment(startTime=0.0)
    if reals:
        s.setReal(fmu.vrs(*reals), list(reals.values()))
    if integers:
        s.setInteger(fmu.vrs(*integers), list(integers.values()))
    s.enterInitializationMode()
    t = time.perf_counter()
    try:
        s.exitInitializationMode()
        ok = True
    except FMICallException:
        ok = False
    return ok, time.perf_counter() - t

def trial(terminal):
    # The learner alone: the plant barely moved from x0 = 0 (a frozen
    # sensor would be refused as one), then x(tf) = terminal.
    tf = s.getReal(fmu.vrs("tf"))[0]
    t = 0.0
    while True:
        s.setReal(fmu.vrs(*learn.STATES), terminal if t >= tf else [0.0, 0.0, 0.0, 1e-9 * t])
        if s.getBoolean(fmu.vrs("trial_done"))[0]:
            break
        ns, nsw = s.getReal(fmu.vrs("next_sample_time", "next_switch_time"))
        s.doStep(t, min(ns, nsw) - t)
        t = min(ns, nsw)
    names = [f"next_schedule[{i}]" for i in range(learn.CAPACITY)]
    return {
        "tf": tf,
        "next_tf": s.getReal(fmu.vrs("next_tf"))[0],
        "status": s.getInteger(fmu.vrs("status"))[0],
        "next_schedule": s.getReal(fmu.vrs(*names)),
        "next": s.getInteger(fmu.vrs("next_n_intervals", "next_trial")),
    }

out["ok"], out["seconds"] = init(case.get("reals", {}), case.get("integers", {}))
if out["ok"] and "terminal" in case:
    out["trial"] = trial(case["terminal"])
    s.terminate()
    s.reset()
    # Carry the outputs into the next trial, as a master does.
    r = out["trial"]
    carried = {f"schedule[{i}]": v for i, v in enumerate(r["next_schedule"])}
    carried["sample_period"] = case.get("reals", {}).get("sample_period", 0.01)
    out["carried_ok"], out["carried_seconds"] = init(carried, {"n_intervals": r["next"][0], "trial": r["next"][1]})
out["log"] = [(st, m) for (i, st, _c, m) in learn.LOG if i == "limits"]
out["peak_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print("@" + json.dumps(out))
"""

GUESS_TF = 1.95 * (0.5 + 11 + 0.5) / 3  # the paper's initial guess, 7.8 s


def isolated(learner_path, case: dict) -> dict:
    try:
        run = subprocess.run(
            [sys.executable, "-c", CHILD, str(HERE.parent), str(learner_path), json.dumps(case)],
            capture_output=True,
            text=True,
            timeout=60,
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"{case}: no answer after 60 s (a hang)")
    assert run.returncode == 0, f"{case}: the child failed ({run.returncode}): {run.stderr[-2000:]}"
    line = next(line for line in run.stdout.splitlines() if line.startswith("@"))
    out = json.loads(line[1:])
    # Python, fmpy and numpy take about 60 MiB; the old learner 2.4 GiB.
    assert out["peak_mib"] < 400, out["peak_mib"]
    return out


@pytest.mark.parametrize(
    "reals, reason",
    [
        ({"sample_period": 1e-7}, "every 1e-7 s needs about 78000002 samples"),
        ({"sample_period": 1e-8}, "every 1e-8 s needs about 780000002 samples"),
        ({"sample_period": 5e-324}, "every 5e-324 s needs about inf samples"),
        ({"schedule[0]": -1e9}, "sampled every 0.01 s needs about 1.000e11 samples"),
        ({"schedule[0]": 3e298}, "tf = 3e298 s"),
        ({"sample_period": GUESS_TF / 4095.5}, "needs 4097 samples"),
    ],
)
def test_too_many_samples_are_refused_fast_with_the_limit_logged(learner_path, reals, reason):
    out = isolated(learner_path, {"reals": reals})
    assert not out["ok"]
    assert out["seconds"] < 0.1, out["seconds"]
    errors = [m for (st, m) in out["log"] if st == 3]
    assert any(m.startswith("fmi2ExitInitializationMode: ") and reason in m and "at most 4096" in m
               for m in errors), errors


def test_exactly_4096_samples_run(learner_path):
    out = isolated(learner_path, {"reals": {"sample_period": GUESS_TF / 4095}, "terminal": [0.0, 0.0, 0.0, 0.0]})
    assert out["ok"] and out["trial"]["status"] == 1, out


def test_an_absurd_measurement_is_implausible_and_the_trial_can_run_again(learner_path):
    out = isolated(learner_path, {"terminal": [1e300, 0.0, 0.0, 0.0]})
    assert out["ok"]
    r = out["trial"]
    assert r["status"] == -2, r
    assert r["next_tf"] == r["tf"] and r["next"] == [13, 0]  # this trial's own state
    warnings = [m for (st, m) in out["log"] if st == 1]
    assert any("theta1 = 1e300 rad at t = 7.8" in m and "implausible" in m and "status = -2" in m
               for m in warnings), warnings
    # Carried into the next trial (the old learner hung here on tf = 3e298).
    assert out["carried_ok"] and out["carried_seconds"] < 0.1


def test_an_update_that_cannot_be_run_fails_with_the_limit_logged(learner_path):
    # A plausible x(tf) for which the paper learner lengthens the schedule
    # to 7.86 s, beyond 4096 samples at this period.
    out = isolated(learner_path, {"reals": {"sample_period": GUESS_TF / 4095}, "terminal": [0.0, 0.0, -100.0, 0.0]})
    r = out["trial"]
    assert r["status"] == -1 and r["next_tf"] == r["tf"], r
    warnings = [m for (st, m) in out["log"] if st == 1]
    assert any("the updated schedule cannot be run" in m and "at most 4096" in m for m in warnings), warnings
    assert out["carried_ok"]
