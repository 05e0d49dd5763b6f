"""Plot a coupled ship + towed-system run (fmpy master, 120 s, step 0.05 s,
head seas, wave period 8 s, amplitude 1 m): one-way and two-way, and the
tension of a one-way run at 0.01 s for comparison.

Usage:  python plot_coupled.py [--out coupled_run.png] [--stop 120] [--step 0.05]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import coupling_common as common  # noqa: E402
from run_fmpy import run_fmpy  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(common.HERE / "coupled_run.png"))
    ap.add_argument("--stop", type=float, default=common.STOP_TIME)
    ap.add_argument("--step", type=float, default=common.STEP)
    ap.add_argument("--ref-step", type=float, default=0.01, help="also plot a one-way run at this step (0: none)")
    ap.add_argument("--tow-fmu", default=str(common.TOW_FMU))
    args = ap.parse_args(argv)
    ship = common.ensure_ship_fmu()
    one = run_fmpy(args.tow_fmu, ship, stop_time=args.stop, step=args.step)
    two = run_fmpy(args.tow_fmu, ship, stop_time=args.stop, step=args.step, two_way=True)
    ref = run_fmpy(args.tow_fmu, ship, stop_time=args.stop, step=args.ref_step) if args.ref_step else None
    t = one["time"]

    fig, ax = plt.subplots(4, 1, figsize=(9, 11), sharex=True)
    ax[0].plot(t, one["ship.towPoint.velocity.x"] - 10.2889, label="surge  $v_x - U$")
    ax[0].plot(t, one["ship.towPoint.velocity.y"], label="heave  $v_y$")
    ax[0].set_ylabel("tow-point velocity\n[m/s]")
    ax[0].set_title(f"ShipMotion.fmu -> TowedSystem.fmu (fmpy), communication step {args.step:g} s\n"
                    "head seas, wave period 8 s, amplitude 1 m: tow-point heave 3.048 m, surge 0.762 m",
                    fontsize=10)
    if ref is not None:
        ax[1].plot(ref["time"], ref["towPoint.tension"] / 1e3, color="0.6", lw=2.5,
                   label=f"one-way, step {args.ref_step:g} s")
    ax[1].plot(t, one["towPoint.tension"] / 1e3, label=f"one-way, step {args.step:g} s")
    ax[1].plot(t, two["towPoint.tension"] / 1e3, "--", label=f"two-way, step {args.step:g} s")
    ax[1].set_ylabel("top tension\n[kN]")
    ax[2].plot(t, one["body.depth"], label="depth (one-way)")
    ax[2].plot(t, two["body.depth"], "--", label="depth (two-way)")
    ax[2].set_ylabel("body depth\n[m]")
    ax[3].plot(t, one["body.layback"], label="layback (one-way)")
    ax[3].plot(t, two["body.layback"], "--", label="layback (two-way)")
    ax[3].set_ylabel("body layback\n[m]")
    ax[3].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(args.out)


if __name__ == "__main__":
    main()
