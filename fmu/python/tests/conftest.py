"""Fixtures: the packed FMUs (``FMU_DIR``, default ``$CARGO_TARGET_DIR/fmu``
or ``target/fmu``), fmpy helpers, and the reference learned tf."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
sys.path.insert(0, str(HERE.parent))

import learn  # noqa: E402

learn.echo_log(False)


def fmu_dir() -> Path:
    d = os.environ.get("FMU_DIR")
    return Path(d) if d else learn.default_fmu_dir()


@pytest.fixture(scope="session")
def acrobot_path() -> Path:
    p = fmu_dir() / "Acrobot.fmu"
    assert p.is_file(), f"{p} is missing: run `cargo run -p mintime-fmu --release --bin pack` first"
    return p


@pytest.fixture(scope="session")
def learner_path() -> Path:
    p = fmu_dir() / "BangBangLearner.fmu"
    assert p.is_file(), f"{p} is missing: run `cargo run -p mintime-fmu --release --bin pack` first"
    return p


@pytest.fixture(scope="session")
def acrobot(acrobot_path):
    f = learn.Fmu(acrobot_path)
    yield f
    f.cleanup()


@pytest.fixture(scope="session")
def learner(learner_path):
    f = learn.Fmu(learner_path)
    yield f
    f.cleanup()


@pytest.fixture(scope="session")
def acrobot3():
    """The FMI 3.0 plant (``FMU_DIR/fmi3/Acrobot.fmu``)."""
    f = learn.Fmu(fmu_dir() / "fmi3" / "Acrobot.fmu")
    yield f
    f.cleanup()


@pytest.fixture(scope="session")
def learner3():
    """The FMI 3.0 learner (``FMU_DIR/fmi3/BangBangLearner.fmu``)."""
    f = learn.Fmu(fmu_dir() / "fmi3" / "BangBangLearner.fmu")
    yield f
    f.cleanup()


@pytest.fixture
def log():
    """The log of the FMUs since the test started: (instance, status, category, message)."""
    start = len(learn.LOG)

    class View:
        def entries(self):
            return learn.LOG[start:]

        def messages(self, instance=None, status=None):
            return [
                m
                for (i, s, _c, m) in self.entries()
                if (instance is None or i == instance) and (status is None or s == status)
            ]

    return View()


def extract_binary(fmu: Path, dest: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        names = [n for n in z.namelist() if n.startswith("binaries/linux64/")]
        assert len(names) == 1, names
        z.extract(names[0], dest)
        return dest / names[0]


def _cargo(*args: str, timeout: float = 1800) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["cargo", "run", "-q", "--release", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def cargo_json(*args: str) -> dict | list:
    """The JSON that ``cargo run -q --release ARGS`` prints; a failed run
    fails the test with its stderr."""
    run = _cargo(*args)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


_REFERENCE: dict[str, dict] = {}


def reference(learner_kind: str) -> dict:
    """The learned tf, trials and intervals of `mintime learn --learner KIND
    --json` when the host
    has that command, else of the core's learner on the core's simulated
    plant (`fmu/examples/reference.rs`). ``MINTIME_REFERENCE=example``
    forces the latter."""
    if learner_kind in _REFERENCE:
        return _REFERENCE[learner_kind]
    result = None
    if os.environ.get("MINTIME_REFERENCE") != "example":
        probe = _cargo("-p", "mintime-host", "--", "learn", "--help")
        if probe.returncode == 0:
            run = _cargo("-p", "mintime-host", "--", "learn", "--learner", learner_kind, "--json")
            try:
                data = json.loads(run.stdout)
                result = {"learned_tf": float(data["learned_tf"]), "trials": data.get("trials"),
                          "intervals": [float(v) for v in data["intervals"]], "source": "mintime learn"}
            except (ValueError, KeyError, TypeError):
                print(f"mintime learn gave no learned_tf (rc {run.returncode}): {run.stderr[-500:]}")
    if result is None:
        run = _cargo("-p", "mintime-fmu", "--example", "reference", "--", learner_kind)
        assert run.returncode == 0, run.stderr
        data = json.loads(run.stdout)
        result = {
            "learned_tf": data["learned_tf"],
            "trials": data["trials"],
            "intervals": data["intervals"],
            "source": "fmu/examples/reference.rs (core learner + SimulatedPlant)",
        }
    _REFERENCE[learner_kind] = result
    return result


def write_report(name: str, data: dict) -> None:
    """Appends a measured figure to FMU_DIR/test-report.jsonl."""
    with open(fmu_dir() / "test-report.jsonl", "a") as f:
        f.write(json.dumps({"test": name, **data}) + "\n")
