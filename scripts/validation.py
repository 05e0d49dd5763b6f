#!/usr/bin/env python3
"""Validation study of fmu/TowedSystem.fmu (issue 4): regenerates docs/VALIDATION.md (from the
template docs/VALIDATION.md.j2) and docs/figures/*.png.

Everything about our model is run through the packaged FMU with fmpy: `simulate_fmu` with the
tow-point velocity as an input signal varied linearly over each communication step
(fmi2SetRealInputDerivatives) and the parameters as start values; the limits section steps an
FMU2Slave itself, because a refused step must end the run and keep its history.  Defaults
(tow speed, line length, body and cable data) are the start values of the FMU's model
description.  The peer model is MoorDyn v2 (tests/python/moordyn_peer.py).  Sections:

  analytic  closed-form cases through the FMU + the numbers printed by the core's Rust tests
  grid      grid convergence (δh = 10, 5, 2.5, 1.25 ft; Paper and SecondOrder schemes)
  table1    the paper's Table 1 experiment (10-ft disturbance along / transverse to the line)
  fig9      the paper's Fig. 9 experiment (transfer function vs speed, 4 lengths, 3 periods)
  moordyn   side-by-side comparison with MoorDyn (steady at 2 speeds, dynamic at 2x2 + default)
  limits    runs that show where the model stops being valid

Usage (from the repository root, in the test venv):

    .venv/bin/python scripts/validation.py            # everything, a few minutes on 2 cores
    .venv/bin/python scripts/validation.py --jobs 1   # serial
    .venv/bin/python scripts/validation.py --sections grid table1   # re-run a subset
    .venv/bin/python scripts/validation.py --report-only   # re-render from the cached results

Results of every section are cached in docs/figures/validation_results.json, so re-running a
subset keeps the other sections' numbers in the report.  The FMU must exist
(`cargo build --release`).
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
FMU_PATH = REPO / "fmu" / "TowedSystem.fmu"
DOCS = REPO / "docs"
FIG = DOCS / "figures"
RESULTS = FIG / "validation_results.json"
TEMPLATE = "VALIDATION.md.j2"  # in DOCS
sys.path.insert(0, str(REPO / "tests" / "python"))

FT = 0.3048
KNOT = 1852.0 / 3600.0
PAPER_AMP = (0.762, 3.048, 0.0)  # 2.5 ft along X, 10 ft along Y, in phase


def heave_acceleration(period):
    """Peak vertical acceleration [m/s²] of the tow point with the paper's heave at `period`."""
    return PAPER_AMP[1] * (2 * math.pi / period) ** 2


PAPER_PERIOD = 8.0
COMM_DT = 0.05  # communication step of every FMU run (0.02 s changes the TF by 3e-5)
PERIODS_RUN = 12  # run length in periods of the ship motion
PERIODS_FIT = 6  # fitted window: the last PERIODS_FIT periods

# The paper's numbers (Table 1, 400-ft towline at 20 kn; amplitudes in ft)
PAPER_TABLE1 = {"along": (9.33, 2.05), "transverse": (2.60, 4.22)}


# =========================================================================== FMU runner
_FMU_CACHE = {}


def snapshot_fmu(wait=600.0):
    """Copies fmu/TowedSystem.fmu to a private temporary file (other developers may rebuild it
    while the study runs), waiting up to `wait` s for it to exist and be a readable zip.
    Returns (path of the copy, sha256, mtime of the original)."""
    import hashlib
    import shutil
    import tempfile
    import zipfile
    t_end = time.time() + wait
    while True:
        try:
            if FMU_PATH.is_file():
                d = tempfile.mkdtemp(prefix="towed_validation_")
                dst = Path(d) / "TowedSystem.fmu"
                shutil.copyfile(FMU_PATH, dst)
                with zipfile.ZipFile(dst) as z:
                    if z.testzip() is None and "modelDescription.xml" in z.namelist():
                        h = hashlib.sha256(dst.read_bytes()).hexdigest()
                        os.environ["TOWED_VALIDATION_FMU"] = str(dst)
                        return str(dst), h, FMU_PATH.stat().st_mtime
        except (OSError, zipfile.BadZipFile):
            pass
        if time.time() > t_end:
            raise FileNotFoundError(f"{FMU_PATH} missing or incomplete (run cargo build --release)")
        time.sleep(5.0)


def _fmu():
    """(model description, unzip dir, name -> (vr, type)) of the FMU, once per process."""
    if "md" not in _FMU_CACHE:
        from fmpy import extract, read_model_description
        path = os.environ.get("TOWED_VALIDATION_FMU") or snapshot_fmu()[0]
        md = read_model_description(path)
        _FMU_CACHE["md"] = md
        _FMU_CACHE["dir"] = extract(path)
        _FMU_CACHE["vars"] = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
        _FMU_CACHE["start"] = {v.name: int(v.start) if v.type == "Integer" else float(v.start)
                               for v in md.modelVariables if v.start is not None}
    return _FMU_CACHE["md"], _FMU_CACHE["dir"], _FMU_CACHE["vars"]


def start(name):
    """The start value of variable `name` in the FMU's model description (the default)."""
    _fmu()
    return _FMU_CACHE["start"][name]


def tow_speed():
    """The default tow speed: the start value of towPoint.velocity.x [m/s]."""
    return start("towPoint.velocity.x")


class FmuError(RuntimeError):
    """fmi2ExitInitializationMode or fmi2DoStep refused; .messages holds the FMU's log."""

    def __init__(self, what, t, messages):
        super().__init__(f"{what} at t = {t:.3f} s: " + " | ".join(messages[-2:]))
        self.what, self.t, self.messages = what, t, messages


class Towed:
    """One FMU2Slave instance with parameters ``params`` (FMU variable names) and initial
    tow-point velocity ``v0`` (sets the steady state; None: the start values), stepped by
    the caller: used where a refused step must end a run but keep its history (limits)."""

    def __init__(self, params=None, v0=None, name="validation"):
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        md, d, var = _fmu()
        self.var = var
        self.messages = []

        def log(env, inst, status, category, message):
            self.messages.append(message.decode(errors="replace"))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(0)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(0)
        self._cb = cb
        self.f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="TowedSystem", instanceName=name)
        self.f.instantiate(callbacks=cb, loggingOn=False)
        self.f.setupExperiment(startTime=0.0)
        self.f.enterInitializationMode()
        for k, v in (params or {}).items():
            vr, typ = var[k]
            if typ == "Integer":
                self.f.setInteger([vr], [int(v)])
            else:
                self.f.setReal([vr], [float(v)])
        self.vin = [var[f"towPoint.velocity.{a}"][0] for a in "xyz"]
        if v0 is not None:
            self.f.setReal(self.vin, [float(x) for x in v0])
        try:
            self.f.exitInitializationMode()
        except Exception:
            msgs = list(self.messages)
            self.close()
            raise FmuError("initialization", 0.0, msgs) from None
        self.t = 0.0

    def get(self, names):
        return self.f.getReal([self.var[n][0] for n in names])

    def substeps(self):
        return self.f.getInteger([self.var["solver.substeps"][0]])[0]

    def step(self, t1, v0, v1):
        """One doStep from the current time to t1; the input varies linearly from v0 to v1."""
        h = t1 - self.t
        self.f.setReal(self.vin, [float(x) for x in v0])
        self.f.setRealInputDerivatives(self.vin, [1, 1, 1], [(b - a) / h for a, b in zip(v0, v1)])
        try:
            self.f.doStep(self.t, h)
        except Exception:
            raise FmuError("doStep", self.t, list(self.messages)) from None
        self.t = t1

    def close(self):
        try:
            self.f.terminate()
        except Exception:
            pass
        try:
            self.f.freeInstance()
        except Exception:
            pass


STEADY_OUT = ["towPoint.tension", "towPoint.elevationAngle", "body.depth", "body.layback", "body.tension"]
STATIONS_OUT = [f"cable.station[{k}].{a}" for k in range(11) for a in "xyz"]
RUN_OUT = ([f"towPoint.position.{a}" for a in "xyz"] + [f"body.position.{a}" for a in "xyz"]
           + ["towPoint.tension", "body.tension"])
VELOCITY_IN = [f"towPoint.velocity.{a}" for a in "xyz"]


def velocity_signal(vel, duration, dt):
    """vel(t) at the communication points t_k = k·dt as an input signal for `simulate_fmu`.

    With `set_input_derivatives`, fmpy sets at t_k the value of the signal there and the slope
    of the segment that *ends* at t_k, except at a repeated time (an input event), where it
    takes the value after the event and the slope of the segment that *starts* there
    (`fmpy.simulation.Input.interpolate`).  So every point is listed twice (and a first
    sample at −dt keeps t = 0 off the signal's start): each step then sees
    vel(t_k) + (vel(t_{k+1}) − vel(t_k))/dt · (t − t_k), the input linear over the step."""
    n = int(round(duration / dt))
    t = np.arange(n + 1) * dt
    v = np.array([vel(x) for x in t], dtype=float).reshape(n + 1, 3)
    tt = np.concatenate([[-dt], np.repeat(t[:-1], 2), t[-1:]])
    vv = np.concatenate([v[:1], np.repeat(v[:-1], 2, axis=0), v[-1:]])
    sig = np.zeros(len(tt), dtype=[("time", float)] + [(name, float) for name in VELOCITY_IN])
    sig["time"] = tt
    for j, name in enumerate(VELOCITY_IN):
        sig[name] = vv[:, j]
    return sig


def _input_class():
    """fmpy's Input, with two changes for `simulate`:

    * its input-derivative buffers sized to the inputs: fmpy 0.3.32 allocates 9 values
      (`derivatives=(value_type * 9)()` in fmpy/simulation.py), so simulate_fmu with
      set_input_derivatives fails with "ValueError: Can only assign sequence of same size" for
      any FMU without exactly 9 continuous inputs (ours has 3);
    * the next input event found by bisection: fmpy scans the event list from its start at
      every step, which for the event at every communication point of `velocity_signal` is
      quadratic in the number of steps (1.2 s of a 96-s run at 0.05 s)."""
    import fmpy.simulation
    from math import isclose

    class Input(fmpy.simulation.Input):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            if self.t is not None:
                self.continuous = [c._replace(derivatives=(c.derivatives._type_ * len(c.vrs))())
                                   for c in self.continuous]

        def nextEvent(self, time):
            if self.t is None:
                return float("inf")
            i = int(np.searchsorted(self.t_events, time, side="right"))
            while i < len(self.t_events) and isclose(self.t_events[i], time):
                i += 1
            return self.t_events[i] if i < len(self.t_events) else float("inf")

    return Input


def simulate(params, duration, output, vel=None, dt=COMM_DT):
    """`fmpy.simulate_fmu` of the FMU with start values `params` (+ the tow-point velocity
    vel(0)) and, if `vel` is given, the input vel(t) linear over each step of `dt`, for
    `duration` s.  Returns the result (structured array, one row per communication point);
    raises FmuError with the FMU's messages if a call is refused."""
    from fmpy import simulate_fmu
    from fmpy.fmi1 import FMICallException
    md, d, _ = _fmu()
    messages = []

    def log(env, inst, status, category, message):
        messages.append(message.decode(errors="replace"))

    start_values = dict(params or {})
    if vel is not None and duration == 0:
        start_values.update(zip(VELOCITY_IN, (float(x) for x in vel(0.0))))
        vel = None
    import fmpy.simulation
    fmpy_input = fmpy.simulation.Input
    fmpy.simulation.Input = _input_class()
    try:
        return simulate_fmu(d, model_description=md, start_values=start_values, stop_time=duration,
                            output_interval=dt, output=output, logger=log, set_stop_time=False,
                            input=None if vel is None else velocity_signal(vel, duration, dt),
                            set_input_derivatives=vel is not None)
    except FMICallException as e:
        if e.function == "fmi2ExitInitializationMode":
            raise FmuError("initialization", 0.0, messages) from None
        raise FmuError(e.function, float("nan"), messages) from None
    finally:
        fmpy.simulation.Input = fmpy_input


def fmu_steady(params=None, speed=None):
    """Steady towing outputs at t = 0 (the FMU's initial state); speed None: the default."""
    speed = tow_speed() if speed is None else speed
    r = simulate(params, 0.0, STEADY_OUT + STATIONS_OUT, vel=lambda t: (speed, 0.0, 0.0))
    v = [float(r[n][0]) for n in STEADY_OUT]
    st = np.array([r[n][0] for n in STATIONS_OUT]).reshape(11, 3)
    return {"top_tension": v[0], "top_angle": v[1], "body_depth": v[2], "layback": v[3],
            "body_tension": v[4], "stations": st.tolist()}


def motion(speed=None, amp=PAPER_AMP, period=PAPER_PERIOD, ramp=None):
    """Tow-point velocity (C + a_x ω cos ωt r, a_y ω cos ωt r, a_z ω cos ωt r),
    r = 1 − exp(−(t/T_r)²), T_r = one period unless given; C = the default tow speed unless given."""
    speed = tow_speed() if speed is None else speed
    w = 2.0 * math.pi / period
    tr = period if ramp is None else ramp
    a = np.asarray(amp, float)

    def fn(t):
        c = w * math.cos(w * t) * (1.0 - math.exp(-(t / tr) ** 2))
        return np.array([speed, 0.0, 0.0]) + a * c

    return fn


def _run_result(t, a, sub, dt, wall, failed):
    sub = np.asarray(sub) if len(sub) else np.array([1])
    return {"t": np.asarray(t), "tow": a[:, 0:3], "body": a[:, 3:6], "top_tension": a[:, 6],
            "body_tension": a[:, 7], "extra": a[:, 8:], "wall": wall, "failed": failed,
            "substep_min": dt / sub.max(), "substep_max": dt / sub.min()}


def fmu_run(params, vel, duration, dt=COMM_DT, extra_out=(), stepwise=False):
    """Runs the FMU with tow-point velocity vel(t) (linear within each communication step).
    Returns a dict of arrays (t, tow, body, top_tension, body_tension, extra), the wall time
    of the run (instantiation, steady state and stepping), the substep size range, and
    `failed` (None or the error text/time).  `simulate_fmu` unless `stepwise`; a run that
    simulate_fmu cannot finish (a refused step) is repeated stepwise, which keeps the
    history up to the refusal and the FMU's message."""
    if stepwise:
        return fmu_run_stepwise(params, vel, duration, dt, extra_out)
    names = RUN_OUT + list(extra_out)
    t0 = time.perf_counter()
    try:
        r = simulate(params, duration, names + ["solver.substeps"], vel=vel, dt=dt)
    except FmuError:
        return fmu_run_stepwise(params, vel, duration, dt, extra_out)
    wall = time.perf_counter() - t0
    a = np.column_stack([r[n] for n in names])
    return _run_result(r["time"], a, r["solver.substeps"][1:], dt, wall, None)


def fmu_run_stepwise(params, vel, duration, dt=COMM_DT, extra_out=()):
    """fmu_run by an FMU2Slave step loop: a refused step ends the run (failed = the FMU's
    message and the time), and the history up to it is returned.  Same communication points
    as simulate_fmu's (t_k = k·dt, steps t_{k+1} − t_k), so that both give the same run."""
    t0 = time.perf_counter()
    m = Towed(params, vel(0.0))
    names = RUN_OUT + list(extra_out)
    n = int(round(duration / dt))
    rows = [m.get(names)]
    ts = [0.0]
    sub = []
    failed = None
    try:
        for k in range(n):
            m.step((k + 1) * dt, vel(k * dt), vel((k + 1) * dt))
            rows.append(m.get(names))
            ts.append((k + 1) * dt)
            sub.append(m.substeps())
    except FmuError as e:
        failed = {"t": e.t, "message": " | ".join(e.messages[-2:]) if e.messages else str(e)}
    m.close()
    return _run_result(ts, np.array(rows), sub, dt, time.perf_counter() - t0, failed)


def harmonic(t, x, period, t_from):
    """Least squares x ≈ c0 + c1 t + a cos ωt + b sin ωt per column over t ≥ t_from;
    returns the complex amplitudes A = a − i b (x ≈ Re(A e^{iωt}))."""
    w = 2.0 * math.pi / period
    sel = t >= t_from - 1e-9
    tt = t[sel]
    basis = np.column_stack([np.ones_like(tt), tt - tt.mean(), np.cos(w * tt), np.sin(w * tt)])
    coef, *_ = np.linalg.lstsq(basis, x[sel], rcond=None)
    return coef[2] - 1j * coef[3]


def semi_major(amp):
    """Resultant amplitude of a 3-D harmonic motion (semi-major axis of its ellipse)."""
    amp = np.asarray(amp)
    return math.sqrt(0.5 * (np.sum(np.abs(amp) ** 2) + abs(np.sum(amp * amp))))


def fmu_transfer(params=None, speed=None, period=PAPER_PERIOD, amp=PAPER_AMP, periods=PERIODS_RUN,
                 fit=PERIODS_FIT, stepwise=False):
    """The paper's dynamic experiment through the FMU: transfer function = resultant body
    amplitude / resultant (fitted) tow-point amplitude; speed None: the default."""
    speed = tow_speed() if speed is None else speed
    dur = periods * period
    r = fmu_run(params, motion(speed, amp, period), dur, stepwise=stepwise)
    low = np.minimum(r["top_tension"], r["body_tension"])
    out = {"speed": speed, "period": period, "wall": r["wall"], "duration": dur,
           "failed": r["failed"], "substep_min": r["substep_min"], "substep_max": r["substep_max"],
           "min_tension": float(low.min()), "min_tension_t": float(r["t"][np.argmin(low)]),
           "negative_tension_steps": int((low < 0.0).sum())}
    if r["failed"]:
        out.update(transfer=float("nan"))
        return out
    t_from = dur - fit * period
    ab = harmonic(r["t"], r["body"], period, t_from)
    at = harmonic(r["t"], r["tow"], period, t_from)
    out.update(transfer=semi_major(ab) / semi_major(at), body_amp=semi_major(ab), tow_amp=semi_major(at),
               body_phasor=[[z.real, z.imag] for z in ab], tow_phasor=[[z.real, z.imag] for z in at])
    return out


def _pool_map(fn, items, jobs):
    if jobs <= 1 or len(items) <= 1:
        return [fn(x) for x in items]
    with mp.get_context("fork").Pool(jobs) as pool:
        return pool.map(fn, items, chunksize=1)


# =========================================================================== analytic
def _analytic_one(case):
    kind = case["kind"]
    if kind == "weightless":
        speed, length = case["speed"], case["length"]
        p = {"cable.length": length, "cable.segments": case["segments"], "cable.weightPerLength": 0.0,
             "cable.tangentialDragCoefficient": 0.0}
        s = fmu_steady(p, speed)
        rho, w, cn, area, cd, wb = (start(k) for k in (
            "water.density", "cable.normalDragWidth", "cable.normalDragCoefficient", "body.referenceArea",
            "body.dragCoefficient", "body.weightInWater"))
        d_b = 0.5 * rho * area * cd * speed ** 2
        t0 = math.hypot(wb, d_b)
        a = d_b / wb
        b = 0.5 * rho * w * cn * speed ** 2 / t0
        depth = (math.asinh(a + b * length) - math.asinh(a)) / b
        layback = (math.sqrt(1 + (a + b * length) ** 2) - math.sqrt(1 + a * a)) / b
        phi = math.atan(1.0 / (a + b * length))
        return {**case, "fmu": s, "exact": {"body_depth": depth, "layback": layback, "top_angle": phi,
                                            "top_tension": t0}}
    if kind == "hanging":
        s = fmu_steady({"cable.length": case["length"], "cable.segments": case["segments"]}, 0.0)
        wb, wt = start("body.weightInWater"), start("cable.weightPerLength")
        return {**case, "fmu": s, "exact": {"top_tension": wb + wt * case["length"],
                                            "body_depth": case["length"], "layback": 0.0}}
    if kind == "wave":
        # hanging line of docs/NUMERICS.md §10 (L = 100 m, μ = 2 kg/m, W_t = 15 N/m,
        # W_B = 1000 N, M = 150 kg, no fluid): a lateral (Z) velocity pulse
        # w* = a sin²(πt/τ) at the tow point, i.e. a smooth displacement step a·τ/2, travels
        # down; the half-rise time at station s is t(s) + τ/2 with t(s) = ∫_s^L ds/c.
        L, mu, wt, wb = 100.0, 2.0, 15.0, 1000.0
        p = {"cable.length": L, "cable.segments": case["segments"], "cable.massPerLength": mu,
             "cable.weightPerLength": wt, "body.mass": 150.0, "body.weightInWater": wb,
             "cable.normalDragCoefficient": 0.0, "cable.tangentialDragCoefficient": 0.0,
             "body.dragCoefficient": 0.0}
        a, tau = 1e-3, 0.5

        def vel(t):
            return np.array([0.0, 0.0, a * math.sin(math.pi * t / tau) ** 2 if t < tau else 0.0])

        t_total = 2 * math.sqrt(mu) * (math.sqrt(wb + wt * L) - math.sqrt(wb)) / wt
        stations = [8, 5, 2]
        r = fmu_run(p, vel, 1.6 * t_total, dt=case.get("dt", 0.02),
                    extra_out=[f"cable.station[{k}].z" for k in stations])
        rows = []
        for j, k in enumerate(stations):
            s = k * L / 10
            tt = r["t"]
            y = np.gradient(r["extra"][:, j], tt)  # lateral velocity of the station
            tr = 2 * math.sqrt(mu) * (math.sqrt(wb + wt * L) - math.sqrt(wb + wt * s)) / wt
            # time centroid of the main lobe (samples around the peak above 5 % of it), as in
            # tests/hanging_cable.rs; the pulse reflected at the body arrives after 2 t_total - t(s)
            kp = int(np.argmax(np.where(tt < 2 * t_total - tr, y, -np.inf)))
            lo = hi = kp
            while lo > 0 and y[lo - 1] > 0.05 * y[kp]:
                lo -= 1
            while hi + 1 < len(y) and y[hi + 1] > 0.05 * y[kp]:
                hi += 1
            cen = float(np.sum(tt[lo:hi + 1] * y[lo:hi + 1]) / np.sum(y[lo:hi + 1]))
            wkb = ((wb + wt * L) / (wb + wt * s)) ** 0.25
            rows.append({"s": s, "centroid": cen, "expected": tr + tau / 2, "travel": tr,
                         "peak_ratio": float(y[kp] / a), "wkb": wkb})
        return {**case, "rows": rows, "t_total": t_total}
    raise ValueError(kind)


def _cargo_core_numbers():
    """Runs the core's Rust analytic tests and collects the numbers they print."""
    t0 = time.perf_counter()
    cmd = ["cargo", "test", "--release", "-q", "--test", "hanging_cable", "--test", "core_physics", "--",
           "--nocapture", "--test-threads=1"]
    try:
        p = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=900)
        out = p.stdout + "\n" + p.stderr
        ok = p.returncode == 0
    except Exception as e:  # pragma: no cover
        out, ok = str(e), False
    keep = [ln.rstrip() for ln in out.splitlines()
            if re.search(r"Bessel|ω|period|orders|wave travel|C=|Paper N=|SecondOrder|energy|amplitude|"
                         r"test result|plunge|drop", ln)
            and not ln.startswith("test ") and "running" not in ln]
    return {"ok": ok, "lines": keep[:80], "wall": time.perf_counter() - t0, "command": " ".join(cmd)}


def section_analytic(jobs):
    cases = [{"kind": "hanging", "length": 121.92, "segments": 80},
             {"kind": "hanging", "length": 609.6, "segments": 400}]
    for kn, L in [(5, 121.92), (20, 121.92), (30, 609.6)]:
        cases.append({"kind": "weightless", "speed": kn * KNOT, "knots": kn, "length": L,
                      "segments": int(round(L / (5 * FT)))})
    cases.append({"kind": "wave", "segments": 200, "dt": 0.005})
    cases.append({"kind": "wave", "segments": 100, "dt": 0.005})
    res = _pool_map(_analytic_one, cases, jobs)
    return {"cases": res, "core": _cargo_core_numbers()}


# =========================================================================== grid convergence
GRID_SEGMENTS = [40, 80, 160, 320]  # δh = 10, 5, 2.5, 1.25 ft on the 400-ft line


def _grid_one(item):
    scheme, n = item
    # solver.maxSubstep = 1 s: the substep is Courant-limited (0.8 δh / c) on every grid, so
    # δK ∝ δh and the refinement is a true space-time refinement.  At the default 80
    # segments the default maxSubstep (0.02 s) is not active either.
    p = {"cable.segments": n, "solver.scheme": scheme, "solver.maxSubstep": 1.0}
    s = fmu_steady(p)
    d = fmu_transfer(p)
    return {"scheme": scheme, "segments": n, "dh_ft": start("cable.length") / n / FT, "steady": s, "dynamic": d}


def observed_order(f1, f2, f3, r=2.0):
    """Observed order from three grids (coarse→fine, ratio r) and the Richardson estimate
    of the fine-grid limit."""
    d12, d23 = f1 - f2, f2 - f3
    scale = max(abs(f1), abs(f2), abs(f3), 1e-300)
    if abs(d12) < 1e-12 * scale and abs(d23) < 1e-12 * scale:
        return float("inf"), f3  # grid-independent
    if d23 == 0 or d12 / d23 <= 0 or abs(d12 / d23 - 1.0) < 1e-9:
        return float("nan"), float("nan")
    p = math.log(d12 / d23) / math.log(r)
    return p, f3 + (f3 - f2) / (r ** p - 1.0)


def section_grid(jobs):
    items = [(sch, n) for sch in (2, 1) for n in GRID_SEGMENTS]
    items.sort(key=lambda x: -x[1])  # longest first for the pool
    res = _pool_map(_grid_one, items, jobs)
    # the paper's own numerical set-up for the Paper scheme (fixed δK = 0.005 s), default grid
    paper_setup = fmu_transfer({"solver.scheme": 1, "solver.maxSubstep": 0.005})
    default_so = fmu_transfer({})
    return {"runs": res, "paper_setup": paper_setup, "default_settings": default_so}


def grid_analysis(g):
    out = {}
    for sch in (2, 1):
        runs = sorted([r for r in g["runs"] if r["scheme"] == sch], key=lambda r: r["segments"])
        q = {"top_tension": [r["steady"]["top_tension"] for r in runs],
             "top_angle_deg": [math.degrees(r["steady"]["top_angle"]) for r in runs],
             "body_depth": [r["steady"]["body_depth"] for r in runs],
             "layback": [r["steady"]["layback"] for r in runs],
             "transfer": [r["dynamic"]["transfer"] for r in runs]}
        res = {}
        for k, v in q.items():
            p_c, _ = observed_order(*v[0:3])
            p_f, ext = observed_order(*v[1:4])
            # Richardson error of the default grid (80 = index 1) from the finest triplet
            err80 = (v[1] - ext) / ext if math.isfinite(ext) else float("nan")
            # conservative: if the order is not clean use the 80-vs-320 difference
            res[k] = {"values": v, "p_coarse": p_c, "p_fine": p_f, "extrapolated": ext, "err_default": err80,
                      "diff_80_320": (v[1] - v[3]) / v[3]}
        out[sch] = {"segments": [r["segments"] for r in runs], "dh_ft": [r["dh_ft"] for r in runs], "q": res,
                    "wall": [r["dynamic"]["wall"] for r in runs]}
    return out


# =========================================================================== Table 1
def _body_tangent(speed=None, params=None):
    """φ at the body from the steady force balance T0 e_y(0) = (D, W_B) (no lift, no current);
    speed and the parameters not in `params`: the defaults."""
    speed = tow_speed() if speed is None else speed
    p = {k: start(k) for k in ("water.density", "body.referenceArea", "body.dragCoefficient", "body.weightInWater")}
    p.update(params or {})
    d = 0.5 * p["water.density"] * p["body.referenceArea"] * p["body.dragCoefficient"] * speed ** 2
    return math.atan2(p["body.weightInWater"], d)


def _table1_one(item):
    case, period, scheme = item
    params = {"solver.scheme": scheme} if scheme == 2 else {"solver.scheme": 1, "solver.maxSubstep": 0.005}
    s = fmu_steady(params)
    phi_l = s["top_angle"]
    e_along = np.array([math.cos(phi_l), math.sin(phi_l), 0.0])
    e_trans = np.array([math.sin(phi_l), -math.cos(phi_l), 0.0])
    d = e_along if case == "along" else e_trans
    amp = 10 * FT * d
    r = fmu_run(params, motion(None, amp, period), PERIODS_RUN * period)
    out = {"case": case, "period": period, "scheme": scheme, "phi_L": phi_l, "failed": r["failed"],
           "min_tension": float(min(r["top_tension"].min(), r["body_tension"].min())),
           "max_tension": float(r["top_tension"].max())}
    if r["failed"]:
        return out
    t_from = (PERIODS_RUN - PERIODS_FIT) * period
    ab = harmonic(r["t"], r["body"], period, t_from)
    at = harmonic(r["t"], r["tow"], period, t_from)
    phi0 = _body_tangent()
    st = np.array(s["stations"])
    ch = st[1] - st[0]
    phi0_chord = math.atan2(ch[1], ch[0])
    b_along = np.array([math.cos(phi0), math.sin(phi0), 0.0])
    b_trans = np.array([math.sin(phi0), -math.cos(phi0), 0.0])
    out.update(phi_0=phi0, phi_0_chord=phi0_chord,
               tow_along=abs(at @ e_along) / FT, tow_trans=abs(at @ e_trans) / FT,
               body_along=abs(ab @ b_along) / FT, body_trans=abs(ab @ b_trans) / FT,
               body_along_top=abs(ab @ e_along) / FT, body_trans_top=abs(ab @ e_trans) / FT,
               body_resultant=semi_major(ab) / FT,
               series={"t": r["t"][::2].tolist(), "body": (r["body"][::2] - r["body"][0]).tolist(),
                       "tow": (r["tow"][::2] - r["tow"][0]).tolist()} if period == PAPER_PERIOD and scheme == 2 else None)
    return out


def section_table1(jobs):
    items = [(c, T, sch) for c in ("along", "transverse") for T in (6.0, 8.0, 10.0) for sch in (2,)]
    items += [(c, 8.0, 1) for c in ("along", "transverse")]
    return {"runs": _pool_map(_table1_one, items, jobs)}


# =========================================================================== Fig. 9
FIG9_LENGTHS_FT = [200, 400, 800, 1200]
FIG9_SPEEDS_KN = [5, 7.5, 10, 12.5, 15, 17.5, 20, 22.5, 25]
FIG9_PERIODS = [6.0, 8.0, 10.0]


def _fig9_one(item):
    lft, kn, period, periods = item
    L = lft * FT
    p = {"cable.length": L, "cable.segments": int(round(lft / 5))}
    try:
        s = fmu_steady(p, kn * KNOT)
    except FmuError as e:
        return {"L_ft": lft, "knots": kn, "period": period, "transfer": float("nan"), "failed": str(e)}
    d = fmu_transfer(p, kn * KNOT, period, periods=periods)
    d.update(L_ft=lft, knots=kn, top_angle_deg=math.degrees(s["top_angle"]), depth=s["body_depth"])
    d.pop("body_phasor", None)
    d.pop("tow_phasor", None)
    return d


def section_fig9(jobs):
    items = [(lft, kn, T, PERIODS_RUN) for lft in FIG9_LENGTHS_FT for kn in FIG9_SPEEDS_KN for T in FIG9_PERIODS]
    # window check: the longest line at the lowest and highest speed with 24 periods
    checks = [(1200, 5, 10.0, 24), (1200, 25, 6.0, 24)]
    items.sort(key=lambda x: -x[0])
    res = _pool_map(_fig9_one, items + checks, jobs)
    return {"runs": res[:len(items)], "window_checks": res[len(items):]}


# =========================================================================== MoorDyn
MD_STEADY_SPEEDS_KN = [10, 20]
MD_DYN = [(10, 6.0), (10, 10.0), (20, 6.0), (20, 10.0), (20, 8.0)]


def _md_steady(kn):
    import moordyn_peer as mdp
    s = mdp.steady(speed=kn * KNOT)
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in s.items()
            if k not in ("nodes",)} | {"nodes": np.asarray(s["nodes"]).tolist(), "knots": kn}


def _md_dyn(item):
    import moordyn_peer as mdp
    kn, period = item
    dur = PERIODS_RUN * period
    vel = motion(kn * KNOT, PAPER_AMP, period)
    r = mdp.run(vel, dur, coupling_dt=0.01)
    t_from = dur - PERIODS_FIT * period
    ab = harmonic(r["t"], r["body"], period, t_from)
    at = harmonic(r["t"], r["tow"], period, t_from)
    ours = fmu_run({}, vel, dur)
    ab2 = harmonic(ours["t"], ours["body"], period, t_from)
    at2 = harmonic(ours["t"], ours["tow"], period, t_from)
    ten_md = harmonic(r["t"], r["top_tension"][:, None], period, t_from)[0]
    ten_us = harmonic(ours["t"], ours["top_tension"][:, None], period, t_from)[0]
    dec = 5  # store every 5th MoorDyn sample (0.05 s, like ours)
    return {"knots": kn, "period": period, "duration": dur,
            "md": {"transfer": semi_major(ab) / semi_major(at), "body": [[z.real, z.imag] for z in ab],
                   "tow_amp": semi_major(at), "tension_amp": abs(ten_md), "wall": r["wall_time"],
                   "settle_wall": r["settle_wall_time"], "settle_time": r["settle_time"], "dt_m": r["dt_m"],
                   "t": r["t"][::dec].tolist(), "body_series": (r["body"][::dec] - r["tow"][::dec]).tolist(),
                   "tension_series": r["top_tension"][::dec].tolist()},
            "ours": {"transfer": semi_major(ab2) / semi_major(at2), "body": [[z.real, z.imag] for z in ab2],
                     "tow_amp": semi_major(at2), "tension_amp": abs(ten_us), "wall": ours["wall"],
                     "substep_min": ours["substep_min"], "substep_max": ours["substep_max"],
                     "t": ours["t"].tolist(), "body_series": (ours["body"] - ours["tow"]).tolist(),
                     "tension_series": ours["top_tension"].tolist()}}


def _md_item(item):
    if item[0] == "steady":
        return ("steady", _md_steady(item[1]))
    return ("dyn", _md_dyn(item[1]))


def section_moordyn(jobs):
    items = [("dyn", x) for x in MD_DYN if x[1] == 10.0] + [("steady", kn) for kn in MD_STEADY_SPEEDS_KN] \
        + [("dyn", x) for x in MD_DYN if x[1] != 10.0]
    res = _pool_map(_md_item, items, jobs)
    steady_md = [r for k, r in res if k == "steady"]
    dyn = [r for k, r in res if k == "dyn"]
    steady_us = [dict(fmu_steady({}, kn * KNOT), knots=kn) for kn in MD_STEADY_SPEEDS_KN]
    import moordyn
    try:
        from importlib.metadata import version
        ver = version("moordyn")
    except Exception:
        ver = getattr(moordyn, "__version__", "?")
    return {"steady_md": steady_md, "steady_ours": steady_us, "dynamic": dyn, "moordyn_version": ver}


# =========================================================================== limits
def _limit_one(item):
    kind, x = item
    if kind == "period":  # slack: heave too violent (20 kn, paper amplitudes, short periods)
        r = fmu_transfer({}, None, x, periods=8, fit=3, stepwise=True)
        return {"kind": kind, "period": x, "failed": r["failed"], "min_tension": r["min_tension"],
                "min_tension_t": r["min_tension_t"], "negative_tension_steps": r["negative_tension_steps"],
                "transfer": r["transfer"]}
    if kind == "short":  # 2.5-s heave with other schemes / communication steps
        T, dt, sch = x
        r = fmu_run({"solver.scheme": sch}, motion(None, PAPER_AMP, T), 8 * T, dt=dt, stepwise=True)
        return {"kind": kind, "period": T, "dt": dt, "scheme": sch, "failed": r["failed"],
                "min_tension": float(min(r["top_tension"].min(), r["body_tension"].min()))}
    if kind == "lowspeed":  # light body (W_B = 500 N, M = 400 kg) at low speed, paper motion
        p = {"body.weightInWater": 500.0, "body.mass": 400.0}
        r = fmu_transfer(p, x * KNOT, 8.0, periods=8, fit=3, stepwise=True)
        return {"kind": kind, "knots": x, "failed": r["failed"], "min_tension": r["min_tension"],
                "transfer": r["transfer"]}
    if kind == "theta":  # body towed sideways (tow point along +Z): the line streams along Z
        p = {"body.weightInWater": x}
        try:
            m = Towed(p, (0.0, 0.0, 10.0))
            th = m.get(["towPoint.lateralAngle"])[0]
            m.close()
            return {"kind": kind, "wb": x, "failed": None, "theta_deg": math.degrees(th)}
        except FmuError as e:
            return {"kind": kind, "wb": x, "failed": {"t": 0.0, "message": " | ".join(e.messages[-2:])}}
    if kind == "plunge":  # a tow point that drops faster than the body can sink (hanging line)
        def vel(t):
            return np.array([0.0, -x * min(t / 0.5, 1.0), 0.0])
        r = fmu_run({}, vel, 3.0, dt=0.05, stepwise=True)
        return {"kind": kind, "speed": x, "failed": r["failed"],
                "min_tension": float(r["body_tension"].min())}
    raise ValueError(kind)


def section_limits(jobs):
    items = [("period", T) for T in (8.0, 6.0, 4.0, 3.0, 2.5, 2.0, 1.5)]
    items += [("short", (2.5, dt, sch)) for sch in (2, 1) for dt in (0.05, 0.01)]
    items += [("lowspeed", kn) for kn in (20.0, 12.0, 8.0, 4.0, 2.0)]
    items += [("theta", wb) for wb in (35590.0, 5000.0, 500.0)]
    items += [("plunge", v) for v in (2.0, 6.0, 10.0)]
    return {"runs": _pool_map(_limit_one, items, jobs)}


# =========================================================================== figures
def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def fig_grid(ga):
    plt = _plt()
    fig, axs = plt.subplots(1, 2, figsize=(10, 4))
    names = {2: "SecondOrder", 1: "Paper"}
    for sch, mk in ((2, "o-"), (1, "s--")):
        a = ga[sch]
        dh = a["dh_ft"]
        tf = np.array(a["q"]["transfer"]["values"])
        ext = a["q"]["transfer"]["extrapolated"]
        axs[0].plot(dh, tf, mk, label=f"{names[sch]} (extrapolated {ext:.5f})")
        axs[1].loglog(dh, np.abs(tf - ext), mk, label=names[sch])
    for ref, p in ((1e-2, 1), (1e-4, 2)):
        x = np.array([1.25, 10])
        axs[1].loglog(x, ref * (x / 10) ** p, "k:", lw=0.8)
        axs[1].text(10, ref, f"  order {p}", fontsize=8)
    axs[0].set_xlabel("δh [ft]")
    axs[0].set_ylabel("transfer function")
    axs[0].legend()
    axs[0].set_title("Transfer function, default scenario")
    axs[1].set_xlabel("δh [ft]")
    axs[1].set_ylabel("|TF − Richardson limit|")
    axs[1].legend()
    axs[1].set_title("Error vs grid")
    fig.tight_layout()
    fig.savefig(FIG / "grid_convergence.png", dpi=110)
    plt.close(fig)


def fig_table1(t1):
    plt = _plt()
    fig, axs = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, case in zip(axs, ("along", "transverse")):
        r = next(x for x in t1["runs"] if x["case"] == case and x["period"] == PAPER_PERIOD and x["scheme"] == 2)
        s = r["series"]
        t = np.array(s["t"])
        b = np.array(s["body"]) - tow_speed() * np.outer(t, [1, 0, 0])  # the runs' tow speed
        w = np.array(s["tow"]) - tow_speed() * np.outer(t, [1, 0, 0])
        phi0, phil = r["phi_0"], r["phi_L"]
        ax.plot(t, (w @ [math.cos(phil), math.sin(phil), 0]) / FT, "k-", lw=0.8, label="tow point, along line")
        ax.plot(t, (w @ [math.sin(phil), -math.cos(phil), 0]) / FT, "k--", lw=0.8, label="tow point, transverse")
        ax.plot(t, (b @ [math.cos(phi0), math.sin(phi0), 0]) / FT, "C0-", label="body, along line")
        ax.plot(t, (b @ [math.sin(phi0), -math.cos(phi0), 0]) / FT, "C3-", label="body, transverse")
        ax.set_title(f"10-ft disturbance {case} the towline (8 s)")
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    axs[0].set_ylabel("displacement about steady towing [ft]")
    axs[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(FIG / "table1_time_series.png", dpi=110)
    plt.close(fig)


def fig_fig9(f9):
    plt = _plt()
    fig, axs = plt.subplots(1, len(FIG9_PERIODS), figsize=(13, 4), sharey=True)
    for ax, T in zip(axs, FIG9_PERIODS):
        for j, lft in enumerate(FIG9_LENGTHS_FT):
            rr = sorted([r for r in f9["runs"] if r["L_ft"] == lft and r["period"] == T], key=lambda r: r["knots"])
            ax.plot([r["knots"] for r in rr], [r["transfer"] for r in rr], "o-", color=f"C{j}", label=f"{lft} ft")
        ax.set_title(f"ship period {T:g} s")
        ax.set_xlabel("towing speed [kn]")
        ax.grid(alpha=0.3)
    axs[0].set_ylabel("transfer function |body| / |ship|")
    axs[0].legend()
    fig.tight_layout()
    fig.savefig(FIG / "fig9_transfer_function.png", dpi=110)
    plt.close(fig)


def fig_moordyn(mdr):
    plt = _plt()
    # steady shapes
    fig, ax = plt.subplots(figsize=(7, 4))
    import moordyn_peer as mdp  # noqa: F401
    for j, (sm, su) in enumerate(zip(mdr["steady_md"], mdr["steady_ours"])):
        nodes = np.array(sm["nodes"])
        tow = np.array(sm["tow"])
        rel = nodes - tow
        st = np.array(su["stations"])
        ax.plot(rel[:, 0], rel[:, 1], "-", color=f"C{j}", label=f"MoorDyn {sm['knots']} kn")
        ax.plot(st[:, 0], st[:, 1], "o", color=f"C{j}", mfc="none", label=f"FMU stations {su['knots']} kn")
    ax.set_xlabel("X relative to the tow point [m]")
    ax.set_ylabel("Y [m]")
    ax.set_aspect("equal")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title("Steady towline shape")
    fig.tight_layout()
    fig.savefig(FIG / "moordyn_steady_shape.png", dpi=110)
    plt.close(fig)
    # dynamic time series
    dyn = mdr["dynamic"]
    fig, axs = plt.subplots(len(dyn), 2, figsize=(11, 2.4 * len(dyn)), squeeze=False)
    for i, d in enumerate(dyn):
        for src, sty in (("ours", "C0-"), ("md", "C3--")):
            t = np.array(d[src]["t"])
            b = np.array(d[src]["body_series"])
            axs[i, 0].plot(t, b[:, 1] - b[0, 1], sty, lw=1, label=("FMU" if src == "ours" else "MoorDyn") + " body Y")
            axs[i, 0].plot(t, b[:, 0] - b[0, 0], sty, lw=0.6, alpha=0.6)
            axs[i, 1].plot(t, np.array(d[src]["tension_series"]) / 1e3, sty, lw=1,
                           label="FMU" if src == "ours" else "MoorDyn")
        axs[i, 0].set_ylabel(f"{d['knots']} kn, {d['period']:g} s\nbody − tow [m]")
        axs[i, 1].set_ylabel("top tension [kN]")
        for ax in axs[i]:
            ax.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=8)
    axs[0, 1].legend(fontsize=8)
    axs[-1, 0].set_xlabel("t [s]  (thick: Y, thin: X, relative to the tow point)")
    axs[-1, 1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(FIG / "moordyn_dynamic.png", dpi=100)
    plt.close(fig)


def fig_limits(lim):
    plt = _plt()
    fig, axs = plt.subplots(1, 2, figsize=(10, 3.8))
    rr = sorted([r for r in lim["runs"] if r["kind"] == "period"], key=lambda r: -r["period"])
    ok = [r for r in rr if not r["failed"]]
    bad = [r for r in rr if r["failed"]]
    axs[0].plot([r["period"] for r in ok], [r["min_tension"] / 1e3 for r in ok], "o-", label="run completed")
    axs[0].plot([r["period"] for r in bad], [0 for r in bad], "rx", ms=10, label="step refused: slack")
    axs[0].set_xlabel("ship period [s] (paper amplitudes, 20 kn)")
    axs[0].set_ylabel("smallest tension [kN]")
    axs[0].legend()
    axs[0].grid(alpha=0.3)
    rr = sorted([r for r in lim["runs"] if r["kind"] == "lowspeed"], key=lambda r: r["knots"])
    ok = [r for r in rr if not r["failed"]]
    bad = [r for r in rr if r["failed"]]
    axs[1].plot([r["knots"] for r in ok], [r["min_tension"] for r in ok], "o-", label="run completed")
    axs[1].plot([r["knots"] for r in bad], [0 for r in bad], "rx", ms=10, label="step refused: slack")
    axs[1].set_xlabel("towing speed [kn] (light body 500 N, 400 kg; paper motion 8 s)")
    axs[1].set_ylabel("smallest tension [N]")
    axs[1].legend()
    axs[1].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(FIG / "limits.png", dpi=110)
    plt.close(fig)


# =========================================================================== report
def _pct(a, b):
    return 100.0 * (a - b) / b


def _fmt_order(p):
    if p == float("inf"):
        return "grid-indep."
    return "—" if not math.isfinite(p) else f"{p:.2f}"


def _fig9_view(f9):
    """The Fig. 9 tables (per period: rows of (length, runs; None where a run failed)), the
    fit-window checks with their 12-period runs, and the pairs that break the paper's trends
    (the TF decreasing with length and with speed)."""
    def run(lft, kn, T):
        return next(x for x in f9["runs"] if x["L_ft"] == lft and x["knots"] == kn and x["period"] == T)

    def ok(r):
        return not r.get("failed") and math.isfinite(r.get("transfer", float("nan")))

    tables = [(T, [(lft, [run(lft, kn, T) if ok(run(lft, kn, T)) else None for kn in FIG9_SPEEDS_KN])
                   for lft in FIG9_LENGTHS_FT]) for T in FIG9_PERIODS]
    viol_len, viol_speed = [], []
    for T in FIG9_PERIODS:
        for kn in FIG9_SPEEDS_KN:
            vals = [run(lft, kn, T)["transfer"] for lft in FIG9_LENGTHS_FT]
            viol_len += [(T, kn, FIG9_LENGTHS_FT[i], FIG9_LENGTHS_FT[i + 1], vals[i], vals[i + 1])
                         for i in range(len(vals) - 1) if vals[i + 1] > vals[i]]
        for lft in FIG9_LENGTHS_FT:
            vals = [run(lft, kn, T)["transfer"] for kn in FIG9_SPEEDS_KN]
            viol_speed += [(T, lft, FIG9_SPEEDS_KN[i], FIG9_SPEEDS_KN[i + 1], vals[i], vals[i + 1])
                           for i in range(len(vals) - 1) if vals[i + 1] > vals[i]]
    return {"tables": tables,
            "window_checks": [(c, run(c["L_ft"], c["knots"], c["period"])) for c in f9["window_checks"]],
            "viol_len": viol_len, "viol_speed": viol_speed,
            "n_len": len(FIG9_PERIODS) * len(FIG9_SPEEDS_KN) * (len(FIG9_LENGTHS_FT) - 1),
            "n_sp": len(FIG9_PERIODS) * len(FIG9_LENGTHS_FT) * (len(FIG9_SPEEDS_KN) - 1)}


def _moordyn_view(m):
    """The MoorDyn section's rows and its worst differences and wall-time ratios."""
    return {"moordyn_version": m["moordyn_version"], "dynamic": m["dynamic"],
            "steady": list(zip(m["steady_ours"], m["steady_md"])),
            "rows": [(d, [complex(*z) for z in d["ours"]["body"]], [complex(*z) for z in d["md"]["body"]])
                     for d in m["dynamic"]],
            "worst_steady": max(abs(_pct(su[k], sm[k])) for su, sm in zip(m["steady_ours"], m["steady_md"])
                                for k in ("top_tension", "top_angle", "body_depth", "layback")),
            "worst_dynamic": max(abs(_pct(d["ours"]["transfer"], d["md"]["transfer"])) for d in m["dynamic"]),
            "wall_ratio": [d["md"]["wall"] / d["ours"]["wall"] for d in m["dynamic"]]}


def _limits_view(lim):
    """The limits table, and the heave runs (by decreasing period) that completed / were refused."""
    heave = sorted((r for r in lim["runs"] if r["kind"] == "period"), key=lambda r: -r["period"])
    return {"runs": lim["runs"], "heave_done": [r for r in heave if not r["failed"]],
            "heave_refused": [r for r in heave if r["failed"]]}


def _table1_view(t1):
    return {"runs": t1["runs"],
            "sorted": sorted(t1["runs"], key=lambda x: (x["case"], x["scheme"] == 1, x["period"])),
            "paper8": {x["case"]: x for x in t1["runs"] if x["period"] == PAPER_PERIOD and x["scheme"] == 2}}


def render_report(R):
    """docs/VALIDATION.md from the template docs/VALIDATION.md.j2, the results R and the FMU's
    start values (the default scenario the prose describes)."""
    import jinja2
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(DOCS), undefined=jinja2.StrictUndefined,
                             trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True)
    env.filters["f"] = format
    env.globals.update(pct=_pct, order=_fmt_order, deg=math.degrees, isfinite=math.isfinite, inf=float("inf"),
                       pi=math.pi, heave_acceleration=heave_acceleration,
                       phase=lambda z: math.degrees(np.angle(z)))
    walls = [(k, R[k]["wall_section"]) for k in SECTIONS if k in R]
    consts = {k: globals()[k] for k in ("COMM_DT", "PERIODS_RUN", "PERIODS_FIT", "MD_STEADY_SPEEDS_KN",
                                        "FIG9_SPEEDS_KN", "FT", "KNOT")}
    _fmu()
    return env.get_template(TEMPLATE).render(
        meta=R["meta"], c=consts, d=_FMU_CACHE["start"], section_walls=walls, total_wall=sum(w for _, w in walls),
        analytic=R.get("analytic"), grid=R.get("grid"), ga=grid_analysis(R["grid"]) if "grid" in R else None,
        t1=_table1_view(R["table1"]) if "table1" in R else None,
        f9=_fig9_view(R["fig9"]) if "fig9" in R else None,
        md=_moordyn_view(R["moordyn"]) if "moordyn" in R else None,
        lim=_limits_view(R["limits"]) if "limits" in R else None)


def write_report(R):
    (DOCS / "VALIDATION.md").write_text(render_report(R))


# =========================================================================== main
SECTIONS = ["analytic", "grid", "table1", "fig9", "moordyn", "limits"]
RUNNERS = {"analytic": section_analytic, "grid": section_grid, "table1": section_table1,
           "fig9": section_fig9, "moordyn": section_moordyn, "limits": section_limits}


def _jsonable(x):
    """numpy arrays and scalars as lists and Python numbers, for json.dumps (which writes NaN
    and Infinity itself, and json.loads reads them back)."""
    if isinstance(x, (np.ndarray, np.generic)):
        return x.tolist()
    raise TypeError(f"{type(x).__name__} is not JSON serializable")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sections", nargs="*", default=SECTIONS, choices=SECTIONS)
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--report-only", action="store_true", help="rewrite the report from the cached JSON")
    args = ap.parse_args(argv)
    FIG.mkdir(parents=True, exist_ok=True)
    R = json.loads(RESULTS.read_text()) if RESULTS.is_file() else {}
    if not args.report_only:
        path, sha, _ = snapshot_fmu()
        git = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout.strip()
        R["meta"] = {"fmu_sha256": sha, "git": git, "date": time.strftime("%Y-%m-%d %H:%M"),
                     "host": f"{platform.machine()} {platform.python_version()}", "jobs": args.jobs}
        for s in args.sections:
            t0 = time.perf_counter()
            print(f"[validation] {s} ...", flush=True)
            R[s] = RUNNERS[s](args.jobs)
            R[s]["wall_section"] = time.perf_counter() - t0
            print(f"[validation] {s} done in {R[s]['wall_section']:.1f} s", flush=True)
            RESULTS.write_text(json.dumps(R, default=_jsonable))
            R = json.loads(RESULTS.read_text())
    if "grid" in R:
        fig_grid(grid_analysis(R["grid"]))
    if "table1" in R:
        fig_table1(R["table1"])
    if "fig9" in R:
        fig_fig9(R["fig9"])
    if "moordyn" in R:
        fig_moordyn(R["moordyn"])
    if "limits" in R:
        fig_limits(R["limits"])
    write_report(R)
    print(f"[validation] wrote {DOCS / 'VALIDATION.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
