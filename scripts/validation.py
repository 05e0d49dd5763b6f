#!/usr/bin/env python3
"""Validation study of fmu/TowedSystem.fmu (issue 4): regenerates docs/VALIDATION.md and
docs/figures/*.png.

Everything about our model is run through the packaged FMU with fmpy (FMU2Slave step loops,
inputs varied linearly over each communication step with fmi2SetRealInputDerivatives); the
peer model is MoorDyn v2 (tests/python/moordyn_peer.py).  Sections:

  analytic  closed-form cases through the FMU + the numbers printed by the core's Rust tests
  grid      grid convergence (δh = 10, 5, 2.5, 1.25 ft; Paper and SecondOrder schemes)
  table1    the paper's Table 1 experiment (10-ft disturbance along / transverse to the line)
  fig9      the paper's Fig. 9 experiment (transfer function vs speed, 4 lengths, 3 periods)
  moordyn   side-by-side comparison with MoorDyn (steady at 2 speeds, dynamic at 2x2 + default)
  limits    runs that show where the model stops being valid

Usage (from the repository root, in the test venv):

    .venv/bin/python scripts/validation.py            # everything, ~5 min on 2 cores
    .venv/bin/python scripts/validation.py --jobs 1   # serial
    .venv/bin/python scripts/validation.py --sections grid table1   # re-run a subset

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
sys.path.insert(0, str(REPO / "tests" / "python"))

FT = 0.3048
KNOT = 1852.0 / 3600.0
SPEED = 10.2889  # 20 kn, the default tow speed
L_DEFAULT = 121.92  # 400 ft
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
    return _FMU_CACHE["md"], _FMU_CACHE["dir"], _FMU_CACHE["vars"]


class FmuError(RuntimeError):
    """fmi2ExitInitializationMode or fmi2DoStep refused; .messages holds the FMU's log."""

    def __init__(self, what, t, messages):
        super().__init__(f"{what} at t = {t:.3f} s: " + " | ".join(messages[-2:]))
        self.what, self.t, self.messages = what, t, messages


class Towed:
    """One FMU2Slave instance with parameters ``params`` (FMU variable names) and initial
    tow-point velocity ``v0`` (sets the steady state)."""

    def __init__(self, params=None, v0=(SPEED, 0.0, 0.0), name="validation"):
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

    def step(self, h, v0, v1):
        """One doStep of size h; the input varies linearly from v0 to v1."""
        self.f.setReal(self.vin, [float(x) for x in v0])
        self.f.setRealInputDerivatives(self.vin, [1, 1, 1], [(b - a) / h for a, b in zip(v0, v1)])
        try:
            self.f.doStep(self.t, h)
        except Exception:
            raise FmuError("doStep", self.t, list(self.messages)) from None
        self.t += h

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
RUN_OUT = ([f"towPoint.position.{a}" for a in "xyz"] + [f"body.position.{a}" for a in "xyz"]
           + ["towPoint.tension", "body.tension"])


def fmu_steady(params=None, speed=SPEED):
    """Steady towing outputs at t = 0 (the FMU's initial state)."""
    m = Towed(params, (speed, 0.0, 0.0))
    try:
        v = m.get(STEADY_OUT)
        st = np.array(m.get([f"cable.station[{k}].{a}" for k in range(11) for a in "xyz"])).reshape(11, 3)
    finally:
        m.close()
    return {"top_tension": v[0], "top_angle": v[1], "body_depth": v[2], "layback": v[3],
            "body_tension": v[4], "stations": st.tolist()}


def motion(speed=SPEED, amp=PAPER_AMP, period=PAPER_PERIOD, ramp=None):
    """Tow-point velocity (C + a_x ω cos ωt r, a_y ω cos ωt r, a_z ω cos ωt r),
    r = 1 − exp(−(t/T_r)²), T_r = one period unless given."""
    w = 2.0 * math.pi / period
    tr = period if ramp is None else ramp
    a = np.asarray(amp, float)

    def fn(t):
        c = w * math.cos(w * t) * (1.0 - math.exp(-(t / tr) ** 2))
        return np.array([speed, 0.0, 0.0]) + a * c

    return fn


def fmu_run(params, vel, duration, dt=COMM_DT, extra_out=()):
    """Runs the FMU with tow-point velocity vel(t) (linear within each communication step).
    Returns a dict of arrays (t, tow, body, top_tension, body_tension, extra), the wall time
    of the stepping, the substep size range, and `failed` (None or the error text/time)."""
    m = Towed(params, vel(0.0))
    names = RUN_OUT + list(extra_out)
    n = int(round(duration / dt))
    rows = [m.get(names)]
    ts = [0.0]
    sub = []
    failed = None
    t0 = time.perf_counter()
    try:
        for k in range(n):
            m.step(dt, vel(k * dt), vel((k + 1) * dt))
            rows.append(m.get(names))
            ts.append((k + 1) * dt)
            sub.append(m.substeps())
    except FmuError as e:
        failed = {"t": e.t, "message": " | ".join(e.messages[-2:]) if e.messages else str(e)}
    wall = time.perf_counter() - t0
    m.close()
    a = np.array(rows)
    sub = np.array(sub) if sub else np.array([1])
    return {"t": np.array(ts), "tow": a[:, 0:3], "body": a[:, 3:6], "top_tension": a[:, 6],
            "body_tension": a[:, 7], "extra": a[:, 8:], "wall": wall, "failed": failed,
            "substep_min": dt / sub.max(), "substep_max": dt / sub.min()}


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


def fmu_transfer(params=None, speed=SPEED, period=PAPER_PERIOD, amp=PAPER_AMP, periods=PERIODS_RUN,
                 fit=PERIODS_FIT):
    """The paper's dynamic experiment through the FMU: transfer function = resultant body
    amplitude / resultant (fitted) tow-point amplitude."""
    dur = periods * period
    r = fmu_run(params, motion(speed, amp, period), dur)
    out = {"speed": speed, "period": period, "wall": r["wall"], "duration": dur,
           "failed": r["failed"], "substep_min": r["substep_min"], "substep_max": r["substep_max"],
           "min_tension": float(min(r["top_tension"].min(), r["body_tension"].min()))}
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
        rho, w, cn, area, cd, wb = 1025.0, 0.1143, 0.1, 3.716, 0.044, 35590.0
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
        return {**case, "fmu": s, "exact": {"top_tension": 35590.0 + 24.81 * case["length"],
                                            "body_depth": case["length"], "layback": 0.0}}
    if kind == "wave":
        # hanging line of EQUATIONS.md §11.2 (L = 100 m, μ = 2 kg/m, W_t = 15 N/m,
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
    return {"scheme": scheme, "segments": n, "dh_ft": L_DEFAULT / n / FT, "steady": s, "dynamic": d}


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
        out[sch] = {"segments": [r["segments"] for r in runs], "q": res,
                    "wall": [r["dynamic"]["wall"] for r in runs]}
    return out


# =========================================================================== Table 1
def _body_tangent(speed=SPEED, params=None):
    """φ at the body from the steady force balance T0 e_y(0) = (D, W_B) (no lift, no current)."""
    p = {"water.density": 1025.0, "body.referenceArea": 3.716, "body.dragCoefficient": 0.044,
         "body.weightInWater": 35590.0}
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
    r = fmu_run(params, motion(SPEED, amp, period), PERIODS_RUN * period)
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
        r = fmu_transfer({}, SPEED, x, periods=8, fit=3)
        return {"kind": kind, "period": x, "failed": r["failed"], "min_tension": r["min_tension"],
                "transfer": r["transfer"]}
    if kind == "short":  # 2.5-s heave with other schemes / communication steps
        T, dt, sch = x
        r = fmu_run({"solver.scheme": sch}, motion(SPEED, PAPER_AMP, T), 8 * T, dt=dt)
        return {"kind": kind, "period": T, "dt": dt, "scheme": sch, "failed": r["failed"],
                "min_tension": float(min(r["top_tension"].min(), r["body_tension"].min()))}
    if kind == "lowspeed":  # light body (W_B = 500 N, M = 400 kg) at low speed, paper motion
        p = {"body.weightInWater": 500.0, "body.mass": 400.0}
        r = fmu_transfer(p, x * KNOT, 8.0, periods=8, fit=3)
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
        r = fmu_run({}, vel, 3.0, dt=0.05)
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
        dh = [L_DEFAULT / n / FT for n in a["segments"]]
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
        b = np.array(s["body"]) - SPEED * np.outer(t, [1, 0, 0])
        w = np.array(s["tow"]) - SPEED * np.outer(t, [1, 0, 0])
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


def write_report(R):
    L = []
    w = L.append
    meta = R["meta"]
    w("# Validation of the TowedSystem FMU")
    w("")
    w("*Generated by `scripts/validation.py` — do not edit by hand; re-run the script.*  ")
    w(f"FMU: `fmu/TowedSystem.fmu` sha256 `{meta['fmu_sha256'][:16]}…`, git `{meta['git']}`, "
      f"{meta['date']}, {meta['host']}, {meta['jobs']} processes.  ")
    tot = sum(R.get(k, {}).get("wall_section", 0.0) for k in SECTIONS)
    w("Run time of the study: " + ", ".join(f"{k} {R[k]['wall_section']:.0f} s" for k in SECTIONS if k in R)
      + f"; **total {tot:.0f} s** ({tot / 60:.1f} min).")
    w("")
    w("Every number for our model is produced by the packaged FMU driven by fmpy (`FMU2Slave`, "
      f"communication step {COMM_DT} s, tow-point velocity varied linearly over each step with "
      "`fmi2SetRealInputDerivatives`). Dynamic runs: the tow point moves as (C + a_x ω cos ωt r(t), "
      "a_y ω cos ωt r(t), a_z ω cos ωt r(t)), r = 1 − exp(−(t/T)²), for "
      f"{PERIODS_RUN} periods T; every displacement component is fitted with mean + linear drift + "
      f"a cos ωt + b sin ωt over the last {PERIODS_FIT} periods, and the *resultant* amplitude is the "
      "semi-major axis of the fitted ellipse. Transfer function (TF) = resultant body amplitude / "
      "resultant (fitted) tow-point amplitude. Default scenario: 400-ft (121.92 m) faired towline, "
      "80 segments (δh = 5 ft), 20 kn, 4082-kg body (W_B = 35 590 N), paper motion a_x = 2.5 ft, "
      "a_y = 10 ft in phase, T = 8 s, SecondOrder scheme.")
    w("")
    # ---- summary
    w("## Summary")
    w("")
    w("| check | result | goal |")
    w("|---|---|---|")
    if "grid" in R:
        ga = grid_analysis(R["grid"])
        q2 = ga[2]["q"]["transfer"]
        q1 = ga[1]["q"]["transfer"]
        w(f"| TF numerical error on the default grid, SecondOrder (Richardson) | {100 * q2['err_default']:+.3f} % "
          f"(order {q2['p_coarse']:.2f} / {q2['p_fine']:.2f}) | < 1 % |")
        w(f"| TF numerical error on the default grid, Paper scheme (Richardson) | {100 * q1['err_default']:+.2f} % "
          f"(order {q1['p_coarse']:.2f} / {q1['p_fine']:.2f}) | — |")
    if "moordyn" in R:
        m = R["moordyn"]
        worst_s = max(abs(_pct(su[k], sm[k])) for su, sm in zip(m["steady_ours"], m["steady_md"])
                      for k in ("top_tension", "top_angle", "body_depth", "layback"))
        worst_d = max(abs(_pct(d["ours"]["transfer"], d["md"]["transfer"])) for d in m["dynamic"])
        w(f"| MoorDyn, steady (T_L, φ_L, depth, layback at {', '.join(str(k) for k in MD_STEADY_SPEEDS_KN)} kn) "
          f"| worst {worst_s:.2f} % | < 2 % |")
        w(f"| MoorDyn, transfer function ({len(m['dynamic'])} speed/period cases) | worst {worst_d:.2f} % | < 5 % |")
    if "table1" in R:
        r = {x["case"]: x for x in R["table1"]["runs"] if x["period"] == PAPER_PERIOD and x["scheme"] == 2}
        w(f"| Table 1 (8 s), along → body along / transverse [ft] | {r['along']['body_along']:.2f} / "
          f"{r['along']['body_trans']:.2f} | paper 9.33 / 2.05 |")
        w(f"| Table 1 (8 s), transverse → body along / transverse [ft] | {r['transverse']['body_along']:.2f} / "
          f"{r['transverse']['body_trans']:.2f} | paper 2.60 / 4.22 |")
    w("")
    # ---- analytic
    if "analytic" in R:
        a = R["analytic"]
        w("## 1. Analytic cases")
        w("")
        w("### 1.1 Through the FMU")
        w("")
        w("Steady shapes with closed forms (FMU outputs at t = 0 against the formula):")
        w("")
        w("| case | quantity | FMU | exact | rel. diff |")
        w("|---|---|---|---|---|")
        for c in a["cases"]:
            if c["kind"] == "hanging":
                lab = f"hanging, C = 0, L = {c['length']:.2f} m, N = {c['segments']}"
                for k in ("top_tension", "body_depth"):
                    w(f"| {lab} | {k} | {c['fmu'][k]:.6f} | {c['exact'][k]:.6f} | "
                      f"{_pct(c['fmu'][k], c['exact'][k]):+.1e} % |")
                w(f"| {lab} | layback | {c['fmu']['layback']:.2e} | 0 | — |")
            elif c["kind"] == "weightless":
                lab = f"weightless, normal drag only, {c['knots']} kn, L = {c['length']:.2f} m, N = {c['segments']}"
                for k in ("top_tension", "top_angle", "body_depth", "layback"):
                    w(f"| {lab} | {k} | {c['fmu'][k]:.6f} | {c['exact'][k]:.6f} | "
                      f"{_pct(c['fmu'][k], c['exact'][k]):+.1e} % |")
        w("")
        w("Weightless line with normal drag only: T = T₀ constant and cot φ(s) = cot φ₀ + (R_n C²/T₀) s, "
          "so Y = [asinh(a+bs) − asinh a]/b, X = [√(1+(a+bs)²) − √(1+a²)]/b with a = D_B/W_B, b = R_n C²/T₀. "
          "Tension and top angle are exact; depth and layback differ by O(δh²) because the FMU "
          "reconstructs positions from the nodal angles (two-point Gauss per cell).")
        w("")
        for c in a["cases"]:
            if c["kind"] != "wave":
                continue
            w(f"Wave travel time (hanging line of EQUATIONS.md §11.2: L = 100 m, μ = 2 kg/m, W_t = 15 N/m, "
              f"W_B = 1000 N, M = 150 kg, no fluid; N = {c['segments']}, communication step {c['dt']} s). "
              "A lateral velocity pulse w* = a sin²(πt/τ), τ = 0.5 s, a = 1 mm/s is applied at the tow point; the "
              "lateral velocity of cable stations (from the `cable.station[k].z` outputs) is compared with "
              f"the characteristic travel time t(s) = ∫ₛᴸ ds/c = 2√μ(√T(L) − √T(s))/W_t "
              f"(∫₀ᴸ = {c['t_total']:.4f} s) and with the WKB amplitude growth (T(L)/T(s))^¼:")
            w("")
            w("| s [m] | lobe centroid [s] | t(s) + τ/2 [s] | rel. error | peak / a | WKB |")
            w("|---|---|---|---|---|---|")
            for r in c["rows"]:
                w(f"| {r['s']:.0f} | {r['centroid']:.4f} | {r['expected']:.4f} | "
                  f"{_pct(r['centroid'], r['expected']):+.2f} % | {r['peak_ratio']:.4f} | {r['wkb']:.4f} |")
            w("")
        w("At N = 200 the travel time is within 0.35 % and the WKB growth within 1 %. At N = 100 the pulse "
          "(≈ 15 m long, 15 cells) is damped by up to 14 % and late by 1.3 %: a 2× coarser grid is ~25× "
          "worse, more than the asymptotic second order implies. Short pulses need ≥ 30 cells per pulse "
          "length; this is also the reason the communication step should not force the substep far below the "
          "Courant limit (with a 0.002-s communication step at N = 100 the peak at s = 20 m was 1.01 a instead "
          "of 1.18 a).")
        w("")
        w("### 1.2 Restated from the core's Rust tests")
        w("")
        core = a["core"]
        w(f"`{core['command']}` ({'passed' if core['ok'] else 'FAILED'}, {core['wall']:.0f} s including the build). "
          "References: §9/§11.2 of EQUATIONS.md (hanging line with tip mass: Bessel frequency equation "
          "ω₁ = 0.282075393804, ω₂ = 0.991086143111 rad/s, exact linear mode shape as initial condition), "
          "∫ds/c for the wave travel, closed-form steady shapes, energy conservation without drag. The lines "
          "they print:")
        w("")
        w("```")
        for ln in core["lines"]:
            w(ln[:240])
        w("```")
        w("")
    # ---- grid
    if "grid" in R:
        g = R["grid"]
        ga = grid_analysis(g)
        w("## 2. Grid convergence (default scenario)")
        w("")
        w("δh = 10, 5, 2.5, 1.25 ft = 40, 80, 160, 320 segments. `solver.maxSubstep` = 1 s so that the substep "
          "is always Courant-limited (0.8 δh / c_max): δK ∝ δh, a true space-time refinement (at the default 80 "
          "segments the default maxSubstep = 0.02 s is not active either, and the default-settings TF is "
          f"{g['default_settings']['transfer']:.6f}). Observed order p from three successive grids "
          "(p = log₂((f₁−f₂)/(f₂−f₃))); Richardson limit f∞ = f₃₂₀ + (f₃₂₀ − f₁₆₀)/(2ᵖ − 1) with the finest "
          "triplet's p; the default grid's error is (f₈₀ − f∞)/f∞.")
        w("")
        names = {2: "SecondOrder", 1: "Paper"}
        for sch in (2, 1):
            a = ga[sch]
            w(f"**{names[sch]}** (dynamic-run wall time per grid: "
              + ", ".join(f"{x:.1f}" for x in a["wall"]) + " s for 96 s simulated)")
            w("")
            w("| quantity | δh = 10 ft | 5 ft (default) | 2.5 ft | 1.25 ft | p (10/5/2.5) | p (5/2.5/1.25) | "
              "Richardson limit | error of default grid |")
            w("|---|---|---|---|---|---|---|---|---|")
            for k, lab, f in (("top_tension", "top tension [N]", "{:.2f}"), ("top_angle_deg", "top angle [°]", "{:.5f}"),
                              ("body_depth", "body depth [m]", "{:.5f}"), ("layback", "layback [m]", "{:.5f}"),
                              ("transfer", "transfer function", "{:.6f}")):
                q = a["q"][k]
                err = "0 (grid-independent)" if q["p_fine"] == float("inf") else f"{100 * q['err_default']:+.4f} %"
                w(f"| {lab} | " + " | ".join(f.format(v) for v in q["values"]) + f" | {_fmt_order(q['p_coarse'])} | "
                  f"{_fmt_order(q['p_fine'])} | {f.format(q['extrapolated'])} | {err} |")
            w("")
        q2 = ga[2]["q"]["transfer"]
        w(f"The steady state is the same for both schemes (it is the initial condition, computed before any "
          f"stepping). Top tension and top angle do not depend on the grid at all (the steady line is integrated "
          f"to a tolerance independent of the mesh); depth and layback converge at second order (position "
          f"reconstruction). **The default grid's numerical error of the transfer function is "
          f"{100 * q2['err_default']:+.3f} % with SecondOrder** (goal < 1 %), and "
          f"{100 * ga[1]['q']['transfer']['err_default']:+.1f} % with the Paper scheme, whose observed order is "
          f"only ≈ 1.1–1.2 (first order as published). With the paper's own set-up (Paper scheme, fixed "
          f"δK = 0.005 s, 80 segments) the TF is {g['paper_setup']['transfer']:.4f}, "
          f"{_pct(g['paper_setup']['transfer'], q2['extrapolated']):+.1f} % above the converged value.")
        w("")
        w("![grid convergence](figures/grid_convergence.png)")
        w("")
    # ---- table 1
    if "table1" in R:
        t1 = R["table1"]
        w("## 3. The paper's Table 1 experiment (400 ft, 20 kn)")
        w("")
        r0 = t1["runs"][0]
        w(f"Tow-point displacement 10 ft · sin ωt (with the ramp r(t)) along the steady top tangent "
          f"e_y(L) = (cos φ_L, sin φ_L, 0), φ_L = {math.degrees(r0['phi_L']):.2f}°, or transverse to it in the "
          f"towing plane, e_x(L) = (sin φ_L, −cos φ_L, 0). The body's fitted complex amplitude is projected on "
          f"the body-end tangent / normal, φ₀ = {math.degrees(r0['phi_0']):.2f}° (from the body's steady force "
          f"balance T₀e_y(0) = (D_B, W_B); the chord of the first tenth of the line gives "
          f"{math.degrees(r0['phi_0_chord']):.2f}°). The paper does not give the period of its disturbance: three "
          "are shown. Amplitudes in ft.")
        w("")
        w("| disturbance at the ship | period | scheme | body along line | body transverse | "
          "(projected on the top tangent: along / transverse) | resultant | smallest tension [N] |")
        w("|---|---|---|---|---|---|---|---|")
        w("| 10 ft along | — | **paper** | **9.33** | **2.05** | | | |")
        w("| 10 ft transverse | — | **paper** | **2.60** | **4.22** | | | |")
        for r in sorted(t1["runs"], key=lambda x: (x["case"], x["scheme"] == 1, x["period"])):
            if r["failed"]:
                w(f"| 10 ft {r['case']} | {r['period']:g} s | {'SecondOrder' if r['scheme'] == 2 else 'Paper, δK=0.005'} "
                  f"| failed: {r['failed']['message'][:80]} | | | | |")
                continue
            w(f"| 10 ft {r['case']} | {r['period']:g} s | {'SecondOrder' if r['scheme'] == 2 else 'Paper, δK=0.005 s'} | "
              f"{r['body_along']:.2f} | {r['body_trans']:.2f} | {r['body_along_top']:.2f} / {r['body_trans_top']:.2f} | "
              f"{r['body_resultant']:.2f} | {r['min_tension']:.0f} |")
        w("")
        w(TABLE1_TEXT)
        w("")
        w("![Table 1 time series](figures/table1_time_series.png)")
        w("")
    # ---- fig 9
    if "fig9" in R:
        f9 = R["fig9"]
        w("## 4. The paper's Fig. 9 experiment: transfer function vs towing speed")
        w("")
        w("Paper motion (vertical = 4 × horizontal, in phase, 10 ft vertical), δh = 5 ft on every length, "
          f"SecondOrder, {PERIODS_RUN} periods, fit over the last {PERIODS_FIT}.")
        w("")
        for T in FIG9_PERIODS:
            w(f"**Ship period {T:g} s** — TF (top angle φ_L in parentheses):")
            w("")
            w("| L [ft] | " + " | ".join(f"{k:g} kn" for k in FIG9_SPEEDS_KN) + " |")
            w("|---|" + "---|" * len(FIG9_SPEEDS_KN))
            for lft in FIG9_LENGTHS_FT:
                cells = []
                for kn in FIG9_SPEEDS_KN:
                    r = next(x for x in f9["runs"] if x["L_ft"] == lft and x["knots"] == kn and x["period"] == T)
                    if r.get("failed") or not math.isfinite(r.get("transfer", float("nan"))):
                        cells.append("fail")
                    else:
                        cells.append(f"{r['transfer']:.3f} ({r['top_angle_deg']:.0f}°)")
                w(f"| {lft} | " + " | ".join(cells) + " |")
            w("")
        for c in f9["window_checks"]:
            r = next(x for x in f9["runs"] if x["L_ft"] == c["L_ft"] and x["knots"] == c["knots"] and x["period"] == c["period"])
            w(f"Fit-window check, {c['L_ft']} ft, {c['knots']} kn, {c['period']:g} s: TF {r['transfer']:.5f} "
              f"({PERIODS_RUN} periods) vs {c['transfer']:.5f} (24 periods), {_pct(r['transfer'], c['transfer']):+.2f} %.  ")
        w("")
        w(fig9_text(f9))
        w("")
        w("![Fig. 9](figures/fig9_transfer_function.png)")
        w("")
    # ---- moordyn
    if "moordyn" in R:
        m = R["moordyn"]
        w("## 5. Peer comparison with MoorDyn v2")
        w("")
        w(MOORDYN_TEXT.format(version=m["moordyn_version"]))
        w("")
        w("### 5.1 Steady towing")
        w("")
        w("| speed | quantity | FMU | MoorDyn | diff |")
        w("|---|---|---|---|---|")
        for su, sm in zip(m["steady_ours"], m["steady_md"]):
            for k, lab, sc, f in (("top_tension", "top tension [N]", 1, "{:.1f}"), ("top_angle", "top angle [°]", 180 / math.pi, "{:.3f}"),
                                  ("body_depth", "body depth [m]", 1, "{:.3f}"), ("layback", "layback [m]", 1, "{:.3f}"),
                                  ("body_tension", "tension at the body [N]", 1, "{:.1f}")):
                w(f"| {su['knots']} kn | {lab} | {f.format(su[k] * sc)} | {f.format(sm[k] * sc)} | "
                  f"{_pct(su[k], sm[k]):+.3f} % |")
            w(f"| {su['knots']} kn | MoorDyn stretch / settling | | {100 * sm['stretch']:.3f} % / "
              f"{sm['settle_time']:.0f} s simulated, {sm['wall_time']:.1f} s wall | |")
        w("")
        w("![steady shape](figures/moordyn_steady_shape.png)")
        w("")
        w("### 5.2 Dynamic response (paper motion a_x = 2.5 ft, a_y = 10 ft)")
        w("")
        w("| speed | period | TF FMU | TF MoorDyn | diff | body X amp FMU / MD [m] | body Y amp FMU / MD [m] | "
          "phase Y FMU / MD [°] | top-tension amp FMU / MD [kN] | wall FMU / MD [s] | substep FMU / dtM [s] |")
        w("|---|---|---|---|---|---|---|---|---|---|---|")
        for d in m["dynamic"]:
            bo = [complex(*z) for z in d["ours"]["body"]]
            bm = [complex(*z) for z in d["md"]["body"]]
            w(f"| {d['knots']} kn | {d['period']:g} s | {d['ours']['transfer']:.4f} | {d['md']['transfer']:.4f} | "
              f"{_pct(d['ours']['transfer'], d['md']['transfer']):+.2f} % | {abs(bo[0]):.3f} / {abs(bm[0]):.3f} | "
              f"{abs(bo[1]):.3f} / {abs(bm[1]):.3f} | {math.degrees(np.angle(bo[1])):.1f} / {math.degrees(np.angle(bm[1])):.1f} | "
              f"{d['ours']['tension_amp'] / 1e3:.2f} / {d['md']['tension_amp'] / 1e3:.2f} | "
              f"{d['ours']['wall']:.1f} / {d['md']['wall']:.1f} | {d['ours']['substep_min']:.4f} / {d['md']['dt_m']:.0e} |")
        w("")
        w(f"Wall times are for the same simulated duration ({PERIODS_RUN} periods); MoorDyn additionally needs "
          "a settling run from its static hanging state to steady towing ("
          + ", ".join(f"{d['md']['settle_time']:.0f} s simulated / {d['md']['settle_wall']:.1f} s wall"
                      for d in m["dynamic"][:2]) + ", …), which the FMU does not (it starts in the steady state).")
        w("")
        w(moordyn_dyn_text(m))
        w("")
        w("![MoorDyn dynamic](figures/moordyn_dynamic.png)")
        w("")
    # ---- limits
    if "limits" in R:
        lim = R["limits"]["runs"]
        w("## 6. Limits of validity, shown by runs")
        w("")
        w("| run | outcome | smallest tension [N] |")
        w("|---|---|---|")
        for r in lim:
            if r["kind"] == "period":
                lab = f"default, paper amplitudes, period {r['period']:g} s (heave acceleration {heave_acceleration(r['period']):.1f} m/s²)"
            elif r["kind"] == "short":
                lab = (f"default, paper amplitudes, period {r['period']:g} s, "
                       f"{'SecondOrder' if r['scheme'] == 2 else 'Paper'} scheme, communication step {r['dt']:g} s")
            elif r["kind"] == "lowspeed":
                lab = f"light body (W_B = 500 N, M = 400 kg), {r['knots']:g} kn, paper motion 8 s"
            elif r["kind"] == "theta":
                lab = f"body W_B = {r['wb']:.0f} N towed sideways (tow point along +Z at 10 m/s)"
            else:
                lab = f"hanging line, tow point drops at {r['speed']:g} m/s reached in 0.5 s ({r['speed'] / 0.5:.0f} m/s²)"
            if r["failed"]:
                out = f"**refused** at t = {r['failed']['t']:.2f} s: {r['failed']['message'][:170]}"
            elif r["kind"] == "theta":
                out = f"initialised, θ_L = {r['theta_deg']:.1f}°"
            else:
                out = "completed" + (f", TF {r['transfer']:.3f}" if "transfer" in r and math.isfinite(r["transfer"]) else "")
            mt = r.get("min_tension")
            w(f"| {lab} | {out} | {'' if mt is None else f'{mt:.0f}'} |")
        w("")
        w(LIMITS_TEXT.format(heave=heave_text(lim)))
        w("")
        w("![limits](figures/limits.png)")
        w("")
    w("## 7. Reproducing")
    w("")
    w("```sh\ncargo build --release                       # fmu/TowedSystem.fmu\n"
      ".venv/bin/python scripts/validation.py      # this report and docs/figures/*.png\n"
      ".venv/bin/python -m pytest tests/python/test_validation.py   # the fast subset\n```")
    w("")
    w("The fast subset (part of `./scripts/test.sh`: MoorDyn steady within 2 %, the default TF within 5 % of "
      "MoorDyn, the SecondOrder observed order on δh = 10/5/2.5 ft in [1.5, 2.5] and the default grid's TF error "
      "< 1 %, two refused limit cases) takes ≈ 40 s. The full study takes ≈ 4 min of computation on 2 cores "
      "(section times above; the wall time is longer if the FMU is being rebuilt when the script starts, since "
      "it waits for a complete archive).")
    w("")
    w("The script copies the FMU to a private temporary file before it starts (other builds may replace "
      "it meanwhile); its hash is printed at the top. Raw numbers: `docs/figures/validation_results.json`.")
    (DOCS / "VALIDATION.md").write_text("\n".join(L) + "\n")


TABLE1_TEXT = """\
**How our set-up differs from the paper's.** The paper publishes neither the body nor the cable data
of this experiment, nor the period or shape of the disturbance; ours are the default scenario's
(faired 4.241 kg/m line, 24.81 N/m in water, C_n = 0.1 on a 0.1143-m chord, C_t = 0.003; 4082-kg body,
35 590 N in water, C_D·A = 0.164 m², no added mass), a sinusoidal disturbance of 10-ft amplitude, and
the body-end projection uses the body-end tangent (φ₀ ≈ 76°), while the paper's "along/transverse at
the body" may refer to the top direction (both projections are tabulated). The paper's body has
rotational degrees of freedom (pitch, roll, yaw) and a separate tow point; ours is a point mass at the
tow point. So only the qualitative conclusions can be checked, not the digits.

**Which conclusions hold.** (i) *Coupling of the two modes on a curved line* — yes: a purely
longitudinal disturbance produces a transverse body motion (≈ 2 ft, as in the paper) and a purely
transverse one a longitudinal body motion (the line turns by φ₀ − φ_L ≈ 50° between ship and body).
(ii) *Longitudinal disturbances pass almost undiminished* — yes, and our along-line numbers are close
to the paper's (≈ 9.9 vs 9.33 ft along, ≈ 2.2 vs 2.05 ft transverse at 8 s): the inextensible line
transmits tangential motion instantaneously. (iii) *Transverse motion is damped much more than
longitudinal* — yes, and more strongly than in the paper: our body's resultant response to the
10-ft transverse disturbance is 1.1–2.2 ft (6–10 s) against the paper's ≈ 4.9 ft (2.60 / 4.22). The
transverse response grows with the period (the line filters short transverse waves: drag acts on
every transverse cable velocity), so a longer or unknown period in the paper, a heavier or
higher-drag body, or a different cable drag could explain the gap; it cannot be resolved without
the paper's data. The Paper scheme (first order, fixed δK = 0.005 s as published) gives ≈ 0.2–0.5 ft more
than SecondOrder in both cases — its 7 % numerical error on the default grid (section 2) is of the
size of the differences one would try to interpret, which is a warning against comparing digits."""


def fig9_text(f9):
    lines = []
    viol_len, viol_speed = [], []
    for T in FIG9_PERIODS:
        for kn in FIG9_SPEEDS_KN:
            vals = [next(x for x in f9["runs"] if x["L_ft"] == l and x["knots"] == kn and x["period"] == T)["transfer"]
                    for l in FIG9_LENGTHS_FT]
            for i in range(len(vals) - 1):
                if vals[i + 1] > vals[i]:
                    viol_len.append((T, kn, FIG9_LENGTHS_FT[i], FIG9_LENGTHS_FT[i + 1], vals[i], vals[i + 1]))
        for l in FIG9_LENGTHS_FT:
            vals = [next(x for x in f9["runs"] if x["L_ft"] == l and x["knots"] == kn and x["period"] == T)["transfer"]
                    for kn in FIG9_SPEEDS_KN]
            for i in range(len(vals) - 1):
                if vals[i + 1] > vals[i]:
                    viol_speed.append((T, l, FIG9_SPEEDS_KN[i], FIG9_SPEEDS_KN[i + 1], vals[i], vals[i + 1]))
    n_len = len(FIG9_PERIODS) * len(FIG9_SPEEDS_KN) * (len(FIG9_LENGTHS_FT) - 1)
    n_sp = len(FIG9_PERIODS) * len(FIG9_LENGTHS_FT) * (len(FIG9_SPEEDS_KN) - 1)
    lines.append("**Do the paper's trends hold?** The paper's figure itself is not in the OCR text, so only its "
                 "stated trends are checked: the TF decreases (a) with towline length and (b) with towing speed.")
    lines.append("")
    lines.append(f"(a) *Decrease with length*: {n_len - len(viol_len)} of {n_len} neighbouring-length pairs "
                 "decrease." + ("" if not viol_len else " Exceptions (period, speed, L₁→L₂: TF₁→TF₂): "
                                + "; ".join(f"{T:g} s, {kn:g} kn, {a}→{b} ft: {x:.3f}→{y:.3f}"
                                            for T, kn, a, b, x, y in viol_len[:12])
                                + (" …" if len(viol_len) > 12 else "") + "."))
    lines.append("")
    lines.append(f"(b) *Decrease with speed*: {n_sp - len(viol_speed)} of {n_sp} neighbouring-speed pairs "
                 "decrease." + ("" if not viol_speed else " Exceptions (period, length, speed₁→speed₂: TF₁→TF₂): "
                                + "; ".join(f"{T:g} s, {l} ft, {a:g}→{b:g} kn: {x:.3f}→{y:.3f}"
                                            for T, l, a, b, x, y in viol_speed[:12])
                                + (" …" if len(viol_speed) > 12 else "") + "."))
    lines.append("")
    lines.append(FIG9_TEXT)
    return "\n".join(lines)


FIG9_TEXT = """\
Where the trends hold: for L ≥ 400 ft above ~10 kn the TF falls monotonically with length and with
speed, and the paper's mechanism is visible in the top angles — a flatter line at higher speed turns
more of the (mostly vertical) ship motion into transverse cable motion, which is damped more.

Where they do not: (1) at low speed (5–7.5 kn) the line is steep (φ_L ≥ 54°, up to 86°) and nearly
straight, the body follows the tow point almost rigidly, TF ≈ 1.00 ± 0.02 and the ordering with
length is within ±2 % and not monotonic; (2) on the short 200-ft line the TF *rises* with speed up to
12.5–15 kn and exceeds 1 (up to 1.05 at 6 s): the body moves more than the ship. This amplification
is not a numerical artefact of our scheme — MoorDyn gives the same TF > 1 on the 400-ft line at 10 kn
(section 5.2: 1.012 vs MoorDyn 1.014). Whether the paper's curves show it cannot be checked (the
figure's data are not in the text). (3) The period has only a weak effect over 6–10 s (a few %),
and not of one sign: longer periods give a slightly larger TF on the 400-ft line, a slightly smaller one
on long lines at high speed."""


MOORDYN_TEXT = """\
MoorDyn (v{version}, lumped-mass, slightly extensible, explicit RK2) is driven from Python with
the tow point as a *Coupled* point and the body as a *Free* point (`tests/python/moordyn_peer.py`,
whose header derives every mapping). What is matched exactly: inertia per length μ (added mass of
the line Ca = 0), weight in water per length (the line diameter is chosen so that MoorDyn's buoyancy
gives W_t), normal drag ½ρ w C_n |v_n| v_n and tangential drag ½ρ P C_t |v_t| v_t per length (Cd,
CdAx rescaled to MoorDyn's diameter), body mass, weight in water (via the point volume) and
isotropic quadratic drag C_D·A_B, no added mass. Modelling differences, all inherent to MoorDyn:
(1) axial stiffness EA = 1e8 N instead of inextensible (steady stretch ≈ 0.04 %, axial wave speed
4.9 km/s instead of infinite) with axial damping ζ = 0.5 of critical; (2) lumped masses: drag is
evaluated at the nodes with the tangent averaged over the two neighbouring segments, and the half
segments at both ends are lumped into the end nodes (the body carries + μ δh/2 of line, the
reported end tensions include half a segment's weight and drag); (3) the top angle is the
direction of the force on the tow point (the top segment's own direction is ~0.1° steeper);
(4) MoorDyn has a free surface and a seabed, so the tow point is placed 10 m below the surface in
1000-m water (our model has neither); (5) MoorDyn starts from a static hanging state and must be
towed until it settles (`settle`: checks 2 s apart within 0.1 mm and 1e-5 in tension), while the
FMU starts in the steady state; (6) MoorDyn's time step dtM = 2e-4 s is set by the axial (stretch)
mode of one segment, δh·√(μ/EA) = 3.1e-4 s, whereas our substep is set by the transverse Courant
limit (≈ 0.01 s); 80 segments in both."""


def moordyn_dyn_text(m):
    d = [abs(_pct(x["ours"]["transfer"], x["md"]["transfer"])) for x in m["dynamic"]]
    wr = [x["md"]["wall"] / x["ours"]["wall"] for x in m["dynamic"]]
    return (f"The transfer functions agree within {max(d):.2f} % (goal 5 %) over the 2 speeds × 2 periods and the "
            f"default case; the body's X and Y amplitudes and phases and the top-tension amplitude agree to the "
            f"same order. MoorDyn's stepping is {min(wr):.1f}–{max(wr):.1f}× slower than the FMU for the same simulated "
            f"time (its step is ~50× smaller, each step is cheaper).")


def heave_text(lim):
    """The heave bullet of section 6, from the runs themselves (shortest completed period, what
    the next shorter one did), so that it cannot drift from the table."""
    runs = sorted((r for r in lim if r["kind"] == "period"), key=lambda r: -r["period"])
    done = [r for r in runs if not r["failed"]]
    refused = [r for r in runs if r["failed"]]
    text = "* **Short, violent heave.** With the paper's 10-ft heave"
    if done:
        last = done[-1]
        text += (f" the runs complete down to a {last['period']:g}-s period\n  ({heave_acceleration(last['period']):.0f} m/s² of "
                 f"tow-point acceleration, more than the body's free sinking 8.7 m/s²: drag and the line's\n  own "
                 f"inertia keep it taut; the smallest tension falls to {last['min_tension'] / 1e3:.1f} kN).")
    for r in refused:
        msg = r["failed"]["message"]
        why = "as slack" if "slack" in msg else "because an iteration failed to converge"
        text += (f" At {r['period']:g} s ({heave_acceleration(r['period']):.0f} m/s²) the step at t = {r['failed']['t']:.2f} s "
                 f"is refused {why}\n  (smallest tension before it {r['min_tension']:.0f} N).")
    text += ("\n  (Builds before the performance work — tension tolerance 1e-10, iteration memory reset at every\n"
             "  step — refused the 2-s case, and the 2.5-s case with the Paper scheme, as slack when the body\n"
             "  solve lost convergence while the tension fell; the converged runs show the tension staying well\n"
             "  above zero there (table): near slack, a refusal can also mean that the iteration gave up.)")
    return text


LIMITS_TEXT = """\
* **Slack cable.** The model is an inextensible line under tension: a step whose solution has
  T < `solver.minTension` anywhere is refused (fmi2Discard/Error with a message naming the node), the
  state is left unchanged, and the importer must stop or change its input. With the default body this
  happens when the tow point accelerates downward faster than the body can sink (W_B/M = 8.7 m/s²
  without drag), e.g. the plunge runs above. Near slack the results are not trustworthy even before
  the refusal: snap loads are outside the model (no axial elasticity).
{heave}
* **θ → ±90°.** The angle parametrisation (φ, θ) is singular when the tangent points along ±Z; the
  FMU refuses to initialise when |θ| > 85° (the light body towed sideways). Lateral towing with a
  heavy body is fine (θ_L ≈ 63° for the default body).
* **Very low speed with a light body.** Drag no longer holds the line taut: with W_B = 500 N and
  M = 400 kg the body's free sinking acceleration is 1.2 m/s² while the paper's 10-ft, 8-s heave
  accelerates the tow point at 1.9 m/s², so the line goes slack at low speed while the same body
  at 20 kn is held by its drag (see the table and the right plot).
* Not shown by a run but outside the model: axial stretch (the line is inextensible; MoorDyn's
  stretch is 0.04 % here), bending stiffness, a body with rotational dynamics or a tow point off
  its centre of mass, the free surface and the sea bed, vortex-induced vibration."""


# =========================================================================== main
SECTIONS = ["analytic", "grid", "table1", "fig9", "moordyn", "limits"]
RUNNERS = {"analytic": section_analytic, "grid": section_grid, "table1": section_table1,
           "fig9": section_fig9, "moordyn": section_moordyn, "limits": section_limits}


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, float) and not math.isfinite(x):
        return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")
    return x


def _unjson(x):
    if isinstance(x, dict):
        return {(int(k) if k.isdigit() else k): _unjson(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_unjson(v) for v in x]
    if isinstance(x, str) and x in ("nan", "inf", "-inf"):
        return float(x)
    return x


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sections", nargs="*", default=SECTIONS, choices=SECTIONS)
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--report-only", action="store_true", help="rewrite the report from the cached JSON")
    args = ap.parse_args(argv)
    FIG.mkdir(parents=True, exist_ok=True)
    R = _unjson(json.loads(RESULTS.read_text())) if RESULTS.is_file() else {}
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
            RESULTS.write_text(json.dumps(_jsonable(R)))
            R = _unjson(json.loads(RESULTS.read_text()))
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
