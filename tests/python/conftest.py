"""Shared fixtures: the packaged FMU (built with the packager `make fmu` uses) and a logger that
records what the FMU logs."""

import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DEFAULT_FMU = os.path.join(ROOT, "target", "fmu", "DemStepMonitor.fmu")


@pytest.fixture(scope="session")
def fmu_path():
    """target/fmu/DemStepMonitor.fmu, (re)built by `cargo run -p xtask -- fmu` (a no-op when it is
    up to date). DEMSTEPMONITOR_FMU=path uses that FMU instead, as is."""
    given = os.environ.get("DEMSTEPMONITOR_FMU")
    if given:
        assert os.path.isfile(given), f"DEMSTEPMONITOR_FMU={given} does not exist"
        return given
    cargo = os.environ.get("CARGO", "cargo")
    r = subprocess.run([cargo, "run", "-q", "-p", "xtask", "--", "fmu"], cwd=ROOT,
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert r.returncode == 0, f"building the FMU failed:\n{r.stdout}"
    # "wrote <path> (...)": the packager knows where the target directory is.
    wrote = [line.split(" ", 2)[1] for line in r.stdout.splitlines() if line.startswith("wrote ")]
    path = wrote[-1] if wrote else DEFAULT_FMU
    assert os.path.isfile(path), r.stdout
    return path


@pytest.fixture(scope="session")
def model_description(fmu_path):
    from fmpy import read_model_description
    return read_model_description(fmu_path)


@pytest.fixture(scope="session")
def unzipped(fmu_path, tmp_path_factory):
    from fmpy import extract
    return extract(fmu_path, unzipdir=str(tmp_path_factory.mktemp("unzipped")))


class Log:
    """A logger callback for fmpy (the FMU's messages, after fmpy's printf proxy)."""

    def __init__(self):
        self.records = []

    def __call__(self, env, instance, status, category, message):
        self.records.append((status, category.decode(), message.decode(errors="replace")))

    def matching(self, status, *needles):
        return [r for r in self.records if r[0] == status and all(n in r[2] for n in needles)]

    def dump(self):
        return "\n".join(f"[{s} {c}] {m}" for s, c, m in self.records)


@pytest.fixture
def log():
    return Log()
