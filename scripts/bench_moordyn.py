"""Speed against the peer code MoorDyn, same run, same 0.01-s coupling step, both driven
from Python: the paper's dynamic experiment (400-ft line, 20 kn, tow point 2.5 ft in X and
10 ft in Y at 8 s) for 60 s simulated.

  .venv/bin/python scripts/bench_moordyn.py [--quick]

TowedSystem runs through fmpy's FMU2Slave (fmu/TowedSystem.fmu, default scenario,
SecondOrder); MoorDyn v2 runs the peer model of tests/python/moordyn_peer.py at its largest
stable internal step (dtM = 3e-4 s: the axial-wave limit δh·sqrt(μ/EA) of its near-rigid
line; 2e-4 s and 1e-4 s give the same transfer function to 6 digits, so the body response is
converged to far better than 1 %). Prints wall times (median of 3; MoorDyn's settling run
before t = 0 reported separately) and their ratio.
"""
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from fmpy import read_model_description, extract
from fmpy.fmi2 import FMU2Slave

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "python"))
import moordyn_peer as peer  # noqa: E402

DT = 0.01


def fmu_run(duration, unzipped, md):
    vr = {v.name: v.valueReference for v in md.modelVariables}
    vin = [vr[f"towPoint.velocity.{a}"] for a in "xyz"]
    vout = [vr[f"body.position.{a}"] for a in "xyz"] + [vr["towPoint.tension"]]
    vel = peer.paper_velocity()
    f = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="bench")
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setReal(vin, list(vel(0.0)))
    f.exitInitializationMode()
    n = int(round(duration / DT))
    t_arr = np.arange(n + 1) * DT
    body = np.empty((n + 1, 3))
    tow = np.empty((n + 1, 3))
    body[0] = f.getReal(vout[:3])
    start = time.perf_counter()
    for k in range(n):
        f.setReal(vin, list(vel(t_arr[k])))
        f.doStep(t_arr[k], DT)
        body[k + 1] = f.getReal(vout[:3])
    wall = time.perf_counter() - start
    f.terminate()
    f.freeInstance()
    return wall, t_arr, body


def main():
    quick = "--quick" in sys.argv
    duration = 16.0 if quick else 60.0
    repeats = 1 if quick else 3
    fmu = REPO / "fmu" / "TowedSystem.fmu"
    md = read_model_description(str(fmu))
    unzipped = extract(str(fmu))
    walls = []
    for _ in range(repeats):
        w, t, body = fmu_run(duration, unzipped, md)
        walls.append(w)
    ours = statistics.median(walls)
    t_from = duration - 2 * peer.PAPER_PERIOD
    a_ours, _ = peer.fit_transfer(t, body, peer.PAPER_PERIOD, t_from)
    md_walls, md_settle, md_tf = [], [], None
    for _ in range(repeats):
        r = peer.paper_transfer(dt_m=3e-4, duration=duration, periods=2)
        md_walls.append(r["wall_time"])
        md_settle.append(r["settle_wall_time"])
        md_tf = r["transfer"]
    theirs = statistics.median(md_walls)
    nominal = math.hypot(*peer.PAPER_AMPLITUDE)
    print(f"paper experiment, {duration:.0f} s simulated, coupling step {DT} s, median of {repeats}")
    print(f"  TowedSystem (fmpy, SecondOrder, 80 segments): {ours:8.3f} s wall  ({duration / ours:6.0f}x real time)"
          f"  transfer function {a_ours / nominal:.4f}")
    print(f"  MoorDyn v2 (dtM 3e-4 s, 80 segments):          {theirs:8.3f} s wall  ({duration / theirs:6.0f}x real time)"
          f"  transfer function {md_tf:.4f}  (+ {statistics.median(md_settle):.1f} s settling before t = 0)")
    print(f"  ratio MoorDyn / TowedSystem wall time: {theirs / ours:.1f}")


if __name__ == "__main__":
    main()
