"""The paper's heave (2.5 ft in X, 10 ft in Y) at a 1.5-s period (53.5 m/s² of tow-point
acceleration, 6x the body's free sinking) against MoorDyn: the line's top nearly goes slack.

The validation report's limits case (default body, 20 kn, 80 segments, 0.05-s communication
steps, the input linear within each step; the ramp r = 1 − exp(−(t/T)²) of
scripts/validation.py's ``motion``). Once a period, 0.3 s after its start, the tow point's
downward acceleration peaks and the top tension falls from 170 kN to a few hundred newtons.

* TowedSystem: every substep's constraint force τ stays above ``solver.minTension`` (the run
  completes); τ's smallest value is positive and grid-converged (measured with the core:
  307 / 319 / 330 N at the end of a step, 186 / 229 / 250 N over the substeps, 40 / 80 / 160
  segments; the FMU does not output τ). The output tension
  T^{n+1} (BDF2, an output only) undershoots on the one step where the falling tension levels
  off: −213 N at t = 3.30 s (80 segments; −158 N at t = 4.80 s with 40; +350 N with 160),
  positive at the next step (356 N). With 0.01-s steps (the same motion with smaller input
  kinks) the output stays positive: 6.9 / 89 / 46 N (40 / 80 / 160 segments).
* MoorDyn (EA 1e8 N, lumped masses, the same piecewise-linear input in 2-ms calls): the top
  of its line is compressed (EA·strain ≤ 0 in the top segments) for 0.33 / 0.32 / 0.25 /
  0.17 s at the first dip with 20 / 40 / 80 / 160 segments (measured), by a slack length
  Σ max(0, −strain)·δh of at most 33 / 11.6 / 4.7 / 2.2 cm: it shrinks faster than δh, a
  lumped-mass artefact as in test_whip.py, not a slack of the continuum line, which agrees
  with τ's positive limit. Both codes' top tension falls below 1 kN at t = 3.30 s and stays
  below 2 kN until 3.6-3.7 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("moordyn")

import fmu_driver  # noqa: E402
import moordyn_peer as peer  # noqa: E402

PERIOD = 1.5
AMPLITUDE = (0.762, 3.048, 0.0)  # 2.5 ft along X, 10 ft along Y, in phase
DT = 0.05
T_END = 3.8  # the first dip (t = 3.3 s) and its recovery
DIP = (3.0, 3.8)
MD_SUB_STEP = 2e-3
MD_SEGMENTS = {40: 4e-4, 80: 2e-4}  # segments: dtM (scaled with δh, moordyn_peer.NUMERICS)
#: TowedSystem's output tension may undershoot on isolated communication points only, by less
#: than this [N] (measured −213 N, 80 segments; −158 N with 40).
UNDERSHOOT = 600.0
#: Both codes' top tension: below LOW [N] from the same communication point, back above HIGH
#: within RECOVERY [s] of each other (measured: below 1 kN from 3.30 s in both; above 2 kN from
#: 3.65 s (ours) and 3.70 s (MoorDyn, 40 and 80 segments)).
LOW, HIGH, RECOVERY = 1000.0, 2000.0, 0.1


def velocity(dt):
    """The tow point's velocity at t_k = k dt, our frame (validation.py's ``motion``)."""
    w = 2.0 * math.pi / PERIOD
    t = np.arange(int(round(T_END / dt)) + 1) * dt
    c = w * np.cos(w * t) * (1.0 - np.exp(-((t / PERIOD) ** 2)))
    v = np.outer(c, AMPLITUDE)
    v[:, 0] += peer.TOW_SPEED
    return v


def moordyn_run(segments):
    """MoorDyn from its steady tow along the same input: top tension and slack length per 2 ms."""
    with peer.PeerModel({}, segments=segments, dt_m=MD_SEGMENTS[segments]) as m:
        peer.settle(m, np.array([peer.TOW_SPEED, 0.0, 0.0]), coupling_dt=0.1, t_min=20.0,
                    tol_pos=1e-3, tol_ten=1e-4)
        sub = int(round(DT / MD_SUB_STEP))
        v = peer.to_md(velocity(DT))
        frac = (np.arange(sub) + 0.5) / sub
        v_sub = (v[:-1, None, :] + (v[1:] - v[:-1])[:, None, :] * frac[None, :, None]).reshape(-1, 3)
        seg = m.params["cable.length"] / segments

        def slack_length():
            q = np.array([peer.moordyn.GetLineNodePos(m._line, i) for i in range(segments + 1)])
            return float(np.clip(seg - np.linalg.norm(np.diff(q, axis=0), axis=1), 0.0, None).sum())

        r = m.drive(v_sub, MD_SUB_STEP, probe=slack_length)
    t = np.arange(1, len(r["force"])) * MD_SUB_STEP
    return {"t": t, "T": np.linalg.norm(peer.from_md(r["force"][1:]), axis=1), "slack": np.array(r["probe"])}


def first(t, mask):
    return float(t[np.argmax(mask)]) if mask.any() else math.inf


def test_heave_at_the_edge_of_slack(towed_fmu):
    fmu = fmu_driver.Fmu(towed_fmu)
    got = fmu.run(velocity(DT), DT, outputs=("towPoint.tension", "body.tension"))
    assert got["error"] is None, got["error"]  # tau >= solver.minTension on every substep
    t, top = got["t"], got["towPoint.tension"]
    neg = np.flatnonzero(np.minimum(top, got["body.tension"]) < 0.0)
    print(f"ours: output tension < 0 at t = {t[neg]} s, smallest {top.min():.0f} N")
    assert top.min() > -UNDERSHOOT
    assert len(neg) <= 1 and (len(neg) == 0 or top[neg[0] + 1] > 0.0)  # one isolated step
    fine = fmu.run(velocity(0.01), 0.01, outputs=("towPoint.tension", "body.tension"))
    assert fine["error"] is None, fine["error"]
    print(f"ours, 0.01-s steps: smallest output tension {fine['towPoint.tension'].min():.1f} N")
    assert fine["towPoint.tension"].min() > 0.0

    dip = (t >= DIP[0]) & (t <= DIP[1])
    ours_low = first(t[dip], top[dip] < LOW)
    ours_high = first(t[dip & (t > ours_low)], top[dip & (t > ours_low)] > HIGH)
    md = {n: moordyn_run(n) for n in MD_SEGMENTS}
    slack = {}
    for n, r in md.items():
        w = (r["t"] >= DIP[0]) & (r["t"] <= DIP[1])
        # MoorDyn's top tension at our communication points
        k = np.searchsorted(r["t"], t[dip] - 1e-9)
        tm = r["T"][k]
        md_low = first(t[dip], tm < LOW)
        md_high = first(t[dip][t[dip] > md_low], tm[t[dip] > md_low] > HIGH)
        slack[n] = (r["slack"][w].max(), MD_SUB_STEP * (r["slack"][w] > 0.0).sum())
        print(f"MoorDyn {n} segments: slack length {100 * slack[n][0]:.2f} cm over {slack[n][1]:.3f} s; "
              f"top < {LOW:.0f} N from {md_low:.2f} s, > {HIGH:.0f} N from {md_high:.2f} s "
              f"(ours {ours_low:.2f}, {ours_high:.2f} s)")
        assert abs(md_low - ours_low) < DT / 2
        assert abs(md_high - ours_high) < RECOVERY
    # MoorDyn's slack: more than halved with twice the segments (measured 11.6 -> 4.7 cm), and
    # shorter (any segment shorter than δh over [3.0, 3.8] s: measured 0.38 -> 0.25 s)
    assert 0.0 < slack[80][0] < 0.5 * slack[40][0]
    assert slack[80][1] <= slack[40][1]
