"""The learning loop driven by fmpy: learner FMU + plant FMU (m1 = m2 = 1.4)
reach the learned schedule of `mintime learn` (or, until the host has that
command, of the core's learner on the core's simulated plant) with the same
learner and sample period, to the bit: the plant FMU carries its
integrator's step from one communication step to the next, as the
simulated plant does over a trial."""

from __future__ import annotations

import struct

import pytest

import learn
from conftest import reference, write_report


def run(acrobot_path, learner_path, kind, **kw):
    return learn.learn(acrobot_path, learner_path, kind, plant_params={"m1": 1.4, "m2": 1.4}, period=0.01, **kw)


def test_exact_learner_matches_the_reference(acrobot_path, learner_path, tmp_path):
    report = run(acrobot_path, learner_path, "exact", trials=30)
    ref = reference("exact")
    diff = abs(report["learned_tf"] - ref["learned_tf"])
    write_report("exact", {"fmu_tf": report["learned_tf"], "reference_tf": ref["learned_tf"], "difference": diff,
                           "fmu_trials": report["trials"], "reference_trials": ref["trials"],
                           "wall_time_s": report["wall_time_s"], "reference": ref["source"]})
    print(f"exact: FMU {report['learned_tf']!r} vs {ref['source']} {ref['learned_tf']!r} (diff {diff:.2e}), "
          f"{report['trials']} trials, {report['wall_time_s']:.2f} s")
    assert report["converged"] and report["trials"] <= 30
    # The plant differs from the model in parameter values only.
    assert report["model_fit"] == "consistent" and report["fit_ratio"] < 1.0
    assert report["learned_tf"] == ref["learned_tf"]
    assert report["intervals"] == ref["intervals"]
    assert report["trials"] == ref["trials"]
    # The learned schedule lands on the target on the plant, and is the
    # plant's true optimum (the paper's Table 1: 7.5512 s).
    assert report["terminal_error"] <= 1e-6
    assert report["learned_tf"] == pytest.approx(7.5512, abs=1e-4)
    assert len(report["intervals"]) == 8
    # The PNG.
    png = tmp_path / "exact.png"
    learn.plot(report, png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", png.read_bytes()[16:24])
    assert width > 800 and height > 500


def test_paper_learner_matches_the_reference(acrobot_path, learner_path):
    report = run(acrobot_path, learner_path, "paper", trials=3000)
    ref = reference("paper")
    diff = abs(report["learned_tf"] - ref["learned_tf"])
    write_report("paper", {"fmu_tf": report["learned_tf"], "reference_tf": ref["learned_tf"], "difference": diff,
                           "fmu_trials": report["trials"], "reference_trials": ref["trials"],
                           "wall_time_s": report["wall_time_s"], "reference": ref["source"]})
    print(f"paper: FMU {report['learned_tf']!r} vs {ref['source']} {ref['learned_tf']!r} (diff {diff:.2e}), "
          f"{report['trials']} trials, {report['wall_time_s']:.2f} s")
    assert report["converged"]
    assert report["learned_tf"] == ref["learned_tf"]
    assert report["intervals"] == ref["intervals"]
    assert report["trials"] == ref["trials"]
    # The paper's learned time, 7.5930 s (Table 1), to its precision.
    assert report["learned_tf"] == pytest.approx(7.5930, rel=2e-3)


def test_the_command_line_prints_the_table_and_writes_the_plot(acrobot_path, learner_path, tmp_path, capsys):
    png = tmp_path / "learn.png"
    rc = learn.main(["--acrobot", str(acrobot_path), "--learner-fmu", str(learner_path), "--learner", "exact",
                     "--plot", str(png)])
    out = capsys.readouterr().out
    assert rc == 0
    assert "trial" in out.splitlines()[0] and "converged" in out
    assert "learned tf = 7.55123" in out
    assert png.stat().st_size > 10_000
