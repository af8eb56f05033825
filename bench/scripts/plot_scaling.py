#!/usr/bin/env python3
"""Draw docs/perf_scaling.png from target/perf/scaling.csv (written by `perf scaling`).

Usage: python3 bench/scripts/plot_scaling.py [scaling.csv] [out.png]
"""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

src = sys.argv[1] if len(sys.argv) > 1 else "target/perf/scaling.csv"
out = sys.argv[2] if len(sys.argv) > 2 else "docs/perf_scaling.png"
rows = list(csv.DictReader(open(src)))
n = [int(r["particles"]) for r in rows]
ns = [float(r["cpu_ns"]) for r in rows]
peak = [float(r["peak_rss_per_particle"]) for r in rows]
run = [float(r["rss_per_particle"]) for r in rows]
arrays = [float(r["world_bytes_per_particle"]) for r in rows]

fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
a.semilogx(n, ns, "o-", label="this project (1 thread)")
a.axhline(1.5 * ns[0], color="grey", ls="--", lw=1, label="1.5 x the smallest bed (target)")
a.set_xlabel("particles")
a.set_ylabel("CPU time per particle-step (ns)")
a.set_ylim(0, max(max(ns), 1.5 * ns[0]) * 1.15)
a.set_title("settled bed: cost per particle-step")
a.grid(True, which="both", alpha=0.3)
a.legend(fontsize=8)

b.loglog(n, peak, "o-", label="peak RSS / particle")
b.loglog(n, run, "s-", label="RSS while stepping / particle")
b.loglog(n, arrays, "^-", label="world arrays / particle")
b.axhline(1024, color="grey", ls="--", lw=1, label="1 KB (target)")
b.set_xlabel("particles")
b.set_ylabel("bytes per particle")
b.set_title("memory per particle")
b.grid(True, which="both", alpha=0.3)
b.legend(fontsize=8)
fig.tight_layout()
fig.savefig(out, dpi=110)
print("wrote", out)
