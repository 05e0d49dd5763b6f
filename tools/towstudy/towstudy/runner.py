"""The study driver: checks, the ship FMU, Dask, results.csv (with resume), aggregate and plots.

Only this client writes files. A row is appended to results.csv (and flushed to
disk) as soon as its run comes back, so an interrupted study loses only the runs in
flight; a rerun skips every run whose key (a hash of its inputs, the run settings,
the parameters and the FMUs' binaries) already has a row with status ok, slack or
failed. Runs whose task raised (status "error": e.g. an FMU missing on a worker)
are tried again by the next rerun. At the end results.csv is rewritten in study
order, so its bytes do not depend on the order in which the runs came back."""

from __future__ import annotations

import csv
import logging
import math
import os
import subprocess
import sys
import time
import zipfile
from pathlib import Path

from . import stats, study as study_mod
from .study import KNOT, StudyError
from .worker import FmuInstance, fingerprint, run_one, ship_parameters

INPUTS = ["speed_kn", "hs_m", "tp_s", "gamma", "heading_deg", "seed"]
COLUMNS = ["key"] + INPUTS + ["status", "message", "end_s"] + stats.RUN_COLUMNS
META_COLUMNS = ["key", "pid", "host", "prepare_s", "run_s", "fresh_tow", "fresh_ship", "simulated_s"]
DONE = ("ok", "slack", "failed")


# --- FMUs ---------------------------------------------------------------------------
def ship_fmu_for(study) -> Path:
    """The ship FMU: [fmu] ship, or ShipMotion.py built with pythonfmu into OUT/fmu/
    (rebuilt when the packaged script differs from the source)."""
    if study.ship_fmu is not None:
        return study.ship_fmu
    src = study_mod.DEFAULT_SHIP_SRC
    out = study.out_dir / "fmu"
    fmu = out / "ShipMotion.fmu"
    if fmu.is_file():
        try:
            with zipfile.ZipFile(fmu) as z:
                if z.read("resources/ShipMotion.py") == src.read_bytes():
                    return fmu
        except (KeyError, zipfile.BadZipFile):
            pass
    out.mkdir(parents=True, exist_ok=True)
    r = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(src), "-d", str(out)],
                       capture_output=True, text=True)
    if r.returncode != 0 or not fmu.is_file():
        raise StudyError(f"building the ship FMU from {src} with pythonfmu failed: {r.stderr.strip()[-500:]}")
    return fmu


def _check_names(section, values, md, fmu_name):
    """Check names, types and declared ranges; returns the values with Reals as floats (so that
    4082 and 4082.0 give the same run key)."""
    vars_ = {v.name: v for v in md.modelVariables}
    out = {}
    params = sorted(n for n, v in vars_.items() if v.causality == "parameter")
    for k, val in values.items():
        v = vars_.get(k)
        if v is None or v.causality != "parameter":
            raise StudyError(f"[{section}] \"{k}\" is not a parameter of {fmu_name} (its parameters: "
                             f"{', '.join(params)}).")
        if v.type == "Integer" and (isinstance(val, bool) or not isinstance(val, int)):
            raise StudyError(f"[{section}] \"{k}\" must be an integer, not {val!r}.")
        if v.type == "Boolean" and not isinstance(val, bool):
            raise StudyError(f"[{section}] \"{k}\" must be true or false, not {val!r}.")
        if v.type == "Real" and isinstance(val, bool):
            raise StudyError(f"[{section}] \"{k}\" must be a number, not {val!r}.")
        lo = float(v.min) if v.min is not None else -math.inf
        hi = float(v.max) if v.max is not None else math.inf
        if v.type in ("Real", "Integer") and not lo <= val <= hi:
            raise StudyError(f"[{section}] \"{k}\" = {val!r} is outside the range [{v.min}, {v.max}] that "
                             f"{fmu_name} declares ({v.description}).")
        out[k] = float(val) if v.type == "Real" else val
    return out


def _refusal(section, values, message, fmu_name, extra=""):
    named = [k for k in values if k in message]
    where = f"[{section}] \"{named[0]}\"" if named else f"[{section}]{extra}"
    return StudyError(f"{where}: {fmu_name} refused the parameters: {message}")


def check_against_fmus(study):
    """Names, types and ranges of [parameters] and [ship] against the model descriptions,
    then each distinct speed initialised once in the TowedSystem FMU and the first sea
    state in the ship FMU on this machine, so that the FMUs' own checks (e.g. a weight in
    water above the weight in air) refuse a study before any run. Fills study.fingerprints
    and returns the ship FMU's path."""
    from fmpy import read_model_description
    from fmpy.fmi1 import FMICallException

    ship_path = ship_fmu_for(study)
    try:
        tow_md = read_model_description(str(study.tow_fmu))
    except Exception as e:
        raise StudyError(f"[fmu] towed: {study.tow_fmu} is not a readable FMU ({e}).") from None
    ship_md = read_model_description(str(ship_path))
    study.parameters = _check_names("parameters", study.parameters, tow_md, "TowedSystem.fmu")
    study.ship = _check_names("ship", study.ship, ship_md, "the ship FMU")
    study.fingerprints = {"tow": fingerprint(study.tow_fmu), "ship": fingerprint(ship_path)}

    tow = FmuInstance(study.tow_fmu, "check")
    for v in study.speed_kn:
        tow.prepare()
        tow.used = True
        try:
            tow.fmu.setupExperiment(startTime=0.0)
            tow.fmu.enterInitializationMode()
            for k, val in study.parameters.items():
                tow.set(k, val)
            tow.fmu.setReal([tow.vr("towPoint.velocity.x")], [v * KNOT])
            tow.fmu.exitInitializationMode()
        except FMICallException as e:
            raise _refusal("parameters", study.parameters, tow.last_error(f"{e.function} failed"),
                           "TowedSystem.fmu", f" at [tow] speed_kn = {v}") from None
    tow.fmu.freeInstance()
    ship = FmuInstance(ship_path, "check")
    ship.prepare()
    first = next(study.runs())
    try:
        ship.fmu.setupExperiment(startTime=0.0)
        ship.fmu.enterInitializationMode()
        for k, val in ship_parameters(_task(study, first, "check", ship_path)).items():
            ship.set(k, val)
        ship.fmu.exitInitializationMode()
    except FMICallException as e:
        raise _refusal("ship", study.ship, ship.last_error(f"{e.function} failed"), "the ship FMU") from None
    ship.fmu.freeInstance()
    return ship_path


def _task(study, inputs, key, ship_path):
    return {
        "key": key,
        "inputs": inputs,
        "tow_fmu": str(study.tow_fmu),
        "tow_sha": study.fingerprints.get("tow"),
        "ship_fmu": str(ship_path),
        "ship_sha": study.fingerprints.get("ship"),
        "parameters": dict(study.parameters),
        "ship_parameters": dict(study.ship),
        "components": study.components,
        "duration_s": study.duration_s,
        "step_s": study.step_s,
        "n_steps": study.n_steps,
        "buildup_s": study.buildup_s,
    }


def tasks(study, ship_path):
    return [_task(study, inp, study.run_key(inp), ship_path) for inp in study.runs()]


# --- results.csv ----------------------------------------------------------------------
def _fmt(v):
    if isinstance(v, float):
        return repr(v)
    return str(v)


def read_rows(path, keyed=True):
    """The rows of a results.csv (numbers parsed; keyed=False for another table of this
    package, e.g. aggregate.csv), [] when it does not exist."""
    path = Path(path)
    if not path.is_file():
        return []
    rows = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            if keyed and (r.get("key") is None or r.get("status") is None):
                continue  # a torn last line of an interrupted write
            out = {}
            for k, v in r.items():
                if k in ("key", "status", "message") or v is None:
                    out[k] = v
                elif k in ("seed", "pid", "runs", "ok", "slack", "failed"):
                    out[k] = int(v)
                else:
                    try:
                        out[k] = float(v)
                    except ValueError:
                        out[k] = v
            rows.append(out)
    return rows


class _Appender:
    def __init__(self, path, columns):
        self.path = Path(path)
        new = not self.path.is_file() or self.path.stat().st_size == 0
        self.fh = open(self.path, "a", newline="")
        self.columns = columns
        self.w = csv.writer(self.fh, lineterminator="\n")
        if new:
            self.w.writerow(columns)
            self._sync()

    def _sync(self):
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def write(self, row):
        self.w.writerow([_fmt(row.get(c, "")) for c in self.columns])
        self._sync()

    def close(self):
        self.fh.close()


def write_rows(path, rows, columns):
    tmp = Path(str(path) + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(columns)
        for r in rows:
            w.writerow([_fmt(r.get(c, "")) for c in columns])
    os.replace(tmp, path)


# --- Dask ----------------------------------------------------------------------------
def connect(workers=None, scheduler=None, connect_timeout=5.0):
    """A dask.distributed Client: to the scheduler at `scheduler`, or to a new local
    cluster of `workers` processes (default: one per core) with one thread each."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout=connect_timeout)
        except (OSError, TimeoutError) as e:
            raise StudyError(f"--scheduler {scheduler}: no Dask scheduler answered within {connect_timeout:g} s "
                             f"({type(e).__name__}: {e}).") from None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                           silence_logs=logging.ERROR)
    return Client(cluster)


def run_study(study_path, workers=None, scheduler=None, progress=True, on_result=None, connect_timeout=5.0,
              client=None, plots=True):
    """Run (or finish) a study. Returns {"ran": runs done now, "skipped": runs already in
    results.csv, "rows": the study's rows in study order, "aggregate": the aggregate rows,
    "out": the output folder}. on_result(client, row, meta) is called after each row is
    written (the tests use it to kill a worker or to interrupt)."""
    study = study_mod.load(study_path)
    study.out_dir.mkdir(parents=True, exist_ok=True)
    ship_path = check_against_fmus(study)
    all_tasks = tasks(study, ship_path)
    results = study.out_dir / "results.csv"
    existing = read_rows(results)
    if existing and list(existing[0].keys()) != COLUMNS:
        raise StudyError(f"[output] dir: {results} has other columns than this version writes; move it away.")
    done = {r["key"]: r for r in existing if r["status"] in DONE}
    todo = [t for t in all_tasks if t["key"] not in done]
    ran = 0
    if todo:
        own = client is None
        if own:
            client = connect(workers, scheduler, connect_timeout)
        try:
            ran = _execute(client, todo, done, results, study.out_dir / "runs-meta.csv", progress, on_result)
        finally:
            if own:
                _close(client)
    rows = [done[t["key"]] for t in all_tasks if t["key"] in done]
    keys = {t["key"] for t in all_tasks}
    written = read_rows(results)
    errors = {r["key"]: r for r in written if r["key"] in keys and r["key"] not in done}  # last one per run
    others = [r for r in written if r["key"] not in keys and r["status"] in DONE]  # runs of an earlier study file
    write_rows(results, rows + list(errors.values()) + others, COLUMNS)
    agg = stats.aggregate(rows, study.duration_s - study.buildup_s, study.exposure_h, study.confidence)
    write_rows(study.out_dir / "aggregate.csv", agg, stats.AGG_COLUMNS)
    if plots:
        from . import plots as plots_mod

        plots_mod.write_all(study, rows, agg)
    return {"ran": ran, "skipped": len(all_tasks) - len(todo), "rows": rows, "aggregate": agg,
            "out": study.out_dir, "missing": len(all_tasks) - len(rows)}


def _close(client):
    cluster = getattr(client, "cluster", None)
    client.close()
    if cluster is not None:
        cluster.close()


def _execute(client, todo, done, results_path, meta_path, progress, on_result):
    from distributed import as_completed
    from tqdm import tqdm

    futures = {client.submit(run_one, t, key=f"towrun-{t['key']}", pure=False, retries=2): t for t in todo}
    rows_out = _Appender(results_path, COLUMNS)
    meta_out = _Appender(meta_path, META_COLUMNS)
    bar = tqdm(total=len(todo), unit="run", file=sys.stderr, disable=not progress, dynamic_ncols=True,
               desc="runs")
    failed = ran = 0
    t0 = time.perf_counter()
    try:
        for fut in as_completed(futures):
            t = futures.pop(fut)
            try:
                res = fut.result()
                row, meta = res["row"], res["meta"]
            except Exception as e:  # the task raised: the run is tried again by the next rerun
                row = dict(key=t["key"], **t["inputs"], status="error", message=f"{type(e).__name__}: {e}",
                           end_s=math.nan)
                row.update({c: math.nan for c in stats.RUN_COLUMNS})
                meta = None
            rows_out.write(row)
            if meta is not None:
                meta_out.write(meta)
            if row["status"] in DONE:
                done[row["key"]] = row
            if row["status"] != "ok":
                failed += 1
            ran += 1
            bar.set_postfix_str(f"failed/slack {failed}")
            bar.update(1)
            if on_result is not None:
                on_result(client, row, meta)
    except BaseException:
        for fut in futures:
            fut.cancel()
        raise
    finally:
        bar.close()
        rows_out.close()
        meta_out.close()
    if progress:
        print(f"{ran} runs in {time.perf_counter() - t0:.1f} s, {failed} not ok", file=sys.stderr)
    return ran
