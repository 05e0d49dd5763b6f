"""Run the ship + towed-system coupling in fmpy, libcosim and ecos and report
how far apart the three results are.

Usage:  python compare_importers.py [--stop 120] [--step 0.05] [--heading 180]

The measure for each quantity q (tow.body.position.{x,y,z}, tow.towPoint.tension)
is  max_k |q_a(t_k) - q_b(t_k)| / max(max_k |q_b(t_k)|, floor)  (floor 1 m / 1 N
so that a quantity that stays ~0, like the lateral position in head seas, is
compared absolutely), i.e. relative to the size of the signal.

Time arithmetic: ecos (and run_fmpy's default) pass h_k = 0.05 exactly to
fmi2DoStep; libcosim keeps time in integer nanoseconds and passes
h_k = t_{k+1} - t_k with t_k = k*50e6/1e9, which differs from 0.05 by an ulp at
many steps. "fmpy-ns" is the fmpy master with libcosim's arithmetic, so each
importer has an fmpy twin with identical doStep arguments.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import coupling_common as common  # noqa: E402
from run_ecos import run_ecos  # noqa: E402
from run_fmpy import run_fmpy  # noqa: E402
from run_libcosim import run_libcosim  # noqa: E402

COMPARED = {
    "body.position.x": 1.0,
    "body.position.y": 1.0,
    "body.position.z": 1.0,
    "towPoint.tension": 1.0,
}
RUNNERS = {
    "fmpy": run_fmpy,  # h_k = 0.05 exactly, like ecos
    "fmpy-ns": lambda *a, **k: run_fmpy(*a, time_arithmetic="libcosim", **k),  # libcosim's time arithmetic
    "libcosim": run_libcosim,
    "ecos": run_ecos,
}
# (a, b): a is compared with b
PAIRS = [("ecos", "fmpy"), ("libcosim", "fmpy-ns"), ("libcosim", "ecos"), ("fmpy-ns", "fmpy")]


def relative_difference(a, b, floor):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), floor))


def run_all(tow_fmu, ship_fmu, stop_time, step, ship_params=None, two_way=False, runners=RUNNERS):
    results, timing = {}, {}
    for name, fn in runners.items():
        t0 = time.perf_counter()
        results[name] = fn(tow_fmu, ship_fmu, stop_time=stop_time, step=step, two_way=two_way,
                           ship_params=ship_params)
        timing[name] = time.perf_counter() - t0
    return results, timing


def differences(results, pairs=PAIRS):
    """{(a, b, quantity): relative difference of importer a to importer b}"""
    out = {}
    for a, b in pairs:
        ra, rb = results[a], results[b]
        if len(ra["time"]) != len(rb["time"]) or np.max(np.abs(ra["time"] - rb["time"])) > 1e-9:
            raise AssertionError(f"{a}: sample times differ from {b}")
        for q, floor in COMPARED.items():
            out[(a, b, q)] = relative_difference(ra[q], rb[q], floor)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop", type=float, default=common.STOP_TIME)
    ap.add_argument("--step", type=float, default=common.STEP)
    ap.add_argument("--heading", type=float, default=180.0, help="wave heading [deg] (180 = head seas)")
    ap.add_argument("--tow-fmu", default=str(common.TOW_FMU))
    args = ap.parse_args(argv)
    ship_fmu = common.ensure_ship_fmu()
    results, timing = run_all(args.tow_fmu, ship_fmu, args.stop, args.step, {"wave.heading": args.heading})
    print(f"{args.stop:g} s at step {args.step:g} s, wave heading {args.heading:g} deg; "
          + ", ".join(f"{k} {v:.1f} s" for k, v in timing.items()))
    for (a, b, q), d in differences(results).items():
        print(f"  {a:8s} vs {b:8s} {q:18s} {d:.3e}")
    ref = results["fmpy"]
    for q in COMPARED:
        print(f"  final {q:18s} {ref[q][-1]: .9g}")


if __name__ == "__main__":
    main()
