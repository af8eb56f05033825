#!/usr/bin/env python3
"""Checkpoint and resume a run with a serialized FMU state (fmpy's low-level API).

`run` simulates a scene from 0 to --stop in communication steps of --h, writes the serialized
FMU state at --at to a file, and records every output at every communication point after it.
`resume` starts a fresh instance in a new process from that file and records the same points.
The two records are equal bit for bit (floats are written with float.hex).

    python3 examples/checkpoint.py run    FMU --scene shaker --stop 0.05 --at 0.02 --state s.bin --out a.json
    python3 examples/checkpoint.py resume FMU --stop 0.05 --state s.bin --out b.json
"""

import argparse
import json
import shutil
import sys
import tempfile

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2LastSuccessfulTime


def outputs(fmu, md):
    """Every output as an exact text (float.hex for reals)."""
    out = {}
    for v in md.modelVariables:
        if v.causality != "output":
            continue
        if v.type == "Real":
            out[v.name] = fmu.getReal([v.valueReference])[0].hex()
        elif v.type == "Integer":
            out[v.name] = fmu.getInteger([v.valueReference])[0]
        elif v.type == "Boolean":
            out[v.name] = bool(fmu.getBoolean([v.valueReference])[0])
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("mode", choices=["run", "resume"])
    p.add_argument("fmu")
    p.add_argument("--scene", default="shaker", help="built-in scene name or scene file (run)")
    p.add_argument("--dt", type=float, default=None, help="dt (run; default: the FMU's start value)")
    p.add_argument("--stop", type=float, required=True)
    p.add_argument("--h", type=float, default=1e-3)
    p.add_argument("--at", type=float, help="checkpoint time (run)")
    p.add_argument("--state", required=True, help="the serialized state's file")
    p.add_argument("--out", required=True, help="the record after the checkpoint (JSON)")
    a = p.parse_args(argv)

    md = read_model_description(a.fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(a.fmu, unzipdir=tempfile.mkdtemp(prefix="checkpoint-"))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=a.mode)
    try:
        fmu.instantiate()
        n = int(round(a.stop / a.h))
        if a.mode == "run":
            k_at = int(round(a.at / a.h))
            if not 0 < k_at < n:
                p.error("--at must lie strictly between 0 and --stop")
            fmu.setString([vr["scene"]], [a.scene])
            if a.dt is not None:
                fmu.setReal([vr["dt"]], [a.dt])
            fmu.setupExperiment(startTime=0.0, stopTime=a.stop)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            for k in range(k_at):
                fmu.doStep(currentCommunicationPoint=k * a.h, communicationStepSize=(k + 1) * a.h - k * a.h)
            state = fmu.getFMUstate()
            with open(a.state, "wb") as fh:
                fh.write(fmu.serializeFMUstate(state))
            fmu.freeFMUstate(state)
            print(f"checkpoint at t = {k_at * a.h:g} s written to {a.state}")
        else:
            with open(a.state, "rb") as fh:
                state = fmu.deSerializeFMUstate(fh.read())
            fmu.setFMUstate(state)
            fmu.freeFMUstate(state)
            # The state holds the FMU's time: the resumed run goes on from that communication point.
            k_at = int(round(fmu.getRealStatus(fmi2LastSuccessfulTime) / a.h))
        record = []
        first = k_at
        for k in range(first, n):
            t = k * a.h
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=(k + 1) * a.h - t)
            record.append(dict(t=((k + 1) * a.h).hex(), **outputs(fmu, md)))
        with open(a.out, "w") as fh:
            json.dump(dict(first=first, record=record), fh)
        print(f"{a.mode}: {len(record)} points from t = {first * a.h:g} s to {a.stop:g} s written to {a.out}")
        fmu.terminate()
        fmu.freeInstance()
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
