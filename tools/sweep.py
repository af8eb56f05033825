#!/usr/bin/env python3
"""Run a grid of DemStepMonitor.fmu runs on dask.distributed and collect their results.

    python3 tools/sweep.py SPEC.toml --out DIR [--workers N] [--scheduler ADDRESS] [--fmu FMU]

SPEC.toml (see bench/sweeps/ for examples):

    fmu = "target/fmu/DemStepMonitor.fmu"   # optional; relative to the spec file's folder;
                                            # default: the FMU `make fmu` builds
    stop_time = 0.02                        # s, every run
    output_interval = 0.001                 # s, communication step (fmi2DoStep's h)
    outputs = ["fraction_rayleigh", "violation_count", "kinetic_energy"]

    [grid]                                  # start values; the Cartesian product is run,
    dt = [1e-6, 1e-5, 1e-4]                 # the first key varying slowest
    scene = ["impact", "wall_impact"]

    [start]                                 # optional: start values shared by every run
    fraction_h = 0.2

    [plot]                                  # optional: the summary plot
    x = "dt"                                # default: the first numeric grid key
    y = ["fraction_rayleigh_max"]           # default: every <output>_max, then cpu_s

A string start value that names an existing file relative to the spec's folder (a scene file)
is passed to the FMU as that file's absolute path; results.csv shows it as written. The FMU runs in
the spec's folder (when the worker sees it). Workers of a remote cluster must see the same file
system for such files; the FMU itself is sent to them.

Output:
    DIR/results.csv   one row per run, in grid order: the grid values, <output>_final and
                      <output>_max for each output, status (ok, warning, error), cpu_s (the
                      worker process's CPU time during the run, its dask threads
                      included), message (the first logged message
                      of the run's worst status)
    DIR/runs/         run_NNNN.csv (time and outputs at every communication point up to the
                      end or the failure) and run_NNNN.log (every message the FMU logged);
                      NNNN is the row of results.csv, counted from 0
    DIR/summary.png   one panel per plotted column against the x key, one line per
                      combination of the other grid values

status: "error" when any FMI call returned fmi2Discard, fmi2Error or fmi2Fatal (or the run could
not be started); "warning" when any returned fmi2Warning; "ok" otherwise. A failing run is recorded
and the sweep goes on. Every column but cpu_s is the same, bit for bit, whatever the number of
workers: floats are written with repr (shortest round-trip form), rows are sorted by grid order.

Workers are processes running one FMU instance at a time: fmpy routes the log messages of every
instance through one process-wide native logger, so each run's messages reach its own logger only
while no other instance runs in that process. A LocalCluster (the default) has N single-threaded
worker processes; on a cluster given with --scheduler, a process lock keeps a worker with several
threads to one run at a time. --workers 0 runs everything in this process, without dask.
"""

import argparse
import csv
import hashlib
import itertools
import logging
import math
import os
import sys
import time
import uuid

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# What `make fmu` builds (in $CARGO_TARGET_DIR when that is set).
DEFAULT_FMU = os.path.join(os.environ.get("CARGO_TARGET_DIR") or os.path.join(ROOT, "target"), "fmu", "DemStepMonitor.fmu")

SPEC_KEYS = {"fmu", "stop_time", "output_interval", "outputs", "grid", "start", "plot"}
STATUS_NAMES = {0: "OK", 1: "WARNING", 2: "DISCARD", 3: "ERROR", 4: "FATAL", 5: "PENDING"}
STATUS_CODES = {v: k for k, v in STATUS_NAMES.items()}


class SpecError(Exception):
    """The spec is unusable; the message names what is wrong."""


# ---------------------------------------------------------------------------------------------
# The spec
# ---------------------------------------------------------------------------------------------

class Spec:
    """A parsed, checked spec: `runs` lists the start values of every run in grid order."""

    def __init__(self, path, fmu_override=None):
        import tomllib
        from fmpy import read_model_description

        self.path = os.path.abspath(path)
        base = os.path.dirname(self.path)
        try:
            with open(self.path, "rb") as f:
                raw = tomllib.load(f)
        except (OSError, tomllib.TOMLDecodeError) as e:
            raise SpecError(f"{path}: {e}") from None
        unknown = sorted(set(raw) - SPEC_KEYS)
        if unknown:
            raise SpecError(f"{path}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(SPEC_KEYS))}")

        if fmu_override:
            self.fmu = os.path.abspath(fmu_override)
        elif "fmu" in raw:
            self.fmu = os.path.normpath(os.path.join(base, raw["fmu"]))
        else:
            self.fmu = DEFAULT_FMU
        if not os.path.isfile(self.fmu):
            hint = ": run `make fmu` first" if self.fmu == DEFAULT_FMU else ""
            raise SpecError(f"the FMU {self.fmu} does not exist{hint}")
        try:
            md = read_model_description(self.fmu)
        except Exception as e:
            raise SpecError(f"the FMU {self.fmu} cannot be read: {e}") from None
        self.model_name = md.modelName
        variables = {v.name: v for v in md.modelVariables}

        for key in ("stop_time", "output_interval"):
            value = raw.get(key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise SpecError(f"{path}: {key} must be a positive number (s), got {value!r}")
        self.stop_time = float(raw["stop_time"])
        self.output_interval = float(raw["output_interval"])

        outputs = raw.get("outputs")
        if not isinstance(outputs, list) or not outputs or not all(isinstance(o, str) for o in outputs):
            raise SpecError(f"{path}: outputs must be a non-empty list of variable names")
        for o in outputs:
            if o not in variables:
                raise SpecError(f"{path}: output '{o}' is not a variable of {md.modelName}")
        if len(set(outputs)) != len(outputs):
            raise SpecError(f"{path}: outputs lists a variable twice")
        self.outputs = outputs

        grid = raw.get("grid")
        if not isinstance(grid, dict) or not grid:
            raise SpecError(f"{path}: [grid] must be a table of start values, each with a list of values")
        start = raw.get("start", {})
        if not isinstance(start, dict):
            raise SpecError(f"{path}: [start] must be a table of start values")
        both = sorted(set(grid) & set(start))
        if both:
            raise SpecError(f"{path}: {', '.join(both)} both in [grid] and in [start]")

        def check_value(table, name, value):
            v = variables.get(name)
            if v is None:
                raise SpecError(f"{path}: [{table}] '{name}' is not a variable of {md.modelName}")
            if v.causality not in ("parameter", "input") or v.variability == "constant":
                raise SpecError(f"{path}: [{table}] '{name}' is {v.causality}/{v.variability}, not a parameter or input")
            ok = {
                "Real": isinstance(value, (int, float)) and not isinstance(value, bool),
                "Integer": isinstance(value, int) and not isinstance(value, bool),
                "Enumeration": isinstance(value, int) and not isinstance(value, bool),
                "Boolean": isinstance(value, bool),
                "String": isinstance(value, str),
            }.get(v.type, False)
            if not ok:
                raise SpecError(f"{path}: [{table}] '{name}' is {v.type}, got {value!r}")
            if v.type == "Real":
                value = float(value)
            if v.type == "String":
                candidate = os.path.join(base, value)
                if os.path.isfile(candidate):
                    return os.path.abspath(candidate)
            return value

        self.grid_keys = list(grid)
        self.grid_values = []  # as results.csv shows them
        self.fmu_values = []  # as the FMU gets them (file paths made absolute)
        for name, values in grid.items():
            if not isinstance(values, list) or not values:
                raise SpecError(f"{path}: [grid] '{name}' must be a non-empty list of values")
            self.fmu_values.append([check_value("grid", name, x) for x in values])
            real = variables[name].type == "Real"
            self.grid_values.append([float(x) if real else x for x in values])
            if len(set(self.grid_values[-1])) != len(values):
                raise SpecError(f"{path}: [grid] '{name}' lists a value twice")
        self.start = {name: check_value("start", name, value) for name, value in start.items()}
        self.types = {name: variables[name].type for name in set(self.grid_keys) | set(self.start) | set(self.outputs)}
        self.refs = {name: variables[name].valueReference for name in self.types}
        self.units = {name: v.unit or (v.declaredType.unit if v.declaredType is not None else None) for name, v in variables.items()}

        self.rows = list(itertools.product(*self.grid_values))
        self.runs = []
        for combo in itertools.product(*self.fmu_values):
            values = dict(self.start)
            values.update(zip(self.grid_keys, combo))
            self.runs.append(values)

        plot = raw.get("plot", {})
        if not isinstance(plot, dict) or set(plot) - {"x", "y"}:
            raise SpecError(f"{path}: [plot] takes x (a grid key) and y (a list of results.csv columns)")
        numeric = [k for k, vs in zip(self.grid_keys, self.grid_values)
                   if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in vs)]
        self.plot_x = plot.get("x", numeric[0] if numeric else self.grid_keys[0])
        if self.plot_x not in self.grid_keys:
            raise SpecError(f"{path}: [plot] x = '{self.plot_x}' is not a grid key")
        self.plot_y = plot.get("y", [f"{o}_max" for o in self.outputs] + ["cpu_s"])
        columns = self.result_columns()
        for y in self.plot_y:
            if y not in columns:
                raise SpecError(f"{path}: [plot] y '{y}' is not a column of results.csv ({', '.join(columns)})")

    def result_columns(self):
        return (list(self.grid_keys) + [f"{o}_{s}" for o in self.outputs for s in ("final", "max")]
                + ["status", "cpu_s", "message"])

    def job(self):
        """What a worker needs besides the FMU and the run's start values."""
        return {"stop_time": self.stop_time, "output_interval": self.output_interval, "outputs": self.outputs,
                "types": self.types, "refs": self.refs, "cwd": os.path.dirname(self.path)}


# ---------------------------------------------------------------------------------------------
# One run (in a worker process)
# ---------------------------------------------------------------------------------------------

def _process_state():
    """State shared by every run in this process, whatever module copy runs it (dask ships this
    file's functions by value): the lock that keeps the process to one FMU instance at a time
    and the extracted FMUs."""
    import threading
    import types

    key = "_demstepmonitor_sweep_process_state"
    state = sys.modules.get(key)
    if state is None:
        new = types.ModuleType(key)
        new.lock = threading.Lock()
        new.unzipped = {}
        state = sys.modules.setdefault(key, new)
    return state


def _unzipped(state, fmu_bytes, digest, workdir):
    """The FMU extracted once per process (and per FMU content) into `workdir`, and its model
    description: (folder, model description)."""
    cached = state.unzipped.get(digest)
    if cached is None or not os.path.isdir(cached[0]):
        import io
        import tempfile
        import zipfile

        if workdir is None:
            try:
                from distributed import get_worker
                workdir = get_worker().local_directory  # removed by dask with the worker
            except (ImportError, ValueError):
                workdir = None
        if workdir is None:
            import atexit
            import shutil
            workdir = tempfile.mkdtemp(prefix="sweep-fmu-")
            atexit.register(shutil.rmtree, workdir, True)
        path = tempfile.mkdtemp(prefix=f"fmu-{digest[:12]}-", dir=workdir)
        with zipfile.ZipFile(io.BytesIO(fmu_bytes)) as z:
            z.extractall(path)
        from fmpy import read_model_description
        cached = (path, read_model_description(os.path.join(path, "modelDescription.xml")))
        state.unzipped[digest] = cached
    return cached


def run_one(index, values, job, fmu_bytes, digest, workdir=None):
    """Run the FMU once with start `values`; return its time series, status and log. Never raises
    for what the FMU does: a failing call ends the run with status "error"."""
    state = _process_state()
    with state.lock:
        try:  # once per process, outside the run's times: imports, extraction, modelDescription.xml
            import fmpy.fmi2  # noqa: F401
            _unzipped(state, fmu_bytes, digest, workdir)
        except Exception:
            pass  # the run below records the error
        cpu0 = time.process_time()
        wall0 = time.perf_counter()
        # Relative names the FMU resolves (a scene that is no file) are relative to the spec's folder,
        # wherever the worker was started, when the worker sees that folder.
        cwd = os.getcwd()
        if os.path.isdir(job["cwd"]):
            os.chdir(job["cwd"])
        try:
            result = _simulate(state, values, job, fmu_bytes, digest, workdir)
        finally:
            os.chdir(cwd)
        result["cpu_s"] = time.process_time() - cpu0
        result["wall_s"] = time.perf_counter() - wall0
        result["index"] = index
        result["pid"] = os.getpid()
        return result


def _simulate(state, values, job, fmu_bytes, digest, workdir):
    from ctypes import byref

    import fmpy
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy

    log = []  # (status, category, message)
    worst = [0]  # the worst status any FMI call returned

    def logger(env, instance, status, category, message):
        log.append((int(status), category.decode(errors="replace"), message.decode(errors="replace")))

    def call_logger(message):
        # fmpy formats every call as "fmi2Xxx(...) -> STATUS".
        status = STATUS_CODES.get(message.rsplit(" -> ", 1)[-1].strip())
        if status is not None:
            worst[0] = max(worst[0], status)

    outputs, types, refs = job["outputs"], job["types"], job["refs"]
    times = []
    series = {o: [] for o in outputs}
    exception = None
    fmu = None
    callbacks = None
    instantiated = False
    try:
        unzipdir, md = _unzipped(state, fmu_bytes, digest, workdir)
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        addLoggerProxy(byref(callbacks))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName="sweep", fmiCallLogger=call_logger)
        fmu.instantiate(callbacks=callbacks, loggingOn=False)
        instantiated = True
        stop, h = job["stop_time"], job["output_interval"]
        fmu.setupExperiment(startTime=0.0, stopTime=stop)
        setters = {"Real": fmu.setReal, "Integer": fmu.setInteger, "Enumeration": fmu.setInteger,
                   "Boolean": fmu.setBoolean, "String": fmu.setString}
        for name, value in values.items():
            setters[types[name]]([refs[name]], [value])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()

        groups = {}
        for o in outputs:
            groups.setdefault(types[o], []).append(o)
        getters = {"Real": fmu.getReal, "Integer": fmu.getInteger, "Enumeration": fmu.getInteger,
                   "Boolean": fmu.getBoolean, "String": fmu.getString}

        def sample(t):
            row = {}
            for kind, names in groups.items():
                for name, value in zip(names, getters[kind]([refs[n] for n in names])):
                    row[name] = value
            times.append(t)
            for o in outputs:
                series[o].append(row[o])

        sample(0.0)
        # Communication points i h (never accumulated), the last one exactly stop_time.
        ratio = stop / h
        n = max(1, round(ratio)) if abs(ratio - round(ratio)) <= 1e-9 * ratio else math.ceil(ratio)
        t = 0.0
        for i in range(1, n + 1):
            t_next = stop if i == n else i * h
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=t_next - t)
            t = t_next
            sample(t)
        fmu.terminate()
    except FMICallException as e:
        worst[0] = max(worst[0], e.status)
        exception = str(e)
    except Exception as e:  # the run could not be set up: recorded, the sweep goes on
        worst[0] = max(worst[0], 4)
        exception = f"{type(e).__name__}: {e}"
    finally:
        if fmu is not None:
            try:
                if instantiated:
                    fmu.fmi2FreeInstance(fmu.component)
                fmu.freeLibrary()
            except Exception as e:
                log.append((4, "sweep", f"freeing the instance failed: {e}"))
    del callbacks  # only after fmi2FreeInstance: the FMU may log until then

    status = "ok" if worst[0] == 0 else "warning" if worst[0] == 1 else "error"
    return {"status": status, "worst": worst[0], "exception": exception, "log": log, "times": times,
            "series": series}


# ---------------------------------------------------------------------------------------------
# Running the grid
# ---------------------------------------------------------------------------------------------

def _fmu_payload(spec):
    with open(spec.fmu, "rb") as f:
        data = f.read()
    return data, hashlib.sha256(data).hexdigest()


def run_serial(spec, progress=False):
    """Every run in this process, in grid order (no dask)."""
    import shutil
    import tempfile

    data, digest = _fmu_payload(spec)
    workdir = tempfile.mkdtemp(prefix="sweep-")
    try:
        results = []
        runs = enumerate(spec.runs)
        if progress:
            from tqdm import tqdm
            runs = tqdm(runs, total=len(spec.runs), desc=os.path.basename(spec.path), unit="run")
        for i, values in runs:
            results.append(run_one(i, values, spec.job(), data, digest, workdir))
        return results
    finally:
        _process_state().unzipped.clear()
        shutil.rmtree(workdir, ignore_errors=True)


def run_dask(spec, workers=None, scheduler=None, progress=True, timings=None):
    """Every run as one dask task: on a LocalCluster of `workers` single-threaded processes, or on
    the cluster whose scheduler is at `scheduler`. Returns the results in grid order; `timings`
    (a dict), if given, gets the wall time from the cluster's start to the last result."""
    timings = {} if timings is None else timings
    import cloudpickle
    from distributed import Client, LocalCluster, as_completed

    module = sys.modules[run_one.__module__]
    if module.__name__ != "__main__":
        # Workers may not be able to import this file (it is no package): send it by value.
        cloudpickle.register_pickle_by_value(module)

    data, digest = _fmu_payload(spec)
    cluster = None
    if scheduler:
        client = Client(scheduler, timeout=30)
    else:
        # Loopback only; no dashboard, and the scheduler's HTTP server on any free port.
        cluster = LocalCluster(n_workers=workers, processes=True, threads_per_worker=1, host="127.0.0.1",
                               scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                               silence_logs=logging.CRITICAL)
        client = Client(cluster)
    try:
        started = time.perf_counter()
        fmu_future = client.scatter(data, broadcast=True)
        job = spec.job()
        tag = uuid.uuid4().hex[:12]
        futures = [client.submit(run_one, i, values, job, fmu_future, digest, key=f"sweep-{tag}-run-{i}")
                   for i, values in enumerate(spec.runs)]
        results = [None] * len(futures)
        position = {f.key: i for i, f in enumerate(futures)}
        done = as_completed(futures)
        if progress:
            from tqdm import tqdm
            done = tqdm(done, total=len(futures), desc=os.path.basename(spec.path), unit="run")
        for future in done:
            i = position[future.key]
            try:
                results[i] = future.result()
            except Exception as e:  # the worker died (a crash in the FMU) or the task could not run
                results[i] = {"index": i, "status": "error", "worst": 4, "exception": f"{type(e).__name__}: {e}",
                              "log": [], "times": [], "series": {o: [] for o in spec.outputs}, "cpu_s": float("nan"),
                              "wall_s": float("nan"), "pid": None}
            future.release()
        timings["runs_wall_s"] = time.perf_counter() - started
        return results
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ---------------------------------------------------------------------------------------------
# Writing the results
# ---------------------------------------------------------------------------------------------

def fmt(value):
    """A value as results.csv and runs/ write it: floats in their shortest round-trip form,
    booleans of the spec as true/false, output booleans as 0/1 (see `fmt_output`)."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(float(value))
    return str(value)


def fmt_output(value):
    if isinstance(value, bool):
        return "1" if value else "0"
    return fmt(value)


def _max(values):
    """The largest value (NaN if any is NaN: the same on every machine)."""
    best = None
    for v in values:
        if isinstance(v, float) and math.isnan(v):
            return v
        if best is None or v > best:
            best = v
    return best


def _message(result):
    worst = result["worst"]
    msgs = [m for s, c, m in result["log"] if s == worst] or [m for s, c, m in result["log"] if s >= 1]
    parts = []
    if msgs:
        parts.append(msgs[0] if len(msgs) == 1 else f"{msgs[0]} (+{len(msgs) - 1} more in runs/)")
    if result["exception"]:
        parts.append(result["exception"])
    return " | ".join(p.replace("\r", " ").replace("\n", " ") for p in parts)


def write_results(spec, results, out):
    """DIR/results.csv, DIR/runs/ and DIR/summary.png; returns the rows of results.csv."""
    runs_dir = os.path.join(out, "runs")
    os.makedirs(runs_dir, exist_ok=True)
    for name in os.listdir(runs_dir):
        if name.startswith("run_") and name.endswith((".csv", ".log")):
            os.remove(os.path.join(runs_dir, name))
    rows = []
    width = max(4, len(str(len(results) - 1)))
    for grid_row, r in zip(spec.rows, results):
        row = [fmt(v) for v in grid_row]
        for o in spec.outputs:
            values = r["series"][o]
            row += [fmt_output(values[-1]) if values else "", fmt_output(_max(values)) if values else ""]
        row += [r["status"], fmt(float(r["cpu_s"])), _message(r)]
        rows.append(row)
        stem = os.path.join(runs_dir, f"run_{r['index']:0{width}d}")
        with open(stem + ".csv", "w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(["time"] + spec.outputs)
            for k, t in enumerate(r["times"]):
                w.writerow([fmt(float(t))] + [fmt_output(r["series"][o][k]) for o in spec.outputs])
        with open(stem + ".log", "w") as f:
            for s, c, m in r["log"]:
                f.write(f"[{STATUS_NAMES.get(s, s)}] [{c}] {m}\n")
            if r["exception"]:
                f.write(f"[{STATUS_NAMES.get(r['worst'], r['worst'])}] [sweep] {r['exception']}\n")
    with open(os.path.join(out, "results.csv"), "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(spec.result_columns())
        w.writerows(rows)
    plot_summary(spec, rows, os.path.join(out, "summary.png"))
    return rows


def plot_summary(spec, rows, path):
    """One panel per plotted column against the x grid key; one line per combination of the
    other grid values; warning runs as triangles, error runs as crosses on the panel's floor."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = spec.result_columns()
    xi = spec.grid_keys.index(spec.plot_x)
    others = [k for k in spec.grid_keys if k != spec.plot_x]
    oi = [spec.grid_keys.index(k) for k in others]
    status_i = columns.index("status")
    xs_numeric = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in spec.grid_values[xi])
    x_values = spec.grid_values[xi]

    def xnum(row_index):
        v = spec.rows[row_index][xi]
        return float(v) if xs_numeric else x_values.index(v)

    groups = {}
    for i, row in enumerate(spec.rows):
        groups.setdefault(tuple(row[j] for j in oi), []).append(i)

    n = len(spec.plot_y)
    ncols = min(3, n)
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.6 * ncols, 3.4 * nrows + 0.6), squeeze=False)
    log_x = xs_numeric and all(float(x) > 0 for x in x_values) and max(map(float, x_values)) >= 10 * min(map(float, x_values))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, col in enumerate(spec.plot_y):
        ax = axes[k // ncols][k % ncols]
        ci = columns.index(col)
        positive = True
        for g, (label, idx) in enumerate(groups.items()):
            color = colors[g % len(colors)]
            pts = []
            for i in idx:
                text = rows[i][ci]
                y = float(text) if text not in ("",) else float("nan")
                pts.append((xnum(i), y, rows[i][status_i]))
            name = ", ".join(f"{key}={fmt(v) if not isinstance(v, str) else os.path.splitext(os.path.basename(v))[0]}"
                             for key, v in zip(others, label)) or None
            good = [(x, y) for x, y, s in pts if s != "error" and math.isfinite(y)]
            if good:
                ax.plot([p[0] for p in good], [p[1] for p in good], "-", color=color, lw=1.2, label=name)
                positive &= all(p[1] > 0 for p in good)
            for x, y, s in pts:
                if s == "error":
                    ax.plot([x], [0.02], "x", color=color, ms=8, mew=2, transform=ax.get_xaxis_transform())
                elif math.isfinite(y):
                    ax.plot([x], [y], "^" if s == "warning" else "o", color=color, ms=6 if s == "warning" else 4,
                            mfc="none" if s == "warning" else color)
        if log_x:
            ax.set_xscale("log")
        if not xs_numeric:
            ax.set_xticks(range(len(x_values)), [str(v) for v in x_values])
        if positive and col not in ("status",) and col.endswith(("_max", "_final", "cpu_s")):
            ys = [float(r[ci]) for r in rows if r[ci] not in ("",) and r[status_i] != "error"]
            if ys and min(ys) > 0 and max(ys) >= 30 * min(ys):
                ax.set_yscale("log")
        unit = spec.units.get(spec.plot_x)
        ax.set_xlabel(f"{spec.plot_x} [{unit}]" if unit else spec.plot_x)
        ax.set_title(col, fontsize=10)
        ax.grid(True, which="major", alpha=0.3)
        if k == 0 and others:
            ax.legend(fontsize=8)
    for k in range(n, nrows * ncols):
        axes[k // ncols][k % ncols].axis("off")
    counts = {s: sum(1 for r in rows if r[status_i] == s) for s in ("ok", "warning", "error")}
    fig.suptitle(f"{os.path.basename(spec.path)}: {len(rows)} runs, stop_time {fmt(spec.stop_time)} s "
                 f"(o ok {counts['ok']}, \u25b3 warning {counts['warning']}, x error {counts['error']})", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------------

def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog="See the top of tools/sweep.py for the spec.")
    p.add_argument("spec", help="the sweep's TOML spec")
    p.add_argument("--out", required=True, help="output folder (results.csv, runs/, summary.png)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the LocalCluster (default: the number of CPUs); 0: in this process, without dask")
    p.add_argument("--scheduler", help="address of a running dask scheduler, e.g. tcp://127.0.0.1:8786 (instead of a LocalCluster)")
    p.add_argument("--fmu", help="the FMU (overrides the spec's)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    if args.scheduler and args.workers is not None:
        p.error("--workers and --scheduler exclude each other (the cluster has its own workers)")
    if args.workers is not None and args.workers < 0:
        p.error("--workers must be >= 0")
    try:
        spec = Spec(args.spec, args.fmu)
    except SpecError as e:
        print(f"sweep: {e}", file=sys.stderr)
        return 2
    os.makedirs(args.out, exist_ok=True)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    if args.workers == 0:
        results = run_serial(spec, progress=not args.no_progress)
        where = "in this process"
    else:
        workers = args.workers or os.cpu_count() or 1
        timings = {}
        results = run_dask(spec, workers=workers, scheduler=args.scheduler, progress=not args.no_progress, timings=timings)
        where = f"on {args.scheduler}" if args.scheduler else f"on {workers} local worker process{'es' if workers > 1 else ''}"
        where += f" ({timings['runs_wall_s']:.2f} s wall from the first task to the last result)"
    rows = write_results(spec, results, args.out)
    wall = time.perf_counter() - wall0
    status_i = spec.result_columns().index("status")
    counts = {s: sum(1 for r in rows if r[status_i] == s) for s in ("ok", "warning", "error")}
    cpu_runs = sum(float(r["cpu_s"]) for r in results if math.isfinite(r["cpu_s"]))
    print(f"{len(rows)} runs {where}: {counts['ok']} ok, {counts['warning']} warning, {counts['error']} error; "
          f"{wall:.2f} s wall, {cpu_runs:.2f} s CPU in the runs, {time.process_time() - cpu0:.2f} s CPU in this process; "
          f"wrote {os.path.join(args.out, 'results.csv')}, runs/, summary.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
