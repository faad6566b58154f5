#!/usr/bin/env python3
"""Talks to the firmware's UART over QEMU's TCP serial socket.

Sends garbage, truncated, oversized, non-ASCII and malformed lines and
checks that each is nacked (`Nack Corrupt` at sequence number 0, or
`Nack Malformed` at the frame's own), then that the board still answers a
`Hello` and a whole trial (SetPlantParams, LoadSchedule, Run,
RequestSamples). Exit code 0 when every check passed.

Usage: wire_client.py PORT
"""
import json
import random
import socket
import sys
import time
import zlib

CORRUPT = {"Nack": {"reason": "Corrupt"}}
MALFORMED = {"Nack": {"reason": "Malformed"}}
PARAMS = [1.4, 1.4, 1.0, 1.0, 0.5, 0.0, 1.0 / 6.0, 0.5, 9.81, 3.0]  # the paper plant


def frame(seq, obj=None, raw=None):
    text = raw if raw is not None else json.dumps(obj, separators=(",", ":"))
    crc = zlib.crc32(f"{seq} {text}".encode()) & 0xFFFFFFFF
    return f"{seq} {crc:08x} {text}\n".encode()


class Board:
    def __init__(self, port):
        deadline = time.time() + 20
        while True:
            try:
                self.s = socket.create_connection(("127.0.0.1", port), timeout=5)
                break
            except OSError:
                if time.time() > deadline:
                    raise
                time.sleep(0.1)
        self.s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.buf = b""

    def lines(self, count, timeout=20.0):
        out = []
        end = time.time() + timeout
        while len(out) < count and time.time() < end:
            while b"\n" in self.buf and len(out) < count:
                line, self.buf = self.buf.split(b"\n", 1)
                out.append(line)
            if len(out) >= count:
                break
            self.s.settimeout(max(0.01, end - time.time()))
            try:
                chunk = self.s.recv(65536)
            except socket.timeout:
                break
            if not chunk:
                break
            self.buf += chunk
        return [decode(l) for l in out]

    def quiet(self, wait=0.3):
        """Nothing more arrives within `wait` seconds."""
        return self.lines(1, timeout=wait) == []

    def send(self, data):
        self.s.sendall(data)


def decode(line):
    text = line.decode("ascii")
    seq, crc, payload = text.split(" ", 2)
    want = zlib.crc32(f"{seq} {payload}".encode()) & 0xFFFFFFFF
    if int(crc, 16) != want:
        return ("badcrc", text)
    return (int(seq), json.loads(payload))


def main():
    port = int(sys.argv[1])
    b = Board(port)
    failed = 0

    def check(ok, what, got=None):
        nonlocal failed
        print(("ok " if ok else "FAIL ") + what + ("" if ok else f": {got!r}"))
        failed += 0 if ok else 1

    b.send(b"\n")  # flush whatever the previous client left
    b.quiet()
    cases = [
        ("garbage text", b"hello board\n"),
        ("binary garbage", bytes(range(256)).replace(b"\n", b"") + b"\n"),
        ("truncated frame", frame(3, {"Hello": {"version": 3, "session": 5}})[:-8] + b"\n"),
        ("oversized line", b"9" * 5000 + b"\n"),
        ("bad CRC", b"4 00000000 \"Abort\"\n"),
        ("non-ASCII", b"5 12345678 {\"\xc3\xa9\":1}\n"),
        ("leading zero", b"05 00000000 \"Abort\"\n"),
    ]
    for name, data in cases:
        b.send(data)
        got = b.lines(1)
        check(got == [(0, CORRUPT)], f"{name} is nacked Corrupt", got)
        check(b.quiet(0.1), f"{name}: one answer only")
    b.send(frame(6, raw='"Launch"'))
    got = b.lines(1)
    check(got == [(6, MALFORMED)], "a sound frame that is no request is nacked Malformed", got)
    b.send(frame(7, raw='{"Run":{"id":1,"trial":' + "[" * 40 + "]" * 40 + "}}"))
    got = b.lines(1)
    check(got == [(7, MALFORMED)], "deep nesting is nacked Malformed", got)
    b.send(frame(8, raw='{"LoadSchedule":{"id":1,"arcs":[[0,1,null]]}}'))
    got = b.lines(1)
    check(got == [(8, MALFORMED)], "a null (NaN) number is nacked Malformed", got)
    # A burst of garbage in one write, then a valid frame right behind it.
    burst = b"".join(bytes([(i * 37 + 11) % 256]) if i % 50 else b"\n" for i in range(1, 3001))
    b.send(burst + b"\n" + frame(20, {"Hello": {"version": 3, "session": 4242}}))
    got = b.lines(200, timeout=3)
    hello = [g for g in got if g[0] == 20]
    check(
        all(g == (0, CORRUPT) for g in got if g[0] != 20) and len(hello) == 1
        and hello[0][1]["Hello"]["session"] == 4242,
        f"after a burst ({len(got) - 1} nacks) the board answers Hello",
        got[-3:],
    )

    # Compiled-model frames (protocol 3) the board refuses, each with a
    # typed reason and a detail saying why; the session goes on.
    nacks = [
        ("an oversize model", {"ModelBegin": {"bytes": 1 << 20, "crc": 0}}, "Capacity", "bytes"),
        ("a chunk without ModelBegin", {"ModelChunk": {"offset": 0, "hex": "00"}}, "BadState", "ModelBegin"),
        ("an empty model", {"ModelBegin": {"bytes": 0, "crc": 0}}, "Capacity", "bytes"),
    ]
    for seq, (what, request, reason, word) in enumerate(nacks, start=30):
        b.send(frame(seq, request))
        got = b.lines(1)
        nack = got[0][1].get("Nack", {}) if got and isinstance(got[0][1], dict) else {}
        check(got and got[0][0] == seq and nack.get("reason") == reason and word in nack.get("detail", ""),
              f"{what} is nacked {reason} with a detail", got)
    b.send(frame(33, {"ModelBegin": {"bytes": 4, "crc": zlib.crc32(b"\x01\x02\x03\x04")}}))
    b.send(frame(34, {"ModelChunk": {"offset": 0, "hex": "01020304"}}))
    b.send(frame(35, "ModelEnd"))
    got = b.lines(3)
    end = got[2][1].get("Nack", {}) if len(got) == 3 and isinstance(got[2][1], dict) else {}
    check([g[1] for g in got[:2]] == ["Ack", "Ack"] and end.get("reason") == "InvalidModel"
          and "not a compiled model" in end.get("detail", ""),
          "4 bytes with a matching CRC that are no compiled model: InvalidModel", got)

    # A whole trial.
    t0 = time.time()
    setup = {"model": {"Builtin": "acrobot"}, "params": PARAMS, "x0": [0.0] * 4, "period": 0.01,
             "noise": 0.0, "seed": 1}
    b.send(frame(41, {"SetPlantParams": setup}))
    got = b.lines(1)
    check(got == [(41, "Ack")], "SetPlantParams acked", got)
    learned = [-0.3697, 0.9805, -1.0187, 1.0428, -1.0806, 1.2033, -1.3276, 0.5700]
    arcs = [[0, 1 if v > 0 else -1, abs(v)] for v in learned]
    b.send(frame(42, {"LoadSchedule": {"id": 3, "arcs": arcs}}))
    got = b.lines(1)
    check(got == [(42, "Ack")], "LoadSchedule acked", got)
    b.send(frame(43, {"Run": {"id": 3, "trial": 0}}))
    got = b.lines(1)
    done = got[0][1].get("TrialDone") if got and isinstance(got[0][1], dict) else None
    check(done is not None and done["samples"] == 761, "Run answered TrialDone, 761 samples", got)
    t_run = time.time() - t0
    # Retransmission: answered from memory.
    b.send(frame(43, {"Run": {"id": 3, "trial": 0}}))
    check(b.lines(1) == got, "a retransmitted Run gets the kept answer")
    seq, start, last = 44, 0, None
    total = done["samples"] if done else 0
    while start < total:
        b.send(frame(seq, {"RequestSamples": {"run": 3, "start": start, "count": 8}}))
        r = b.lines(1)
        if not r or r[0][0] != seq or "TrajectorySamples" not in r[0][1]:
            check(False, "samples chunk", r)
            break
        chunk = r[0][1]["TrajectorySamples"]["samples"]
        start += len(chunk)
        last = chunk[-1]
        seq += 1
    t_all = time.time() - t0
    check(done is not None and start == total and last == done["terminal"],
          "all samples fetched; the last is TrialDone's terminal")
    print(f"bench wire trial: run {t_run:.3f} s, whole trial with {seq - 44} chunks {t_all:.3f} s")

    def fetch(seq, total):
        out = []
        while len(out) < total:
            b.send(frame(seq, {"RequestSamples": {"run": 3, "start": len(out), "count": 8}}))
            r = b.lines(1)
            if not r or r[0][0] != seq or "TrajectorySamples" not in r[0][1]:
                return out, seq
            out += r[0][1]["TrajectorySamples"]["samples"]
            seq += 1
        return out, seq

    clean, seq = fetch(seq, total)

    def run(seq, trial, garbage):
        run = frame(seq, {"Run": {"id": 3, "trial": trial}})
        if not garbage:
            b.send(run)
        else:
            # The first burst in the same write as the Run, so that it
            # arrives while the board starts the trial; then more during it.
            rng = random.Random(7)
            junk = lambda: bytes(rng.randrange(256) for _ in range(400)) + b"\n"
            b.send(run + junk())
            for _ in range(19):
                b.send(junk())
                time.sleep(0.01)
        done = None
        end = time.time() + 60
        while done is None and time.time() < end:
            for r in b.lines(1, timeout=5):
                if r[0] == seq and isinstance(r[1], dict) and "TrialDone" in r[1]:
                    done = r[1]["TrialDone"]
        b.lines(1000, timeout=0.5)  # the garbage's nacks
        samples, seq = fetch(seq + 1, total)
        return done, samples, seq

    def spread(x, y):
        if len(x) != len(y) or any(p[0] != q[0] for p, q in zip(x, y)):
            return float("inf")
        return max(abs(u - v) for p, q in zip(x, y) for u, v in zip(p[1], q[1]))

    # The same trial again, clean, then with 8000 bytes of garbage on the
    # line while it runs. The UART and the protocol sit below the switch
    # and sample tasks, so garbage may not move a switch or drop a sample:
    # every sample there, at the same instants, every switch within 1 us,
    # and the samples within 2e-5 of the clean trial's. Two clean trials
    # differ too (a switch's stamp is at 40 ns counts, and an interrupt
    # lands on an instruction boundary: one or two counts of jitter, a few
    # 1e-6 in the samples); a switch delayed by a handler's 2 us moves
    # them by 7e-5 (board/src/realtime.rs, the_samples_tell_a_moved_switch).
    done1, clean2, seq = run(seq, 1, False)
    done2, noisy, seq = run(seq, 2, True)
    ok = done1 is not None and done2 is not None
    check(ok and done2["samples"] == total, "the trial under garbage ran whole", done2)
    jitter, moved = spread(clean, clean2), spread(clean, noisy)
    timing = done2["timing"] if ok else {}
    check(ok and timing["deadline_misses"] == 0 and timing["switch_error_max_s"] <= 1e-6,
          "under garbage: no missed deadline, every switch within 1 us", timing)
    check(moved <= 2e-5, f"under garbage every sample is there and within 2e-5 of the clean trial's ({moved:.2e}; two clean trials: {jitter:.2e})")
    print(f"bench wire garbage: 8000 bytes during the trial; clean vs clean {jitter:.2e}, clean vs garbage {moved:.2e}; timing {timing}")
    b.send(frame(seq, "Abort"))
    check(b.lines(1) == [(seq, "Ack")], "Abort acked")
    b.s.close()
    print("wire client: all passed" if failed == 0 else f"wire client: {failed} failed")
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
