"""Speed against the peer code MoorDyn, same run, same 0.01-s coupling step, both driven
from Python: the paper's dynamic experiment (400-ft line, 20 kn, tow point 2.5 ft in X and
10 ft in Y at 8 s) for 60 s simulated.

  .venv/bin/python scripts/bench_moordyn.py [--quick]

TowedSystem runs through fmpy (fmu/TowedSystem.fmu, default scenario, SecondOrder), twice:
with fmpy's FMU2Slave methods (setReal/doStep/getReal, which build ctypes arrays from lists
at every call) and with fmpy's bound C functions on preallocated arrays (what a
performance-minded master does); the difference is the Python side's cost per step.
MoorDyn v2 runs the peer model of tests/python/moordyn_peer.py. Its internal step is chosen
as the issue asks, the largest that keeps the body response within 1 % of its converged
value: the full run tries dtM = 6e-4, 4e-4, 3e-4 s against a 1e-4-s reference (above
~3e-4 s the near-rigid line's axial waves, δh·sqrt(μ/EA), make it diverge); the quick run
uses 3e-4 s. Prints wall times (median of 3; MoorDyn's settling run before t = 0 reported
separately) and the ratios.
"""
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from fmpy import read_model_description, extract
from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2ValueReference, fmi2True

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "python"))
import moordyn_peer as peer  # noqa: E402

DT = 0.01


def fmu_run(duration, unzipped, md, raw=False):
    """Wall time of the stepping loop and the body trajectory. ``raw``: fmpy's bound C
    functions on preallocated ctypes arrays instead of the FMU2Slave convenience methods."""
    vr = {v.name: v.valueReference for v in md.modelVariables}
    vin = [vr[f"towPoint.velocity.{a}"] for a in "xyz"]
    vout = [vr[f"body.position.{a}"] for a in "xyz"]
    vel = peer.paper_velocity()
    f = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="bench")
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setReal(vin, list(vel(0.0)))
    f.exitInitializationMode()
    n = int(round(duration / DT))
    t_arr = [k * DT for k in range(n + 1)]
    body = np.empty((n + 1, 3))
    body[0] = f.getReal(vout)
    if raw:
        c = f.component
        set_real, do_step, get_real = f.fmi2SetReal, f.fmi2DoStep, f.fmi2GetReal
        r_in, r_out = (fmi2ValueReference * 3)(*vin), (fmi2ValueReference * 3)(*vout)
        x_in, x_out = (fmi2Real * 3)(), (fmi2Real * 3)()
        start = time.perf_counter()
        for k in range(n):
            x_in[0], x_in[1], x_in[2] = vel(t_arr[k])
            set_real(c, r_in, 3, x_in)
            do_step(c, t_arr[k], DT, fmi2True)
            get_real(c, r_out, 3, x_out)
            body[k + 1] = x_out
        wall = time.perf_counter() - start
    else:
        start = time.perf_counter()
        for k in range(n):
            f.setReal(vin, list(vel(t_arr[k])))
            f.doStep(t_arr[k], DT)
            body[k + 1] = f.getReal(vout)
        wall = time.perf_counter() - start
    f.terminate()
    f.freeInstance()
    return wall, np.array(t_arr), body


def moordyn_step(duration, quick):
    """The MoorDyn step: the largest candidate within 1 % of the converged transfer function."""
    if quick:
        return 3e-4, []
    ref = peer.paper_transfer(dt_m=1e-4, duration=duration, periods=2)["transfer"]
    tried = []
    for dt_m in (6e-4, 4e-4, 3e-4):
        try:
            with peer.silenced():
                tf = peer.paper_transfer(dt_m=dt_m, duration=duration, periods=2)["transfer"]
        except peer.MoorDynDiverged:
            tried.append((dt_m, "diverged"))
            continue
        err = abs(tf / ref - 1.0)
        tried.append((dt_m, f"TF {tf:.5f}, {100 * err:.3f} % from dtM 1e-4 s ({ref:.5f})"))
        if err <= 0.01:
            return dt_m, tried
    raise SystemExit(f"no MoorDyn step within 1 %: {tried}")


def main():
    quick = "--quick" in sys.argv
    duration = 16.0 if quick else 60.0
    repeats = 1 if quick else 3
    fmu = REPO / "fmu" / "TowedSystem.fmu"
    md = read_model_description(str(fmu))
    unzipped = extract(str(fmu))
    results = {}
    for raw in (False, True):
        walls = []
        for _ in range(repeats):
            w, t, body = fmu_run(duration, unzipped, md, raw=raw)
            walls.append(w)
        t_from = duration - 2 * peer.PAPER_PERIOD
        a_ours, _ = peer.fit_transfer(t, body, peer.PAPER_PERIOD, t_from)
        results[raw] = (statistics.median(walls), a_ours)
    dt_m, tried = moordyn_step(duration, quick)
    md_walls, md_settle, md_tf = [], [], None
    for _ in range(repeats):
        r = peer.paper_transfer(dt_m=dt_m, duration=duration, periods=2)
        md_walls.append(r["wall_time"])
        md_settle.append(r["settle_wall_time"])
        md_tf = r["transfer"]
    theirs = statistics.median(md_walls)
    nominal = math.hypot(*peer.PAPER_AMPLITUDE)
    print(f"paper experiment, {duration:.0f} s simulated, coupling step {DT} s, median of {repeats}")
    for dt_try, what in tried:
        print(f"  MoorDyn dtM {dt_try:.0e} s: {what}")
    for raw, label in ((False, "FMU2Slave methods"), (True, "bound C functions")):
        ours, a_ours = results[raw]
        print(f"  TowedSystem (fmpy {label:17s}, SecondOrder, 80 segments): {ours:7.3f} s wall"
              f" ({duration / ours:5.0f}x real time, {ours / duration * DT * 1e6:5.1f} us per step)"
              f"  transfer function {a_ours / nominal:.4f}")
    print(f"  MoorDyn v2 (dtM {dt_m:.0e} s, 80 segments):{'':27s}{theirs:7.3f} s wall"
          f" ({duration / theirs:5.0f}x real time, {theirs / duration * DT * 1e6:5.1f} us per step)"
          f"  transfer function {md_tf:.4f}  (+ {statistics.median(md_settle):.1f} s settling before t = 0)")
    for raw, label in ((False, "FMU2Slave methods"), (True, "bound C functions")):
        print(f"  ratio MoorDyn / TowedSystem wall time ({label}): {theirs / results[raw][0]:.1f}")


if __name__ == "__main__":
    main()
