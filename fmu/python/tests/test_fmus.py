"""The packed FMUs as files: fmpy validation, fmpy simulation, exported symbols."""

from __future__ import annotations

import csv
import math
import subprocess
import sys

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from conftest import extract_binary

FUNCTIONS = """fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate
fmi2FreeInstance fmi2SetupExperiment fmi2EnterInitializationMode fmi2ExitInitializationMode
fmi2Terminate fmi2Reset fmi2GetReal fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2SetReal
fmi2SetInteger fmi2SetBoolean fmi2SetString fmi2GetFMUstate fmi2SetFMUstate fmi2FreeFMUstate
fmi2SerializedFMUstateSize fmi2SerializeFMUstate fmi2DeSerializeFMUstate
fmi2GetDirectionalDerivative fmi2SetRealInputDerivatives fmi2GetRealOutputDerivatives
fmi2DoStep fmi2CancelStep fmi2GetStatus fmi2GetRealStatus fmi2GetIntegerStatus
fmi2GetBooleanStatus fmi2GetStringStatus""".split()

UNITS = {"rad", "rad/s", "N.m", "kg", "m", "kg.m2", "m/s2", "s"}


@pytest.mark.parametrize("which", ["acrobot_path", "learner_path"])
def test_fmpy_validate_finds_no_problem(which, request):
    path = request.getfixturevalue(which)
    assert validate_fmu(str(path)) == []
    cli = subprocess.run([sys.executable, "-m", "fmpy", "validate", str(path)], capture_output=True, text=True)
    assert cli.returncode == 0 and "No problems found" in cli.stdout, cli.stdout + cli.stderr


def test_descriptions_declare_units_experiment_and_capabilities(acrobot_path, learner_path):
    units = set()
    for path, identifier, serialize in [(acrobot_path, "Acrobot", True), (learner_path, "BangBangLearner", True)]:
        md = read_model_description(str(path))
        cs = md.coSimulation
        assert cs.modelIdentifier == identifier
        assert cs.canHandleVariableCommunicationStepSize and cs.canGetAndSetFMUstate
        assert cs.canSerializeFMUstate == serialize
        assert float(md.defaultExperiment.stopTime) > 0 and float(md.defaultExperiment.stepSize) == 0.01
        assert md.modelVariables[0].name == "time" and md.modelVariables[0].valueReference == 0
        outputs = {v.name for v in md.modelVariables if v.causality == "output"}
        assert {u.variable.name for u in md.outputs} == outputs
        assert {u.variable.name for u in md.initialUnknowns} == outputs
        units |= {v.unit for v in md.modelVariables if v.unit}
    assert units == UNITS


@pytest.mark.parametrize("which", ["acrobot_path", "learner_path"])
def test_nm_lists_every_fmi2_cosimulation_function(which, request, tmp_path):
    binary = extract_binary(request.getfixturevalue(which), tmp_path)
    out = subprocess.run(["nm", "-D", "--defined-only", str(binary)], capture_output=True, text=True, check=True).stdout
    exported = {line.split()[-1] for line in out.splitlines() if " T " in line}
    missing = [f for f in FUNCTIONS if f not in exported]
    assert not missing, missing
    assert len(FUNCTIONS) == 34


def _acrobot_rhs(p, x, u):
    """The acrobot's equations of motion (paper.md), written again here."""
    t1, t2, w1, w2 = x
    d11 = p["m1"] * p["lc1"] ** 2 + p["m2"] * (p["l1"] ** 2 + p["lc2"] ** 2 + 2 * p["l1"] * p["lc2"] * math.cos(t2)) + p["i1"] + p["i2"]
    d12 = p["m2"] * (p["lc2"] ** 2 + p["l1"] * p["lc2"] * math.cos(t2)) + p["i2"]
    d22 = p["m2"] * p["lc2"] ** 2 + p["i2"]
    h1 = -p["m2"] * p["l1"] * p["lc2"] * math.sin(t2) * (w2 * w2 + 2 * w1 * w2)
    h2 = p["m2"] * p["l1"] * p["lc2"] * math.sin(t2) * w1 * w1
    phi2 = p["m2"] * p["lc2"] * p["g"] * math.sin(t1 + t2)
    phi1 = (p["m1"] * p["lc1"] + p["m2"] * p["l1"]) * p["g"] * math.sin(t1) + phi2
    qdd = np.linalg.solve([[d11, d12], [d12, d22]], [-h1 - phi1, u - h2 - phi2])
    return np.array([w1, w2, qdd[0], qdd[1]])


def _rk4(p, x, u, t, dt=1e-3):
    x = np.array(x, float)
    for _ in range(int(round(t / dt))):
        k1 = _acrobot_rhs(p, x, u)
        k2 = _acrobot_rhs(p, x + dt / 2 * k1, u)
        k3 = _acrobot_rhs(p, x + dt / 2 * k2, u)
        k4 = _acrobot_rhs(p, x + dt * k3, u)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def test_fmpy_simulate_runs_the_plant_with_an_input_table(acrobot_path, tmp_path):
    table = tmp_path / "input.csv"
    # +2 N·m for 1 s, then -5 N·m (saturated at u_max = 3) for 0.5 s.
    table.write_text("time,u\n0,2\n1,2\n1,-5\n1.5,-5\n")
    out = tmp_path / "out.csv"
    cli = subprocess.run(
        [sys.executable, "-m", "fmpy", "simulate", str(acrobot_path), "--input-file", str(table),
         "--output-file", str(out), "--stop-time", "1.5", "--start-values", "lc2", "0.3", "m2", "1.4"],
        capture_output=True, text=True,
    )
    assert cli.returncode == 0, cli.stdout + cli.stderr
    rows = list(csv.DictReader(out.open()))
    assert float(rows[-1]["time"]) == pytest.approx(1.5)
    p = dict(m1=1.0, m2=1.4, l1=1.0, l2=1.0, lc1=0.5, lc2=0.3, i1=1 / 6, i2=0.5, g=9.81)
    x1 = _rk4(p, [0, 0, 0, 0], 2.0, 1.0)
    x2 = _rk4(p, x1, -3.0, 0.5)
    at = {round(float(r["time"]), 9): r for r in rows}
    for t, x in [(1.0, x1), (1.5, x2)]:
        got = [float(at[t][n]) for n in ("theta1", "theta2", "dtheta1", "dtheta2")]
        assert np.allclose(got, x, rtol=0, atol=1e-9), (t, got, x)


def test_fmpy_simulate_runs_the_learner_alone(learner_path, tmp_path):
    # No plant: the learner runs the paper's guess for its 7.8 s and
    # computes an update from whatever it measured (its inputs stay 0).
    res = simulate_fmu(str(learner_path), output=["u", "tf", "trial_done", "status", "n_samples"])
    assert res["time"][-1] == pytest.approx(7.8)
    assert set(np.unique(res["u"][:-1])) == {-3.0, 3.0}
    assert res["trial_done"][-1] and not res["trial_done"][0]
    assert res["n_samples"][-1] == 781  # t = 0, 0.01, ..., 7.79 and tf
    out = tmp_path / "learner.csv"
    cli = subprocess.run(
        [sys.executable, "-m", "fmpy", "simulate", str(learner_path), "--output-file", str(out),
         "--output-interval", "0.005"],
        capture_output=True, text=True,
    )
    assert cli.returncode == 0, cli.stdout + cli.stderr
    assert out.stat().st_size > 0
