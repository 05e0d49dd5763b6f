"""Per-run statistics and the extreme-value estimate of the most probable maximum (MPM).

Per run (after the build-up, of the signals sampled at the communication step):
tension at the tow point max/mean/std/min and its mean up-crossing period; body
depth below the tow point's mean level (-body.position.y) mean/std/min (the
depth's std is also that of the body's vertical displacement); body vertical
velocity (body.velocity.y) std and largest magnitude; mean layback (body.layback).

Per condition (speed, sea state, heading), the MPM of the top tension over an
exposure E (default 3 h) from the per-run maxima, two ways:

* Gumbel (the estimate reported as mpm_N, with a confidence interval): the maximum
  X of one run of record length T (duration - build-up) is taken as Gumbel(mu, beta)
  distributed (the asymptotic law of maxima of many weakly dependent peaks with an
  exponential-type tail, as Rayleigh peaks of a Gaussian process have), fitted by
  maximum likelihood (scipy.stats.gumbel_r.fit). The maximum over E is the maximum of
  n = E / T independent such records, Gumbel(mu + beta ln n, beta), whose mode is
  MPM = mu + beta ln n. The interval is a parametric bootstrap: samples of the same
  size from the fitted law, refitted, their MPM's percentiles (deterministic seed).
  Assumptions: runs are independent realisations of a stationary sea state, T is long
  against the tension's up-crossing period, the build-up transient is over; with few
  runs (5 seeds) the interval is wide and says so.
* Rayleigh (mpm_rayleigh_N, a cross-check): the tension as a narrow-banded Gaussian
  process, mean m and std s, with N = E / T_z up-crossings in the exposure; its peaks
  above the mean are Rayleigh(s) and the mode of the largest of N is `rayleigh_mpm`
  (about m + s sqrt(2 ln N)). Snap-like, non-Gaussian tensions make it unconservative.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np

RUN_COLUMNS = [
    "tension_max_N",
    "tension_mean_N",
    "tension_std_N",
    "tension_min_N",
    "tension_tz_s",
    "body_depth_mean_m",
    "body_depth_std_m",
    "body_depth_min_m",
    "body_vy_std_mps",
    "body_vy_max_mps",
    "layback_mean_m",
]


def upcrossing_period(x, dt):
    """Mean up-crossing period of x about its mean [s] (record length / up-crossings; inf if none)."""
    y = x - x.mean()
    n = int(np.count_nonzero((y[:-1] < 0.0) & (y[1:] >= 0.0)))
    return (len(x) - 1) * dt / n if n else math.inf


def run_statistics(tension, body_y, body_vy, layback, dt) -> dict:
    depth = -body_y
    return {
        "tension_max_N": float(tension.max()),
        "tension_mean_N": float(tension.mean()),
        "tension_std_N": float(tension.std()),
        "tension_min_N": float(tension.min()),
        "tension_tz_s": float(upcrossing_period(tension, dt)),
        "body_depth_mean_m": float(depth.mean()),
        "body_depth_std_m": float(depth.std()),
        "body_depth_min_m": float(depth.min()),
        "body_vy_std_mps": float(body_vy.std()),
        "body_vy_max_mps": float(np.abs(body_vy).max()),
        "layback_mean_m": float(layback.mean()),
    }


def gumbel_fit(x):
    """(mu, beta) of a Gumbel (maximum) law fitted to x by maximum likelihood."""
    from scipy import stats

    x = np.asarray(x, dtype=np.float64)
    if len(x) < 2 or np.ptp(x) == 0.0:
        return math.nan, math.nan
    mu, beta = stats.gumbel_r.fit(x)
    return float(mu), float(beta)


def gumbel_mpm(mu, beta, n_blocks):
    """Mode of the maximum of n_blocks independent Gumbel(mu, beta) maxima."""
    return mu + beta * math.log(n_blocks)


def gumbel_mpm_interval(x, n_blocks, confidence=0.90, draws=500, seed=0):
    """(mpm, lo, hi): the Gumbel MPM over n_blocks records from the maxima x and its
    parametric-bootstrap interval at the given confidence."""
    from scipy import stats

    mu, beta = gumbel_fit(x)
    if not math.isfinite(mu):
        return math.nan, math.nan, math.nan
    mpm = gumbel_mpm(mu, beta, n_blocks)
    rng = np.random.default_rng(seed)
    sims = stats.gumbel_r.rvs(loc=mu, scale=beta, size=(draws, len(x)), random_state=rng)
    boot = []
    for s in sims:
        m, b = gumbel_fit(s)
        if math.isfinite(m):
            boot.append(gumbel_mpm(m, b, n_blocks))
    a = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(np.array(boot), [a, 1.0 - a])
    return mpm, float(lo), float(hi)


def rayleigh_mpm(sigma, n):
    """Mode of the largest of n independent Rayleigh(sigma) peaks (exact): the root of
    d/dx log(n F^(n-1) f) = 0, in y = x^2 / (2 sigma^2):
    2 y [(n - 1) e^-y / (1 - e^-y) - 1] + 1 = 0; about sigma sqrt(2 ln n) for large n."""
    from scipy.optimize import brentq

    if n <= 1:
        return sigma  # the mode of one Rayleigh peak

    def g(y):
        return 2.0 * y * ((n - 1) * math.exp(-y) / -math.expm1(-y) - 1.0) + 1.0

    y = brentq(g, 1e-9, math.log(n) + 10.0, xtol=1e-14, rtol=1e-14)
    return sigma * math.sqrt(2.0 * y)


CONDITION = ("speed_kn", "hs_m", "tp_s", "gamma", "heading_deg")
AGG_COLUMNS = list(CONDITION) + [
    "runs", "ok", "slack", "failed", "record_s", "exposure_h", "tension_max_mean_N", "gumbel_mu_N",
    "gumbel_beta_N", "mpm_N", "mpm_lo_N", "mpm_hi_N", "confidence", "mpm_rayleigh_N",
]


def aggregate(rows, record_s, exposure_h, confidence):
    """One row per condition (speed, Hs, Tp, gamma, heading), in first-seen order."""
    groups = {}
    for r in rows:
        groups.setdefault(tuple(r[c] for c in CONDITION), []).append(r)
    out = []
    n_blocks = exposure_h * 3600.0 / record_s
    for cond, rs in groups.items():
        ok = [r for r in rs if r["status"] == "ok"]
        maxima = np.array([r["tension_max_N"] for r in ok])
        seed = int.from_bytes(hashlib.sha256(repr(cond).encode()).digest()[:8], "little")
        mpm, lo, hi = gumbel_mpm_interval(maxima, n_blocks, confidence, seed=seed)
        mu, beta = gumbel_fit(maxima)
        if ok:
            mean = float(np.mean([r["tension_mean_N"] for r in ok]))
            std = float(np.sqrt(np.mean([r["tension_std_N"] ** 2 for r in ok])))
            tz = float(np.mean([r["tension_tz_s"] for r in ok]))
            n_up = exposure_h * 3600.0 / tz if math.isfinite(tz) and tz > 0 else math.nan
            ray = mean + rayleigh_mpm(std, n_up) if math.isfinite(n_up) else math.nan
        else:
            ray = math.nan
        row = dict(zip(CONDITION, cond))
        row.update(
            runs=len(rs), ok=len(ok), slack=sum(r["status"] == "slack" for r in rs),
            failed=sum(r["status"] not in ("ok", "slack") for r in rs), record_s=record_s, exposure_h=exposure_h,
            tension_max_mean_N=float(maxima.mean()) if len(ok) else math.nan, gumbel_mu_N=mu, gumbel_beta_N=beta,
            mpm_N=mpm, mpm_lo_N=lo, mpm_hi_N=hi, confidence=confidence, mpm_rayleigh_N=ray,
        )
        out.append(row)
    return out
