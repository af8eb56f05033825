#!/usr/bin/env python3
"""Draw docs/accuracy/order.png from order.csv (`cargo run --release -p dem-bench --bin accuracy -- order`):
relative error against steps per contact, both integrators, the damped impacts.

    python3 bench/scripts/plot_order.py [DIR]        (default DIR: docs/accuracy)
"""

import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

DIR = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "docs", "accuracy")
CASES = ["pair_e0.9_friction", "pair_e0.5_friction", "wall_e0.9_friction", "wall_e0.5_friction"]
METRICS = ["rebound", "max_overlap", "duration"]
COLORS = ["tab:blue", "tab:orange", "tab:green"]
STYLE = {"liggghts": "o-", "second_order": "s--"}

with open(os.path.join(DIR, "order.csv"), newline="") as f:
    rows = list(csv.DictReader(f))

fig, axes = plt.subplots(1, len(CASES), figsize=(5.0 * len(CASES), 4.2), squeeze=False)
for k, case in enumerate(CASES):
    ax = axes[0][k]
    for scheme, style in STYLE.items():
        rs = sorted([r for r in rows if r["case"] == case and r["integrator"] == scheme], key=lambda r: float(r["steps_per_contact"]))
        n = [float(r["steps_per_contact"]) for r in rs]
        for c, m in enumerate(METRICS):
            ax.loglog(n, [float(r[m + "_mean"]) for r in rs], style, ms=3, lw=1, color=COLORS[c], label=f"{m}, {scheme}")
    for p, y0 in ((1, 3e-1), (2, 3e-1)):
        ax.loglog([25, 400], [y0 * (25 / 25) ** -p, y0 * (400 / 25) ** -p], color="0.6", lw=0.8, ls=":")
        ax.text(400, y0 * 16 ** -p, f" order {p}", fontsize=7, color="0.4")
    ax.axvspan(25, 400, color="0.93", zorder=0)
    ax.set_title(case.replace("_", " ") + " (mean over 16 touch positions)", fontsize=9)
    ax.set_xlabel("steps per contact")
    ax.set_ylabel("relative error vs exact")
    ax.grid(True, which="major", alpha=0.3)
    if k == 0:
        ax.legend(fontsize=6)
fig.suptitle("Observed order: integrator = liggghts (solid) and second_order (dashed); shaded: the fitted range 25..400", fontsize=10)
out = os.path.join(DIR, "order.png")
fig.savefig(out, dpi=110, bbox_inches="tight")
print("wrote", out)
