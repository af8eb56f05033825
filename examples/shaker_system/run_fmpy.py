#!/usr/bin/env python3
"""The shaker system on fmpy's low-level API (FMU2Slave): a coupling loop over the components,
parameters and connections of the SSP's SystemStructure.ssd, so that it runs the same system as
libcosim does (run_ssp.py).

The scheme is libcosim's fixed-step Jacobi scheme: in each communication step [t_k, t_k + h] both
FMUs step with the inputs taken from the other's outputs at t_k, then outputs are exchanged. Time
is counted as libcosim counts it, in integer nanoseconds: t_k = k h_ns / 1e9 and h = t_{k+1} - t_k,
so both masters pass the FMUs the same arguments bit for bit.

  python3 examples/shaker_system/run_fmpy.py --stop-time 1.0 --out result.npz [--uncoupled]"""

import os
import sys
import xml.etree.ElementTree as ET

import numpy as np

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}

# What is recorded after every communication step. Not the drive's acceleration: it depends on
# load_force directly, so its value read after a step depends on whether the master has already set
# the new input (libcosim's observers read before, ecos after the exchange).
DRIVE_OUT = ["position", "velocity", "current", "voltage", "coil_force", "amplitude", "amplitude_reference",
             "voltage_amplitude"]
BED_OUT = ["wall_force", "wall_position", "kinetic_energy", "fraction_rayleigh", "fraction_hertz",
           "skin_ratio", "max_overlap"]
BED_BOOL = ["violation"]
BED_INT = ["n_contacts", "n_steps"]


def read_ssd(ssp_dir):
    """Components {name: (fmu path, {parameter: value})} and connections [(from, var, to, var)]."""
    root = ET.parse(os.path.join(ssp_dir, "SystemStructure.ssd")).getroot()
    comps = {}
    for c in root.iter(f"{{{NS['ssd']}}}Component"):
        params = {}
        for p in c.iter(f"{{{NS['ssv']}}}Parameter"):
            for kind, conv in (("Real", float), ("Integer", int), ("Boolean", lambda s: s == "true"), ("String", str)):
                v = p.find(f"ssv:{kind}", NS)
                if v is not None:
                    params[p.get("name")] = conv(v.get("value"))
        comps[c.get("name")] = (os.path.join(ssp_dir, c.get("source")), params)
    conns = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in root.iter(f"{{{NS['ssd']}}}Connection")]
    return comps, conns


def time_points(stop_time, step):
    """libcosim's communication points for a step in seconds: integer nanoseconds, then double."""
    h_ns = int(round(step * 1e9))
    n = int(round(stop_time * 1e9)) // h_ns
    return [k * h_ns / 1e9 for k in range(n + 1)]


def variables(fmu):
    from fmpy import read_model_description
    md = read_model_description(fmu)
    return md, {v.name: v for v in md.modelVariables}


class Log:
    """The FMUs' messages, through fmpy's printf proxy: (instance, status, category, message)."""

    def __init__(self):
        self.records = []

    def __call__(self, env, instance, status, category, message):
        self.records.append((instance.decode(), status, category.decode(), message.decode(errors="replace")))

    def text(self):
        return "\n".join(f"[{i} {s} {c}] {m}" for i, s, c, m in self.records)


def callbacks_for(log):
    """FMI callbacks with log as the logger. fmpy's printf proxy keeps one logger per process, so
    every instance gets its own callbacks, kept alive as long as the instance."""
    import fmpy
    from ctypes import byref
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(log)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
    addLoggerProxy(byref(cb))
    return cb


def run_fmpy(ssp_dir, stop_time, step=1e-4, coupled=True, scheme="jacobi", clock="nanoseconds", log=None,
             parameters=None):
    """The coupling loop on FMU2Slave. Returns a dict of arrays keyed "time", "drive.position",
    "bed.wall_force", ... (the outputs after each communication step).

    coupled=False leaves the drive's load_force at 0 (the bed still follows the drive): the drive as
    it would move without its load. scheme="gauss-seidel" steps the drive first and passes its new
    velocity to the bed before the bed steps (the bed's force still lags by one step).
    clock="accumulated" counts time as t += h in doubles with a constant h (as ecos does) instead of
    libcosim's integer nanoseconds. log (a Log) receives the FMUs' messages; parameters
    {"drive.mass": 0.05, ...} override the .ssd's values."""
    if scheme not in ("jacobi", "gauss-seidel") or clock not in ("nanoseconds", "accumulated"):
        raise ValueError(f"scheme {scheme!r}, clock {clock!r}")
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    comps, conns = read_ssd(ssp_dir)
    if not coupled:
        conns = [c for c in conns if c[2] != "drive"]
    log = log if log is not None else Log()
    for key, value in (parameters or {}).items():
        comp, pname = key.split(".", 1)
        comps[comp][1][pname] = value
    slaves, vars_, keep = {}, {}, []
    try:
        for name, (fmu, params) in comps.items():
            md, v = variables(fmu)
            vars_[name] = v
            s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName=name)
            keep.append(callbacks_for(log))
            s.instantiate(callbacks=keep[-1])
            slaves[name] = s
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            for pname, value in params.items():
                vr = v[pname].valueReference
                if isinstance(value, str):
                    # A scene path relative to the SSP folder, as libcosim sees it from its working directory.
                    s.setString([vr], [os.path.join(ssp_dir, value)])
                elif isinstance(value, bool):
                    s.setBoolean([vr], [value])
                elif isinstance(value, int):
                    s.setInteger([vr], [value])
                else:
                    s.setReal([vr], [value])

        def transfer():
            values = [slaves[a].getReal([vars_[a][va].valueReference])[0] for a, va, b, vb in conns]
            for (a, va, b, vb), x in zip(conns, values):
                slaves[b].setReal([vars_[b][vb].valueReference], [x])

        # libcosim's initialization: outputs read and passed to the inputs in initialization mode.
        for _ in range(len(slaves)):
            transfer()
        for s in slaves.values():
            s.exitInitializationMode()
        transfer()

        rec = {k: [] for k in keys()}
        ts = time_points(stop_time, step)
        if clock == "accumulated":
            ts = [0.0]
            for _ in range(len(time_points(stop_time, step)) - 1):
                ts.append(ts[-1] + step)
        for k in range(len(ts) - 1):
            t, h = ts[k], (ts[k + 1] - ts[k] if clock == "nanoseconds" else step)
            if scheme == "jacobi":
                for s in slaves.values():
                    s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            else:
                slaves["drive"].doStep(currentCommunicationPoint=t, communicationStepSize=h)
                for a, va, b, vb in conns:
                    if a == "drive":
                        slaves[b].setReal([vars_[b][vb].valueReference], [slaves[a].getReal([vars_[a][va].valueReference])[0]])
                slaves["bed"].doStep(currentCommunicationPoint=t, communicationStepSize=h)
            rec["time"].append(ts[k + 1])
            drive, bed = slaves["drive"], slaves["bed"]
            for n, x in zip(DRIVE_OUT, drive.getReal([vars_["drive"][n].valueReference for n in DRIVE_OUT])):
                rec["drive." + n].append(x)
            for n, x in zip(BED_OUT, bed.getReal([vars_["bed"][n].valueReference for n in BED_OUT])):
                rec["bed." + n].append(x)
            for n, x in zip(BED_BOOL, bed.getBoolean([vars_["bed"][n].valueReference for n in BED_BOOL])):
                rec["bed." + n].append(bool(x))
            for n, x in zip(BED_INT, bed.getInteger([vars_["bed"][n].valueReference for n in BED_INT])):
                rec["bed." + n].append(x)
            transfer()
        for s in slaves.values():
            s.terminate()
    finally:
        for s in slaves.values():
            s.freeInstance()
    return {k: np.array(v) for k, v in rec.items()}


def keys():
    return ["time"] + ["drive." + n for n in DRIVE_OUT] + ["bed." + n for n in BED_OUT + BED_BOOL + BED_INT]


def compare(a, b):
    """Largest absolute and relative differences per recorded variable, and whether all are equal
    bit for bit."""
    diffs = {}
    for k in keys():
        x, y = np.asarray(a[k], dtype=float), np.asarray(b[k], dtype=float)
        d = float(np.max(np.abs(x - y))) if len(x) else 0.0
        scale = float(np.max(np.abs(x))) if len(x) else 0.0
        diffs[k] = (d, d / scale if scale else 0.0)
    identical = all(np.array_equal(np.asarray(a[k]), np.asarray(b[k])) for k in keys())
    return identical, diffs


def main():
    import argparse
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import build
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop-time", type=float, default=1.0)
    ap.add_argument("--step", type=float, default=1e-4, help="communication step (s)")
    ap.add_argument("--uncoupled", action="store_true", help="leave the drive's load_force at 0")
    ap.add_argument("--ssp-dir", help="an SSP folder made by build.py (default: build it)")
    ap.add_argument("--out", required=True, help="the recorded variables, as .npz")
    a = ap.parse_args()
    folder = a.ssp_dir or build.build()["ssp_dir"]
    r = run_fmpy(folder, a.stop_time, a.step, coupled=not a.uncoupled)
    np.savez(a.out, **r)
    print(f"wrote {a.out} ({len(r['time'])} communication steps)")


if __name__ == "__main__":
    main()
