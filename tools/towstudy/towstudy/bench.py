"""Benchmark of sea-state studies (printed numbers, not a test):

    python -m towstudy.bench [--runs 8] [--duration 600] [--segments 40] [--step 0.05]

Prints: instantiate against reset of the two FMUs (in this process); for local Dask
clusters of 1 and 2 workers the cluster's start-up, the study's wall time, runs per
hour, simulated seconds per wall second and the scaling efficiency; the scheduling
overhead per task (no-op tasks, and the study's wall time against the workers' own run
time); the resident memory per worker; and, on paper, the cores and machines a
10 000-run study of such runs needs for a one-hour turnaround at the measured rate."""

from __future__ import annotations

import argparse
import math
import os
import statistics
import tempfile
import time
from pathlib import Path

from . import runner, study as study_mod, worker

STUDY = """
[tow]
speed_kn = 10.0
[sea]
hs_m = 2.0
tp_s = 8.0
heading_deg = 180.0
[run]
seeds = {runs}
first_seed = {first}
duration_s = {duration}
step_s = {step}
buildup_s = 20.0
[parameters]
"cable.segments" = {segments}
[output]
dir = "{out}"
{fmu}
"""


def _noop(i):
    return i


def instantiate_vs_reset(tow_path, ship_path, repeat=5):
    out = {}
    for role, path in (("TowedSystem", tow_path), ("ShipMotion", ship_path)):
        load, inst, reset = [], [], []
        for i in range(repeat):
            t0 = time.perf_counter()
            f = worker.FmuInstance(path, f"bench{i}")
            t1 = time.perf_counter()
            f.prepare()
            t2 = time.perf_counter()
            f.used = True
            f.prepare()  # reset
            t3 = time.perf_counter()
            f.fmu.freeInstance()
            load.append(t1 - t0)
            inst.append(t2 - t1)
            reset.append(t3 - t2)
        out[role] = (statistics.median(load), statistics.median(inst), statistics.median(reset))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--segments", type=int, default=40)
    ap.add_argument("--step", type=float, default=0.05)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args(argv)
    from distributed import Client, LocalCluster
    import logging

    tmp = Path(tempfile.mkdtemp(prefix="towstudy-bench-"))
    print(f"benchmark: {args.runs} runs of {args.duration:g} s, {args.segments} segments, step {args.step:g} s, "
          f"{os.cpu_count()} cores here")
    ship = None
    rates = {}
    for n, first in zip(args.workers, range(1, 1000, args.runs)):
        out = tmp / f"w{n}"
        fmu = f'[fmu]\nship = "{ship}"' if ship else ""
        path = tmp / f"w{n}.toml"
        path.write_text(STUDY.format(runs=args.runs, first=first, duration=args.duration, step=args.step,
                                     segments=args.segments, out=out, fmu=fmu))
        st = study_mod.load(path)
        ship = runner.check_against_fmus(st)
        t0 = time.perf_counter()
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=logging.ERROR)
        client = Client(cluster)
        t1 = time.perf_counter()
        try:
            # the first study on new workers: imports, FMU extraction and instantiation included
            res = runner.run_study(path, client=client, progress=False, plots=False)
            t2 = time.perf_counter()
            assert res["ran"] == args.runs and res["missing"] == 0
            meta = runner.read_rows(out / "runs-meta.csv", keyed=False)
            run_s = [m["run_s"] for m in meta]
            prep = [m["prepare_s"] for m in meta]
            # a second study with other seeds on the warm workers (instances reset, not instantiated)
            path2 = tmp / f"w{n}b.toml"
            path2.write_text(STUDY.format(runs=args.runs, first=first + 500, duration=args.duration, step=args.step,
                                          segments=args.segments, out=out / "warm", fmu=f'[fmu]\nship = "{ship}"'))
            t3 = time.perf_counter()
            res2 = runner.run_study(path2, client=client, progress=False, plots=False)
            t4 = time.perf_counter()
            assert res2["ran"] == args.runs
            meta2 = runner.read_rows(out / "warm" / "runs-meta.csv", keyed=False)
            run2 = [m["run_s"] for m in meta2]
            t5 = time.perf_counter()
            client.gather(client.map(_noop, range(200), pure=False))
            noop = (time.perf_counter() - t5) / 200
            mem = client.run(worker.worker_memory)
        finally:
            client.close()
            cluster.close()
        wall = t4 - t3
        rates[n] = args.runs / wall
        print(f"\n{n} worker(s): cluster start {t1 - t0:.1f} s; first study (cold workers) {t2 - t1:.1f} s "
              f"(prepare: first {max(prep):.2f} s, later {statistics.median(prep) * 1e3:.2f} ms)")
        print(f"  warm study: {wall:.1f} s for {args.runs} runs -> {rates[n] * 3600:.0f} runs/h, "
              f"{rates[n] * args.duration:.0f} simulated s per wall s")
        print(f"  per run on the worker: {statistics.median(run2):.2f} s median ({statistics.median(run_s):.2f} s cold); "
              f"study overhead per run (checks, files, aggregate: wall x workers - worker time): "
              f"{(wall * n - sum(run2)) / args.runs * 1e3:.0f} ms")
        print(f"  no-op task round trip: {noop * 1e3:.2f} ms per task")
        print(f"  resident memory per worker: " + ", ".join(f"{v / 2**20:.0f} MiB" for v in mem.values()))
    inst = instantiate_vs_reset(st.tow_fmu, ship)
    print("\nin this process (median of 5): load = extract + read the model description + load the library")
    for role, (load, make, reset) in inst.items():
        print(f"  {role}: load {load * 1e3:.1f} ms, fmi2Instantiate {make * 1e3:.2f} ms, fmi2Reset {reset * 1e3:.3f} ms")
    if 1 in rates and len(rates) > 1:
        for n, r in rates.items():
            if n > 1:
                print(f"\nscaling 1 -> {n} workers: {r / rates[1]:.2f}x, efficiency {r / rates[1] / n:.0%}")
    print("\non paper: 10 000 runs like these in one hour need "
          f"{10_000 / 3600:.2f} runs/s (if the file system serves the FMUs to every worker)")
    for n, r in sorted(rates.items()):
        per_core = r / n
        need = math.ceil(10_000 / 3600.0 / per_core)
        print(f"  at the rate per core measured with {n} worker(s), {per_core * 3600:.0f} runs/h: {need} cores = "
              f"{math.ceil(need / 32)} machine(s) of 32 cores, or {math.ceil(need / 2)} like this one")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
