"""FMU states through fmpy, the roll-back and checkpoint examples, and the same bits of the driven
wall in every master."""

import json
import os
import subprocess
import sys

from fmpy import simulate_fmu
from fmpy.fmi2 import FMU2Slave

from conftest import ROOT, Log
from test_other_masters import run_script

EXAMPLES = os.path.join(ROOT, "examples")


def bench_scene(name):
    return os.path.join(ROOT, "bench", "scenes", name + ".toml")


def record(fmu, md, t0, h, n):
    """n communication steps of size h from t0: every output, exactly, at every point."""
    outs = [v for v in md.modelVariables if v.causality == "output"]
    rows = []
    for k in range(n):
        t = t0 + k * h
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=t0 + (k + 1) * h - t)
        row = []
        for v in outs:
            if v.type == "Real":
                row.append(fmu.getReal([v.valueReference])[0].hex())
            elif v.type == "Integer":
                row.append(fmu.getInteger([v.valueReference])[0])
            else:
                row.append(fmu.getBoolean([v.valueReference])[0])
        rows.append(row)
    return rows


def test_fmpy_restores_states_bit_for_bit(model_description, unzipped):
    md = model_description
    vr = {v.name: v.valueReference for v in md.modelVariables}

    def new(name):
        f = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        f.instantiate()
        return f

    f = new("a")
    f.setString([vr["scene"]], [bench_scene("shaker_small")])
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    h = 2e-3
    record(f, md, 0.0, h, 10)
    state = f.getFMUstate()
    first = record(f, md, 10 * h, h, 10)
    f.setFMUstate(state)
    assert record(f, md, 10 * h, h, 10) == first
    blob = f.serializeFMUstate(state)
    f.freeFMUstate(state)
    # Into a fresh instance, reusing a state it holds already (fmpy passes it for reuse).
    g = new("b")
    own = g.getFMUstate()
    restored = g.deSerializeFMUstate(blob, own)
    g.setFMUstate(restored)
    assert record(g, md, 10 * h, h, 10) == first
    g.freeFMUstate(restored)
    for x in (f, g):
        x.terminate()
        x.freeInstance()


def test_a_rerun_from_a_state_matches_simulate_fmu(fmu_path, model_description, unzipped):
    """Steps redone after fmi2SetFMUstate give the bits of an uninterrupted simulate_fmu run."""
    h = 1e-3
    full = simulate_fmu(fmu_path, start_values={"scene": "gas"}, stop_time=0.01, output_interval=h, logger=Log(),
                        output=["kinetic_energy", "n_steps"])
    md = model_description
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="half")
    f.instantiate()
    f.setString([vr["scene"]], ["gas"])
    f.setupExperiment(startTime=0.0, stopTime=0.01)
    f.enterInitializationMode()
    f.exitInitializationMode()
    for k in range(5):
        f.doStep(currentCommunicationPoint=k * h, communicationStepSize=(k + 1) * h - k * h)
    ke, = f.getReal([vr["kinetic_energy"]])
    assert ke == full["kinetic_energy"][5]
    state = f.getFMUstate()
    for k in range(5, 10):
        f.doStep(currentCommunicationPoint=k * h, communicationStepSize=(k + 1) * h - k * h)
    f.setFMUstate(state)
    for k in range(5, 10):
        f.doStep(currentCommunicationPoint=k * h, communicationStepSize=(k + 1) * h - k * h)
        assert f.getReal([vr["kinetic_energy"]])[0] == full["kinetic_energy"][k + 1]
    f.freeFMUstate(state)
    f.terminate()
    f.freeInstance()


def test_rollback_example_reaches_the_stop_time_where_the_fixed_dt_fails(fmu_path, tmp_path):
    out, png = tmp_path / "rollback.json", tmp_path / "rollback.png"
    r = subprocess.run([sys.executable, os.path.join(EXAMPLES, "rollback.py"), fmu_path,
                        "--scene", bench_scene("shaker_fast"), "--set", "fraction_r=0.5", "--stop", "0.045", "--dt", "4.5e-5",
                        "--json", str(out), "--plot", str(png)],
                       cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=600)
    assert r.returncode == 0, r.stdout
    res = json.loads(out.read_text())
    assert res["fixed_status"].startswith("fmi2Error"), res["fixed_status"]
    assert res["fixed_end"] < res["stop"]
    assert abs(res["end"] - res["stop"]) <= 1e-9 * res["stop"]
    assert res["violations"] == 0
    assert len(res["retries"]) >= 1
    assert "retry at t = " in r.stdout
    # The retries went to a smaller dt, and dt rose again after them.
    assert all(new < old for _, old, new in res["retries"])
    assert max(res["dts"]) > min(res["dts"])
    assert png.stat().st_size > 10_000


def test_checkpoint_example_resumes_bit_for_bit_in_another_process(fmu_path, tmp_path):
    state, a, b = tmp_path / "state.bin", tmp_path / "a.json", tmp_path / "b.json"
    common = ["--stop", "0.03", "--h", "1e-3", "--state", str(state)]
    r = subprocess.run([sys.executable, os.path.join(EXAMPLES, "checkpoint.py"), "run", fmu_path,
                        "--scene", bench_scene("shaker_small"), "--at", "0.012", "--out", str(a)] + common,
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=300)
    assert r.returncode == 0, r.stdout
    r = subprocess.run([sys.executable, os.path.join(EXAMPLES, "checkpoint.py"), "resume", fmu_path,
                        "--out", str(b)] + common,
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=300)
    assert r.returncode == 0, r.stdout
    ra, rb = json.loads(a.read_text()), json.loads(b.read_text())
    assert ra["first"] == rb["first"] == 12
    assert len(ra["record"]) == 18
    assert ra["record"] == rb["record"]


def test_the_shaker_gives_the_same_bits_in_fmpy_libcosim_and_ecos(fmu_path, model_description):
    """The driven wall follows the FMU's own step count, not the master's rounded time."""
    vrs = {v.name: v.valueReference for v in model_description.modelVariables}
    stop = 0.2
    res = simulate_fmu(fmu_path, start_values={"scene": "shaker"}, stop_time=stop, output_interval=1e-3,
                       logger=Log(), output=["kinetic_energy", "wall_position", "n_steps"])
    fmpy_out = dict(ke=float(res["kinetic_energy"][-1]).hex(), wall=float(res["wall_position"][-1]).hex(),
                    n=int(res["n_steps"][-1]))
    cosim = run_script(f"""
        import json
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimSlave import CosimLocalSlave
        from libcosimpy.CosimObserver import CosimObserver
        ex = CosimExecution.from_step_size(step_size=int(1e-4 * 1e9))
        idx = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path={fmu_path!r}, instance_name="dsm"))
        assert ex.string_initial_value(slave_index=idx, variable_reference={vrs['scene']}, value="shaker")
        obs = CosimObserver.create_last_value()
        ex.add_observer(observer=obs)
        assert ex.simulate_until(target_time=int({stop} * 1e9))
        ke, wall = obs.last_real_values(slave_index=idx, variable_references=[{vrs['kinetic_energy']}, {vrs['wall_position']}])
        n, = obs.last_integer_values(slave_index=idx, variable_references=[{vrs['n_steps']}])
        print("RESULT " + json.dumps(dict(ke=float(ke).hex(), wall=float(wall).hex(), n=n)))
    """)
    ecos = run_script(f"""
        import json
        from ecospy import EcosSimulationStructure, EcosSimulation
        ss = EcosSimulationStructure()
        ss.add_model("dsm", {fmu_path!r})
        ss.add_parameter_set("p", {{"dsm::scene": "shaker"}})
        with EcosSimulation(structure=ss, step_size=5e-4) as sim:
            sim.init(parameter_set="p")
            sim.step(int(round({stop} / 5e-4)))
            out = dict(ke=sim.get_real("dsm::kinetic_energy").hex(), wall=sim.get_real("dsm::wall_position").hex(),
                       n=sim.get_integer("dsm::n_steps"))
            sim.terminate()
        print("RESULT " + json.dumps(out))
    """)
    assert fmpy_out["n"] == cosim["n"] == ecos["n"] == 20000
    assert fmpy_out == cosim == ecos, (fmpy_out, cosim, ecos)
