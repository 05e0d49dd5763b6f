"""Independent peer model of the default towing scenario in MoorDyn v2.

The FMU (Schram & Reyle 1968 method of characteristics, inextensible cable) is checked
against a completely different numerical model: MoorDyn-C v2 (`moordyn` PyPI package), a
lumped-mass, slightly extensible, explicitly integrated line model.  This module builds the
MoorDyn input file from the FMU parameter names (``DEFAULTS``), drives the tow point as a
MoorDyn *Coupled* point from Python and returns everything in OUR frame and SI units.

Frames
------
Ours: X towing direction, Y up, Z lateral (right-handed).  MoorDyn: x, y horizontal, z up
(right-handed).  The mapping used everywhere is

    x = X,   y = -Z,   z = Y - TOW_DEPTH

(``e_x × e_y = X × (-Z) = Y = e_z``, so handedness is kept).  The tow point starts at our
origin, i.e. ``TOW_DEPTH`` (10 m) below MoorDyn's still-water surface, so that every node
stays fully wet even when the tow point heaves by ±3 m (MoorDyn reduces buoyancy and drag
of nodes above z = 0; our model has no free surface).  Water depth is 1000 m: the seabed is
never touched.  Horizontal positions returned by :func:`run` are shifted so that the tow
point is at X = Z = 0 at t = 0 (the settling run before t = 0 moves it by ~1 km).

Mapping of the physics
----------------------
Cable (MoorDyn LINE TYPE):
  * ``Mass/m`` = μ: MoorDyn's inertia per length is Mass/m + Ca·ρ·π d²/4 and we set
    Ca = CaAx = 0 (no added mass), so the inertia is exactly μ.
  * Weight in water: MoorDyn uses (Mass/m − ρ·π d²/4)·g per length with d the line
    diameter, so d is *chosen* for buoyancy: d = sqrt(4(μ − W_t/g)/(πρ)) (0.0461 m for the
    default), which gives exactly W_t while the inertia stays μ - no mismatch.
  * Drag: MoorDyn normal ½ρ·d·Cd·|v_n|v_n, tangential ½ρ·π d·CdAx·|v_t|v_t; we set
    Cd = w·C_n/d and CdAx = P·C_t/(π d), so both per-length drag laws equal ours exactly.
  * EA (default 1e8 N) makes the cable nearly inextensible (mean stretch 0.039 % in
    steady towing, T/EA ≤ 0.05 % at the 48 kN peak of the dynamic run), internal axial damping BA = −ζ (fraction of critical, default ζ = 0.5) damps
    the axial (stretch) modes only, which do not exist in the inextensible FMU.  EI = 0.
Body (MoorDyn Free POINT):
  * Mass = M (+ added mass: MoorDyn's point added mass is Ca·ρ·V, so Ca = m_a/(ρV)),
    Volume V = (M g − W_B)/(ρ g) so that the weight in water is W_B, CdA = C_D·A_B
    (MoorDyn point drag ½ρ·CdA·|v|v, isotropic, on the total relative velocity).
Remaining modelling differences (inherent to MoorDyn): lumped masses with drag evaluated at
the nodes (tangent = average of the two adjacent segments); the half segments at both ends
are lumped into the end nodes, so the end node at the body moves with it (the "body" mass
seen by the dynamics is M + μ·δh/2) and the reported end tensions include half a
segment's weight and drag; finite EA (axial waves at c = sqrt(EA/μ) ≈ 4.9 km/s instead of
infinitely fast); explicit RK2 time integration.  No lift (C_L = 0 in the default scenario).

Tension and angle at the tow point are taken from the force the line exerts on the coupled
tow point (what ``moordyn.Step`` returns), i.e. top-segment tension plus the top half
segment's weight and drag: the lumped-mass estimate of T(L).  The top angle is the
elevation of −F (the cable tangent rising toward the ship) above the horizontal plane.

Settling and initial conditions: MoorDyn's static IC solver (``moordyn.Init``) gives the
hanging state to ~0.2 % in tension; its residual excites the nearly undamped vertical
bounce of the body on the elastic cable (period ~0.45 s).  :func:`settle` then accelerates
the tow point smoothly (1 − exp(−(t/5 s)²)) to the tow velocity and tows until two checks
2 s apart differ by < 0.1 mm in body position relative to the tow point and < 1e-5 in top
tension (102 s of simulated time for the default), with quadratic drag killing the bounce.

Measured for the default scenario (80 segments, dtM = 2e-4 s, 0.01-s coupling step):
top tension 41 224 N, top angle 26.11° (26.21° from the top segment), body depth 80.99 m,
layback 86.35 m, body tension 36 679 N; paper dynamic experiment (60 s): transfer
function |body|/|tow| = 0.6983 (2.194 m / 3.1418 m), 4.3 s of MoorDyn stepping wall time.

API (all our frame, SI): ``DEFAULTS``, :func:`steady`, :func:`run`, the lower-level
:class:`PeerModel`, and :func:`fit_transfer` for the periodic-response analysis.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
import time

import numpy as np
from fmpy import read_model_description

try:
    import moordyn
except ImportError:  # pragma: no cover - handled by the tests (importorskip)
    moordyn = None

#: Gravity used for every weight <-> mass conversion (and passed to MoorDyn).
G = 9.80665
#: Depth of the tow point below MoorDyn's still-water surface at t = 0 [m].
TOW_DEPTH = 10.0
#: Water depth in MoorDyn [m] (seabed never reached).
WATER_DEPTH = 1000.0
#: Start values of the FMU's variables: its model description is the one source of the defaults.
_START = {v.name: int(v.start) if v.type == "Integer" else float(v.start) for v in read_model_description(
    os.path.join(os.path.dirname(__file__), "..", "..", "modelDescription", "modelDescription.xml"),
    validate=False).modelVariables if v.start is not None}
#: 20 knots in m/s.
TOW_SPEED = _START["towPoint.velocity.x"]

#: The default towing scenario, keyed like the FMU parameters (SI units).
DEFAULTS = {k: _START[k] for k in (
    "cable.length", "cable.segments", "cable.massPerLength", "cable.weightPerLength", "cable.normalDragWidth",
    "cable.normalDragCoefficient", "cable.tangentialDragPerimeter", "cable.tangentialDragCoefficient",
    "body.mass", "body.addedMass", "body.weightInWater", "body.referenceArea", "body.dragCoefficient",
    "water.density")}

#: Numerical defaults of the MoorDyn model.
#: Stability of the explicit RK2 scheme is set by the axial mode of one segment,
#: δh/c = δh·sqrt(μ/EA) = 3.1e-4 s for the default (80 segments, EA = 1e8 N): dtM = 3e-4 s
#: still runs clean, 3.5e-4 s gives spurious tension spikes, 4e-4 s diverges (NaN); without
#: axial damping (ζ = 0) even 3e-4 s diverges.  The default 2e-4 s keeps a 1.5x margin; the
#: paper transfer function is identical to 6 digits for dtM = 5e-5 ... 3e-4 s.
#: dtM must be scaled with δh·sqrt(μ/EA) when segments or EA change.
NUMERICS = {
    "ea": 1.0e8,
    "zeta": 0.5,
    "dt_m": 2.0e-4,
    "scheme": "RK2",
}


class MoorDynDiverged(RuntimeError):
    """MoorDyn's explicit integration blew up (typically dtM above the stability limit)."""


# --------------------------------------------------------------------------- frames
def to_md(v):
    """Our-frame vector(s) (..., 3) -> MoorDyn-frame vector(s), no offset."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 0], -v[..., 2], v[..., 1]], axis=-1)


def from_md(v):
    """MoorDyn-frame vector(s) (..., 3) -> our-frame vector(s), no offset."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 0], v[..., 2], -v[..., 1]], axis=-1)


def pos_to_md(p):
    """Our-frame position -> MoorDyn position (tow point origin is TOW_DEPTH under water)."""
    q = to_md(p)
    q[..., 2] -= TOW_DEPTH
    return q


def pos_from_md(q):
    """MoorDyn position -> our-frame position."""
    q = np.array(q, dtype=float)
    q[..., 2] += TOW_DEPTH
    return from_md(q)


# --------------------------------------------------------------------------- parameters
def merged_params(params=None):
    """DEFAULTS updated with ``params`` (unknown keys are rejected)."""
    p = dict(DEFAULTS)
    if params:
        unknown = set(params) - set(DEFAULTS)
        if unknown:
            raise KeyError(f"unknown parameter(s): {sorted(unknown)}")
        p.update(params)
    return p


def md_properties(params=None):
    """MoorDyn line/point properties equivalent to our parameters (see module doc)."""
    p = merged_params(params)
    rho = p["water.density"]
    mu = p["cable.massPerLength"]
    wt = p["cable.weightPerLength"]
    buoy_mass = mu - wt / G  # ρ·π d²/4 [kg/m]
    if buoy_mass <= 0.0:
        raise ValueError("weightPerLength > massPerLength*g: MoorDyn line would need d^2 < 0")
    d = math.sqrt(4.0 * buoy_mass / (math.pi * rho))
    cdn = p["cable.normalDragWidth"] * p["cable.normalDragCoefficient"] / d
    cdt = p["cable.tangentialDragPerimeter"] * p["cable.tangentialDragCoefficient"] / (math.pi * d)
    m_b = p["body.mass"]
    vol = (m_b * G - p["body.weightInWater"]) / (rho * G)
    if vol < 0.0:
        raise ValueError("body.weightInWater > body.mass*g: MoorDyn point would need V < 0")
    if p["body.addedMass"] > 0.0 and vol == 0.0:
        raise ValueError("body.addedMass > 0 needs a positive displaced volume in MoorDyn")
    ca_b = p["body.addedMass"] / (rho * vol) if p["body.addedMass"] > 0.0 else 0.0
    cda = p["body.dragCoefficient"] * p["body.referenceArea"]
    return {"d": d, "mass_per_length": mu, "cdn": cdn, "cdt": cdt,
            "body_mass": m_b, "body_volume": vol, "body_ca": ca_b, "body_cda": cda,
            "rho": rho, "length": p["cable.length"]}


def _input_file(params, segments, dt_m, ea, zeta, scheme, body0_md, tow0_md,
                tmax_ic=120.0, thresh_ic=1e-3):
    m = md_properties(params)
    f = lambda v: f"{v:.12g}"  # noqa: E731
    return "\n".join([
        "--------------------- MoorDyn Input File ------------------------------------",
        "TowedSystem peer model: ship tow point (Coupled) - towline - towed body (Free)",
        "---------------------- LINE TYPES ----------------------------------------------",
        "TypeName Diam Mass/m EA BA/-zeta EI Cd Ca CdAx CaAx",
        "(name) (m) (kg/m) (N) (N-s/-) (N-m^2) (-) (-) (-) (-)",
        f"towline {f(m['d'])} {f(m['mass_per_length'])} {f(ea)} {f(-zeta)} 0 "
        f"{f(m['cdn'])} 0 {f(m['cdt'])} 0",
        "---------------------- POINTS --------------------------------------------------",
        "ID Attachment X Y Z Mass Volume CdA Ca",
        "(#) (word) (m) (m) (m) (kg) (m^3) (m^2) (-)",
        f"1 Free {f(body0_md[0])} {f(body0_md[1])} {f(body0_md[2])} {f(m['body_mass'])} "
        f"{f(m['body_volume'])} {f(m['body_cda'])} {f(m['body_ca'])}",
        f"2 Coupled {f(tow0_md[0])} {f(tow0_md[1])} {f(tow0_md[2])} 0 0 0 0",
        "---------------------- LINES ---------------------------------------------------",
        "ID LineType AttachA AttachB UnstrLen NumSegs LineOutputs",
        "(#) (name) (ID) (ID) (m) (-) (-)",
        f"1 towline 1 2 {f(m['length'])} {int(segments)} -",
        "---------------------- OPTIONS -------------------------------------------------",
        "0 writeLog",
        f"{f(dt_m)} dtM",
        f"{scheme} tScheme",
        f"{f(G)} g",
        f"{f(m['rho'])} rho",
        f"{f(WATER_DEPTH)} WtrDpth",
        f"{f(tmax_ic)} TmaxIC",
        f"{f(thresh_ic)} threshIC",
        "1 disableOutput",
        "1 disableOutTime",
        "---------------------- OUTPUTS -------------------------------------------------",
        "------------------------- need this line ----------------------------------------",
        "",
    ])


@contextlib.contextmanager
def _quiet(enabled=True):
    """Silence MoorDyn's C++ console output (fd 1) while creating/initialising."""
    if not enabled:
        yield
        return
    sys.stdout.flush()
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), fd)
            yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


@contextlib.contextmanager
def silenced():
    """MoorDyn's C++ core prints every node when it diverges: silence fds 1 and 2."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved + [null]:
            os.close(fd)


# --------------------------------------------------------------------------- the model
class PeerModel:
    """One MoorDyn system (tow point Coupled, body Free, one line), in our frame.

    Created hanging: the body straight below the tow point, then MoorDyn's static IC solver
    (``moordyn.Init``) finds the equilibrium with the tow point at rest at ``tow0``.
    Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, params=None, segments=None, dt_m=None, ea=None, zeta=None,
                 scheme=None, tow0=(0.0, 0.0, 0.0), quiet=True):
        if moordyn is None:
            raise ImportError("the 'moordyn' package is not installed")
        self.params = merged_params(params)
        self.segments = int(segments if segments is not None else self.params["cable.segments"])
        self.dt_m = float(dt_m if dt_m is not None else NUMERICS["dt_m"])
        self.ea = float(ea if ea is not None else NUMERICS["ea"])
        self.zeta = float(zeta if zeta is not None else NUMERICS["zeta"])
        self.scheme = scheme or NUMERICS["scheme"]
        self.props = md_properties(self.params)
        self.quiet = quiet
        self._sys = None
        self._tmp = tempfile.TemporaryDirectory(prefix="moordyn_peer_")
        tow0 = np.asarray(tow0, dtype=float)
        tow0_md = pos_to_md(tow0)
        body0_md = tow0_md - np.array([0.0, 0.0, self.params["cable.length"]])
        path = os.path.join(self._tmp.name, "towed.txt")
        with open(path, "w") as fh:
            fh.write(_input_file(self.params, self.segments, self.dt_m, self.ea, self.zeta,
                                 self.scheme, body0_md, tow0_md))
        try:
            with _quiet(quiet):
                self._sys = moordyn.Create(path)
                if self._sys is None:
                    raise RuntimeError("moordyn.Create failed")
                err = moordyn.Init(self._sys, list(tow0_md), [0.0, 0.0, 0.0])
            if err != 0:
                raise RuntimeError(f"moordyn.Init failed with code {err}")
            self._body = moordyn.GetPoint(self._sys, 1)
            self._tow = moordyn.GetPoint(self._sys, 2)
            self._line = moordyn.GetLine(self._sys, 1)
        except BaseException:
            self.close()
            raise
        self.tow_md = tow0_md.copy()
        self.time = 0.0
        self.force_md = np.array(moordyn.GetPointForce(self._tow), dtype=float)

    # -- lifetime
    def close(self):
        if self._sys is not None:
            with _quiet(self.quiet):
                moordyn.Close(self._sys)
            self._sys = None
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):  # last resort; prefer close()/with
        try:
            self.close()
        except Exception:
            pass

    # -- stepping
    def step_md(self, x_md, v_md, dt):
        """One coupling step in MoorDyn coordinates: the tow point moves from x_md at
        constant velocity v_md during [time, time+dt] (``self.time`` is MoorDyn's clock,
        continuous over settling and run).  Returns the line force on the tow point."""
        t = self.time
        try:
            f = moordyn.Step(self._sys, list(map(float, x_md)), list(map(float, v_md)),
                             float(t), float(dt))
        except RuntimeError as exc:  # MoorDyn found NaNs: explicit scheme unstable
            raise MoorDynDiverged(
                f"MoorDyn diverged at t = {t:.4f} s (dtM = {self.dt_m} s too large?): {exc}"
            ) from exc
        self.time = t + dt
        if f is None:
            raise RuntimeError(f"moordyn.Step failed at t = {t}")
        self.tow_md = np.asarray(x_md, dtype=float) + dt * np.asarray(v_md, dtype=float)
        self.force_md = np.asarray(f, dtype=float)
        if not np.all(np.isfinite(self.force_md)):
            raise MoorDynDiverged(f"MoorDyn diverged (dtM = {self.dt_m} s too large?) at t = {t}")
        return self.force_md

    def drive(self, v_md, coupling_dt, probe=None):
        """Coupling steps at constant tow-point velocities ``v_md`` ((n, 3), MoorDyn frame,
        one row per step), starting from the current tow-point position; the loop does
        nothing but ``moordyn.Step`` and the body position (and ``probe()``, when given,
        after each step), so its wall time is MoorDyn's.
        Returns a dict: tow (n + 1, 3), body (n + 1, 3), force (n + 1, 3) (the line's force
        on the tow point), all MoorDyn frame; wall [s] (the loop); probe (n values)."""
        v_md = np.asarray(v_md, dtype=float)
        dt = float(coupling_dt)
        n = len(v_md)
        tow = self.tow_md + np.concatenate([np.zeros((1, 3)), np.cumsum(v_md * dt, axis=0)])
        xs, vs = tow[:-1].tolist(), v_md.tolist()
        step, pos, sys_, body = moordyn.Step, moordyn.GetPointPos, self._sys, self._body
        body_md, force = [pos(body)], [self.force_md.tolist()]
        t = self.time
        probes = []
        start = time.perf_counter()
        try:
            for k in range(n):
                force.append(step(sys_, xs[k], vs[k], t + k * dt, dt))
                body_md.append(pos(body))
                if probe is not None:
                    probes.append(probe())
        except RuntimeError as exc:  # MoorDyn found NaNs: explicit scheme unstable
            raise MoorDynDiverged(f"MoorDyn diverged at t = {t + (len(force) - 1) * dt:.4f} s "
                                  f"(dtM = {self.dt_m} s too large?): {exc}") from exc
        wall = time.perf_counter() - start
        force = np.array(force, dtype=float)
        if not np.all(np.isfinite(force)):
            raise MoorDynDiverged(f"MoorDyn diverged (dtM = {self.dt_m} s too large?)")
        self.time = t + n * dt
        self.tow_md = tow[-1].copy()
        self.force_md = force[-1].copy()
        return {"tow": tow, "body": np.array(body_md, dtype=float), "force": force, "wall": wall,
                "probe": probes}

    def node_tension_min(self):
        """The smallest tension over the line's nodes [N] (``moordyn.GetLineNodeTen``)."""
        ten = moordyn.GetLineNodeTen
        return min(float(np.linalg.norm(ten(self._line, i))) for i in range(self.segments + 1))

    # -- snapshots and the internal step
    def snapshot(self):
        """The whole state (MoorDyn's ``Serialize`` plus the clock and the tow point)."""
        return (moordyn.Serialize(self._sys), self.time, self.tow_md.copy(), self.force_md.copy())

    def restore(self, snap):
        """Return to a state taken by :meth:`snapshot` (of this system or one with the same
        input file up to dtM)."""
        blob, self.time, tow, force = snap
        moordyn.Deserialize(self._sys, blob)
        self.tow_md, self.force_md = tow.copy(), force.copy()

    def set_dt_m(self, dt_m):
        """Change MoorDyn's internal step dtM (``moordyn.SetDt``)."""
        moordyn.SetDt(self._sys, float(dt_m))
        self.dt_m = float(dt_m)

    # -- getters (our frame)
    def body_md(self):
        return np.array(moordyn.GetPointPos(self._body), dtype=float)

    def body_pos(self):
        return pos_from_md(self.body_md())

    def body_vel(self):
        return from_md(np.array(moordyn.GetPointVel(self._body), dtype=float))

    def tow_pos(self):
        return pos_from_md(self.tow_md)

    def nodes(self):
        """Node positions (segments+1, 3), node 0 at the body, our frame."""
        q = [moordyn.GetLineNodePos(self._line, i) for i in range(self.segments + 1)]
        return pos_from_md(np.array(q, dtype=float))

    def top_force(self):
        """Force of the line on the tow point, our frame [N]."""
        return from_md(self.force_md)

    def body_force(self):
        """Force of the line on the body (net force of line end node 0), our frame [N]."""
        return from_md(np.array(moordyn.GetLineNodeForce(self._line, 0), dtype=float))

    def stretch(self):
        """Relative stretch of the line (stretched length / L − 1)."""
        x = self.nodes()
        return float(np.sum(np.linalg.norm(np.diff(x, axis=0), axis=1)) / self.params["cable.length"] - 1.0)

    def summary(self):
        """Top tension/angle, body depth/layback and body tension of the current state."""
        f = self.top_force()
        tow, body = self.tow_pos(), self.body_pos()
        d = tow - body
        x = self.nodes()
        seg = x[-1] - x[-2]
        return {
            "top_tension": float(np.linalg.norm(f)),
            "top_angle": float(math.atan2(-f[1], math.hypot(f[0], f[2]))),
            "top_angle_segment": float(math.atan2(seg[1], math.hypot(seg[0], seg[2]))),
            "body_depth": float(d[1]),
            "layback": float(math.hypot(d[0], d[2])),
            "body_tension": float(np.linalg.norm(self.body_force())),
            "stretch": self.stretch(),
        }


def _ramp(t, t_ramp):
    return 1.0 - math.exp(-(t / t_ramp) ** 2) if t_ramp > 0 else 1.0


def settle(model, velocity, coupling_dt=0.01, t_ramp=5.0, t_min=30.0, t_max=300.0,
           check_every=2.0, tol_pos=1e-4, tol_ten=1e-5):
    """Accelerate the tow point of ``model`` from rest to the constant our-frame
    ``velocity`` (ramp 1 − exp(−(t/t_ramp)²)) and keep towing until settled: two checks
    ``check_every`` s apart differ by less than ``tol_pos`` m in the body position relative
    to the tow point and by less than ``tol_ten`` (relative) in the top tension, after at
    least ``t_min`` s.  Returns the simulated time spent and whether it converged."""
    v_md = to_md(velocity)
    t = 0.0
    n_check = max(1, int(round(check_every / coupling_dt)))
    k = 0
    last = None
    converged = False
    while t < t_max - 1e-9:
        r0, r1 = _ramp(t, t_ramp), _ramp(t + coupling_dt, t_ramp)
        rm = _ramp(t + 0.5 * coupling_dt, t_ramp)
        vbar = v_md * (r0 + 4.0 * rm + r1) / 6.0  # exact-ish mean velocity over the step
        model.step_md(model.tow_md, vbar, coupling_dt)
        t += coupling_dt
        k += 1
        if k % n_check == 0:
            rel = model.body_md() - model.tow_md
            ten = float(np.linalg.norm(model.force_md))
            if last is not None and t >= t_min:
                if (np.max(np.abs(rel - last[0])) < tol_pos
                        and abs(ten - last[1]) < tol_ten * ten):
                    converged = True
                    break
            last = (rel, ten)
    return t, converged


def steady(params=None, speed=TOW_SPEED, segments=None, dt=None, **kw):
    """Steady towing state at ``speed`` along +X (no current) from MoorDyn.

    Static IC (hanging at rest) by ``moordyn.Init``, then a time run with the tow point
    accelerated smoothly to ``speed`` and held until settled (see :func:`settle`).
    ``dt`` is MoorDyn's internal step dtM (default NUMERICS['dt_m']); ``segments`` defaults
    to params['cable.segments'] (80).  Extra keywords go to :class:`PeerModel` (ea, zeta,
    scheme) or :func:`settle` (coupling_dt, t_max, ...).
    Returns top_tension [N], top_angle [rad] (from the force on the tow point),
    top_angle_segment [rad] (direction of the top segment), body_depth [m], layback [m],
    body_tension [N], stretch [-], settle_time [s], converged, dt_m [s], wall_time [s],
    nodes (segments+1, 3), top_force (3,), tow (3,), body (3,) (our frame, MoorDyn's
    horizontal origin: the tow point has moved ~1 km during settling)."""
    model_kw = {k: kw.pop(k) for k in ("ea", "zeta", "scheme") if k in kw}
    t0 = time.perf_counter()
    with PeerModel(params, segments=segments, dt_m=dt, **model_kw) as m:
        t_set, ok = settle(m, np.array([speed, 0.0, 0.0]), **kw)
        out = m.summary()
        out.update(settle_time=t_set, converged=ok, dt_m=m.dt_m, nodes=m.nodes(),
                   top_force=m.top_force(), tow=m.tow_pos(), body=m.body_pos())
    out["wall_time"] = time.perf_counter() - t0
    return out


def run(velocity_fn, duration, coupling_dt=0.01, dt_m=None, params=None, segments=None,
        settle_kw=None, **model_kw):
    """Time run with a prescribed our-frame tow-point velocity ``velocity_fn(t)`` (3,).

    The system is first brought to the steady towing state at the horizontal part of
    velocity_fn(0) (as in :func:`steady`; a vertical velocity at t = 0 would drive the tow
    point out of the water during settling, so it is not used there), then t = 0 starts
    with the tow point at our origin.  At every coupling
    step [t, t+dt] the tow point is passed to ``moordyn.Step`` as its position at t and the
    Simpson mean velocity over the step (so it reaches the Simpson-integrated position at
    t+dt exactly); MoorDyn sub-steps internally with dtM = ``dt_m``.
    Returns a dict of arrays: t (n,), tow (n, 3), body (n, 3), top_tension (n,),
    top_force (n, 3), plus wall_time [s] (MoorDyn stepping of the run only),
    settle_wall_time, settle_time, settled, dt_m."""
    coupling_dt = float(coupling_dt)
    n = int(round(duration / coupling_dt))
    v0 = np.asarray(velocity_fn(0.0), dtype=float)
    tw0 = time.perf_counter()
    with PeerModel(params, segments=segments, dt_m=dt_m, **model_kw) as m:
        t_set, ok = settle(m, v0 * np.array([1.0, 0.0, 1.0]), coupling_dt=coupling_dt,
                           **(settle_kw or {}))
        settle_wall = time.perf_counter() - tw0
        # shift so that the tow point is at our origin at t = 0 (horizontal only: the
        # vertical position of the tow point is kept at its start value, Y = 0)
        shift_md = m.tow_md.copy()
        shift_md[2] = 0.0
        t_arr = np.arange(n + 1) * coupling_dt
        v = to_md(np.array([velocity_fn(t) for t in np.arange(2 * n + 1) * (0.5 * coupling_dt)]))
        vbar = (v[0:-1:2] + 4.0 * v[1::2] + v[2::2]) / 6.0  # Simpson mean over each step
        d = m.drive(vbar, coupling_dt)
        tow = pos_from_md(d["tow"] - shift_md)
        body = pos_from_md(d["body"] - shift_md)
        ften = from_md(d["force"])
        wall = d["wall"]
        dtm = m.dt_m
    return {"t": t_arr, "tow": tow, "body": body, "top_force": ften,
            "top_tension": np.linalg.norm(ften, axis=1), "wall_time": wall,
            "settle_wall_time": settle_wall, "settle_time": t_set, "settled": ok,
            "dt_m": dtm}


# --------------------------------------------------------------------------- analysis
#: The paper's dynamic experiment: tow-point oscillation amplitudes (X, Y) [m], period [s].
PAPER_AMPLITUDE = (0.762, 3.048)
PAPER_PERIOD = 8.0


def paper_velocity(speed=TOW_SPEED, period=PAPER_PERIOD, amplitude=PAPER_AMPLITUDE,
                   t_ramp=8.0):
    """velocity_fn of the paper's dynamic experiment:
    (C + a_x ω cos ωt r(t), a_y ω cos ωt r(t), 0), r(t) = 1 − exp(−(t/t_ramp)²)."""
    w = 2.0 * math.pi / period

    def fn(t):
        c = w * math.cos(w * t) * _ramp(t, t_ramp)
        return np.array([speed + amplitude[0] * c, amplitude[1] * c, 0.0])

    return fn


def fit_transfer(t, pos, period, t_from):
    """Least-squares fit pos_k(t) = c0 + c1 t + a_k cos ωt + b_k sin ωt over t >= t_from
    per component; returns (semi-major axis of the ellipse traced by the periodic part,
    complex amplitudes A_k = a_k − i b_k)."""
    w = 2.0 * math.pi / period
    sel = t >= t_from - 1e-9
    tt = t[sel]
    basis = np.column_stack([np.ones_like(tt), tt, np.cos(w * tt), np.sin(w * tt)])
    coef, *_ = np.linalg.lstsq(basis, pos[sel], rcond=None)
    amp = coef[2] - 1j * coef[3]
    semi_major = math.sqrt(0.5 * (np.sum(np.abs(amp) ** 2) + abs(np.sum(amp * amp))))
    return semi_major, amp


def paper_transfer(dt_m=None, duration=60.0, coupling_dt=0.01, params=None, segments=None,
                   periods=3, **kw):
    """Run the paper's dynamic experiment and return the transfer function
    |body| / |tow| (resultant semi-major amplitudes over the last ``periods`` periods),
    the amplitudes, and the wall time of the run."""
    r = run(paper_velocity(), duration, coupling_dt=coupling_dt, dt_m=dt_m, params=params,
            segments=segments, **kw)
    t_from = duration - periods * PAPER_PERIOD
    a_body, _ = fit_transfer(r["t"], r["body"], PAPER_PERIOD, t_from)
    a_tow, _ = fit_transfer(r["t"], r["tow"], PAPER_PERIOD, t_from)
    nominal = math.hypot(*PAPER_AMPLITUDE)
    return {"transfer": a_body / nominal, "body_amplitude": a_body, "tow_amplitude": a_tow,
            "tow_amplitude_nominal": nominal, "wall_time": r["wall_time"],
            "settle_wall_time": r["settle_wall_time"], "dt_m": r["dt_m"], "run": r}


if __name__ == "__main__":  # quick report
    s = steady()
    print({k: (round(v, 6) if isinstance(v, float) else v) for k, v in s.items()})
    print("top angle [deg]", math.degrees(s["top_angle"]))
    p = paper_transfer()
    print("transfer", p["transfer"], "body amp", p["body_amplitude"], "tow amp",
          p["tow_amplitude"], "wall", p["wall_time"])
