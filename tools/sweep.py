#!/usr/bin/env python3
"""Run a grid of FMU runs on dask.distributed and collect one row per run.

    tools/sweep.py SPEC.toml --out DIR [--workers N] [--scheduler ADDRESS] [--serial]

SPEC.toml:

    fmu = "target/fmu/DemStepMonitor.fmu"   # optional; default: the FMU `make fmu` builds
    stop_time = 0.05
    output_interval = 1e-3
    outputs = ["fraction_rayleigh", "violation", "kinetic_energy"]

    [grid]                                   # every key a start value; the product is run
    scene = ["impact", "gas"]
    dt = [5e-6, 1e-5, 2e-5]

A `scene` value that names a file relative to the spec's folder is passed as that file's absolute
path (the built-in names are passed as they are).

Writes DIR/results.csv (one row per run, in grid order: the grid values, `<output>_final` and
`<output>_max` of every output, `status` ("ok", "warning": the FMU returned fmi2Warning at least
once, "error": the run failed) and `cpu_s`), DIR/runs/run_NNN.csv (each run's time series, NNN
the row of results.csv) and DIR/summary.png.

Runs go to a LocalCluster of N worker processes (one thread each), or to the cluster whose
scheduler is at ADDRESS. Each worker process runs one FMU instance at a time (fmpy formats log
messages through one process-wide native proxy). The FMU is sent to the workers as bytes, so a
remote cluster does not need the file. `--serial` runs everything in this process, without dask.
Results do not depend on the number of workers: every run is the same deterministic computation
wherever it runs.
"""

import argparse
import csv
import hashlib
import itertools
import os
import sys
import tempfile
import time
try:
    import tomllib
except ImportError:  # Python < 3.11
    import tomli as tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_FMU = os.path.join(os.environ.get("CARGO_TARGET_DIR") or os.path.join(ROOT, "target"), "fmu", "DemStepMonitor.fmu")


class SpecError(Exception):
    pass


def load_spec(path):
    """The spec as a dict: fmu, stop_time, output_interval, outputs, grid (dict of lists)."""
    with open(path, "rb") as f:
        spec = tomllib.load(f)
    known = {"fmu", "stop_time", "output_interval", "outputs", "grid"}
    unknown = set(spec) - known
    if unknown:
        raise SpecError(f"{path}: unknown keys {sorted(unknown)} (known: {sorted(known)})")
    for key in ("stop_time", "output_interval"):
        if not isinstance(spec.get(key), (int, float)) or not spec[key] > 0:
            raise SpecError(f"{path}: `{key}` must be a number > 0")
    outputs = spec.get("outputs")
    if not isinstance(outputs, list) or not outputs or not all(isinstance(o, str) for o in outputs):
        raise SpecError(f"{path}: `outputs` must be a non-empty list of variable names")
    grid = spec.get("grid")
    if not isinstance(grid, dict) or not grid:
        raise SpecError(f"{path}: needs a [grid] table of start values, each a list of values")
    for k, v in grid.items():
        if not isinstance(v, list) or not v:
            raise SpecError(f"{path}: grid.{k} must be a non-empty list")
    base = os.path.dirname(os.path.abspath(path))
    fmu = spec.get("fmu", DEFAULT_FMU)
    fmu = os.path.join(base, fmu)  # unchanged when absolute
    if "scene" in grid:
        grid["scene"] = [os.path.normpath(os.path.join(base, s)) if isinstance(s, str) and os.path.isfile(os.path.join(base, s)) else s
                         for s in grid["scene"]]
    return {"fmu": fmu, "stop_time": float(spec["stop_time"]), "output_interval": float(spec["output_interval"]),
            "outputs": outputs, "grid": grid}


def grid_points(grid):
    keys = list(grid)
    return keys, [dict(zip(keys, values)) for values in itertools.product(*(grid[k] for k in keys))]


def _process_state():
    """A dict that lives as long as this process: the dask worker's, else this module's globals
    (a function sent to a worker by value gets fresh globals with every task)."""
    try:
        from distributed import get_worker
        holder = get_worker().__dict__
    except (ImportError, ValueError):
        holder = globals()
    return holder.setdefault("_sweep_state", {})


def _unpacked(fmu_bytes):
    """The FMU extracted once per process (by content), so every run reuses it."""
    from fmpy import extract

    digest = hashlib.sha256(fmu_bytes).hexdigest()[:16]
    cache = _process_state().setdefault("unpacked", {})
    if digest not in cache:
        d = tempfile.mkdtemp(prefix=f"sweep-fmu-{digest}-")
        path = os.path.join(d, "model.fmu")
        with open(path, "wb") as f:
            f.write(fmu_bytes)
        cache[digest] = (path, extract(path, unzipdir=os.path.join(d, "unzipped")))
    return cache[digest]


def run_one(fmu_bytes, start_values, stop_time, output_interval, outputs):
    """One run: (status, cpu seconds, message, time series as a list of rows [time, outputs...])."""
    import threading

    from fmpy import read_model_description, simulate_fmu

    # One FMU instance at a time in this process, whatever the number of threads the worker has.
    lock = _process_state().setdefault("lock", threading.Lock())
    with lock:
        path, unzipdir = _unpacked(fmu_bytes)
        md = read_model_description(path)
        warnings = []

        def logger(env, instance, status, category, message):
            if status == 1:
                warnings.append(message.decode(errors="replace"))

        cpu = time.process_time()
        try:
            res = simulate_fmu(unzipdir, model_description=md, start_values=start_values, stop_time=stop_time,
                               output_interval=output_interval, output=outputs, logger=logger)
        except Exception as e:  # the FMU's error, as fmpy raises it
            return "error", time.process_time() - cpu, f"{type(e).__name__}: {e}", []
        cpu = time.process_time() - cpu
        # Booleans as 0/1, integers as integers, reals as floats.
        rows = [[float(r["time"])] + [int(r[o]) if res.dtype[o].kind in "biu" else float(r[o]) for o in outputs] for r in res]
        return ("warning" if warnings else "ok"), cpu, (warnings[0] if warnings else ""), rows


def fmt(x):
    """A number as Python's repr (round-trips exactly)."""
    if isinstance(x, float):
        return repr(x)
    return str(x)


def write_results(out, keys, points, outputs, results):
    os.makedirs(os.path.join(out, "runs"), exist_ok=True)
    with open(os.path.join(out, "results.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(keys + [f"{o}_{k}" for o in outputs for k in ("final", "max")] + ["status", "cpu_s"])
        for n, (p, (status, cpu, _, rows)) in enumerate(zip(points, results)):
            stats = []
            for j in range(len(outputs)):
                column = [r[1 + j] for r in rows]
                stats += [fmt(column[-1]), fmt(max(column))] if column else ["", ""]
            w.writerow([fmt(p[k]) for k in keys] + stats + [status, f"{cpu:.3f}"])
            with open(os.path.join(out, "runs", f"run_{n:03d}.csv"), "w", newline="") as g:
                rw = csv.writer(g)
                rw.writerow(["time"] + outputs)
                for r in rows:
                    rw.writerow([fmt(x) for x in r])


def plot_summary(out, keys, points, outputs, results):
    """<output>_max against the first grid key, one line per combination of the other keys."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x_key, others = keys[0], keys[1:]
    numeric_x = all(isinstance(p[x_key], (int, float)) and not isinstance(p[x_key], bool) for p in points)
    fig, axes = plt.subplots(len(outputs), 1, figsize=(7, 2.6 * len(outputs)), squeeze=False, sharex=True)
    groups = {}
    for p, r in zip(points, results):
        groups.setdefault(tuple(p[k] for k in others), []).append((p[x_key], r))
    labels = [str(p[x_key]) for p in points]
    for j, o in enumerate(outputs):
        ax = axes[j][0]
        for g, members in groups.items():
            xs, ys, bad = [], [], []
            for k, (x, (status, _, _, rows)) in enumerate(members):
                xv = x if numeric_x else labels.index(str(x))
                if rows:
                    xs.append(xv)
                    ys.append(max(r[1 + j] for r in rows))
                    if status != "ok":
                        bad.append((xv, ys[-1]))
            name = ", ".join(f"{k}={os.path.basename(str(v))}" for k, v in zip(others, g)) or o
            ax.plot(xs, ys, "o-", label=name)
            if bad:
                ax.plot(*zip(*bad), "x", color="red", markersize=9)
        ax.set_ylabel(f"{o} (max)")
        ys_all = [max(r[1 + j] for r in rows) for (_, _, _, rows) in results if rows]
        if ys_all and min(ys_all) > 0 and max(ys_all) > 100 * min(ys_all):
            ax.set_yscale("log")
        if numeric_x and all(p[x_key] > 0 for p in points) and max(p[x_key] for p in points) > 3 * min(p[x_key] for p in points):
            ax.set_xscale("log")
        if others:
            ax.legend(fontsize=7)
    axes[-1][0].set_xlabel(x_key + ("" if numeric_x else " (categories)"))
    fig.suptitle("sweep: maximum of each output per run (x: warning or error)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "summary.png"), dpi=110)
    plt.close(fig)


def run_sweep(spec, out, workers=2, scheduler=None, serial=False, progress=True):
    """Run the spec's grid; write DIR/results.csv, DIR/runs/, DIR/summary.png. Returns the results."""
    from tqdm import tqdm

    keys, points = grid_points(spec["grid"])
    if not os.path.isfile(spec["fmu"]):
        raise SpecError(f"the FMU {spec['fmu']} does not exist (`make fmu` builds the default one)")
    with open(spec["fmu"], "rb") as f:
        fmu_bytes = f.read()
    args = (spec["stop_time"], spec["output_interval"], spec["outputs"])
    results = [None] * len(points)
    bar = tqdm(total=len(points), desc="runs", unit="run", disable=not progress, file=sys.stderr)
    if serial:
        for n, p in enumerate(points):
            results[n] = run_one(fmu_bytes, p, *args)
            bar.update()
    else:
        from dask.distributed import Client, LocalCluster, as_completed

        cluster = None
        if scheduler:
            client = Client(scheduler)
        else:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
        try:
            [shared] = client.scatter([fmu_bytes], broadcast=True)
            futures = {client.submit(run_one, shared, p, *args, pure=False): n for n, p in enumerate(points)}
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                bar.update()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    bar.close()
    write_results(out, keys, points, spec["outputs"], results)
    plot_summary(out, keys, points, spec["outputs"], results)
    return keys, points, results


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("spec", help="the sweep's TOML spec")
    ap.add_argument("--out", required=True, help="output folder (results.csv, runs/, summary.png)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="worker processes of the LocalCluster")
    ap.add_argument("--scheduler", help="address of an existing dask scheduler (tcp://host:8786) instead of a LocalCluster")
    ap.add_argument("--serial", action="store_true", help="run in this process, without dask")
    a = ap.parse_args()
    if a.workers < 1:
        ap.error("--workers must be at least 1")
    try:
        spec = load_spec(a.spec)
        keys, points, results = run_sweep(spec, a.out, a.workers, a.scheduler, a.serial)
    except SpecError as e:
        print(f"sweep: {e}", file=sys.stderr)
        return 2
    counts = {s: sum(1 for r in results if r[0] == s) for s in ("ok", "warning", "error")}
    print(f"{len(points)} runs: {counts['ok']} ok, {counts['warning']} warning, {counts['error']} error; "
          f"wrote {os.path.join(a.out, 'results.csv')}, {os.path.join(a.out, 'runs')}/, {os.path.join(a.out, 'summary.png')}")
    for p, r in zip(points, results):
        if r[0] == "error":
            print(f"  error at {p}: {r[2]}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
