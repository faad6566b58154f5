"""Bad input to the FMI 3.0 functions of the packed binaries: calls out of
state, NULL arrays and outputs, wrong array lengths, wrong types and value
references, non-finite values, wrong tokens, corrupt FMU states. Each is
refused with ``fmi3Error`` (or a NULL instance) and a logged reason, and
leaves the instance usable where FMI says it stays usable.

Every case runs in a child Python process (raw ctypes calls into the
binary, so that NULL pointers and wrong lengths reach it), with a timeout:
a crash or a hang fails that case only."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import fmu_dir

HERE = Path(__file__).resolve().parent

CHILD = r"""
import json, sys
sys.path.insert(0, sys.argv[1])
import ctypes as C
import learn
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import fmi3ValueReference, fmi3Float64, fmi3Int32, fmi3UInt64, fmi3Boolean
learn.echo_log(False)
L, P, L2 = learn.Fmu(sys.argv[2]), learn.Fmu(sys.argv[3]), learn.Fmu(sys.argv[4])
case = sys.argv[5]
out = {"status": None, "null": None, "after": None}

def raw(sl, name, *args):
    return sl.s._functions[name](sl.s.component, *args)

def vrs(f, *names):
    return (fmi3ValueReference * len(names))(*[f.vr[n] for n in names])

def f64(*values):
    return (fmi3Float64 * len(values))(*values)

def init(sl):
    sl.s.enterInitializationMode(startTime=0.0)
    sl.s.exitInitializationMode()

def status(call):
    try:
        call()
        return 0
    except FMICallException as e:
        return e.status

def instantiate(fmu, name=b"bad", token=b"ours", n_required=0, kind="fmi3InstantiateCoSimulation"):
    f = L.slave("probe").s  # any loaded binary of this FMU kind
    fn = f._functions[kind]
    token = fmu.md.guid.encode() if token == b"ours" else token
    if kind == "fmi3InstantiateCoSimulation":
        req = (fmi3ValueReference * 1)(1)
        c = fn(name, token, None, False, False, False, False, req if n_required else None, n_required, None,
               learn.LOGGER3, C.cast(None, type(f.intermediateUpdate)))
    else:
        c = fn(name, token, None, False, False, None, learn.LOGGER3)
    return c

def step(sl, t, h, null=False):
    flags = [fmi3Boolean() for _ in range(3)]
    last = fmi3Float64()
    if null:
        return raw(sl, "fmi3DoStep", t, h, False, None, None, None, None)
    return raw(sl, "fmi3DoStep", t, h, False, *(C.byref(x) for x in flags), C.byref(last))

l = L.slave("bad")
p = P.slave("bad")
buf = f64(*([0.0] * 64))

if case == "null valueReferences":
    init(l)
    out["status"] = raw(l, "fmi3GetFloat64", None, 1, buf, 1)
    out["after"] = l.get_real(L.vrs("tf"))[0] > 0
elif case == "null values":
    init(l)
    out["status"] = raw(l, "fmi3GetFloat64", vrs(L, "tf"), 1, None, 1)
    out["after"] = l.get_real(L.vrs("tf"))[0] > 0
elif case == "array too short for get":
    init(l)
    out["status"] = raw(l, "fmi3GetFloat64", vrs(L, "schedule"), 1, buf, 31)
    out["after"] = len(l.s.getFloat64(L.vrs("schedule"), 32)) == 32
elif case == "array too long for set":
    out["status"] = raw(l, "fmi3SetFloat64", vrs(L, "schedule"), 1, f64(*([1.0] * 33)), 33)
    init(l)
    # Nothing was set: the guess's 13 intervals, then zeros.
    s = l.s.getFloat64(L.vrs("schedule"), 32)
    out["after"] = s[13:] == [0.0] * 19 and all(v != 0 for v in s[:13])
elif case == "non-finite interval":
    s = [float("nan")] + [0.0] * 31
    l.s.setFloat64(L.vrs("schedule"), s)
    l.s.setInt32(L.vrs("n_intervals"), [1])
    l.s.enterInitializationMode(startTime=0.0)
    out["status"] = raw(l, "fmi3ExitInitializationMode")
    # The error state: no step; reset recovers.
    out["after"] = step(l, 0.0, 0.01) == 3 and status(l.s.reset) == 0 and status(lambda: init(l)) == 0
elif case == "non-finite plant parameter":
    p.s.setFloat64(P.vrs("m1"), [float("inf")])
    p.s.enterInitializationMode(startTime=0.0)
    out["status"] = raw(p, "fmi3ExitInitializationMode")
    out["after"] = status(p.s.reset) == 0 and status(lambda: init(p)) == 0
elif case == "non-finite start time":
    out["status"] = raw(p, "fmi3EnterInitializationMode", False, 0.0, float("nan"), False, 0.0)
    out["after"] = status(lambda: init(p)) == 0
elif case == "wrong token":
    out["null"] = not instantiate(L, token=b"{00000000-0000-0000-0000-000000000000}")
elif case == "FMI 2.0 GUID as token":
    out["null"] = not instantiate(L, token=L2.md.guid.encode())
elif case == "NULL name":
    out["null"] = not instantiate(L, name=None)
elif case == "NULL token":
    out["null"] = not instantiate(L, token=None)
elif case == "required intermediate variables":
    out["null"] = not instantiate(L, n_required=1)
elif case == "model exchange":
    out["null"] = not instantiate(L, kind="fmi3InstantiateModelExchange")
elif case == "step before initialization":
    out["status"] = step(l, 0.0, 0.01)
    out["after"] = status(lambda: init(l)) == 0 and step(l, 0.0, 0.01) == 0
elif case == "step with NULL outputs":
    init(p)
    out["status"] = step(p, 0.0, 0.01, null=True)
    out["after"] = step(p, 0.0, 0.01) == 0
elif case == "step size NaN":
    init(p)
    out["status"] = step(p, 0.0, float("nan"))
    out["after"] = step(p, 0.0, 0.01) == 0
elif case == "step size negative":
    init(p)
    out["status"] = step(p, 0.0, -0.01)
    out["after"] = step(p, 0.0, 0.01) == 0
elif case == "step from the wrong time":
    init(p)
    out["status"] = step(p, 0.5, 0.01)
    out["after"] = step(p, 0.0, 0.01) == 0
elif case == "event mode not used":
    init(l)
    out["status"] = raw(l, "fmi3EnterEventMode")
    out["after"] = step(l, 0.0, 0.01) == 0
elif case == "update discrete states in step mode":
    init(l)
    b = [fmi3Boolean() for _ in range(5)]
    t = fmi3Float64()
    out["status"] = raw(l, "fmi3UpdateDiscreteStates", *(C.byref(x) for x in b), C.byref(t))
    out["after"] = step(l, 0.0, 0.01) == 0
elif case == "structural parameter outside configuration mode":
    out["status"] = raw(l, "fmi3SetUInt64", vrs(L, "schedule_capacity"), 1, (fmi3UInt64 * 1)(16), 1)
    init(l)
    out["after"] = len(l.s.getFloat64(L.vrs("schedule"), 32)) == 32
elif case in ("structural parameter 0", "structural parameter 33", "structural parameter 2**40"):
    value = eval(case.split()[-1])
    l.s.enterConfigurationMode()
    out["status"] = raw(l, "fmi3SetUInt64", vrs(L, "schedule_capacity"), 1, (fmi3UInt64 * 1)(value), 1)
    l.s.exitConfigurationMode()
    init(l)
    out["after"] = len(l.s.getFloat64(L.vrs("schedule"), 32)) == 32
elif case == "configuration mode after initialization":
    init(l)
    out["status"] = raw(l, "fmi3EnterConfigurationMode")
    out["after"] = step(l, 0.0, 0.01) == 0
elif case == "a parameter in configuration mode":
    l.s.enterConfigurationMode()
    out["status"] = raw(l, "fmi3SetFloat64", vrs(L, "sample_period"), 1, f64(0.02), 1)
    out["after"] = status(l.s.exitConfigurationMode) == 0 and status(lambda: init(l)) == 0
elif case == "wrong type":
    init(l)
    out["status"] = raw(l, "fmi3GetInt32", vrs(L, "tf"), 1, (fmi3Int32 * 1)(), 1)
    out["after"] = l.get_real(L.vrs("tf"))[0] > 0
elif case == "unknown value reference":
    init(l)
    out["status"] = raw(l, "fmi3GetFloat64", (fmi3ValueReference * 1)(99999), 1, buf, 1)
    out["after"] = l.get_real(L.vrs("tf"))[0] > 0
elif case == "a 2.0 element reference":
    init(l)
    out["status"] = raw(l, "fmi3GetFloat64", (fmi3ValueReference * 1)(L.vr["schedule"] + 1), 1, buf, 1)
    out["after"] = l.get_real(L.vrs("tf"))[0] > 0
elif case == "set an output":
    init(l)
    out["status"] = raw(l, "fmi3SetFloat64", vrs(L, "tf"), 1, f64(1.0), 1)
    out["after"] = l.get_real(L.vrs("tf"))[0] > 1.0
elif case == "set a parameter after initialization":
    init(l)
    out["status"] = raw(l, "fmi3SetFloat64", vrs(L, "sample_period"), 1, f64(0.02), 1)
    out["after"] = step(l, 0.0, 0.01) == 0
elif case == "get a clock":
    init(l)
    out["status"] = raw(l, "fmi3GetClock", vrs(L, "tf"), 1, (fmi3Boolean * 1)())
    out["after"] = l.get_real(L.vrs("tf"))[0] > 0
elif case == "corrupt FMU state":
    init(l)
    data = (C.c_uint8 * 3)(1, 2, 3)
    state = C.c_void_p()
    out["status"] = raw(l, "fmi3DeserializeFMUState", data, 3, C.byref(state))
    out["after"] = not state.value and step(l, 0.0, 0.01) == 0
elif case == "an FMI 2.0 FMU state":
    l2 = L2.slave("v2")
    l2.s.setupExperiment(startTime=0.0)
    l2.s.enterInitializationMode()
    l2.s.exitInitializationMode()
    blob = l2.serialize()
    init(l)
    data = (C.c_uint8 * len(blob)).from_buffer_copy(blob)
    state = C.c_void_p()
    out["status"] = raw(l, "fmi3DeserializeFMUState", data, len(blob), C.byref(state))
    out["after"] = not state.value and step(l, 0.0, 0.01) == 0
elif case == "truncated FMU state":
    init(l)
    blob = l.serialize()[:-5]
    data = (C.c_uint8 * len(blob)).from_buffer_copy(blob)
    state = C.c_void_p()
    out["status"] = raw(l, "fmi3DeserializeFMUState", data, len(blob), C.byref(state))
    out["after"] = not state.value and step(l, 0.0, 0.01) == 0
elif case == "NULL FMU state":
    init(l)
    out["status"] = raw(l, "fmi3SetFMUState", None)
    out["after"] = step(l, 0.0, 0.01) == 0
elif case == "directional derivative":
    init(p)
    out["status"] = raw(p, "fmi3GetDirectionalDerivative", None, 0, None, 0, None, 0, None, 0)
    out["after"] = step(p, 0.0, 0.01) == 0
elif case == "unknown log category":
    cats = (C.c_char_p * 1)(b"logNope")
    out["status"] = raw(l, "fmi3SetDebugLogging", True, 1, cats)
    out["after"] = status(lambda: init(l)) == 0
elif case == "NULL instance":
    fns = l.s._functions
    b = [fmi3Boolean() for _ in range(3)]
    t = fmi3Float64()
    codes = [
        fns["fmi3DoStep"](None, 0.0, 0.1, False, *(C.byref(x) for x in b), C.byref(t)),
        fns["fmi3GetFloat64"](None, vrs(L, "tf"), 1, buf, 1),
        fns["fmi3Reset"](None),
        fns["fmi3EnterInitializationMode"](None, False, 0.0, 0.0, False, 0.0),
    ]
    fns["fmi3FreeInstance"](None)
    out["status"] = max(codes) if min(codes) == max(codes) else codes
    out["after"] = True
else:
    raise SystemExit(f"unknown case {case}")
out["log"] = [m for (_i, st, _c, m) in learn.LOG if st >= 3]
print("@" + json.dumps(out))
"""

# (case, a fragment of the logged reason)
CASES = [
    ("null valueReferences", "fmi3GetFloat64: valueReferences[] is NULL"),
    ("null values", "fmi3GetFloat64: values[] is NULL"),
    ("array too short for get", "nValues = 31, but the 1 variables hold 32 values"),
    ("array too long for set", "nValues = 33, but the 1 variables hold 32 values"),
    ("non-finite interval", "schedule[0] = NaN"),
    ("non-finite plant parameter", "invalid parameter m1: must be finite"),
    ("non-finite start time", "start time must be finite"),
    ("wrong token", "instantiationToken {00000000-0000-0000-0000-000000000000} does not match"),
    ("FMI 2.0 GUID as token", "does not match this binary's"),
    ("NULL name", "instanceName is NULL"),
    ("NULL token", "instantiationToken is NULL"),
    ("required intermediate variables", "providesIntermediateUpdate = false"),
    ("model exchange", "co-simulation only"),
    ("step before initialization", "fmi3DoStep: illegal call sequence: not allowed in state instantiated"),
    ("step with NULL outputs", "lastSuccessfulTime must not be NULL"),
    ("step size NaN", "communication step size must be > 0 and finite, was NaN"),
    ("step size negative", "communication step size must be > 0 and finite, was -0.01"),
    ("step from the wrong time", "currentCommunicationPoint 0.5 is not the FMU's time 0"),
    ("event mode not used", "eventModeUsed = false"),
    ("update discrete states in step mode", "fmi3UpdateDiscreteStates: illegal call sequence"),
    ("structural parameter outside configuration mode", "set it in configuration mode"),
    ("structural parameter 0", "schedule_capacity = 0 must be in 1..=32"),
    ("structural parameter 33", "schedule_capacity = 33 must be in 1..=32"),
    ("structural parameter 2**40",
     "values[0] for schedule_capacity (value reference 115): 1099511627776 is above 2147483647"),
    ("configuration mode after initialization", "fmi3EnterConfigurationMode: illegal call sequence"),
    ("a parameter in configuration mode", "configuration mode sets structural parameters only"),
    ("wrong type", "is a Float64, not a Int32"),
    ("unknown value reference", "unknown value reference 99999"),
    ("a 2.0 element reference", "unknown value reference"),
    ("set an output", "tf (value reference 62) cannot be set: it is an output"),
    ("set a parameter after initialization", "a fixed parameter: set it before fmi3ExitInitializationMode"),
    ("get a clock", "is a Float64, not a Clock"),
    ("corrupt FMU state", "fmi3DeserializeFMUState"),
    ("an FMI 2.0 FMU state", "belongs to another FMU or build"),
    ("truncated FMU state", "truncated"),
    ("NULL FMU state", "fmi3SetFMUState: FMUstate is NULL"),
    ("directional derivative", "providesDirectionalDerivatives = false"),
    ("unknown log category", "unknown log category \"logNope\""),
    ("NULL instance", None),
]


@pytest.mark.parametrize("case, reason", CASES, ids=[c for c, _ in CASES])
def test_bad_input_is_refused_with_a_reason(case, reason):
    d = fmu_dir()
    args = [str(HERE.parent), str(d / "fmi3" / "BangBangLearner.fmu"), str(d / "fmi3" / "Acrobot.fmu"),
            str(d / "BangBangLearner.fmu"), case]
    try:
        run = subprocess.run([sys.executable, "-c", CHILD, *args], capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{case}: no answer after 60 s (a hang)")
    assert run.returncode == 0, f"{case}: the child died ({run.returncode}): {run.stderr[-2000:]}"
    out = json.loads(next(line for line in run.stdout.splitlines() if line.startswith("@"))[1:])
    if out["null"] is not None:
        assert out["null"], f"{case}: an instance was created"
    else:
        assert out["status"] == 3, f"{case}: status {out['status']}"
        assert out["after"], f"{case}: the instance is not usable afterwards"
    if reason is not None:
        assert any(reason in m for m in out["log"]), f"{case}: {reason!r} not in {out['log']}"
