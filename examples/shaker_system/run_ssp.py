#!/usr/bin/env python3
"""The shaker system's SSP run by libcosim (libcosimpy), in a subprocess because libcosim aborts the
process instead of raising. libcosim loads the SSP folder made by build.py (SystemStructure.ssd with
the FMUs and the scene under resources/), with its fixed-step (Jacobi) algorithm; observers record
the outputs after every step.

  python3 examples/shaker_system/run_ssp.py --stop-time 1.0 --out result.npz"""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from run_fmpy import BED_BOOL, BED_INT, BED_OUT, DRIVE_OUT, variables, keys, read_ssd, time_points  # noqa: E402

LIBCOSIM_SCRIPT = """
import json, sys
import numpy as np
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver
a = json.loads(sys.argv[1])
ex = CosimExecution.from_ssp_file(ssp_path=a["ssp_dir"], step_size=a["step_ns"])
obs = CosimObserver.create_last_value()
ex.add_observer(observer=obs)
drive = ex.slave_index_from_instance_name("drive")
bed = ex.slave_index_from_instance_name("bed")
rec = {k: [] for k in a["keys"]}
for k in range(a["n_steps"]):
    if not ex.step():
        sys.exit("libcosim: step %d failed" % k)
    rec["time"].append((k + 1) * a["step_ns"] / 1e9)
    for n, x in zip(a["drive_out"], obs.last_real_values(slave_index=drive, variable_references=a["drive_vr"])):
        rec["drive." + n].append(x)
    for n, x in zip(a["bed_out"], obs.last_real_values(slave_index=bed, variable_references=a["bed_vr"])):
        rec["bed." + n].append(x)
    for n, x in zip(a["bed_bool"], obs.last_boolean_values(slave_index=bed, variable_references=a["bed_bool_vr"])):
        rec["bed." + n].append(bool(x))
    for n, x in zip(a["bed_int"], obs.last_integer_values(slave_index=bed, variable_references=a["bed_int_vr"])):
        rec["bed." + n].append(x)
np.savez(a["out"], **{k: np.array(v) for k, v in rec.items()})
print("libcosim: done")
"""


def run_libcosim(ssp_dir, stop_time, step=1e-4, out=None, timeout=600):
    """libcosim on the SSP folder, in a subprocess whose working directory is the SSP folder (the
    scene path in the .ssd is relative to it). Returns the same dict as run_fmpy."""
    comps, _ = read_ssd(ssp_dir)
    _, dv = variables(comps["drive"][0])
    _, bv = variables(comps["bed"][0])
    out = out or os.path.join(ssp_dir, "libcosim_result.npz")
    step_ns = int(round(step * 1e9))
    args = dict(ssp_dir=os.path.abspath(ssp_dir), step_ns=step_ns, n_steps=len(time_points(stop_time, step)) - 1,
                out=os.path.abspath(out), keys=keys(),
                drive_out=DRIVE_OUT, drive_vr=[dv[n].valueReference for n in DRIVE_OUT],
                bed_out=BED_OUT, bed_vr=[bv[n].valueReference for n in BED_OUT],
                bed_bool=BED_BOOL, bed_bool_vr=[bv[n].valueReference for n in BED_BOOL],
                bed_int=BED_INT, bed_int_vr=[bv[n].valueReference for n in BED_INT])
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(LIBCOSIM_SCRIPT), json.dumps(args)], cwd=ssp_dir,
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=timeout)
    if r.returncode != 0 or not os.path.isfile(out):
        raise RuntimeError(f"libcosim failed (exit {r.returncode}):\n{r.stdout[-4000:]}")
    with np.load(out) as z:
        return {k: z[k] for k in z.files}



ECOS_SCRIPT = """
import json, sys
import numpy as np
from ecospy import EcosSimulation
a = json.loads(sys.argv[1])
rec = {k: [] for k in a["keys"]}
with EcosSimulation(step_size=a["step"], ssp_path=a["ssp_dir"]) as sim:
    sim.init(parameter_set="initial")
    for k in range(a["n_steps"]):
        sim.step(1)
        rec["time"].append(sim.get_time())
        for n in a["drive_out"]:
            rec["drive." + n].append(sim.get_real("drive::" + n))
        for n in a["bed_out"]:
            rec["bed." + n].append(sim.get_real("bed::" + n))
        for n in a["bed_bool"]:
            rec["bed." + n].append(bool(sim.get_bool("bed::" + n)))
        for n in a["bed_int"]:
            rec["bed." + n].append(sim.get_integer("bed::" + n))
    sim.terminate()
np.savez(a["out"], **{k: np.array(v) for k, v in rec.items()})
print("ecos: done")
"""


def run_ecos(ssp_dir, stop_time, step=1e-4, out=None, timeout=600):
    """ecos (ecospy) on the same SSP folder, in a subprocess with the SSP folder as its working
    directory. ecos counts time as t += h in doubles and passes the constant h to every
    fmi2DoStep; its parameter set is the ParameterSet name of the .ssd ("initial")."""
    out = out or os.path.join(ssp_dir, "ecos_result.npz")
    args = dict(ssp_dir=os.path.abspath(ssp_dir), step=step, n_steps=len(time_points(stop_time, step)) - 1,
                out=os.path.abspath(out), keys=keys(), drive_out=DRIVE_OUT, bed_out=BED_OUT, bed_bool=BED_BOOL,
                bed_int=BED_INT)
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(ECOS_SCRIPT), json.dumps(args)], cwd=ssp_dir,
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=timeout)
    if r.returncode != 0 or not os.path.isfile(out):
        raise RuntimeError(f"ecos failed (exit {r.returncode}):\n{r.stdout[-4000:]}")
    with np.load(out) as z:
        return {k: z[k] for k in z.files}


def main():
    import argparse
    import build
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop-time", type=float, default=1.0)
    ap.add_argument("--step", type=float, default=1e-4, help="communication step (s)")
    ap.add_argument("--ssp-dir", help="an SSP folder made by build.py (default: build it)")
    ap.add_argument("--master", choices=["libcosim", "ecos"], default="libcosim")
    ap.add_argument("--out", required=True, help="the recorded variables, as .npz")
    a = ap.parse_args()
    folder = a.ssp_dir or build.build()["ssp_dir"]
    run = run_libcosim if a.master == "libcosim" else run_ecos
    r = run(folder, a.stop_time, a.step, out=os.path.abspath(a.out))
    print(f"wrote {a.out} ({len(r['time'])} communication steps)")


if __name__ == "__main__":
    main()
