"""Every registry model's plant and learner FMU (``pack`` writes
``<Model>.fmu`` and ``<Model>Learner.fmu`` for each): fmpy validates both;
fmpy, stepping the plant FMU through the model's default guess, lands on the
core's own simulation of it (the simulated plant, ``AnyModel::simulate``);
and for the two-input two-link arm and the cart-pole, an fmpy-driven
learning loop with the exact learner on the plant FMU with the model's
documented mismatch converges as the core's learner does
(``core/tests/registry.rs``); and every model's FMI 3.0 FMUs (``fmi3/``)
learn as its FMI 2.0 ones, to the bit when the master steps to the
instants, to 1e-12 on a fixed grid with early return and event mode.

The core's side comes from ``fmu/examples/registry.rs`` (through the
registry's erased interface), so nothing here names a model's variables."""

from __future__ import annotations


import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

import learn
from conftest import cargo_json, fmu_dir, write_report

# The exact learner's learned tf on the default experiment, as
# core/tests/registry.rs measures it (the plant's own optimum to 0.05 %).
CORE_TF = {"cart-pole": 4.702404520324862, "two-link-arm": 2.0207161152092343}


def _example(*args: str) -> dict | list:
    return cargo_json("-p", "mintime-fmu", "--example", "registry", "--", *args)


@pytest.fixture(scope="session")
def models() -> list[dict]:
    return _example("models")


def test_pack_wrote_a_plant_and_a_learner_fmu_for_every_model(models):
    assert len(models) >= 8
    for m in models:
        for kind in ("plant", "learner"):
            path = fmu_dir() / f"{m[kind]}.fmu"
            assert path.is_file(), path
            md = read_model_description(str(path))
            assert md.coSimulation.modelIdentifier == m[kind]
    # The acrobot's learner under its historical name: the same variables.
    legacy = read_model_description(str(fmu_dir() / "BangBangLearner.fmu"))
    acrobot = read_model_description(str(fmu_dir() / "AcrobotLearner.fmu"))
    assert [(v.name, v.valueReference) for v in legacy.modelVariables] == [
        (v.name, v.valueReference) for v in acrobot.modelVariables
    ]
    assert legacy.guid != acrobot.guid


def test_fmpy_validates_every_models_fmus(models):
    problems = {}
    for m in models:
        for kind in ("plant", "learner"):
            found = validate_fmu(str(fmu_dir() / f"{m[kind]}.fmu"))
            if found:
                problems[m[kind]] = found
    assert not problems, problems
    print(f"fmpy validate: {2 * len(models)} FMUs, no problems")


def test_every_models_variables_follow_the_registry(models):
    for m in models:
        plant = read_model_description(str(fmu_dir() / f"{m['plant']}.fmu"))
        learner = read_model_description(str(fmu_dir() / f"{m['learner']}.fmu"))
        outputs = [v.name for v in plant.modelVariables if v.causality == "output"]
        assert outputs == m["states"], m["name"]
        assert [v.name for v in plant.modelVariables if v.causality == "input"] == m["inputs"]
        assert [v.name for v in learner.modelVariables if v.causality == "input"] == m["states"]
        learner_outputs = {v.name for v in learner.modelVariables if v.causality == "output"}
        assert set(m["inputs"]) <= learner_outputs
        for md in (plant, learner):
            names = [v.name for v in md.modelVariables]
            assert len(names) == len(set(names))
            assert [v.valueReference for v in md.modelVariables] == list(range(len(names)))
            for v in md.modelVariables:
                if v.causality in ("input", "output") and v.type == "Real" and v.name.split("[")[0] in m["states"] + m["inputs"]:
                    assert v.unit, (m["name"], v.name)
            params = [v for v in md.modelVariables if v.causality == "parameter" and v.unit]
            assert params, m["name"]


def _level(signed: list[float], t: float, lower: float, upper: float) -> float:
    """The input of one input's signed intervals at ``t`` (inside an interval)."""
    end = 0.0
    for d in signed:
        end += abs(d)
        if t < end:
            return upper if d > 0 else lower
    return upper if signed[-1] > 0 else lower


def test_the_plant_fmu_follows_the_cores_simulation_of_the_guess(models):
    """fmpy steps each plant FMU to every switching instant of the default
    guess and every sample instant of the core's simulation; the states
    agree with the core's at every sample to 1e-12. (Not to the bit: the
    switching instants here are sums of the guess's intervals, not the
    core's plan; `test_learning.py` steps at the learner FMU's instants,
    which are the core's, and is bit-identical.)"""
    worst = {}
    for m in models:
        fmu = learn.Fmu(fmu_dir() / f"{m['plant']}.fmu")
        try:
            s = fmu.slave(f"sim-{m['name']}")
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            s.exitInitializationMode()
            v_states, v_inputs = fmu.vrs(*m["states"]), fmu.vrs(*m["inputs"])
            tf = m["tf"]
            tie = 1e-12 * max(tf, 1.0)
            events = list(m["times"])
            for signed in m["guess"]:
                end = 0.0
                for d in signed:
                    end += abs(d)
                    if end < tf - tie and all(abs(end - e) > tie for e in events):
                        events.append(end)
            events.sort()
            samples = {t: x for t, x in zip(m["times"], m["samples"])}
            x = s.getReal(v_states)
            assert max(abs(a - b) for a, b in zip(x, m["x0"])) == 0.0, m["name"]
            err = 0.0
            t = 0.0
            for t_next in events[1:]:
                mid = 0.5 * (t + t_next)
                u = [_level(sig, mid, lo, hi) for sig, lo, hi in zip(m["guess"], m["lower"], m["upper"])]
                s.setReal(v_inputs, u)
                s.doStep(currentCommunicationPoint=t, communicationStepSize=t_next - t)
                t = t_next
                if t in samples:
                    x = s.getReal(v_states)
                    err = max(err, max(abs(a - b) for a, b in zip(x, samples[t])))
            assert t == m["times"][-1]
            s.terminate()
            s.freeInstance()
        finally:
            fmu.cleanup()
        worst[m["name"]] = err
        assert err <= 1e-12, (m["name"], err)
    write_report("simulation", {"max_abs_difference": worst})
    print("plant FMU vs core simulation, max |x_fmu - x_core| over the samples:",
          ", ".join(f"{k} {v:.1e}" for k, v in worst.items()))


@pytest.mark.parametrize("name", ["cart-pole", "two-link-arm"])
def test_exact_learning_on_the_plant_fmu_matches_the_core(models, name):
    m = next(m for m in models if m["name"] == name)
    core = _example("learn", name, "--trials", "10")
    report = learn.learn(
        fmu_dir() / f"{m['plant']}.fmu",
        fmu_dir() / f"{m['learner']}.fmu",
        "exact",
        trials=10,
        plant_params=m["plant_mismatch"],
        period=0.01,
    )
    diff = abs(report["learned_tf"] - core["learned_tf"])
    write_report(name, {"fmu_tf": report["learned_tf"], "reference_tf": core["learned_tf"], "difference": diff,
                        "fmu_trials": report["trials"], "reference_trials": core["trials"],
                        "terminal_error": report["terminal_error"], "wall_time_s": report["wall_time_s"],
                        "reference": "fmu/examples/registry.rs (registry learner + SimulatedPlant)"})
    print(f"{name}: FMU tf {report['learned_tf']!r} in {report['trials']} trials (terminal {report['terminal_error']:.1e}); "
          f"core {core['learned_tf']!r} in {core['trials']} trials; |diff| {diff:.1e}")
    assert report["converged"] and report["trials"] <= 10
    assert report["terminal_error"] <= 1e-9
    assert core["converged"] and report["trials"] == core["trials"]
    assert report["learned_tf"] == core["learned_tf"]
    assert report["terminal_error"] == core["terminal_error"]
    assert abs(report["learned_tf"] - CORE_TF[name]) <= 1e-9


@pytest.mark.parametrize("name", ["acrobot", "double-integrator", "harmonic-oscillator", "planar-double-integrator",
                                  "cart-pole", "gantry-crane", "pendubot", "two-link-arm"])
def test_every_models_fmi3_fmus_learn_as_the_fmi2_ones(models, name):
    """The same exact-learning loop on a model's FMI 2.0 and FMI 3.0 FMUs
    (documented plant mismatch, stepping to the instants): identical
    schedules trial by trial; and on a fixed 0.1 s grid with early return
    and event mode the same trials to 1e-12."""
    m = next(m for m in models if m["name"] == name)
    args = dict(trials=10, plant_params=m["plant_mismatch"], period=0.01)
    fmi3 = fmu_dir() / "fmi3"
    r2 = learn.learn(fmu_dir() / f"{m['plant']}.fmu", fmu_dir() / f"{m['learner']}.fmu", "exact", **args)
    r3 = learn.learn(fmi3 / f"{m['plant']}.fmu", fmi3 / f"{m['learner']}.fmu", "exact", **args)
    grid = learn.learn(fmi3 / f"{m['plant']}.fmu", fmi3 / f"{m['learner']}.fmu", "exact", grid=0.1, event_mode=True,
                       **args)
    assert r2["converged"] and r3["converged"] and grid["converged"]
    assert [h.next_schedule for h in r3["history"]] == [h.next_schedule for h in r2["history"]]
    assert (r3["learned_tf"], r3["terminal_error"]) == (r2["learned_tf"], r2["terminal_error"])
    assert grid["trials"] == r2["trials"]
    assert grid["learned_tf"] == pytest.approx(r2["learned_tf"], rel=1e-12)
    assert grid["terminal_error"] <= 1e-9
