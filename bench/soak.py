#!/usr/bin/env python3
"""Soak: the `shaker` scene for many DEM steps through fmpy, every output read at every
communication point. Checks that the resident memory stays flat, that the time per DEM step stays
flat (the first tenth of the run against the last tenth) and that every output is finite.

    python3 bench/soak.py [--fmu target/fmu/DemStepMonitor.fmu] [--steps 1000000] [--dt 1e-5] [--h 1e-3]
                          [--warmup-steps 50000]

The measured steps follow a warm-up (default 0.5 s of simulated time) in which the particles, placed
at random, fall onto the floor and the shaking sets in: a falling particle has no contacts and
costs a fraction of one in the shaken bed, so without it the first tenth would compare a different
physical state. Outputs are read and checked in the warm-up too.

Prints the figures and writes them as JSON (--out, default target/soak/soak.json). Exits 1 when an
output is not finite, a call fails, the RSS grows by more than --max-rss-growth-mib between the
end of the first tenth and the end of the run, or the last tenth's time per step is more than
--max-time-ratio times the first tenth's. A benchmark command, not a test: it takes minutes.
"""

import argparse
import json
import math
import os
import resource
import shutil
import sys
import time

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def rss_mib():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", default=os.path.join(os.environ.get("CARGO_TARGET_DIR", os.path.join(root, "target")), "fmu", "DemStepMonitor.fmu"))
    ap.add_argument("--scene", default="shaker")
    ap.add_argument("--steps", type=int, default=1_000_000, help="DEM steps in all")
    ap.add_argument("--dt", type=float, default=1e-5, help="DEM time step (s)")
    ap.add_argument("--h", type=float, default=1e-3, help="communication step (s); a multiple of dt")
    ap.add_argument("--warmup-steps", type=int, default=50_000, help="DEM steps before the measured ones")
    ap.add_argument("--max-rss-growth-mib", type=float, default=8.0)
    ap.add_argument("--max-time-ratio", type=float, default=1.25)
    ap.add_argument("--out", default=os.path.join(root, "target", "soak", "soak.json"))
    a = ap.parse_args()

    per_call = round(a.h / a.dt)
    points = a.steps // per_call
    warmup = a.warmup_steps // per_call
    md = read_model_description(a.fmu)
    vrs = {v.name: v for v in md.modelVariables}
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    reals = [v.valueReference for v in outputs if v.type == "Real"]
    ints = [v.valueReference for v in outputs if v.type == "Integer"]
    bools = [v.valueReference for v in outputs if v.type == "Boolean"]
    real_names = [v.name for v in outputs if v.type == "Real"]

    unzip = extract(a.fmu)
    failures = []
    try:
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="soak")
        fmu.instantiate()
        fmu.setString([vrs["scene"].valueReference], [a.scene])
        fmu.setReal([vrs["dt"].valueReference], [a.dt])
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()

        tenth = max(points // 10, 1)
        marks = {}  # point index -> (wall time, cpu time, rss)
        non_finite = 0
        first_bad = None
        t = 0.0
        rss_series = []

        def point(k):
            nonlocal t, non_finite, first_bad
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=(k + 1) * a.h - t)
            t = (k + 1) * a.h
            r = fmu.getReal(reals)
            fmu.getInteger(ints)
            fmu.getBoolean(bools)
            for name, x in zip(real_names, r):
                if not math.isfinite(x):
                    non_finite += 1
                    if first_bad is None:
                        first_bad = (k + 1, t, name, x)

        for k in range(warmup):
            point(k)
        start_wall = time.perf_counter()
        marks[0] = (time.perf_counter(), time.process_time(), rss_mib())
        for j in range(points):
            point(warmup + j)
            k = j
            if (k + 1) % tenth == 0 or k + 1 == points:
                marks[k + 1] = (time.perf_counter(), time.process_time(), rss_mib())
                rss_series.append(round(marks[k + 1][2], 1))
        total_wall = time.perf_counter() - start_wall
        n_steps = fmu.getInteger([vrs["n_steps"].valueReference])[0]
        fmu.terminate()
        fmu.freeInstance()
    finally:
        shutil.rmtree(unzip, ignore_errors=True)

    keys = sorted(marks)
    first, last = (keys[0], keys[1]), (keys[-2], keys[-1])

    def per_step(span, which):
        (a0, b0) = span
        return (marks[b0][which] - marks[a0][which]) / ((b0 - a0) * per_call)

    first_us, last_us = per_step(first, 0) * 1e6, per_step(last, 0) * 1e6
    first_cpu_us, last_cpu_us = per_step(first, 1) * 1e6, per_step(last, 1) * 1e6
    rss_after_first = marks[keys[1]][2]
    rss_end = marks[keys[-1]][2]
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    result = {
        "scene": a.scene,
        "dt": a.dt,
        "h": a.h,
        "warmup_dem_steps": warmup * per_call,
        "communication_points": points,
        "dem_steps": n_steps,
        "extra_dem_steps": n_steps - (warmup + points) * per_call,
        "outputs_read_per_point": len(reals) + len(ints) + len(bools),
        "wall_seconds": round(total_wall, 2),
        "us_per_step_first_tenth": round(first_us, 3),
        "us_per_step_last_tenth": round(last_us, 3),
        "time_ratio_last_first": round(last_us / first_us, 4),
        "cpu_us_per_step_first_tenth": round(first_cpu_us, 3),
        "cpu_us_per_step_last_tenth": round(last_cpu_us, 3),
        "cpu_ratio_last_first": round(last_cpu_us / first_cpu_us, 4),
        "rss_mib_start": round(marks[0][2], 1),
        "rss_mib_after_first_tenth": round(rss_after_first, 1),
        "rss_mib_end": round(rss_end, 1),
        "rss_mib_by_tenth": rss_series,
        "peak_rss_mib": round(peak_mib, 1),
        "non_finite_outputs": non_finite,
    }
    # A point's h = (k + 1) h - k h carries the rounding of t, which at t of a few seconds exceeds
    # the step rule's relative tolerance now and then: such a call takes one DEM step more.
    if n_steps < (warmup + points) * per_call:
        failures.append(f"n_steps = {n_steps}, fewer than the {(warmup + points) * per_call} the communication steps need")
    if non_finite:
        failures.append(f"{non_finite} output values not finite, the first at point {first_bad[0]} (t = {first_bad[1]}): {first_bad[2]} = {first_bad[3]}")
    if rss_end - rss_after_first > a.max_rss_growth_mib:
        failures.append(f"RSS grew by {rss_end - rss_after_first:.1f} MiB after the first tenth (limit {a.max_rss_growth_mib} MiB)")
    if last_cpu_us > a.max_time_ratio * first_cpu_us:
        failures.append(f"CPU time per step grew {last_cpu_us / first_cpu_us:.3f}x from the first tenth to the last (limit {a.max_time_ratio}x)")
    result["failures"] = failures
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(result, f, indent=2)
    for k, v in result.items():
        print(f"{k}: {v}")
    print(f"written: {a.out}")
    if failures:
        print("FAILED: " + "; ".join(failures))
        return 1
    print("soak passed: RSS flat, time per step flat, every output finite")
    return 0


if __name__ == "__main__":
    sys.exit(main())
