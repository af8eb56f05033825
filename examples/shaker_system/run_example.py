#!/usr/bin/env python3
"""The shaker system example: packages the drive FMU and the SSP (build.py), runs the coupled system
in libcosim and in ecos (both load the SSP) and in the fmpy coupling loop, and the fmpy loop once
more without the bed's load on the drive; compares the masters, prints figures, writes the plot.

  python3 examples/shaker_system/run_example.py --stop-time 1.0 --plot docs/shaker_system.png

--variants adds the fmpy loop in Gauss-Seidel order and with half the communication step, and prints
how the steady-state figures change."""

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import build  # noqa: E402
import plot  # noqa: E402
import run_fmpy  # noqa: E402
import run_ssp  # noqa: E402

FREQUENCY = 15.0  # the drive frequency of SystemStructure.ssd
RAMP = 0.2  # its ramp_time


def bed_weight(scene):
    """m g of the scene's particles: their mass is not an FMU output, so it is recomputed from the
    scene's count, radius range and density (uniform radii: the mean of r^3)."""
    import tomllib
    with open(scene, "rb") as f:
        s = tomllib.load(f)
    rho = s["material"][0]["density"]
    g = -s["gravity"][2]
    m = 0.0
    for p in s["particles"]:
        lo, hi = p["radius"]
        mean_r3 = (hi ** 4 - lo ** 4) / (4 * (hi - lo))
        m += p["count"] * 4.0 / 3.0 * np.pi * mean_r3 * rho
    return m * g


def steady(r):
    """Figures over the whole drive periods from twice the ramp time on, after the controller's
    transient (the second half of a short run)."""
    t = r["time"]
    periods = int((t[-1] - 2 * RAMP) * FREQUENCY + 1e-9) if t[-1] > 3 * RAMP else 0
    late = t > t[-1] - periods / FREQUENCY if periods else t > 0.5 * t[-1]
    x = r["drive.position"][late]
    return dict(window=float(t[late][0]), x_min=float(x.min()), x_max=float(x.max()), x_mean=float(x.mean()),
                amplitude=float(r["drive.amplitude"][late].mean()), u=float(r["drive.voltage_amplitude"][late].mean()),
                force=float(r["bed.wall_force"][late].mean()), ke=float(r["bed.kinetic_energy"][late].mean()))


def describe(name, s):
    print(f"{name:>22}: position {1e3 * s['x_min']:+.3f} .. {1e3 * s['x_max']:+.3f} mm (mean {1e3 * s['x_mean']:+.4f}), "
          f"amplitude estimate {1e3 * s['amplitude']:.4f} mm, U {s['u']:.4f} V, wall_force {s['force']:.4f} N, "
          f"kinetic energy {1e3 * s['ke']:.4f} mJ")


def first_difference(a, b, key):
    d = np.nonzero(np.asarray(a[key]) != np.asarray(b[key]))[0]
    return (float(a["time"][d[0]]) if len(d) else None), float(np.max(np.abs(a[key] - b[key])))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop-time", type=float, default=1.0)
    ap.add_argument("--step", type=float, default=1e-4, help="communication step (s)")
    ap.add_argument("--plot", help="write the figure here")
    ap.add_argument("--out", help="build folder (default: target/shaker_system)")
    ap.add_argument("--dem-fmu", help="the bed FMU (default: target/fmu/DemStepMonitor.fmu)")
    ap.add_argument("--variants", action="store_true", help="also Gauss-Seidel order and half the step")
    a = ap.parse_args()

    paths = build.build(a.out, a.dem_fmu)
    ssp = paths["ssp_dir"]
    runs, wall = {}, {}
    for name, f in (("libcosim", lambda: run_ssp.run_libcosim(ssp, a.stop_time, a.step)),
                    ("ecos", lambda: run_ssp.run_ecos(ssp, a.stop_time, a.step)),
                    ("fmpy", lambda: run_fmpy.run_fmpy(ssp, a.stop_time, a.step)),
                    ("fmpy, ecos clock", lambda: run_fmpy.run_fmpy(ssp, a.stop_time, a.step, clock="accumulated")),
                    ("fmpy without load", lambda: run_fmpy.run_fmpy(ssp, a.stop_time, a.step, coupled=False))):
        w = time.perf_counter()
        runs[name] = f()
        wall[name] = time.perf_counter() - w
    if a.variants:
        w = time.perf_counter()
        runs["fmpy Gauss-Seidel"] = run_fmpy.run_fmpy(ssp, a.stop_time, a.step, scheme="gauss-seidel")
        wall["fmpy Gauss-Seidel"] = time.perf_counter() - w
        w = time.perf_counter()
        runs["fmpy h/2"] = run_fmpy.run_fmpy(ssp, a.stop_time, a.step / 2)
        wall["fmpy h/2"] = time.perf_counter() - w
    print("wall time: " + ", ".join(f"{k} {v:.1f} s" for k, v in wall.items()))

    same = {}
    for x, y in (("libcosim", "fmpy"), ("ecos", "fmpy, ecos clock"), ("libcosim", "ecos")):
        same[(x, y)], diffs = run_fmpy.compare(runs[x], runs[y])
        if same[(x, y)]:
            print(f"{x} vs {y}: identical bits in every recorded variable")
        else:
            t0, dmax = first_difference(runs[x], runs[y], "bed.wall_force")
            print(f"{x} vs {y}: differ; wall_force first at t = {t0} s, largest |diff| {dmax:.3e} N")

    if a.variants:
        j, g = runs["fmpy"], runs["fmpy Gauss-Seidel"]
        for t_end in (0.01, 0.05):
            m = j["time"] <= t_end + 1e-12
            dx = np.abs(g["drive.position"][m] - j["drive.position"][m]).max()
            df = np.abs(g["bed.wall_force"][m] - j["bed.wall_force"][m]).max()
            print(f"Gauss-Seidel vs Jacobi up to t = {t_end} s: armature position {dx:.2e} m, wall_force {df:.2e} N")
    c = runs["fmpy"]
    print(f"floor vs armature: max |wall_position - position| {np.abs(c['bed.wall_position'] - c['drive.position']).max():.2e} m "
          f"(the floor moves with the velocity held over each step)")
    w = bed_weight(os.path.join(ssp, "resources", "shaker_bed.toml"))
    print(f"bed weight {w:.4f} N, peak wall_force {runs['fmpy']['bed.wall_force'].max():.3f} N")
    stats = {k: steady(r) for k, r in runs.items()}
    print(f"steady state over t > {stats['fmpy']['window']:.3f} s:")
    for k, s in stats.items():
        describe(k, s)
    free = runs["fmpy without load"]
    print(f"largest difference in armature position, coupled vs without load: "
          f"{1e3 * np.abs(c['drive.position'] - free['drive.position']).max():.4f} mm")
    print(f"monitor: max fraction_rayleigh {c['bed.fraction_rayleigh'].max():.4f}, max fraction_hertz "
          f"{c['bed.fraction_hertz'].max():.4f}, min skin_ratio {c['bed.skin_ratio'].min():.2f}, "
          f"violating steps {int(c['bed.violation'].sum())}")
    ok = same[("libcosim", "fmpy")] and same[("ecos", "fmpy, ecos clock")]
    if a.plot:
        note = ("libcosim (SSP) and the fmpy loop: identical bits" if same[("libcosim", "fmpy")]
                else "libcosim and fmpy differ")
        plot.plot(a.plot, c, free, bed_weight=w, note=f"Jacobi coupling, h = {a.step:g} s; {note}")
        print(f"wrote {a.plot}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
