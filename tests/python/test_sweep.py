"""tools/sweep.py: a grid of FMU runs on a 2-worker dask LocalCluster gives the same results, bit
for bit, as the same runs one after the other in one process."""

import csv
import os
import subprocess
import sys

from conftest import ROOT

SWEEP = os.path.join(ROOT, "tools", "sweep.py")


def sweep(spec, out, *args):
    r = subprocess.run([sys.executable, SWEEP, str(spec), "--out", str(out), *args], cwd=ROOT,
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    return r


def rows(out):
    with open(os.path.join(out, "results.csv")) as f:
        return list(csv.reader(f))


def test_two_worker_cluster_gives_the_serial_results(fmu_path, tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(f"""
fmu = "{os.path.abspath(fmu_path)}"
stop_time = 0.004
output_interval = 1e-3
outputs = ["fraction_rayleigh", "violation", "kinetic_energy"]

[grid]
scene = ["impact", "wall_impact", "no_such_scene.toml"]
dt = [1e-5, 5e-5]
fraction_r = [0.1, 0.3]
""")
    cluster = sweep(spec, tmp_path / "cluster", "--workers", "2")
    serial = sweep(spec, tmp_path / "serial", "--serial")
    assert "12/12" in cluster.stderr, cluster.stderr  # the progress bar
    a, b = rows(tmp_path / "cluster"), rows(tmp_path / "serial")
    header = a[0]
    assert header == ["scene", "dt", "fraction_r", "fraction_rayleigh_final", "fraction_rayleigh_max", "violation_final",
                      "violation_max", "kinetic_energy_final", "kinetic_energy_max", "status", "cpu_s"]
    assert len(a) == len(b) == 13
    # Everything but the CPU time is the same text, hence the same bits (floats are written as repr).
    assert [r[:-1] for r in a] == [r[:-1] for r in b]
    status = {(r[0], r[1], r[2]): r[9] for r in a[1:]}
    assert status[("impact", "1e-05", "0.1")] == "ok"
    # dt = 5e-5 s is above 0.1 of the Rayleigh time of these spheres, not above 0.3 of it.
    assert status[("impact", "5e-05", "0.1")] == "warning" and status[("impact", "5e-05", "0.3")] == "ok"
    assert all(status[("no_such_scene.toml", dt, f)] == "error" for dt in ("1e-05", "5e-05") for f in ("0.1", "0.3"))
    assert "no_such_scene.toml" in cluster.stderr
    for n in range(12):
        name = f"run_{n:03d}.csv"
        with open(tmp_path / "cluster" / "runs" / name) as f, open(tmp_path / "serial" / "runs" / name) as g:
            x, y = f.read(), g.read()
        assert x == y, name
        if status[tuple(a[1 + n][:3])] != "error":
            assert len(x.splitlines()) == 6, x  # header and t = 0, 1, 2, 3, 4 ms
    for d in ("cluster", "serial"):
        assert os.path.getsize(tmp_path / d / "summary.png") > 10_000


def test_a_bad_spec_is_refused_with_the_reason(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text('stop_time = 0.01\noutput_interval = 1e-3\noutputs = ["violation"]\n[grid]\ndt = 1e-5\n')
    r = subprocess.run([sys.executable, SWEEP, str(spec), "--out", str(tmp_path / "o"), "--serial"], cwd=ROOT,
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert r.returncode == 2 and "grid.dt must be a non-empty list" in r.stderr, r.stderr
