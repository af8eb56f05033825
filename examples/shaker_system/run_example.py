#!/usr/bin/env python3
"""The shaker system example: packages the drive FMU and the SSP (build.py), runs the coupled system
in libcosim (the SSP) and in the fmpy coupling loop, and the fmpy loop once more without the bed's
load on the drive; compares the two masters, prints figures, writes the plot.

  python3 examples/shaker_system/run_example.py --stop-time 1.0 --plot docs/shaker_system.png"""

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



def bed_weight(scene):
    """m g of the scene's particles: their mass is not an FMU output, so it is recomputed from the
    scene's count, radius range and density (uniform radii: mean of r^3)."""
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


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop-time", type=float, default=1.0)
    ap.add_argument("--step", type=float, default=1e-4, help="communication step (s)")
    ap.add_argument("--plot", help="write the figure here")
    ap.add_argument("--out", help="build folder (default: target/shaker_system)")
    ap.add_argument("--dem-fmu", help="the bed FMU (default: target/fmu/DemStepMonitor.fmu)")
    a = ap.parse_args()

    paths = build.build(a.out, a.dem_fmu)
    ssp = paths["ssp_dir"]
    c0 = time.process_time()
    w0 = time.perf_counter()
    cosim = run_ssp.run_libcosim(ssp, a.stop_time, a.step)
    w1 = time.perf_counter()
    fmpy = run_fmpy.run_fmpy(ssp, a.stop_time, a.step)
    w2 = time.perf_counter()
    free = run_fmpy.run_fmpy(ssp, a.stop_time, a.step, coupled=False)
    w3 = time.perf_counter()
    print(f"wall time: libcosim {w1 - w0:.1f} s, fmpy {w2 - w1:.1f} s, fmpy uncoupled {w3 - w2:.1f} s "
          f"(CPU of this process {time.process_time() - c0:.1f} s)")

    identical, diffs = run_fmpy.compare(cosim, fmpy)
    print("libcosim vs fmpy: " + ("identical bits in every recorded variable" if identical else "DIFFERENT"))
    if not identical:
        for k, (d, rel) in diffs.items():
            if d:
                print(f"  {k}: max |diff| {d:.3e} (relative {rel:.3e})")

    t = fmpy["time"]
    # The last whole drive periods after the ramp (or the second half of a short run).
    f = 15.0
    periods = int((t[-1] - 0.2) * f) if t[-1] > 0.4 else 0
    late = t > t[-1] - periods / f if periods else t > 0.5 * t[-1]
    w = bed_weight(os.path.join(ssp, "resources", "shaker_bed.toml"))
    print(f"bed weight {w:.4f} N; mean wall_force over t > {t[late][0]:.2f} s: {fmpy['bed.wall_force'][late].mean():.4f} N, "
          f"peak {fmpy['bed.wall_force'].max():.3f} N")
    for name, r in (("coupled", fmpy), ("without load", free)):
        x = r["drive.position"][late]
        print(f"{name:>12}: position {1e3 * x.min():+.3f} .. {1e3 * x.max():+.3f} mm (mean {1e3 * x.mean():+.4f} mm), "
              f"amplitude estimate {1e3 * r['drive.amplitude'][-1]:.4f} mm, controller output U {r['drive.voltage_amplitude'][-1]:.4f} V")
    dx = np.abs(fmpy["drive.position"] - free["drive.position"]).max()
    print(f"largest difference in armature position, coupled vs without load: {1e3 * dx:.4f} mm")
    print(f"monitor: max fraction_rayleigh {fmpy['bed.fraction_rayleigh'].max():.4f}, max fraction_hertz "
          f"{fmpy['bed.fraction_hertz'].max():.4f}, min skin_ratio {fmpy['bed.skin_ratio'].min():.2f}, "
          f"violating steps {int(fmpy['bed.violation'].sum())}")
    if a.plot:
        note = ("libcosim (SSP) and the fmpy loop: identical bits" if identical else "libcosim and fmpy differ")
        plot.plot(a.plot, fmpy, free, bed_weight=w, note=f"Jacobi coupling, h = {a.step:g} s; {note}")
        print(f"wrote {a.plot}")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
