"""The shaker system example (examples/shaker_system): the drive FMU built from the repository, the
SSP run by libcosim and the same system coupled on fmpy's low-level API, briefly."""

import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "examples", "shaker_system"))
import build  # noqa: E402
import run_fmpy  # noqa: E402
import run_ssp  # noqa: E402

STOP = 0.05  # s: the lowest particles are on the floor from the first steps
STEP = 1e-4


@pytest.fixture(scope="module")
def ssp(fmu_path, tmp_path_factory):
    return build.build(str(tmp_path_factory.mktemp("shaker_system")), fmu_path)


@pytest.fixture(scope="module")
def runs(ssp):
    folder = ssp["ssp_dir"]
    return dict(libcosim=run_ssp.run_libcosim(folder, STOP, STEP), fmpy=run_fmpy.run_fmpy(folder, STOP, STEP),
                ecos=run_ssp.run_ecos(folder, STOP, STEP),
                fmpy_ecos_clock=run_fmpy.run_fmpy(folder, STOP, STEP, clock="accumulated"),
                free=run_fmpy.run_fmpy(folder, STOP, STEP, coupled=False))


def test_drive_fmu_is_fmi2_compliant(ssp):
    r = subprocess.run([sys.executable, "-c",
                        "import sys; from fmu_manipulation_toolbox.cli.fmutool import fmutool; sys.exit(fmutool())",
                        "-input", ssp["drive_fmu"], "-check"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert r.returncode == 0, r.stdout
    assert "compliant with FMI-2.0" in r.stdout, r.stdout
    assert "ERROR" not in r.stdout, r.stdout


def test_ssp_archive_holds_the_structure_both_fmus_and_the_scene(ssp):
    import zipfile
    names = set(zipfile.ZipFile(ssp["ssp"]).namelist())
    assert {"SystemStructure.ssd", "resources/ShakerDrive.fmu", "resources/DemStepMonitor.fmu",
            "resources/shaker_bed.toml"} <= names, names


def test_both_masters_give_the_same_bits(runs):
    a, b = runs["libcosim"], runs["fmpy"]
    n = round(STOP / STEP)
    for k in run_fmpy.keys():
        assert len(a[k]) == len(b[k]) == n, k
        assert np.array_equal(a[k], b[k]), (k, np.max(np.abs(np.asarray(a[k], float) - np.asarray(b[k], float))))
    # The bed took the DEM steps of every communication step (h / dt = 10).
    assert b["bed.n_steps"][-1] == 10 * n


def test_ecos_runs_the_same_ssp_and_differs_only_by_its_clock(runs):
    # ecos counts time as t += h in doubles: the fmpy loop with that clock gives its bits exactly.
    a, b = runs["ecos"], runs["fmpy_ecos_clock"]
    for k in run_fmpy.keys():
        assert np.array_equal(a[k], b[k]), (k, np.max(np.abs(np.asarray(a[k], float) - np.asarray(b[k], float))))
    # Against libcosim's nanosecond clock the FMUs see step sizes a few ulp apart: the drive's
    # state differs in the last bits from the first steps on, and the bed, once the particles touch.
    c = runs["libcosim"]
    assert not np.array_equal(a["drive.position"], c["drive.position"])
    rel = np.max(np.abs(a["drive.position"] - c["drive.position"])) / np.max(np.abs(c["drive.position"]))
    assert 0 < rel < 1e-6, rel


def test_outputs_are_finite(runs):
    for name, r in runs.items():
        for k in run_fmpy.keys():
            assert np.all(np.isfinite(np.asarray(r[k], float))), (name, k)


def test_coupling_is_real_both_ways(runs):
    c, free = runs["fmpy"], runs["free"]
    # The bed follows the drive: its floor has moved by the integral of the armature velocity
    # (held over each step, so within one step's travel of the armature position).
    travel = np.max(np.abs(c["drive.velocity"])) * STEP
    assert np.max(np.abs(c["bed.wall_position"])) > 1e-5
    assert np.max(np.abs(c["bed.wall_position"] - c["drive.position"])) < 2 * travel + 1e-12
    # The bed loads the drive: a real floor force, pressing down (positive) on average.
    assert np.max(np.abs(c["bed.wall_force"])) > 0.01
    assert np.mean(c["bed.wall_force"]) > 0
    # And the drive feels it: the armature sits lower than without its load, by more than noise.
    diff = c["drive.position"] - free["drive.position"]
    assert np.max(np.abs(diff)) > 1e-5
    assert np.mean(diff) < 0
    # Without the feedback the bed is still driven: only the load path was cut.
    assert np.max(np.abs(free["bed.wall_position"])) > 1e-5


def test_drive_fmu_refuses_a_bad_parameter_with_a_logged_message(ssp):
    from fmpy.fmi1 import FMICallException
    log = run_fmpy.Log()
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode"):
        run_fmpy.run_fmpy(ssp["ssp_dir"], STOP, STEP, log=log, parameters={"drive.mass": 0.0})
    assert any(i == "drive" and s == 3 and "parameter mass = 0 must be finite and > 0" in m
               for i, s, c, m in log.records), log.text()
