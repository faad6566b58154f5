"""The FMUs through fmpy's FMU2Slave: episodes with reset, FMU state copies
and serialization, several instances, the state machine, bad parameters."""

from __future__ import annotations

import math
import struct
import zlib

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2Error, fmi2LastSuccessfulTime, fmi2Terminated

import learn

STATES = learn.STATES


def unseal(data: bytes) -> bytes:
    """A serialized FMU state without its CRC-32 (the last 4 bytes)."""
    (crc,) = struct.unpack("<I", data[-4:])
    assert crc == zlib.crc32(data[:-4])
    return data[:-4]


def seal(body: bytes) -> bytes:
    """``body`` with its CRC-32 appended: a patched state that the
    checksum passes, so that the value checks behind it are reached."""
    return body + struct.pack("<I", zlib.crc32(body))


def start_plant(fmu: learn.Fmu, name: str, **params) -> FMU2Slave:
    s = fmu.slave(name)
    init_plant(fmu, s, **params)
    return s


def init_plant(fmu, s, **params):
    s.setupExperiment(startTime=0.0)
    if params:
        s.setReal(fmu.vrs(*params), list(params.values()))
    s.enterInitializationMode()
    s.exitInitializationMode()


def drive(fmu, s, t0, t1, h=0.01, u=lambda t: 3.0 if t < 0.7 else -3.0):
    """Steps the plant from t0 to t1 with the bang-bang input u(t); returns
    the states after every step as float.hex strings."""
    out = []
    n = round((t1 - t0) / h)
    for k in range(n):
        t = t0 + k * h
        s.setReal(fmu.vrs("u"), [u(t)])
        s.doStep(t, h)
        out.append([v.hex() for v in s.getReal(fmu.vrs(*STATES))])
    return out


def test_reset_starts_a_new_episode_identical_to_the_first(acrobot):
    s = start_plant(acrobot, "episodes", m1=1.4, m2=1.4)
    first = drive(acrobot, s, 0.0, 1.5)
    for _ in range(2):
        s.terminate()
        s.reset()
        # After reset: the start values again (m1 back to 1.0) ...
        s.enterInitializationMode()
        assert s.getReal(acrobot.vrs("m1", *STATES)) == [1.0, 0.0, 0.0, 0.0, 0.0]
        s.exitInitializationMode()
        nominal = drive(acrobot, s, 0.0, 1.5)
        assert nominal != first
        s.terminate()
        s.reset()
        init_plant(acrobot, s, m1=1.4, m2=1.4)
        assert drive(acrobot, s, 0.0, 1.5) == first
    s.terminate()
    s.freeInstance()


def test_learner_reset_repeats_a_trial_exactly(learner, acrobot):
    session = learn.Session(learner, acrobot, "exact")
    try:
        a, _ = session.run_trial(learn.Carry())
        b, _ = session.run_trial(learn.Carry())
    finally:
        session.close()
    assert a == b and a.next_schedule == b.next_schedule
    assert a.status == 1 and a.n_samples == 781 and a.intervals == 13
    assert a.steps == 780 + 12  # every sample instant and every switch


def test_get_set_and_serialized_state_continue_bit_for_bit(acrobot):
    s = start_plant(acrobot, "original", m1=1.4, m2=1.4)
    drive(acrobot, s, 0.0, 1.0)
    state = s.getFMUstate()
    data = s.serializeFMUstate(state)
    reference = drive(acrobot, s, 1.0, 2.0)
    assert s.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(2.0)

    # Back in time with fmi2SetFMUstate: the same continuation.
    s.setFMUstate(state)
    assert s.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(1.0)
    assert drive(acrobot, s, 1.0, 2.0) == reference
    # An FMU state may be taken again into the same slot.
    state = s.getFMUstate()
    s.freeFMUstate(state)

    # Serialized and restored into a new instance (never initialized): the
    # same continuation, to the bit, with the plant's parameters restored.
    other = acrobot.slave("restored")
    copy = other.deSerializeFMUstate(data)
    other.setFMUstate(copy)
    other.freeFMUstate(copy)
    assert other.getReal(acrobot.vrs("m1", "m2")) == [1.4, 1.4]
    assert drive(acrobot, other, 1.0, 2.0) == reference
    # A round trip of the bytes is the identity.
    again = other.deSerializeFMUstate(data)
    assert other.serializeFMUstate(again) == data
    other.freeFMUstate(again)
    for x in (s, other):
        x.terminate()
        x.freeInstance()


def test_the_carried_step_is_part_of_the_serialized_state(acrobot, log):
    """The plant's serialized state ends with its integrator's carried step
    (8 bytes, little endian): restored with it, the continuation is the
    uninterrupted one to the bit; with the step zeroed (chosen afresh) it
    differs in the last bits; a negative or non-finite step is refused."""
    import struct

    s = start_plant(acrobot, "carried", m1=1.4, m2=1.4)
    drive(acrobot, s, 0.0, 1.0)
    data = s.serializeFMUstate(s.getFMUstate())
    reference = drive(acrobot, s, 1.0, 2.0)
    body = unseal(data)
    (carried,) = struct.unpack("<d", body[-8:])
    assert 0.0 < carried < 1.0

    def continue_from(blob):
        other = acrobot.slave("carried-restored")
        try:
            state = other.deSerializeFMUstate(blob)
            other.setFMUstate(state)
            other.freeFMUstate(state)
            return drive(acrobot, other, 1.0, 2.0)
        finally:
            other.terminate()
            other.freeInstance()

    assert continue_from(data) == reference
    afresh = continue_from(seal(body[:-8] + struct.pack("<d", 0.0)))
    assert afresh != reference
    worst = max(abs(float.fromhex(a) - float.fromhex(b))
                for ra, rb in zip(afresh, reference) for a, b in zip(ra, rb))
    assert worst < 1e-9
    for bad in (-1e-3, math.nan, math.inf):
        with pytest.raises(FMICallException):
            s.deSerializeFMUstate(seal(body[:-8] + struct.pack("<d", bad)))
    assert any("carried step" in m for m in log.messages("carried"))
    s.terminate()
    s.freeInstance()


@pytest.mark.parametrize("fmi", ["2.0", "3.0"])
@pytest.mark.parametrize("learner_kind", ["exact", "paper"])
def test_a_checkpointed_trial_resumes_bit_for_bit(request, learner_kind, fmi):
    """Both FMUs serialized mid-trial (`Session.checkpoint`), restored into a
    new session's never-initialized instances (`Session.resume`): the trial
    ends with the uninterrupted trial's result, update included, to the
    bit; and so does the next trial. The FMI 2.0 and the FMI 3.0 FMUs."""
    suffix = "" if fmi == "2.0" else "3"
    learner, acrobot = request.getfixturevalue("learner" + suffix), request.getfixturevalue("acrobot" + suffix)
    reference = learn.Session(learner, acrobot, learner_kind)
    try:
        whole, carry = reference.run_trial(learn.Carry())
        second, _ = reference.run_trial(carry)
    finally:
        reference.close()
    first = learn.Session(learner, acrobot, learner_kind)
    try:
        first.begin(learn.Carry())
        assert not first.advance(max_steps=400)
        blob = first.checkpoint()
        assert first.advance()
        here, _ = first.finish()
    finally:
        first.close()
    resumed = learn.Session(learner, acrobot, learner_kind)
    try:
        resumed.resume(blob)
        assert resumed.advance()
        there, carry_there = resumed.finish()
        again, _ = resumed.run_trial(carry_there)
    finally:
        resumed.close()
    assert here == whole and there == whole
    assert there.next_schedule == whole.next_schedule and there.steps == whole.steps
    assert again == second and again.next_schedule == second.next_schedule
    with pytest.raises(ValueError):
        learn.Session(learner, acrobot, learner_kind).resume(blob[:-1])


def test_corrupt_serialized_states_are_refused(acrobot, learner, log):
    s = start_plant(acrobot, "corrupt")
    data = s.serializeFMUstate(s.getFMUstate())
    for bad in (data[:-3], b"garbage" + data, data[:20] + b"X" + data[21:]):
        with pytest.raises(FMICallException):
            s.deSerializeFMUstate(bad)
    assert any("serialized state" in m for m in log.messages("corrupt"))
    s.freeInstance()
    # The learner's part (cursor, missed samples, flags, samples, the last
    # update's terminal state) is checked against its own trial.
    ls = learner.slave("learner-state")
    ls.setupExperiment(startTime=0.0)
    ls.enterInitializationMode()
    ls.exitInitializationMode()
    data = ls.serializeFMUstate(ls.getFMUstate())
    body = unseal(data)
    cursor_at = len(body) - (4 + 4 + 1 + 4)  # no samples yet, no update
    huge = seal(body[:cursor_at] + struct.pack("<II", 10**6, 0) + body[cursor_at + 8:])
    lying = seal(body[:-4] + struct.pack("<I", 5))  # 5 samples claimed, none there
    for bad in (data[:-1], data + b"\0", huge, lying):
        with pytest.raises(FMICallException):
            ls.deSerializeFMUstate(bad)
    assert any("does not fit its trial" in m for m in log.messages("learner-state"))
    ls.freeInstance()


def test_two_instances_in_one_process_do_not_share_state(acrobot, learner):
    light = start_plant(acrobot, "light")
    heavy = start_plant(acrobot, "heavy", m1=1.4, m2=1.4)
    alone_light = drive(acrobot, light, 0.0, 1.0)
    alone_heavy = drive(acrobot, heavy, 0.0, 1.0)
    for s, p in ((light, {}), (heavy, {"m1": 1.4, "m2": 1.4})):
        s.terminate()
        s.reset()
        init_plant(acrobot, s, **p)
    a, b = [], []
    for k in range(100):
        t = k * 0.01
        for s, out in ((light, a), (heavy, b)):
            s.setReal(acrobot.vrs("u"), [3.0 if t < 0.7 else -3.0])
            s.doStep(t, 0.01)
            out.append([v.hex() for v in s.getReal(acrobot.vrs(*STATES))])
    assert a == alone_light and b == alone_heavy and a != b
    for s in (light, heavy):
        s.terminate()
        s.freeInstance()
    # Two learners (paper and exact) at once, each with its own plant.
    sessions = [learn.Session(learner, acrobot, kind) for kind in ("paper", "exact")]
    try:
        results = [sess.run_trial(learn.Carry())[0] for sess in sessions]
    finally:
        for sess in sessions:
            sess.close()
    assert results[0].next_tf != results[1].next_tf
    assert results[0].terminal_error == results[1].terminal_error


def test_illegal_call_sequences_return_errors_not_crashes(acrobot, learner, log):
    s = acrobot.slave("illegal")
    vr_u = acrobot.vrs("u")
    with pytest.raises(FMICallException) as e:
        s.doStep(0.0, 0.01)  # before initialization
    assert e.value.status == fmi2Error
    assert any("fmi2DoStep: illegal call sequence" in m for m in log.messages("illegal"))
    with pytest.raises(FMICallException):
        s.getReal(acrobot.vrs(*STATES))  # outputs are not readable before initialization
    with pytest.raises(FMICallException):
        s.exitInitializationMode()
    with pytest.raises(FMICallException):
        s.terminate()
    # The instance is still usable.
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    with pytest.raises(FMICallException):
        s.setupExperiment(startTime=0.0)
    s.exitInitializationMode()
    with pytest.raises(FMICallException):
        s.setReal(acrobot.vrs("theta1"), [1.0])  # an output
    with pytest.raises(FMICallException):
        s.setReal(acrobot.vrs("m1"), [2.0])  # a fixed parameter after initialization
    with pytest.raises(FMICallException):
        s.setReal([999], [0.0])  # unknown value reference
    with pytest.raises(FMICallException):
        s.setInteger(vr_u, [1])  # a Real variable
    with pytest.raises(FMICallException):
        s.doStep(0.5, 0.01)  # not the FMU's time
    with pytest.raises(FMICallException):
        s.doStep(0.0, 0.0)  # step size must be positive
    with pytest.raises(FMICallException):
        s.getDirectionalDerivative(acrobot.vrs("theta1"), vr_u, [1.0])
    with pytest.raises(FMICallException):
        s.cancelStep()
    with pytest.raises(FMICallException):
        s.setRealInputDerivatives(vr_u, [1], [0.0])
    with pytest.raises(FMICallException):
        s.getRealOutputDerivatives(acrobot.vrs("theta1"), [1])
    with pytest.raises(FMICallException):
        s.getString([1])
    assert s.getBooleanStatus(fmi2Terminated) is False
    messages = " | ".join(log.messages("illegal"))
    for expected in ("is an output", "fixed parameter", "unknown value reference 999", "is a Real, not a Integer",
                     "not the FMU's time", "must be > 0", "providesDirectionalDerivative = false",
                     "canRunAsynchronuously = false", "canInterpolateInputs = false",
                     "maxOutputDerivativeOrder = 0", "not a String variable"):
        assert expected in messages, expected
    # After all these refusals the instance steps normally.
    s.setReal(vr_u, [1.0])
    s.doStep(0.0, 0.01)
    assert s.getReal(acrobot.vrs("dtheta2"))[0] > 0
    s.terminate()
    with pytest.raises(FMICallException):
        s.doStep(0.01, 0.01)  # after terminate
    s.freeInstance()


def test_instantiation_checks_the_guid(acrobot, learner, log):
    wrong = FMU2Slave(guid=learner.md.guid, unzipDirectory=acrobot.dir, modelIdentifier="Acrobot", instanceName="wrong-guid")
    with pytest.raises(Exception, match="Failed to instantiate"):
        wrong.instantiate(callbacks=learn.CALLBACKS)
    assert any("GUID" in m for m in log.messages())
    wrong.freeLibrary()


@pytest.mark.parametrize(
    "params, reason",
    [
        ({"m1": -1.0}, "m1: must be positive"),
        ({"m2": math.nan}, "m2: must be finite"),
        ({"i2": 0.0, "lc2": 0.0}, "mass matrix is singular"),
        ({"g": math.inf}, "g: must be finite"),
        ({"u_max": 0.0}, "u_max: must be positive"),
    ],
)
def test_bad_plant_parameters_are_refused_at_exit_initialization(acrobot, log, params, reason):
    s = acrobot.slave("bad-plant")
    s.setupExperiment(startTime=0.0)
    s.setReal(acrobot.vrs(*params), list(params.values()))
    s.enterInitializationMode()
    with pytest.raises(FMICallException) as e:
        s.exitInitializationMode()
    assert e.value.status == fmi2Error
    errors = log.messages("bad-plant", status=fmi2Error)
    assert any("fmi2ExitInitializationMode" in m and reason in m for m in errors), errors
    with pytest.raises(FMICallException):
        s.doStep(0.0, 0.01)  # the error state
    # Reset, good parameters: it runs.
    s.reset()
    init_plant(acrobot, s, m1=1.4)
    s.doStep(0.0, 0.01)
    s.terminate()
    s.freeInstance()


@pytest.mark.parametrize(
    "reals, integers, reason",
    [
        ({"m1": -1.0}, {}, "m1: must be positive"),
        ({"l1": math.nan}, {}, "l1: must be finite"),
        ({"k_r": 2.0}, {}, "1 ≥ k_r ≥ k_n > 0"),
        ({"sample_period": 0.0}, {}, "sample_period"),
        ({"schedule[3]": 0.0}, {}, "schedule[3] = 0"),
        ({"schedule[20]": 0.5}, {}, "beyond n_intervals"),
        ({"schedule[0]": math.nan}, {}, "schedule[0] = NaN"),
        ({}, {"n_intervals": 0}, "n_intervals = 0"),
        ({}, {"learner": 7}, "learner = 7"),
        ({"theta[0]": -1.0}, {"learner": 1, "estimates": 2}, "theta[]"),
        ({}, {"trial": -1}, "must be >= 0"),
    ],
)
def test_bad_learner_parameters_are_refused_at_exit_initialization(learner, log, reals, integers, reason):
    s = learner.slave("bad-learner")
    s.setupExperiment(startTime=0.0)
    if reals:
        s.setReal(learner.vrs(*reals), list(reals.values()))
    if integers:
        s.setInteger(learner.vrs(*integers), list(integers.values()))
    s.enterInitializationMode()
    with pytest.raises(FMICallException):
        s.exitInitializationMode()
    errors = log.messages("bad-learner", status=fmi2Error)
    assert any("fmi2ExitInitializationMode" in m and reason in m for m in errors), errors
    s.reset()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.freeInstance()


def test_learner_outputs_pass_the_schedule_through_until_the_trial_ends(learner):
    s = learner.slave("passthrough")
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    # Outputs are readable in initialization mode.
    assert s.getReal(learner.vrs("tf"))[0] == pytest.approx(7.8)
    s.exitInitializationMode()
    nxt = s.getReal(learner.vrs(*[f"next_schedule[{i}]" for i in range(32)]))
    starts = {v.name: float(v.start) for v in learner.md.modelVariables if v.name.startswith("schedule[")}
    assert nxt == [starts[f"schedule[{i}]"] for i in range(32)]
    assert s.getInteger(learner.vrs("next_n_intervals", "status", "trial_index")) == [13, 0, 0]
    u, ns, nsw = s.getReal(learner.vrs("u", "next_sample_time", "next_switch_time"))
    assert (u, ns) == (-3.0, 0.01) and nsw == pytest.approx(0.325)
    s.terminate()
    s.freeInstance()


def test_debug_logging_categories_and_step_warnings(learner, log):
    s = learner.slave("logging")
    s.setDebugLogging(True, ["logEvents"])
    with pytest.raises(FMICallException):
        s.setDebugLogging(True, ["noSuchCategory"])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    events = log.messages("logging", status=0)
    assert any(m.startswith("trial 0: paper learner, 13 intervals") for m in events), events
    # A step over the first switching instant (0.325 s): a warning, once.
    s.doStep(0.0, 0.5)
    s.doStep(0.5, 0.5)
    warnings = [m for m in log.messages("logging", status=1) if "crosses the switching instant" in m]
    assert len(warnings) == 1 and "0.325" in warnings[0], warnings
    s.setDebugLogging(False, [])
    s.terminate()
    s.freeInstance()
