"""The figure of the shaker system example (docs/shaker_system.png)."""

import numpy as np


def plot(path, coupled, uncoupled=None, title=None, bed_weight=None, note=None):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = coupled["time"]
    fig, ax = plt.subplots(4, 1, figsize=(10, 11), sharex=True, constrained_layout=True)

    a = ax[0]
    a.plot(t, 1e3 * coupled["drive.position"], lw=0.6, color="C0", label="armature position, coupled")
    if uncoupled is not None:
        a.plot(uncoupled["time"], 1e3 * uncoupled["drive.position"], lw=0.6, color="C7", alpha=0.7,
               label="armature position without the bed's load")
    a.plot(t, 1e3 * coupled["drive.amplitude"], color="C1", label="amplitude estimate (coupled)")
    a.plot(t, 1e3 * coupled["drive.amplitude_reference"], "k--", lw=0.8, label="amplitude reference")
    a.set_ylabel("mm")
    a.set_title((title or "Voice-coil shaker with amplitude control, coupled both ways to the DEM bed")
                + (f"\n{note}" if note else ""), fontsize=10)
    a.legend(loc="lower left", fontsize=8, ncol=2)

    a = ax[1]
    a.plot(t, coupled["drive.voltage_amplitude"], color="C0", label="controller output U (coupled)")
    if uncoupled is not None:
        a.plot(uncoupled["time"], uncoupled["drive.voltage_amplitude"], color="C7", label="U without the bed's load")
    a.set_ylabel("amplifier voltage amplitude (V)")
    b = a.twinx()
    b.plot(t, coupled["drive.coil_force"], lw=0.4, color="C2", alpha=0.6, label="coil force (coupled)")
    b.set_ylabel("coil force (N)", color="C2")
    h1, l1 = a.get_legend_handles_labels()
    h2, l2 = b.get_legend_handles_labels()
    a.legend(h1 + h2, l1 + l2, loc="upper left", fontsize=8)

    a = ax[2]
    a.plot(t, coupled["bed.wall_force"], lw=0.5, color="C3", label="wall_force: the bed's load on the table")
    if bed_weight is not None:
        a.axhline(bed_weight, color="k", ls=":", lw=0.8, label=f"bed weight {bed_weight:.3f} N")
    a.set_ylabel("N")
    b = a.twinx()
    b.plot(t, 1e3 * coupled["bed.kinetic_energy"], color="C4", lw=0.8, label="kinetic_energy")
    b.set_ylabel("kinetic energy (mJ)", color="C4")
    h1, l1 = a.get_legend_handles_labels()
    h2, l2 = b.get_legend_handles_labels()
    a.legend(h1 + h2, l1 + l2, loc="upper right", fontsize=8)

    a = ax[3]
    a.plot(t, coupled["bed.fraction_rayleigh"], label="fraction_rayleigh")
    a.plot(t, coupled["bed.fraction_hertz"], label="fraction_hertz")
    skin = coupled["bed.skin_ratio"]
    a.plot(t, np.where(skin < 1e300, 1.0 / skin, 0.0), label="1 / skin_ratio")
    a.axhline(0.1, color="k", ls="--", lw=0.8, label="fraction_r = fraction_h = 0.1")
    b = a.twinx()
    v = coupled["bed.violation"].astype(float)
    b.step(t, v, where="pre", color="C3", lw=0.8, label=f"violation ({int(v.sum())} of {len(v)} steps)")
    b.set_ylim(-0.05, 1.05)
    b.set_yticks([0, 1])
    b.set_ylabel("violation flag", color="C3")
    a.set_ylim(0, 0.13)
    a.set_ylabel("monitor ratios")
    a.set_xlabel("time (s)")
    h1, l1 = a.get_legend_handles_labels()
    h2, l2 = b.get_legend_handles_labels()
    a.legend(h1 + h2, l1 + l2, loc="center right", fontsize=8, ncol=3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
