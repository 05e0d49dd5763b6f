"""Two-way coupling study (fmpy master): ship.towPoint.velocity -> tow and
tow.towPoint.force.{x,y,z} -> ship.towForce.{x,y,z}, ship.twoWay = true, at communication
steps 0.01, 0.02, 0.05 and 0.1 s.

For each step it runs one-way and two-way and reports stability indicators (finite, ship-speed excursion,
tension range, a step-to-step "sawtooth" indicator and the growth of the
tension oscillation from the first to the last wave period) and the difference
to the 0.01-s two-way run, sampled every 0.1 s (a multiple of every step), and
for two-way the difference to the one-way run at the same step ("two-one").

Usage:  python two_way_study.py [--stop 120] [--steps 0.01 0.02 0.05 0.1]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import coupling_common as common  # noqa: E402
from run_fmpy import run_fmpy  # noqa: E402

STEPS = (0.01, 0.02, 0.05, 0.1)
SAMPLE = 0.1  # common sampling interval for comparing steps [s]
U = 10.2889


def stability_metrics(r, step, wave_period=8.0, ramp_time=20.0):
    """Indicators of a stable, non-growing coupled response.

    sawtooth: max over k of |T_{k+1} - 2 T_k + T_{k-1}| / (tension range) after
      the ramp (from 1.5 ramp times, or two wave periods before the end for
      short runs). A coupling instability at a communication step shows as an
      alternating (period 2h) oscillation that makes this O(1); a smooth
      response with wave period P gives about (2 pi h / P)^2.
    growth: tension range over the last wave period / over the first full wave
      period after the ramp time (about 1 for a steady periodic response).
    """
    t, T = r["time"], r["towPoint.tension"]
    finite = all(np.all(np.isfinite(r[k])) for k in common.RECORDED)
    t_start = min(1.5 * ramp_time, t[-1] - 2 * wave_period)
    after = t >= t_start
    Ta = T[after]
    rng = float(Ta.max() - Ta.min())
    d2 = np.abs(Ta[2:] - 2 * Ta[1:-1] + Ta[:-2])
    first = (t >= t_start) & (t < t_start + wave_period)
    last = t > t[-1] - wave_period
    growth = float((T[last].max() - T[last].min()) / max(T[first].max() - T[first].min(), 1e-12))
    return {
        "finite": bool(finite),
        "max_speed_dev": float(np.max(np.abs(r["ship.speed"] - U))),
        "tension_min": float(T.min()),
        "tension_max": float(T.max()),
        "sawtooth": float(d2.max() / max(rng, 1e-12)),
        "growth": growth,
    }


def resample(r, step, sample=SAMPLE):
    every = int(round(sample / step))
    return {k: v[::every] for k, v in r.items()}


def study(tow_fmu, ship_fmu, stop_time=common.STOP_TIME, steps=STEPS, ship_params=None):
    runs, failed = {}, {}
    for h in steps:
        for two_way in (False, True):
            try:
                runs[h, two_way] = run_fmpy(tow_fmu, ship_fmu, stop_time=stop_time, step=h, two_way=two_way,
                                            ship_params=ship_params)
            except common.StepFailed as e:
                failed[h, two_way] = e
    h0 = min(h for h, tw in runs if tw)
    ref = resample(runs[h0, True], h0)
    table = {}
    for (h, two_way), r in runs.items():
        m = stability_metrics(r, h)
        s = resample(r, h)
        for q in ("body.position.x", "body.position.y", "body.position.z", "towPoint.tension"):
            m[f"diff {q}"] = float(np.max(np.abs(s[q] - ref[q])))
        if two_way and (h, False) in runs:
            one = runs[h, False]
            for q in ("body.position.x", "body.position.y", "towPoint.tension"):
                m[f"two-one {q}"] = float(np.max(np.abs(r[q] - one[q])))
        table[h, two_way] = m
    return runs, table, failed


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop", type=float, default=common.STOP_TIME)
    ap.add_argument("--steps", type=float, nargs="+", default=list(STEPS))
    ap.add_argument("--tow-fmu", default=str(common.TOW_FMU))
    args = ap.parse_args(argv)
    ship_fmu = common.ensure_ship_fmu()
    runs, table, failed = study(args.tow_fmu, ship_fmu, args.stop, tuple(args.steps))
    print(f"{args.stop:g} s; diff = max |q - q(two-way, {min(args.steps):g} s)| sampled every {SAMPLE:g} s")
    for (h, two_way), m in sorted(table.items()):
        r = runs[h, two_way]
        print(f"step {h:5.3f} s {'two-way' if two_way else 'one-way'}: "
              + ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in m.items()))
        print(f"    final: body x {r['body.position.x'][-1]:.4f} y {r['body.position.y'][-1]:.4f} "
              f"z {r['body.position.z'][-1]:.3g} m, tension {r['towPoint.tension'][-1]:.1f} N, "
              f"ship speed {r['ship.speed'][-1]:.5f} m/s")
    for (h, two_way), e in sorted(failed.items()):
        print(f"step {h:5.3f} s {'two-way' if two_way else 'one-way'}: FAILED: {e}")

if __name__ == "__main__":
    main()
