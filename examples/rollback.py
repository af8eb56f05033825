#!/usr/bin/env python3
"""A co-simulation master that rolls back steps the time-step monitor rejects (fmpy's low-level API).

Before each communication step the master takes an FMU state. When the step ends in fmi2Error
(`error = true`: the FMU stops at the first violating check) or with `violation` set, the master
restores that state, sets the tunable `dt` to a fraction of `dt_limit` and redoes the step. After
an accepted step it raises `dt` again, by a bounded factor, as far as `dt_limit` (and the `dt` it
started with) allow. Each retry is logged.

The same scene is also run at the fixed starting `dt`, which ends in fmi2Error on a scene that
needs a smaller step somewhere. With --plot, a figure of `dt` over time (retries marked) against
the fixed-`dt` run is written; with --json, a summary of both runs.

    python3 examples/rollback.py target/fmu/DemStepMonitor.fmu --scene bench/scenes/shaker_fast.toml \\
        --set fraction_r=0.5 --stop 0.1 --dt 4.5e-5 --plot docs/rollback.png
"""

import argparse
import ctypes
import json
import math
import os
import shutil
import sys
import tempfile

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave


class Fmu:
    """One instance with the variables by name."""

    def __init__(self, md, unzipdir, name, scene, dt, log, params=()):
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(loggingOn=False, callbacks=None)
        self.fmu.setString([self.vr["scene"]], [scene])
        self.fmu.setReal([self.vr["dt"]], [dt])
        # Stop at the first violating check (fmi2Error), so that a rejected step costs no more than
        # the steps up to the violation; warnings are not needed, the master reads the outputs.
        self.fmu.setBoolean([self.vr["error"], self.vr["warn"]], [True, False])
        for name, value in params:
            self.fmu.setReal([self.vr[name]], [value])
        self.log = log
        self.last_ok = True

    def real(self, name):
        return self.fmu.getReal([self.vr[name]])[0]

    def violation(self):
        return self.fmu.getBoolean([self.vr["violation"]])[0]

    def set_dt(self, dt):
        self.fmu.setReal([self.vr["dt"]], [dt])

    def step(self, t, h):
        """True if the step was done without fmi2Error."""
        try:
            self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            self.last_ok = True
        except FMICallException:
            self.last_ok = False
        return self.last_ok

    def free(self):
        if self.last_ok:  # (fmi2Terminate is not allowed in the Error state)
            self.fmu.terminate()
        self.fmu.freeInstance()


def run_fixed(md, unzipdir, scene, dt, stop, h, params):
    """The scene at a fixed dt: (times reached, end time, status text)."""
    f = Fmu(md, unzipdir, "fixed", scene, dt, print, params)
    f.fmu.setupExperiment(startTime=0.0, stopTime=stop)
    f.fmu.enterInitializationMode()
    f.fmu.exitInitializationMode()
    n = int(round(stop / h))
    t = 0.0
    status = "reached stop time"
    for k in range(n):
        t = k * h
        if not f.step(t, (k + 1) * h - t):
            status = f"fmi2Error in the step from t = {t:.6g} s (violation_flags = {f.fmu.getInteger([f.vr['violation_flags']])[0]})"
            break
        t = (k + 1) * h
    f.free()
    return t, status


def run_rollback(md, unzipdir, scene, dt0, stop, h, safety, grow, max_retries, log, params):
    """The scene with roll-back: the accepted points and dts, the retries, the end time."""
    f = Fmu(md, unzipdir, "rollback", scene, dt0, log, params)
    f.fmu.setupExperiment(startTime=0.0, stopTime=stop)
    f.fmu.enterInitializationMode()
    f.fmu.exitInitializationMode()
    n = int(round(stop / h))
    dt = dt0
    accepted = []  # (t_end, dt used, violation)
    retries = []  # (t, rejected dt, new dt)
    state = None
    for k in range(n):
        t = k * h
        step = (k + 1) * h - t
        state = f.fmu.getFMUstate() if state is None else _reuse(f, state)
        for attempt in range(max_retries + 1):
            ok = f.step(t, step)
            if ok and not f.violation():
                break
            limit = f.real("dt_limit")
            new_dt = safety * limit
            if not (new_dt < dt):
                new_dt = 0.5 * dt  # dt_limit above the rejected dt: halve instead
            log(f"retry at t = {t:.6g} s: dt = {dt:.4e} s rejected ({'fmi2Error' if not ok else 'violation'}; "
                f"dt_limit = {limit:.4e} s), redoing the step with dt = {new_dt:.4e} s")
            retries.append((t, dt, new_dt))
            f.fmu.setFMUstate(state)
            f.last_ok = True
            dt = new_dt
            f.set_dt(dt)
        else:
            raise RuntimeError(f"t = {t}: no dt accepted after {max_retries} retries")
        accepted.append((t + step, f.real("dt_used"), f.violation()))
        # Raise dt again where the monitor allows it (never above the starting dt).
        target = min(dt0, safety * f.real("dt_limit"))
        if target > dt:
            dt = min(target, grow * dt)
            f.set_dt(dt)
    f.fmu.freeFMUstate(state)
    f.free()
    return accepted, retries


def _reuse(f, state):
    # fmi2GetFMUstate with an existing state overwrites it (no allocation per step).
    f.fmu.fmi2GetFMUstate(f.fmu.component, ctypes.byref(state))
    return state


def plot(path, accepted, retries, dt0, fixed_end, fixed_status, stop, scene):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.2))
    ts = [0.0] + [a[0] for a in accepted]
    dts = [accepted[0][1]] + [a[1] for a in accepted]
    ax.step(ts, dts, where="pre", color="tab:blue", label="roll-back: dt of each accepted step")
    if retries:
        ax.plot([r[0] for r in retries], [r[1] for r in retries], "x", color="tab:red", markersize=7,
                label=f"rejected step, redone with a smaller dt ({len(retries)})")
    ax.plot([0.0, fixed_end], [dt0, dt0], color="tab:gray", linestyle="--", label="fixed dt")
    ax.plot([fixed_end], [dt0], "o", color="black", label=f"fixed dt: {fixed_status.split(' (')[0]}")
    ax.set_xlim(0.0, stop)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("dt (s)")
    ax.set_title(f"{os.path.basename(scene)}: roll-back to the state before a rejected step")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("fmu")
    p.add_argument("--scene", default="bench/scenes/shaker_fast.toml", help="built-in scene name or scene file")
    p.add_argument("--stop", type=float, default=0.1, help="stop time (s)")
    p.add_argument("--h", type=float, default=1e-3, help="communication step (s)")
    p.add_argument("--dt", type=float, default=4.5e-5, help="starting (and largest) dt (s)")
    p.add_argument("--safety", type=float, default=0.8, help="fraction of dt_limit to use after a rejection")
    p.add_argument("--grow", type=float, default=1.25, help="largest factor dt grows by per accepted step")
    p.add_argument("--max-retries", type=int, default=8)
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a Real parameter for both runs, e.g. fraction_r=0.3 (repeatable)")
    p.add_argument("--plot", help="write the dt-over-time figure here (PNG)")
    p.add_argument("--json", help="write a summary of both runs here")
    a = p.parse_args(argv)
    scene = os.path.abspath(a.scene) if os.path.isfile(a.scene) else a.scene
    params = [(kv.split("=", 1)[0], float(kv.split("=", 1)[1])) for kv in a.set]

    md = read_model_description(a.fmu)
    unzipdir = extract(a.fmu, unzipdir=tempfile.mkdtemp(prefix="rollback-"))
    try:
        fixed_end, fixed_status = run_fixed(md, unzipdir, scene, a.dt, a.stop, a.h, params)
        print(f"fixed dt = {a.dt:.4e} s: {fixed_status}, at t = {fixed_end:.6g} s")
        accepted, retries = run_rollback(md, unzipdir, scene, a.dt, a.stop, a.h, a.safety, a.grow, a.max_retries, print, params)
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)
    end = accepted[-1][0] if accepted else 0.0
    violations = sum(1 for x in accepted if x[2])
    print(f"roll-back: reached t = {end:.6g} s in {len(accepted)} steps with {len(retries)} retries; "
          f"dt from {min(x[1] for x in accepted):.4e} to {max(x[1] for x in accepted):.4e} s; "
          f"{violations} accepted steps with a violation")
    if a.plot:
        plot(a.plot, accepted, retries, a.dt, fixed_end, fixed_status, a.stop, a.scene)
        print(f"wrote {a.plot}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(dict(fixed_end=fixed_end, fixed_status=fixed_status, end=end, stop=a.stop,
                           steps=len(accepted), retries=[list(r) for r in retries],
                           violations=violations, dts=[x[1] for x in accepted]), fh)
    return 0 if math.isclose(end, a.stop, rel_tol=1e-9) and violations == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
