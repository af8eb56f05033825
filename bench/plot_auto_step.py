"""Plots of the adaptive step: docs/accuracy/auto_step_dt.png (dt over time for the fast shaker with
a burst of the driven floor, from auto_step_dt.csv of `accuracy auto-stress`) and
docs/accuracy/target_check.png (error against target, and the step against the best fixed dt,
from target_check.csv of `accuracy target-check`).

    python3 bench/plot_auto_step.py [docs/accuracy]
"""

import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def dt_over_time(out):
    r = rows(os.path.join(out, "auto_step_dt.csv"))
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    for target, color in (("0e0", "tab:blue"), ("1e-2", "tab:orange")):
        s = [x for x in r if x["target_error"] == target and x["burst"] == "1"]
        t = [float(x["t"]) for x in s]
        name = "default fractions" if target == "0e0" else "target_error = 1e-2"
        a.semilogy(t, [float(x["dt_max_used"]) for x in s], color=color, label=f"{name}: largest step of the interval")
        a.semilogy(t, [float(x["dt_min_used"]) for x in s], color=color, lw=0.6, alpha=0.6, label=f"{name}: smallest step")
    s = [x for x in r if x["target_error"] == "0e0" and x["burst"] == "1"]
    a.set_ylabel("DEM step (s)")
    a.set_title("shaker_fast with auto_step (dt = 1 ms): floor burst at t = 0.1 s")
    a.legend(fontsize=7)
    b.plot([float(x["t"]) for x in s], [float(x["wall_velocity"]) for x in s])
    b.set_ylabel("wall_velocity\ninput (m/s)")
    b.set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "auto_step_dt.png"), dpi=110)


def target_check(out):
    r = rows(os.path.join(out, "target_check.csv"))
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for scene in sorted({x["scene"] for x in r}):
        s = [x for x in r if x["scene"] == scene]
        tg = [float(x["target_error"]) for x in s]
        a.loglog(tg, [float(x["error_max"]) for x in s], "o-", label=scene)
        b.semilogx(tg, [float(x["dt_max_over_best_fixed"]) for x in s], "o-", label=scene)
    lim = [1e-4, 1e-2]
    a.loglog(lim, lim, "k--", lw=0.8, label="error = target")
    a.set_xlabel("target_error")
    a.set_ylabel("largest relative error (rebound, max overlap, duration)")
    a.legend(fontsize=8)
    b.set_xlabel("target_error")
    b.set_ylabel("adaptive step / best fixed dt meeting the target")
    b.set_ylim(0, 1.05)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "target_check.png"), dpi=110)


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "docs", "accuracy")
    target_check(out)
    if os.path.exists(os.path.join(out, "auto_step_dt.csv")):
        dt_over_time(out)
