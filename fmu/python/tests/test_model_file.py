"""FMUs packed from a model file (``pack --model-file models/two-mass-drive.toml
--out-dir $FMU_DIR/files``, which ``fmu/test.sh`` runs): the same generic
binaries as every registry model's FMUs, the file in ``resources/model.toml``.
fmpy validates them; an fmpy-driven learning loop with the exact learner on
the plant FMU with the file's documented plant (``[learn] plant``) equals
``mintime learn --model-file`` to the bit, trial for trial; and the FMI 3.0
FMUs learn as the FMI 2.0 ones."""

from __future__ import annotations

import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

import learn
from conftest import ROOT, cargo_json, fmu_dir, write_report

MODEL_FILE = ROOT / "models" / "two-mass-drive.toml"


def _mintime(*args: str) -> dict:
    return cargo_json("-p", "mintime-host", "--", *args)


@pytest.fixture(scope="module")
def table() -> dict:
    return _mintime("models", "--file", str(MODEL_FILE), "--json")["models"][0]


@pytest.fixture(scope="module")
def reference() -> dict:
    return _mintime("learn", "--model-file", str(MODEL_FILE), "--learner", "exact", "--json")


def _paths(version: int = 2):
    d = fmu_dir() / "files"
    if version == 3:
        d = d / "fmi3"
    plant, learner = d / "TwoMassDrive.fmu", d / "TwoMassDriveLearner.fmu"
    for p in (plant, learner):
        assert p.is_file(), f"{p} is missing: fmu/test.sh packs it with pack --model-file {MODEL_FILE}"
    return plant, learner


@pytest.mark.parametrize("version", [2, 3])
def test_the_files_fmus_validate_and_carry_the_file(version, table):
    for path in _paths(version):
        assert validate_fmu(str(path)) == [], path
        with zipfile.ZipFile(path) as z:
            assert z.read("resources/model.toml") == MODEL_FILE.read_bytes()
        md = read_model_description(str(path))
        names = {v.name for v in md.modelVariables}
        # The file's parameters, by name, with its nominal values.
        for p in table["params"]:
            assert p["name"] in names, (path, p["name"])
            start = next(v.start for v in md.modelVariables if v.name == p["name"])
            assert float(start) == p["default"], (path, p["name"])


def test_fmpy_learning_equals_mintime_learn_with_the_file(table, reference):
    plant, learner = _paths()
    report = learn.learn(plant, learner, "exact", trials=10, plant_params=table["plant_mismatch"], period=0.01)
    write_report("model-file two-mass-drive", {
        "fmu_tf": report["learned_tf"], "reference_tf": reference["learned_tf"],
        "difference": abs(report["learned_tf"] - reference["learned_tf"]),
        "fmu_trials": report["trials"], "reference_trials": reference["trials"],
        "terminal_error": report["terminal_error"], "wall_time_s": report["wall_time_s"],
        "reference": "mintime learn --model-file models/two-mass-drive.toml --learner exact"})
    print(f"two-mass-drive from its file: FMU tf {report['learned_tf']!r} in {report['trials']} trials "
          f"(terminal {report['terminal_error']:.1e}); mintime learn --model-file: {reference['learned_tf']!r} "
          f"in {reference['trials']} trials")
    assert reference["converged"] and report["converged"]
    assert report["trials"] == reference["trials"] <= 10
    assert report["learned_tf"] == reference["learned_tf"]
    assert report["intervals"] == reference["intervals"]
    assert report["terminal_error"] == reference["terminal_error"] <= 1e-9
    # Trial for trial: each trial's tf and terminal error as the CLI's.
    for fmu_trial, cli_trial in zip(report["history"], reference["history"]):
        assert fmu_trial.tf == cli_trial["tf"], (fmu_trial, cli_trial)
        assert fmu_trial.terminal_error == cli_trial["terminal_error"], (fmu_trial, cli_trial)


def test_the_files_fmi3_fmus_learn_as_the_fmi2_ones(table):
    runs = [learn.learn(*_paths(v), "exact", trials=10, plant_params=table["plant_mismatch"], period=0.01)
            for v in (2, 3)]
    assert runs[0]["trials"] == runs[1]["trials"]
    assert runs[0]["learned_tf"] == runs[1]["learned_tf"]
    assert runs[0]["intervals"] == runs[1]["intervals"]
