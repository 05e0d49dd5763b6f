"""Plot the ECCO run of run_ecco.py against the fixed-step runs (120 s, two-way, head seas,
wave period 8 s, amplitude 1 m, ramp 20 s): ECCO's step size with the ship's heave velocity,
the bond's energy residual E_tow - E_ship, and the drift of the tow point TowedSystem
integrates against the ship's.

Usage:  python plot_ecco.py [--out ecco_run.png] [--stop 120]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import coupling_common as common  # noqa: E402
import run_ecco  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(common.HERE / "ecco_run.png"))
    ap.add_argument("--stop", type=float, default=common.STOP_TIME)
    ap.add_argument("--tow-fmu", default=str(common.TOW_FMU))
    args = ap.parse_args(argv)
    res = run_ecco.study(args.tow_fmu, stop_time=args.stop)
    r, e = res["ecco"]

    fig, ax = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    t = r["time"][1:]
    ax[0].plot(t, e["h"] * 1e3, color="C0", lw=0.8, label="ECCO step")
    ax[0].set_ylabel("step [ms]")
    twin = ax[0].twinx()
    twin.plot(r["time"], r["ship.velocity.y"], color="C1", lw=0.6, alpha=0.7, label="ship heave velocity")
    twin.set_ylabel("heave velocity [m/s]")
    ax[0].set_title(f"ECCO: {len(e['h'])} steps; fixed 0.01 / 0.05 / 0.1 s: "
                    f"{int(round(args.stop / 0.01))} / {int(round(args.stop / 0.05))} / {int(round(args.stop / 0.1))}")
    lines = ax[0].get_lines() + twin.get_lines()
    ax[0].legend(lines, [ln.get_label() for ln in lines], loc="upper right", fontsize=8)
    for name, (run, en) in res.items():
        ax[1].plot(run["time"][1:], en["residual"] * 1e-3, lw=0.9, label=name)
        ax[2].plot(run["time"], (run["tow.position.y"] - run["ship.displacement.y"]) * 1e3, lw=0.6, label=name)
    ax[1].set_ylabel("$E_{tow} - E_{ship}$ [kJ]")
    ax[1].legend(fontsize=8)
    ax[2].set_ylabel("tow point y − ship [mm]")
    ax[2].set_xlabel("time [s]")
    ax[2].legend(fontsize=8, ncol=3)
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out, dpi=90)
    print(args.out)
    return np.asarray(e["h"])


if __name__ == "__main__":
    main()
