"""tools/sweep.py: a grid of FMU runs on dask.distributed gives the bits of the same runs made one
after the other in this process, records failing and warning runs, and runs on a separate
scheduler and worker as on a LocalCluster."""

import csv
import json
import os
import signal
import subprocess
import sys
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tools"))
import sweep  # noqa: E402

SWEEP = os.path.join(ROOT, "tools", "sweep.py")
OUTPUTS = ["fraction_rayleigh", "fraction_hertz", "violation_count", "kinetic_energy", "max_overlap", "n_steps"]

# 3 scenes x 4 dt = 12 runs, a few milliseconds of simulated time each. The dt limit of both real
# scenes is about 2.5e-5 s (a tenth of the Rayleigh time of their 2 mm spheres): dt = 1e-4 s
# violates it (warning), dt < 0 is refused (error), and so is a scene that does not exist.
GRID_SPEC = """
stop_time = 0.008
output_interval = 0.0005
outputs = {outputs}

[grid]
scene = ["impact", "wall_impact", "no_such_scene"]
dt = [-1e-5, 5e-6, 1e-5, 1e-4]
"""


def write_spec(tmp_path, text, name="spec.toml"):
    path = tmp_path / name
    path.write_text(text.format(outputs=json.dumps(OUTPUTS)))
    return str(path)


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def without_cpu(rows):
    i = rows[0].index("cpu_s")
    return [r[:i] + r[i + 1:] for r in rows]


def assert_same_bits(a, b):
    """results.csv equal but for cpu_s, every runs/*.csv byte for byte."""
    ra, rb = read_csv(os.path.join(a, "results.csv")), read_csv(os.path.join(b, "results.csv"))
    assert without_cpu(ra) == without_cpu(rb)
    series = sorted(n for n in os.listdir(os.path.join(a, "runs")) if n.endswith(".csv"))
    assert series == sorted(n for n in os.listdir(os.path.join(b, "runs")) if n.endswith(".csv"))
    assert len(series) == len(ra) - 1
    for name in series:
        with open(os.path.join(a, "runs", name), "rb") as fa, open(os.path.join(b, "runs", name), "rb") as fb:
            assert fa.read() == fb.read(), name


def serial(spec_path, fmu_path, out):
    spec = sweep.Spec(spec_path, fmu_path)
    results = sweep.run_serial(spec)
    sweep.write_results(spec, results, str(out))
    return spec, results


@pytest.fixture(scope="module")
def grid(fmu_path, tmp_path_factory):
    """The 12-run grid, on a 2-process LocalCluster and in this process."""
    tmp = tmp_path_factory.mktemp("sweep_grid")
    spec_path = write_spec(tmp, GRID_SPEC)
    spec = sweep.Spec(spec_path, fmu_path)
    t0, c0 = time.perf_counter(), time.process_time()
    parallel = sweep.run_dask(spec, workers=2, progress=False)
    print(f"\n2 workers: {time.perf_counter() - t0:.2f} s wall, {sum(r['cpu_s'] for r in parallel):.2f} s CPU in the runs, "
          f"{time.process_time() - c0:.2f} s CPU in the client")
    sweep.write_results(spec, parallel, str(tmp / "parallel"))
    t0 = time.perf_counter()
    _, alone = serial(spec_path, fmu_path, tmp / "serial")
    print(f"serial: {time.perf_counter() - t0:.2f} s wall, {sum(r['cpu_s'] for r in alone):.2f} s CPU in the runs")
    return dict(spec=spec, parallel=parallel, serial=alone, dir=tmp)


def rows_by_key(path):
    rows = read_csv(path)
    header = rows[0]
    return header, {(r[0], r[1]): dict(zip(header, r)) for r in rows[1:]}


def test_two_worker_processes_give_the_bits_of_serial_runs(grid):
    assert len(grid["parallel"]) == 12
    pids = {r["pid"] for r in grid["parallel"]}
    assert len(pids) == 2 and os.getpid() not in pids, pids
    assert_same_bits(str(grid["dir"] / "parallel"), str(grid["dir"] / "serial"))


def test_results_csv_has_grid_values_outputs_status_and_cpu_time_in_grid_order(grid):
    rows = read_csv(str(grid["dir"] / "parallel" / "results.csv"))
    header = rows[0]
    assert header == (["scene", "dt"] + [f"{o}_{s}" for o in OUTPUTS for s in ("final", "max")]
                      + ["status", "cpu_s", "message"])
    keys = [(r[0], r[1]) for r in rows[1:]]
    assert keys == [(s, d) for s in ["impact", "wall_impact", "no_such_scene"] for d in ["-1e-05", "5e-06", "1e-05", "0.0001"]]
    _, by = rows_by_key(str(grid["dir"] / "parallel" / "results.csv"))
    for scene in ["impact", "wall_impact"]:
        for dt in ["5e-06", "1e-05"]:
            r = by[(scene, dt)]
            assert r["status"] == "ok", r
            assert r["violation_count_final"] == "0"
            assert float(r["cpu_s"]) > 0
            # 0.008 s at dt: every DEM step taken; finals are the last row of the run's series.
            assert int(r["n_steps_final"]) == round(0.008 / float(dt))
            series = read_csv(str(grid["dir"] / "parallel" / "runs" / f"run_{keys.index((scene, dt)):04d}.csv"))
            assert series[0] == ["time"] + OUTPUTS
            assert len(series) == 1 + 17 and series[-1][0] == "0.008"
            col = series[0].index("kinetic_energy")
            assert series[-1][col] == r["kinetic_energy_final"]
            assert max(float(s[col]) for s in series[1:]) == float(r["kinetic_energy_max"])
            # Written in their shortest round-trip form: reading them back gives the same floats.
            assert all(repr(float(s[col])) == s[col] for s in series[1:])
    # The spheres collide within the run: the largest overlap is positive.
    assert float(by[("impact", "5e-06")]["max_overlap_max"]) > 0


def test_a_too_large_dt_is_a_warning_run(grid):
    _, by = rows_by_key(str(grid["dir"] / "parallel" / "results.csv"))
    for scene in ["impact", "wall_impact"]:
        r = by[(scene, "0.0001")]
        assert r["status"] == "warning", r
        assert int(r["violation_count_final"]) > 0
        assert float(r["fraction_rayleigh_max"]) > 0.1
        assert "ayleigh" in r["message"], r["message"]


def test_failing_runs_are_recorded_as_errors_with_the_fmus_message(grid):
    header, by = rows_by_key(str(grid["dir"] / "parallel" / "results.csv"))
    for scene in ["impact", "wall_impact", "no_such_scene"]:
        r = by[(scene, "-1e-05")]
        assert r["status"] == "error", r
        assert "dt" in r["message"], r["message"]
    for dt in ["5e-06", "1e-05", "0.0001"]:
        r = by[("no_such_scene", dt)]
        assert r["status"] == "error", r
        assert "no_such_scene" in r["message"], r["message"]
        # Nothing was computed: no values, and the run's log names the problem.
        assert r["kinetic_energy_final"] == "" and r["kinetic_energy_max"] == ""
    logs = sorted(n for n in os.listdir(grid["dir"] / "parallel" / "runs") if n.endswith(".log"))
    assert len(logs) == 12
    text = (grid["dir"] / "parallel" / "runs" / logs[-1]).read_text()
    assert "[ERROR]" in text and "no_such_scene" in text, text


def test_a_run_that_fails_midway_keeps_its_series_up_to_the_failure(fmu_path, tmp_path):
    # The spheres of "impact" are 6 mm apart and close at 1 m/s: with 4.5 mm per DEM step, the second
    # step makes them overlap by 3 mm, more than their radius, and fmi2DoStep fails.
    spec_path = write_spec(tmp_path, """
stop_time = 0.018
output_interval = 0.0045
outputs = {outputs}

[grid]
dt = [5e-6, 0.0045]

[start]
scene = "impact"
""")
    serial(spec_path, fmu_path, tmp_path / "out")
    rows = read_csv(str(tmp_path / "out" / "results.csv"))
    header = rows[0]
    assert [r[header.index("status")] for r in rows[1:]] == ["ok", "error"]
    failed = dict(zip(header, rows[2]))
    assert "overlap" in failed["message"] and "fmi2DoStep" in failed["message"], failed["message"]
    series = read_csv(str(tmp_path / "out" / "runs" / "run_0001.csv"))
    assert [s[0] for s in series[1:]] == ["0.0", "0.0045"]
    assert failed["n_steps_final"] == "1" and failed["violation_count_final"] == "2"
    assert failed["kinetic_energy_final"] == series[-1][series[0].index("kinetic_energy")]
    log = (tmp_path / "out" / "runs" / "run_0001.log").read_text()
    assert "[ERROR] [logStatusError] fmi2DoStep" in log and "more than the smaller radius" in log, log


def test_the_scheduler_option_runs_on_a_separate_scheduler_and_worker(fmu_path, tmp_path):
    spec_path = write_spec(tmp_path, """
stop_time = 0.008
output_interval = 0.001
outputs = {outputs}

[grid]
scene = ["impact", "no_such_scene"]
dt = [5e-6, 1e-4]
""")
    serial(spec_path, fmu_path, tmp_path / "serial")
    scheduler_file = tmp_path / "scheduler.json"
    procs = []
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON="False")

    def start(args, log):
        procs.append(subprocess.Popen([sys.executable, "-m"] + args, stdout=open(tmp_path / log, "w"),
                                      stderr=subprocess.STDOUT, cwd=str(tmp_path), env=env, start_new_session=True))

    try:
        start(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
               "--scheduler-file", str(scheduler_file)], "scheduler.log")
        deadline = time.monotonic() + 60
        while not scheduler_file.exists() or not scheduler_file.read_text().strip():
            assert procs[0].poll() is None, (tmp_path / "scheduler.log").read_text()
            assert time.monotonic() < deadline, "the scheduler did not start within 60 s"
            time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:"), address
        start(["distributed.cli.dask_worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard",
               "--host", "127.0.0.1", "--local-directory", str(tmp_path / "worker"), "--death-timeout", "60"],
              "worker.log")
        r = subprocess.run([sys.executable, SWEEP, spec_path, "--out", str(tmp_path / "remote"), "--scheduler", address,
                            "--fmu", fmu_path], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                           text=True, timeout=300)
        assert r.returncode == 0, r.stdout + (tmp_path / "worker.log").read_text()
        assert f"4 runs on {address} (" in r.stdout and ": 1 ok, 1 warning, 2 error;" in r.stdout, r.stdout
        assert "4/4" in r.stdout  # the progress bar
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
    assert_same_bits(str(tmp_path / "remote"), str(tmp_path / "serial"))


def test_the_command_line_writes_results_and_summary_plot(fmu_path, tmp_path):
    spec_path = write_spec(tmp_path, """
stop_time = 0.002
output_interval = 0.001
outputs = {outputs}

[grid]
dt = [1e-5, 1e-4]
scene = ["wall_impact"]
""")
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, SWEEP, spec_path, "--out", str(out), "--workers", "0", "--fmu", fmu_path],
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "2 runs in this process: 1 ok, 1 warning, 0 error" in r.stdout, r.stdout
    assert "2/2" in r.stderr  # the progress bar
    with open(out / "summary.png", "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    assert sorted(os.listdir(out / "runs")) == ["run_0000.csv", "run_0000.log", "run_0001.csv", "run_0001.log"]


@pytest.mark.parametrize("text, needle", [
    ("stop_time = 1\noutput_interval = 0.1\noutputs = ['kinetic_energy']\n[grid]\ndtt = [1e-5]\n", "'dtt' is not a variable"),
    ("stop_time = 1\noutput_interval = 0.1\noutputs = ['kinetic_energy']\n[grid]\nn_steps = [1]\n", "not a parameter or input"),
    ("stop_time = 1\noutput_interval = 0.1\noutputs = ['kinetic_energy']\n[grid]\ndt = 1e-5\n", "'dt' must be a non-empty list"),
    ("stop_time = 1\noutput_interval = 0.1\noutputs = ['kinetic_energy']\n[grid]\ndt = ['x']\n", "'dt' is Real"),
    ("stop_time = 1\noutput_interval = 0.1\noutputs = ['energy']\n[grid]\ndt = [1e-5]\n", "output 'energy'"),
    ("stop_time = -1\noutput_interval = 0.1\noutputs = ['kinetic_energy']\n[grid]\ndt = [1e-5]\n", "stop_time must be a positive"),
    ("stoptime = 1\noutput_interval = 0.1\noutputs = ['kinetic_energy']\n[grid]\ndt = [1e-5]\n", "unknown key(s) stoptime"),
])
def test_a_bad_spec_is_refused_naming_what_is_wrong(fmu_path, tmp_path, text, needle):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(sweep.SpecError) as e:
        sweep.Spec(str(path), fmu_path)
    assert needle in str(e.value), str(e.value)


def test_the_command_line_refuses_a_bad_spec_with_exit_status_2(fmu_path, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("stop_time = 1\noutput_interval = 0.1\noutputs = ['kinetic_energy']\n[grid]\ndtt = [1e-5]\n")
    r = subprocess.run([sys.executable, SWEEP, str(path), "--out", str(tmp_path / "o"), "--fmu", fmu_path],
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=60)
    assert r.returncode == 2 and "'dtt' is not a variable of DemStepMonitor" in r.stderr, r.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("name", ["dt_scene.toml", "stress.toml"])
def test_the_example_specs_are_valid(fmu_path, name):
    spec = sweep.Spec(os.path.join(ROOT, "bench", "sweeps", name), fmu_path)
    assert len(spec.runs) >= 8
    for values in spec.runs:
        scene = values.get("scene", "bed")
        assert scene in ("impact", "wall_impact", "gas", "bed", "shaker") or os.path.isfile(scene), scene
