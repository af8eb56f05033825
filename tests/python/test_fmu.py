"""DemStepMonitor.fmu driven by fmpy, the way users and other masters use it."""

import math
import os
import shutil

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Error)
from fmpy.validation import validate_fmu

from conftest import Log

SMALL = "impact"  # two spheres: fast


def simulate(fmu, **kw):
    """simulate_fmu, always with a logger callback: fmpy's printf proxy keeps one global logger, so
    a run with fmpy's default logger after a run with a custom one calls a freed callback (a crash
    in fmpy, whatever the FMU). Every run here passes its own."""
    kw.setdefault("logger", Log())
    return simulate_fmu(fmu, **kw)


def outputs(md):
    return [v.name for v in md.modelVariables if v.causality == "output"]


def vr(md, name):
    return next(v.valueReference for v in md.modelVariables if v.name == name)


def slave(md, unzipdir, log, name="slave", guid=None):
    """An FMU2Slave instantiated with a logger callback (through fmpy's printf proxy, as
    simulate_fmu does)."""
    import fmpy
    from ctypes import byref
    from fmpy.logging import addLoggerProxy

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(log)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
    addLoggerProxy(byref(callbacks))
    fmu = FMU2Slave(guid=guid or md.guid, unzipDirectory=unzipdir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu._test_callbacks = callbacks  # keep them alive
    return fmu, callbacks


# ---------------------------------------------------------------------------------------------
# validate_fmu, simulate_fmu
# ---------------------------------------------------------------------------------------------

def test_validate_fmu_reports_no_problem(fmu_path):
    assert validate_fmu(fmu_path) == []


def test_the_fmu_has_the_expected_layout(fmu_path):
    import zipfile
    with zipfile.ZipFile(fmu_path) as z:
        names = set(z.namelist())
    assert {"modelDescription.xml", "binaries/linux64/DemStepMonitor.so", "documentation/index.html"} <= names
    assert {f"resources/scenes/{s}.toml" for s in ["bed", "gas", "impact", "shaker", "wall_impact"]} <= names


def test_default_experiment_returns_every_output(fmu_path, model_description, log):
    md = model_description
    res = simulate(fmu_path, output=outputs(md), logger=log)
    de = md.defaultExperiment
    start, stop, step = float(de.startTime), float(de.stopTime), float(de.stepSize)
    assert set(res.dtype.names) == {"time"} | set(outputs(md))
    assert res["time"][0] == start
    assert res["time"][-1] == pytest.approx(stop, abs=1e-12)
    assert len(res) == round((stop - start) / step) + 1
    for name in outputs(md):
        col = res[name].astype(float)
        assert np.all(np.isfinite(col)), name
    # The default scene and its start values.
    assert np.all(res["n_particles"] > 100)
    dt = float(next(v.start for v in md.modelVariables if v.name == "dt"))
    # The step rule: h/n <= dt (1 + 1e-12); with fmpy's h = stepSize (+ rounding noise) exactly
    # stepSize/dt DEM steps per communication step.
    assert np.all(res["dt_used"][1:] <= dt * (1 + 1e-12))
    assert res["n_steps"][-1] == round((stop - start) / dt)
    assert np.all(np.diff(res["n_steps"]) > 0)
    assert np.all((res["fraction_rayleigh"] > 0) & (res["fraction_rayleigh"] < 1))
    assert res["kinetic_energy"].max() > 0
    # violation is latched per step; violation_count counts the violating checks.
    assert (res["violation_count"][-1] == 0) == (not res["violation"].any())
    assert not log.matching(3), log.dump()


def test_variable_step_sizes_as_other_masters_pick_them(fmu_path):
    # (stop - start)/500 and a last step that fmpy shortens to reach the stop time exactly.
    res = simulate(fmu_path, start_values={"scene": SMALL}, stop_time=0.0101, output_interval=0.0101 / 500,
                       output=["n_steps", "dt_used"])
    assert res["time"][-1] == pytest.approx(0.0101, abs=1e-15)
    assert np.all(res["dt_used"][1:] <= 1e-5 * (1 + 1e-12))
    res = simulate(fmu_path, start_values={"scene": SMALL}, stop_time=0.0105, output_interval=0.001,
                       output=["n_steps"])
    assert res["time"][-1] == pytest.approx(0.0105, abs=1e-15)


def test_fmu_copied_to_another_folder_runs_from_there(fmu_path, tmp_path, log):
    # A folder name with a space and a percent sign: the resource URI is percent-encoded.
    dest = tmp_path / "copied 100% here"
    dest.mkdir()
    copy = str(dest / "DemStepMonitor.fmu")
    shutil.copy(fmu_path, copy)
    unzipdir = tmp_path / "unzipped elsewhere"
    from fmpy import extract
    extract(copy, unzipdir=str(unzipdir))
    res = simulate(str(unzipdir), start_values={"scene": "bed"}, stop_time=0.002, debug_logging=True,
                       logger=log, output=["n_particles", "n_steps"])
    assert res["n_steps"][-1] >= 200
    resources = os.path.join(str(unzipdir), "resources")
    # The FMU found its resources folder in the copy and read the built-in scene from it.
    assert log.matching(0, "fmi2Instantiate: instance", f"resources: {resources}"), log.dump()
    assert log.matching(0, os.path.join(resources, "scenes", "bed.toml")), log.dump()


# ---------------------------------------------------------------------------------------------
# Start values: every parameter, and the input
# ---------------------------------------------------------------------------------------------

def run(fmu_path, stop=0.002, log=None, **start):
    return simulate(fmu_path, start_values=start, stop_time=stop, output_interval=1e-3, logger=log or Log(),
                        output=["n_particles", "n_steps", "dt_used", "fraction_rayleigh", "fraction_hertz",
                                "skin_ratio", "violation", "violation_flags", "violation_count", "v_rel_max",
                                "hertz_time", "wall_position", "scene", "check_neighbors"])


def check_scene(fmu_path, log):
    assert run(fmu_path, scene="impact")["n_particles"][-1] == 2
    assert run(fmu_path, scene="gas")["n_particles"][-1] > 2


def check_dt(fmu_path, log):
    res = run(fmu_path, scene=SMALL, dt=2e-6)
    assert res["dt_used"][-1] == pytest.approx(2e-6)
    assert res["n_steps"][-1] == 1000


def check_skin(fmu_path, log):
    a = run(fmu_path, scene=SMALL, skin=5e-4)["skin_ratio"][-1]
    b = run(fmu_path, scene=SMALL, skin=1e-3)["skin_ratio"][-1]
    assert b == pytest.approx(2 * a, rel=1e-12)


def check_nevery(fmu_path, log):
    # Every check violates (tiny fraction_r): the count is 1 (initialization) + steps / nevery.
    res = run(fmu_path, scene=SMALL, fraction_r=1e-9, warn=False, nevery=5)
    assert res["violation_count"][-1] == 1 + res["n_steps"][-1] // 5


def check_fraction_r(fmu_path, log):
    assert not run(fmu_path, scene=SMALL)["violation"].any()
    res = run(fmu_path, scene=SMALL, fraction_r=1e-9, log=log)
    assert res["violation"][-1] and res["violation_flags"][-1] & 1
    assert log.matching(1, "fmi2DoStep:", "Rayleigh time"), log.dump()


def check_fraction_h(fmu_path, log):
    res = run(fmu_path, scene=SMALL, fraction_h=1e-9, warn=False)
    assert res["violation_flags"][-1] & 2


def check_warn(fmu_path, log):
    run(fmu_path, scene=SMALL, fraction_r=1e-9, warn=False, log=log)
    assert not log.matching(1), log.dump()


def check_error(fmu_path, log):
    with pytest.raises(FMICallException, match="fmi2DoStep failed with status 3"):
        run(fmu_path, scene=SMALL, fraction_r=1e-9, error=True, log=log)
    assert log.matching(3, "fmi2DoStep:", "error = true", "Rayleigh time"), log.dump()


def check_vmax(fmu_path, log):
    res = run(fmu_path, scene=SMALL, vmax=100.0)
    assert res["v_rel_max"][-1] >= 200.0


def check_liggghts_compatible(fmu_path, log):
    a = run(fmu_path, scene=SMALL)["hertz_time"][-1]
    b = run(fmu_path, scene=SMALL, liggghts_compatible=True)["hertz_time"][-1]
    assert b / a == pytest.approx(2 ** 0.4, rel=1e-9)


def check_check_neighbors(fmu_path, log):
    res = run(fmu_path, scene="gas", check_neighbors=True)
    assert res["check_neighbors"].all()
    assert res["n_steps"][-1] == 200


def check_threads(fmu_path, log):
    # A gas big enough to be cut into several slabs: two threads give the same bits as one.
    import tempfile
    scene = os.path.join(tempfile.mkdtemp(), "big_gas.toml")
    with open(scene, "w") as f:
        f.write("""domain = { lo = [0.0, 0.0, 0.0], hi = [0.12, 0.12, 0.12], periodic = [true, true, true] }
[[material]]
youngs_modulus = 5e6
poisson_ratio = 0.45
density = 2500.0
[pair]
restitution = [[0.9]]
friction = [[0.5]]
[[particles]]
count = 8000
radius = [0.0018, 0.0022]
velocity = { mean = [0.0, 0.0, 0.0], sigma = 1.0 }
seed = 3
""")
    one = simulate(fmu_path, start_values={"scene": scene, "threads": 1}, stop_time=0.001, output_interval=1e-3,
                   logger=Log(), output=["kinetic_energy", "n_contacts"])
    two = simulate(fmu_path, start_values={"scene": scene, "threads": 2}, stop_time=0.001, output_interval=1e-3,
                   logger=log, debug_logging=True, output=["kinetic_energy", "n_contacts"])
    assert log.matching(0, "8000 particles", "2 thread(s)"), log.dump()
    assert one["kinetic_energy"][-1] == two["kinetic_energy"][-1]
    assert one["n_contacts"][-1] == two["n_contacts"][-1] > 0


def check_max_particle_steps(fmu_path, log):
    # 100 DEM steps per communication step on 2 particles: 200 particle-steps. At the limit it runs;
    # one below, fmi2DoStep is refused with the figures.
    res = run(fmu_path, scene=SMALL, max_particle_steps=200.0)
    assert res["n_steps"][-1] == 200
    with pytest.raises(FMICallException, match="fmi2DoStep failed with status 3"):
        run(fmu_path, scene=SMALL, max_particle_steps=199.0, log=log)
    assert log.matching(3, "fmi2DoStep:", "100 DEM steps", "2 particles", "max_particle_steps = 1.99e2"), log.dump()


def check_integrator(fmu_path, log):
    # The head-on impact at e = 0.9 through its contact (about 50 DEM steps at dt = 1e-5): the
    # rebound's kinetic energy is e^2 times the impact's. The schemes differ; the second-order one
    # meets it to 1e-3 (its rebound speed error at 50 steps per contact is below 2e-4 wherever the
    # touch falls within a step: docs/accuracy/order.csv).
    def kinetic(integrator):
        res = simulate(fmu_path, start_values={"scene": SMALL, "integrator": integrator}, stop_time=0.01,
                       output_interval=1e-3, logger=Log(), output=["kinetic_energy", "n_contacts"])
        assert res["n_contacts"][-1] == 0
        return res["kinetic_energy"][0], res["kinetic_energy"][-1]
    k0, ligg = kinetic("liggghts")
    k0b, second = kinetic("second_order")
    assert k0 == k0b
    assert ligg != second
    assert abs(second / k0 - 0.81) < 1e-3, (ligg / k0, second / k0)
    with pytest.raises(FMICallException):
        simulate(fmu_path, start_values={"scene": SMALL, "integrator": "verlet"}, stop_time=0.001, logger=log)
    assert log.matching(fmi2Error, "'integrator' (String vr 17)", '"verlet" is not an integrator', '"liggghts" or "second_order"'), log.dump()


def check_wall_velocity(fmu_path, log):
    a = run(fmu_path, scene="shaker")["wall_position"][-1]
    b = run(fmu_path, scene="shaker", wall_velocity=0.1)["wall_position"][-1]
    assert b - a == pytest.approx(0.1 * 0.002, rel=1e-9)


DRUM = os.path.join(os.path.dirname(__file__), "..", "..", "examples", "mesh_scenes", "drum.toml")


def check_wall_angular_velocity(fmu_path, log):
    # The driven drum turns at its own omega plus the input; the bed exerts a torque on it.
    out = ["wall_angle", "wall_torque"]
    a = simulate(fmu_path, start_values={"scene": DRUM}, stop_time=0.002, output_interval=1e-3, logger=log, output=out)
    b = simulate(fmu_path, start_values={"scene": DRUM, "wall_angular_velocity": 1.5}, stop_time=0.002,
                 output_interval=1e-3, logger=log, output=out)
    assert a["wall_angle"][-1] == pytest.approx(4.2 * 0.002, rel=1e-9)
    assert b["wall_angle"][-1] - a["wall_angle"][-1] == pytest.approx(1.5 * 0.002, rel=1e-9)
    assert np.isfinite(b["wall_torque"]).all()


def run_auto(fmu_path, log=None, **start):
    return simulate(fmu_path, start_values=start, stop_time=0.003, output_interval=1e-3, logger=log or Log(),
                    debug_logging=log is not None,
                    output=["n_steps", "n_steps_interval", "dt_used", "dt_min_used", "dt_max_used", "dt_limit",
                            "fraction_h_used", "fraction_r_used", "violation_flags"])


def check_auto_step(fmu_path, log):
    # dt far above the limit: the limit sets the steps, every interval ends on its point.
    res = run_auto(fmu_path, scene=SMALL, dt=1e-3, auto_step=True, warn=False)
    assert (res["dt_max_used"][1:] <= 0.9 * res["dt_limit"][:-1].clip(min=res["dt_limit"][1:]) * (1 + 1e-12)).all(), res
    assert (res["dt_min_used"][1:] > 0).all()
    assert (np.diff(res["n_steps"]) == res["n_steps_interval"][1:]).all()
    assert res["n_steps_interval"][-1] >= 1e-3 / res["dt_max_used"][-1] * (1 - 1e-12)
    fixed = run_auto(fmu_path, scene=SMALL, dt=1e-5)
    assert (fixed["dt_min_used"][1:] == 1e-5).all() and (fixed["n_steps_interval"][1:] == 100).all()


def check_safety(fmu_path, log):
    a = run_auto(fmu_path, scene=SMALL, dt=1e-3, auto_step=True, warn=False, safety=0.9)
    b = run_auto(fmu_path, scene=SMALL, dt=1e-3, auto_step=True, warn=False, safety=0.45)
    assert b["n_steps"][-1] >= 2 * a["n_steps"][-1] - 3
    assert b["dt_max_used"][1] == pytest.approx(0.5 * a["dt_max_used"][1], rel=1e-6)


def check_target_error(fmu_path, log):
    off = run_auto(fmu_path, scene=SMALL)
    assert off["fraction_h_used"][-1] == 0.1 and off["fraction_r_used"][-1] == 0.1
    coarse = run_auto(fmu_path, scene=SMALL, target_error=1e-2, warn=False, log=log)
    fine = run_auto(fmu_path, scene=SMALL, target_error=1e-4, warn=False)
    assert 0 < fine["fraction_h_used"][-1] < coarse["fraction_h_used"][-1]
    assert 0 < fine["fraction_r_used"][-1] < coarse["fraction_r_used"][-1]
    assert log.matching(0, "target_error = 1e-2", "fraction_h = "), log.dump()
    # With the adaptive step the target's fractions set the steps.
    auto = run_auto(fmu_path, scene=SMALL, dt=1e-3, auto_step=True, target_error=1e-3, warn=False)
    assert auto["dt_max_used"][-1] <= 0.9 * auto["fraction_r_used"][-1] * 2.518503449048551e-4 * (1 + 1e-9)


CHECKS = {name[len("check_"):]: f for name, f in dict(globals()).items() if name.startswith("check_")}


def test_every_parameter_and_input_has_a_start_value_check(model_description):
    settable = {v.name for v in model_description.modelVariables if v.causality in ("parameter", "input")}
    assert settable == set(CHECKS)


@pytest.mark.parametrize("name", sorted(CHECKS))
def test_start_value_takes_effect(fmu_path, log, name):
    CHECKS[name](fmu_path, log)


# ---------------------------------------------------------------------------------------------
# The low-level FMU2Slave API
# ---------------------------------------------------------------------------------------------

def full_sequence(md, unzipdir, log, name):
    fmu, _ = slave(md, unzipdir, log, name=name)
    fmu.instantiate(loggingOn=False, callbacks=fmu._test_callbacks)
    # The default scene (2000 particles): the library is unloaded after freeInstance and loaded
    # again, with whatever the simulation of a large scene left behind.
    fmu.setString([vr(md, "scene")], ["bed"])
    fmu.setupExperiment(startTime=0.0, stopTime=0.01)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    t, h = 0.0, 1e-3
    for k in range(10):
        fmu.setReal([vr(md, "wall_velocity")], [0.0])
        fmu.doStep(currentCommunicationPoint=k * h, communicationStepSize=(k + 1) * h - k * h)
    values = fmu.getReal([vr(md, n) for n in ["fraction_rayleigh", "fraction_hertz", "skin_ratio", "kinetic_energy"]])
    steps = fmu.getInteger([vr(md, "n_steps")])[0]
    viol = fmu.getBoolean([vr(md, "violation")])[0]
    assert fmu.getRealStatus(2) == pytest.approx(0.01, abs=1e-15)  # fmi2LastSuccessfulTime
    assert fmu.getBooleanStatus(3) is False or fmu.getBooleanStatus(3) == 0  # fmi2Terminated
    fmu.terminate()
    fmu.freeInstance()
    return values, steps, viol


def test_fmu2slave_full_sequence_twice_in_one_process(model_description, unzipped, log):
    first = full_sequence(model_description, unzipped, log, "first")
    second = full_sequence(model_description, unzipped, log, "second")
    assert first == second, "the same run twice gives the same numbers"
    # n = the smallest number of DEM steps with h/n <= dt (1 + 1e-12), for each h = (k+1) 1e-3 - k 1e-3:
    # 100 each, although h carries rounding noise.
    expected = sum(next(n for n in range(1, 1000) if ((k + 1) * 1e-3 - k * 1e-3) / n <= 1e-5 * (1 + 1e-12)) for k in range(10))
    assert expected == 1000
    assert first[1] == expected
    assert all(math.isfinite(v) and v > 0 for v in first[0])
    assert not log.matching(3), log.dump()


def test_two_instances_at_once(model_description, unzipped, log):
    a, _ = slave(model_description, unzipped, log, name="a")
    b, _ = slave(model_description, unzipped, log, name="b")
    for fmu, dt in ((a, 1e-5), (b, 2e-6)):
        fmu.instantiate(callbacks=fmu._test_callbacks)
        fmu.setString([vr(model_description, "scene")], [SMALL])
        fmu.setReal([vr(model_description, "dt")], [dt])
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
    for k in range(5):
        a.doStep(k * 1e-3, 1e-3)
        b.doStep(k * 1e-3, 1e-3)
    assert a.getInteger([vr(model_description, "n_steps")])[0] == 500
    assert b.getInteger([vr(model_description, "n_steps")])[0] == 2500
    for fmu in (a, b):
        fmu.terminate()
        fmu.fmi2FreeInstance(fmu.component)  # free both before the library is unloaded
    a.freeLibrary()
    b.freeLibrary()


# ---------------------------------------------------------------------------------------------
# Refused calls: status fmi2Error, the reason logged through the logger callback
# ---------------------------------------------------------------------------------------------

def test_wrong_call_order_is_refused_with_a_logged_message(model_description, unzipped, log):
    fmu, _ = slave(model_description, unzipped, log, name="order")
    fmu.instantiate(callbacks=fmu._test_callbacks)
    with pytest.raises(FMICallException, match="fmi2DoStep failed with status 3"):
        fmu.doStep(0.0, 1e-3)
    assert log.matching(fmi2Error, "fmi2DoStep: illegal call sequence: not allowed in state Instantiated"), log.dump()
    with pytest.raises(FMICallException, match="fmi2GetReal"):
        fmu.getReal([vr(model_description, "fraction_rayleigh")])
    assert log.matching(fmi2Error, "fmi2GetReal: illegal call sequence"), log.dump()
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode"):
        fmu.exitInitializationMode()
    # The refused calls changed nothing: the normal sequence still works.
    fmu.setString([vr(model_description, "scene")], [SMALL])
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 1e-3)
    with pytest.raises(FMICallException):
        fmu.doStep(0.5, 1e-3)
    assert log.matching(fmi2Error, "fmi2DoStep: currentCommunicationPoint = 5.00000000000000000e-1 does not match"), log.dump()
    with pytest.raises(FMICallException):
        fmu.doStep(1e-3, 0.0)
    assert log.matching(fmi2Error, "communicationStepSize = 0e0 must be finite and > 0")
    fmu.terminate()
    fmu.freeInstance()


def test_bad_values_are_refused_with_a_logged_message(model_description, unzipped, log):
    md = model_description
    fmu, _ = slave(md, unzipped, log, name="values")
    fmu.instantiate(callbacks=fmu._test_callbacks)
    cases = [
        (lambda: fmu.setReal([vr(md, "dt")], [float("nan")]), "fmi2SetReal: 'dt' (Real vr 2): value NaN is not finite"),
        (lambda: fmu.setReal([vr(md, "dt")], [0.0]), "'dt' (Real vr 2): value 0e0 must be greater than 0"),
        (lambda: fmu.setReal([vr(md, "wall_velocity")], [float("inf")]), "'wall_velocity'"),
        (lambda: fmu.setInteger([vr(md, "nevery")], [0]), "'nevery' (Integer vr 4): value 0 is below its min = 1"),
        (lambda: fmu.setString([vr(md, "scene")], [""]), "'scene' (String vr 1): must not be empty"),
        (lambda: fmu.setString([vr(md, "integrator")], ["Second_Order"]), "'integrator' (String vr 17): \"Second_Order\" is not an integrator"),
        (lambda: fmu.setReal([vr(md, "fraction_rayleigh")], [0.5]), "fmi2SetReal: 'fraction_rayleigh' (Real vr 200) is an output: only parameters and inputs can be set"),
        (lambda: fmu.setReal([9999], [1.0]), "fmi2SetReal: unknown value reference 9999"),
        (lambda: fmu.setReal([vr(md, "skin")], [0.0]), "'skin' (Real vr 3): value 0e0 must be greater than 0"),
        (lambda: fmu.setReal([vr(md, "vmax")], [1e308]), "'vmax' (Real vr 9): value 1e308 is too large (the relative speed 2 vmax would overflow)"),
        (lambda: fmu.setReal([vr(md, "safety")], [0.0]), "'safety' (Real vr 15): value 0e0 must be greater than 0"),
        (lambda: fmu.setReal([vr(md, "safety")], [1.5]), "'safety' (Real vr 15): value 1.5e0 is above its max = 1"),
        (lambda: fmu.setReal([vr(md, "target_error")], [1e-7]), "'target_error' (Real vr 16): value 1e-7 is below 1e-4, the smallest error"),
        (lambda: fmu.setReal([vr(md, "target_error")], [-1.0]), "'target_error' (Real vr 16): value -1e0 is below its min = 0"),
    ]
    for call, text in cases:
        with pytest.raises(FMICallException):
            call()
        assert log.matching(fmi2Error, text), f"{text!r} not logged:\n{log.dump()}"
    fmu.setString([vr(md, "scene")], [SMALL])
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        fmu.setReal([vr(md, "skin")], [1e-3])
    assert log.matching(fmi2Error, "parameter 'skin' (vr 3) is fixed"), log.dump()
    assert fmu.getReal([vr(md, "dt")]) == [1e-5], "nothing bad was written"
    fmu.terminate()
    fmu.freeInstance()


def in_initialization_mode(md, unzipped, log, name, start=(), stop=None):
    """A slave in initialization mode (the small scene), with (vr name, value) Real start values."""
    fmu, _ = slave(md, unzipped, log, name=name)
    fmu.instantiate(callbacks=fmu._test_callbacks)
    fmu.setString([vr(md, "scene")], [SMALL])
    for k, v in start:
        fmu.setReal([vr(md, k)], [v])
    fmu.setupExperiment(startTime=0.0, stopTime=stop)
    fmu.enterInitializationMode()
    return fmu


def initialized(md, unzipped, log, name, start=(), stop=None):
    """As `in_initialization_mode`, through fmi2ExitInitializationMode."""
    fmu = in_initialization_mode(md, unzipped, log, name, start, stop)
    fmu.exitInitializationMode()
    return fmu


def test_a_step_past_stop_time_is_refused(model_description, unzipped, log):
    fmu = initialized(model_description, unzipped, log, "stop", stop=2e-3)
    fmu.doStep(0.0, 1e-3)
    fmu.doStep(1e-3, 1e-3)
    with pytest.raises(FMICallException, match="fmi2DoStep failed with status 3"):
        fmu.doStep(2e-3, 1e-3)
    assert log.matching(fmi2Error, "fmi2DoStep: the step from 2e-3 s to 3e-3 s would end after stopTime = 2e-3 s"), log.dump()
    # Refused before anything was computed: the outputs are those of t = 2e-3.
    assert fmu.getInteger([vr(model_description, "n_steps")])[0] == 200
    fmu.terminate()
    fmu.freeInstance()


def test_a_step_of_too_many_dem_steps_is_refused_at_once(model_description, unzipped, log):
    import time
    fmu = initialized(model_description, unzipped, log, "tiny-dt", start=[("dt", 1e-300)])
    t0 = time.monotonic()
    with pytest.raises(FMICallException, match="fmi2DoStep failed with status 3"):
        fmu.doStep(0.0, 1e-3)
    assert time.monotonic() - t0 < 5.0, "refused, not run"
    assert log.matching(fmi2Error, "communicationStepSize = 1e-3 s needs more than 1000000000 DEM steps of dt = 1e-300 s"), log.dump()
    # Refused before anything was computed: with a usable dt (tunable) the run goes on.
    fmu.setReal([vr(model_description, "dt")], [1e-5])
    fmu.doStep(0.0, 1e-3)
    assert fmu.getInteger([vr(model_description, "n_steps")])[0] == 100
    fmu.terminate()
    fmu.freeInstance()


def test_exit_initialization_mode_repeats_the_warning_it_returns(model_description, unzipped, log):
    md = model_description
    # dt far above the impact's limits: a violation at t = 0.
    fmu = in_initialization_mode(md, unzipped, log, "init-warning", start=[("dt", 1e-4)])
    fmu.getReal([vr(md, "fraction_rayleigh")])  # initializes the model (and warns)
    assert log.matching(1, "fmi2GetReal: t = 0", "Rayleigh time"), log.dump()
    status = fmu.fmi2ExitInitializationMode(fmu.component)
    assert status == 1, status  # fmi2Warning
    assert log.matching(1, "fmi2ExitInitializationMode (as at initialization): t = 0", "Rayleigh time"), log.dump()
    fmu.terminate()
    fmu.freeInstance()


def one_block_scene(side, youngs, count, radius):
    """A scene file's text: one material, no gravity, a cube of the given side filled by one
    generated block."""
    return f"""
domain = {{ lo = [0.0, 0.0, 0.0], hi = [{side}, {side}, {side}] }}
[[material]]
youngs_modulus = {youngs}
poisson_ratio = 0.3
density = 2500.0
[pair]
restitution = [[0.9]]
friction = [[0.5]]
[[particles]]
count = {count}
radius = {radius}
material = 1
region = {{ lo = [0.0, 0.0, 0.0], hi = [{side}, {side}, {side}] }}
seed = 1
"""


@pytest.mark.parametrize("youngs, needle", [
    ("1e308", "fraction_hertz = inf"),   # Y^2 overflows in the Hertz time's prefactor: t_h = 0
    ("1e-300", "hertz_time = inf"),      # Y^2 underflows: the Hertz time overflows (it read as "never")
])
def test_a_check_beyond_double_precision_is_an_error_not_an_infinite_output(fmu_path, tmp_path, youngs, needle):
    log = Log()
    scene = tmp_path / "extreme.toml"
    scene.write_text(one_block_scene(0.1, youngs, count=2, radius=0.005) + "velocity = { mean = [1.0, 0.0, 0.0], sigma = 0.0 }\n")
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode"):
        simulate(fmu_path, start_values={"scene": str(scene)}, stop_time=1e-3, logger=log)
    assert log.matching(fmi2Error, "the time-step check is not finite", needle, "extreme.toml"), log.dump()


def test_a_scene_beyond_the_memory_left_is_refused_not_aborted(fmu_path, tmp_path):
    """The process keeps running (an allocation failure would abort it, master and all): under a
    3 GB address-space limit, 10^8 particles (about 51 GB) are refused at initialization."""
    import subprocess
    import sys
    scene = tmp_path / "huge.toml"
    scene.write_text(one_block_scene(10.0, "5e6", count=100_000_000, radius=0.001))
    script = f"""
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
messages = []
def logger(env, instance, status, category, message):
    messages.append(message.decode(errors="replace"))
try:
    simulate_fmu({fmu_path!r}, start_values={{"scene": {str(scene)!r}}}, stop_time=1e-3, logger=logger)
    print("NO ERROR")
except FMICallException as e:
    print("REFUSED", e)
print("\\n".join(messages))
"""
    r = subprocess.run([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=120)
    assert r.returncode == 0, f"the master process died (status {r.returncode}):\n{r.stdout}"
    assert "REFUSED" in r.stdout and "fmi2ExitInitializationMode" in r.stdout, r.stdout
    assert "the scene's 100000000 particles need about 51.20 GB" in r.stdout, r.stdout


def test_wrong_guid_is_refused_at_instantiation(model_description, unzipped, log):
    fmu, _ = slave(model_description, unzipped, log, name="guid", guid="{not-the-guid}")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(callbacks=fmu._test_callbacks)
    assert log.matching(fmi2Error, "fmi2Instantiate: wrong GUID \"{not-the-guid}\"", model_description.guid), log.dump()
    fmu.freeLibrary()


def test_percent_in_a_message_reaches_fmpy_unchanged(fmu_path, log):
    with pytest.raises(FMICallException):
        simulate(fmu_path, start_values={"scene": "no%such%sscene%d"}, stop_time=0.001, logger=log)
    assert log.matching(fmi2Error, "fmi2ExitInitializationMode: initialization failed", "no%such%sscene%d"), log.dump()
