"""The FMU in other masters and checkers than fmpy. libcosim and ecos crash the process instead
of raising when something is wrong, so each runs in a subprocess."""

import json
import subprocess
import sys
import textwrap


def run_script(code, timeout=300):
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True, timeout=timeout)
    assert r.returncode == 0, f"exit {r.returncode}:\n{r.stdout[-4000:]}"
    lines = [line for line in r.stdout.splitlines() if line.startswith("RESULT ")]
    assert lines, r.stdout[-4000:]
    return json.loads(lines[-1][len("RESULT "):])


def test_fmutool_check_finds_no_problem(fmu_path):
    r = subprocess.run([sys.executable, "-c",
                        "import sys; from fmu_manipulation_toolbox.cli.fmutool import fmutool; sys.exit(fmutool())",
                        "-input", fmu_path, "-check"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert r.returncode == 0, r.stdout
    assert "compliant with FMI-2.0" in r.stdout, r.stdout
    assert "No semantic error" in r.stdout, r.stdout
    assert "ERROR" not in r.stdout, r.stdout


def test_libcosim_runs_the_fmu(fmu_path, model_description):
    vrs = {v.name: v.valueReference for v in model_description.modelVariables}
    res = run_script(f"""
        import json
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimSlave import CosimLocalSlave
        from libcosimpy.CosimObserver import CosimObserver
        ex = CosimExecution.from_step_size(step_size=int(1e-4 * 1e9))
        idx = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path={fmu_path!r}, instance_name="dsm"))
        obs = CosimObserver.create_last_value()
        ex.add_observer(observer=obs)
        ok = ex.simulate_until(target_time=int(0.002e9))
        reals = obs.last_real_values(slave_index=idx, variable_references=[{vrs['fraction_rayleigh']}, {vrs['dt_used']}])
        ints = obs.last_integer_values(slave_index=idx, variable_references=[{vrs['n_particles']}, {vrs['n_steps']}])
        print("RESULT " + json.dumps(dict(ok=ok, reals=reals, ints=ints)))
    """)
    assert res["ok"] is True
    fraction_rayleigh, dt_used = res["reals"]
    n_particles, n_steps = res["ints"]
    assert 0 < fraction_rayleigh < 1
    assert 0 < dt_used <= 1e-5 * (1 + 1e-12)
    assert n_particles > 100  # the default scene
    # 0.002 s in communication steps of 1e-4 s (libcosim: 1.0000000000000026e-4): 10 DEM steps each.
    assert n_steps == 200


def test_ecos_runs_the_fmu_with_parameters(fmu_path):
    res = run_script(f"""
        import json
        from ecospy import EcosSimulationStructure, EcosSimulation
        ss = EcosSimulationStructure()
        ss.add_model("dsm", {fmu_path!r})
        ss.add_parameter_set("p", {{"dsm::scene": "impact", "dsm::dt": 2e-6}})
        with EcosSimulation(structure=ss, step_size=1e-4) as sim:
            sim.init(parameter_set="p")
            sim.step(20)
            out = dict(t=sim.get_time(), n_steps=sim.get_integer("dsm::n_steps"),
                       n_particles=sim.get_integer("dsm::n_particles"), scene=sim.get_string("dsm::scene"),
                       fr=sim.get_real("dsm::fraction_rayleigh"))
            sim.terminate()
        print("RESULT " + json.dumps(out))
    """)
    assert res["scene"] == "impact"
    assert res["n_particles"] == 2
    assert res["n_steps"] == 20 * 50  # h = 1e-4, dt = 2e-6
    assert 0 < res["fr"] < 1
