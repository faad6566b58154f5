"""Serialized FMU states that were altered: every one refused with a logged
reason, none accepted silently (issue 27, item 7). Plant and learner, FMI
2.0 and 3.0, each mid-trial: single bit flips (the CRC-32 at the end of
the state catches each), and values patched with the checksum made to
match again (the value checks behind it catch each: non-finite or backward
times, a non-finite plant value, a non-finite or out-of-order sample)."""

from __future__ import annotations

import math
import random
import struct

import pytest
from fmpy.fmi1 import FMICallException

import learn
from test_slave import seal, unseal

# Bits flipped per state: all of the first HEAD bytes (magic, GUID, flags,
# times, the first values), then a seeded sample of the rest.
HEAD = 160
SAMPLED = 1200


def mid_trial(request, fmi: str, kind: str) -> learn.Session:
    suffix = "" if fmi == "2.0" else "3"
    session = learn.Session(
        request.getfixturevalue("learner" + suffix), request.getfixturevalue("acrobot" + suffix), kind
    )
    session.begin(learn.Carry())
    assert not session.advance(max_steps=300)
    return session


def refused(fmu: learn.Fmu, data: bytes, log, name: str) -> str:
    """Deserializes ``data`` into ``fmu``; it must be refused, and the log
    must say why (not an illegal call: the state check itself)."""
    before = len(log.entries())
    with pytest.raises(FMICallException):
        fmu.deserialize(data)
    said = [m for (_i, _s, _c, m) in log.entries()[before:]]
    assert said and not any("illegal call sequence" in m for m in said), (name, said)
    return said[-1]


def flipped(fmu: learn.Fmu, data: bytes, bit: int, log) -> None:
    """``data`` with ``bit`` flipped is refused: by its magic (the first 8
    bytes) or else by its checksum."""
    bad = bytearray(data)
    bad[bit // 8] ^= 1 << (bit % 8)
    said = refused(fmu, bytes(bad), log, f"bit {bit}")
    expected = "not a serialized state" if bit < 64 else "CRC-32"
    assert expected in said, (bit, said)


def layout(body: bytes) -> tuple[int, int, int]:
    """Offsets in a serialized state: start time, the first value, the
    model's part (after its presence flag and length)."""
    (guid_len,) = struct.unpack_from("<I", body, 8)
    start = 12 + guid_len + 2
    (count,) = struct.unpack_from("<I", body, start + 16)
    values = start + 20
    model = values + 9 * count + 1 + 4
    return start, values, model


def flips(data: bytes, seed: int) -> list[int]:
    bits = list(range(min(HEAD, len(data)) * 8))
    rest = range(HEAD * 8, len(data) * 8)
    if len(rest) > 0:
        bits += random.Random(seed).sample(rest, min(SAMPLED, len(rest)))
    return bits


@pytest.mark.parametrize("fmi", ["2.0", "3.0"])
def test_altered_plant_states_are_refused(request, fmi, log):
    session = mid_trial(request, fmi, "exact")
    try:
        plant = session.plant
        data = plant.serialize()
        plant.deserialize(data)  # the unaltered state is taken
        for bit in flips(data, 1):
            flipped(plant, data, bit, log)
        body = unseal(data)
        start, values, _ = layout(body)
        patches = {
            "NaN time": (start + 8, struct.pack("<d", math.nan)),
            "infinite start time": (start, struct.pack("<d", math.inf)),
            "time before start": (start + 8, struct.pack("<d", -1.0)),
        }
        # Every Real the plant holds (time, states, input, parameters).
        (count,) = struct.unpack_from("<I", body, start + 16)
        for k in range(count):
            at = values + 9 * k
            if body[at] == 0:
                patches[f"value {k} NaN"] = (at + 1, struct.pack("<d", math.nan))
                patches[f"value {k} -inf"] = (at + 1, struct.pack("<d", -math.inf))
        for name, (at, raw) in patches.items():
            bad = seal(body[:at] + raw + body[at + len(raw):])
            said = refused(plant, bad, log, name)
            assert "CRC" not in said, (name, said)
        assert len(patches) > 10
        plant.deserialize(data)  # still usable, and the trial goes on
        assert session.advance()
        session.finish()
    finally:
        session.close()


@pytest.mark.parametrize("fmi", ["2.0", "3.0"])
@pytest.mark.parametrize("kind", ["exact", "paper"])
def test_altered_learner_states_are_refused(request, fmi, kind, log):
    session = mid_trial(request, fmi, kind)
    try:
        learner = session.learner
        data = learner.serialize()
        learner.deserialize(data)
        for bit in flips(data, 2):
            flipped(learner, data, bit, log)
        body = unseal(data)
        start, _, model = layout(body)
        # The learner's part: cursor, missed, flags, count, then the sample
        # times and the sample states.
        (count,) = struct.unpack_from("<I", body, model + 9)
        assert count >= 2, "the trial has samples"
        times = model + 13
        states = times + 8 * count
        patches = {
            "NaN time": (start + 8, struct.pack("<d", math.nan)),
            "time before start": (start + 8, struct.pack("<d", -1.0)),
            "NaN sample time": (times, struct.pack("<d", math.nan)),
            "samples out of order": (times + 8, struct.pack("<d", -5.0)),
            "NaN sample state": (states, struct.pack("<d", math.nan)),
            "infinite sample state": (states + 8 * (count - 1), struct.pack("<d", math.inf)),
        }
        for name, (at, raw) in patches.items():
            bad = seal(body[:at] + raw + body[at + len(raw):])
            said = refused(learner, bad, log, name)
            assert "CRC" not in said, (name, said)
        learner.deserialize(data)
        assert session.advance()
        session.finish()
    finally:
        session.close()
