#!/usr/bin/env python3
"""Run DemStepMonitor.fmu with fmpy (default: its DefaultExperiment, the default scene), print the
time-step ratios, the violation flag and a few diagnostics over time, and write a plot.

    python3 tools/run_default.py [FMU] [--scene NAME] [--stop-time T] [--dt DT] [--out-dir DIR]
"""

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("fmu", nargs="?", default=os.path.join(ROOT, "target", "fmu", "DemStepMonitor.fmu"))
    p.add_argument("--scene", help="built-in scene name or scene file (default: the FMU's start value)")
    p.add_argument("--dt", type=float, help="largest DEM time step (default: the FMU's start value)")
    p.add_argument("--stop-time", type=float, help="default: the DefaultExperiment's")
    p.add_argument("--rows", type=int, default=21, help="rows of the printed table (default 21)")
    p.add_argument("--out-dir", default=os.path.join(ROOT, "target", "run"))
    args = p.parse_args(argv)

    from fmpy import read_model_description, simulate_fmu

    if not os.path.isfile(args.fmu):
        sys.exit(f"{args.fmu} not found: run `make fmu` first")
    md = read_model_description(args.fmu)
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    start_values = {}
    if args.scene:
        start_values["scene"] = args.scene
    if args.dt:
        start_values["dt"] = args.dt

    messages = []

    def logger(env, instance, status, category, message):
        messages.append((status, category.decode(), message.decode(errors="replace")))

    t0 = time.perf_counter()
    res = simulate_fmu(args.fmu, start_values=start_values, stop_time=args.stop_time, output=outputs, logger=logger)
    wall = time.perf_counter() - t0

    params = {v.name: v.start for v in md.modelVariables if v.causality == "parameter"}
    params.update({k: str(v) for k, v in start_values.items()})
    de = md.defaultExperiment
    stop = args.stop_time if args.stop_time is not None else float(de.stopTime)
    print(f"{md.modelName}: scene {params['scene']}, dt {params['dt']} s, fraction_r {params['fraction_r']}, "
          f"fraction_h {params['fraction_h']}, skin {params['skin']} m; t = {float(de.startTime):g} .. {stop:g} s, "
          f"{len(res) - 1} communication steps, {wall:.2f} s wall time")
    print(f"{res['n_particles'][-1]} particles, {res['n_steps'][-1]} DEM steps")
    print()
    cols = [("time", "{:>9.4f}"), ("fraction_rayleigh", "{:>17.4e}"), ("fraction_hertz", "{:>14.4e}"),
            ("skin_ratio", "{:>10.3e}"), ("violation", "{!s:>9}"), ("dt_limit", "{:>10.3e}"),
            ("kinetic_energy", "{:>14.4e}"), ("n_contacts", "{:>10d}"), ("max_overlap", "{:>11.3e}")]
    print(" ".join(f"{name:>{len(fmt.format(res[name][0]))}}" for name, fmt in cols))
    rows = np.unique(np.linspace(0, len(res) - 1, max(2, args.rows)).round().astype(int))
    for i in rows:
        print(" ".join(fmt.format(res[name][i]) for name, fmt in cols))
    print()
    print(f"max fraction_rayleigh {res['fraction_rayleigh'].max():.4e} (limit fraction_r = {params['fraction_r']}), "
          f"max fraction_hertz {res['fraction_hertz'].max():.4e} (limit fraction_h = {params['fraction_h']}), "
          f"min skin_ratio {res['skin_ratio'].min():.4e} (should be > 1)")
    n_viol = int(res["violation"].sum())
    print(f"violation at {n_viol} of {len(res)} communication points (t = 0 and the ends of {len(res) - 1} steps); violating checks: {res['violation_count'][-1]}")
    warnings = [m for m in messages if m[0] == 1]
    errors = [m for m in messages if m[0] >= 3]
    for m in warnings[:5] + errors[:5]:
        print(f"  [{m[1]}] {m[2]}")
    if len(warnings) > 5:
        print(f"  ... {len(warnings)} warnings in all")

    os.makedirs(args.out_dir, exist_ok=True)
    # A built-in scene's name, or a scene file's name without its folders and .toml.
    stem = os.path.basename(params["scene"])
    stem = stem[:-5] if stem.endswith(".toml") else stem
    png = os.path.join(args.out_dir, f"{stem or 'scene'}.png")
    plot(res, params, png)
    print(f"plot: {png}")


def plot(res, params, png):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = res["time"]
    fig, ax = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    ax[0].plot(t, res["fraction_rayleigh"], label="dt / Rayleigh time")
    ax[0].plot(t, res["fraction_hertz"], label="dt / Hertz time")
    fr, fh = float(params["fraction_r"]), float(params["fraction_h"])
    if fr == fh:
        ax[0].axhline(fr, ls="--", c="k", lw=0.8, label=f"fraction_r = fraction_h = {fr:g}")
    else:
        ax[0].axhline(fr, ls="--", c="C0", lw=0.8, label="fraction_r")
        ax[0].axhline(fh, ls=":", c="C1", lw=0.8, label="fraction_h")
    ax[0].set_ylabel("ratio")
    ax[0].legend(loc="best", fontsize=8)
    skin = np.where(res["skin_ratio"] > 1e300, np.nan, res["skin_ratio"])
    ax[1].semilogy(t, skin, c="C2", label="skin / (v_rel dt)")
    ax[1].axhline(1.0, ls="--", c="k", lw=0.8, label="1")
    viol = res["violation"].astype(bool)
    if viol.any():
        ax[1].scatter(t[viol], np.nan_to_num(skin[viol], nan=1.0), c="r", s=8, label="violation", zorder=3)
    ax[1].set_ylabel("skin ratio")
    ax[1].legend(loc="best", fontsize=8)
    ax[2].plot(t, res["kinetic_energy"], c="C3", label="kinetic energy [J]")
    ax[2].set_ylabel("kinetic energy [J]")
    ax2 = ax[2].twinx()
    ax2.plot(t, res["n_contacts"], c="C4", lw=0.8, label="contacts")
    ax2.set_ylabel("contacts")
    lines = ax[2].get_lines() + ax2.get_lines()
    ax[2].legend(lines, [l.get_label() for l in lines], loc="center right", fontsize=8)
    ax[2].set_xlabel("time [s]")
    fig.suptitle(f"DemStepMonitor: scene {params['scene']}, dt = {params['dt']} s")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
