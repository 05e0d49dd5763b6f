"""Impulsive starts compared with MoorDyn (issue 13, "A false slack that the new scheme must
not have").

The paper's motion (tow point 2.5 ft in X and 10 ft in Y, period 8 s) is switched on at
t = 0 without build-up: the velocity samples are v_0 = (C, 0, 0) (the steady tow both codes
start from) and v_k = (C + a_x ω cos ωt_k, a_y ω cos ωt_k, 0) for k ≥ 1, so the tow-point
velocity jumps by ≈ (0.6, 2.4) m/s within the first step (the FMU ramps linearly over each
step; MoorDyn's tow point follows the same ramp in 2-ms calls). The line answers with a
tension spike (65–112 kN at the 4082-kg body for a 0.1-s start at 20–10 kn), not with a
slack line: MoorDyn (EA 1e8 N) keeps every node's tension far above zero (checked here).
TowedSystem must run through, and after the transient its response must match MoorDyn's.

What is compared, over the last two periods of a 40-s run (5 periods): the first harmonic
(amplitude) and the mean of the tension at the tow point and at the body, and the first
harmonic of the body's heave, each fitted as c0 + c1·t + a·cos ωt + b·sin ωt
(moordyn_peer.fit_transfer's model). The tolerance comes from the same comparison with the
motion built up over the first period (moordyn_peer.paper_velocity), which the two codes
agree on as well as their models allow (TowedSystem 40 segments, MoorDyn 20 segments at
dtM = 1 ms): the measured differences are in ``BUILD_UP_AGREEMENT`` below. An impulsive
start must agree with MoorDyn to within the same case's built-up difference plus
``START_MARGIN`` (the share of the start's transient still left after three periods,
measured on each code alone as the difference between its impulsive and built-up runs),
and must itself be within START_MARGIN of its own built-up run.

The cases: a heavy body (the peer case's 4082 kg, W_B = 35 590 N) and a light one (1000 kg,
W_B = 8000 N: the tow point's largest downward acceleration a_y ω² = 1.9 m/s² stays far
below W_B / M_B = 8 m/s², so nothing here is a real slack), at 10, 15 and 20 kn. The start
within a 0.1-s first step (``STARTS_WITHIN_A_TENTH``) and, the false slack of issue 13,
within a 0.01-s first step on MoorDyn's peer case at 15 and 20 kn
(``STARTS_OF_THE_FALSE_SLACK_ISSUE``: the jump of ≈ 2.4 m/s in 0.01 s). A scheme whose
tension iteration has an odd-even mode (the trapezoid core that issue 13 replaces) refuses
those in its second step as "slack cable", with the tension at the body far below zero.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("moordyn")

import fmu_driver  # noqa: E402
import moordyn_peer as peer  # noqa: E402

KNOT = 0.514444
PERIOD = peer.PAPER_PERIOD
DURATION = 40.0
WINDOW = 2 * PERIOD
OURS_SEGMENTS = 40
MD_SEGMENTS = 20
MD_DT = 1e-3
MD_SUB_STEP = 2e-3

BODIES = {
    "heavy": {},
    "light": {"body.mass": 1000.0, "body.weightInWater": 8000.0},
}
CASES = [(body, knots) for body in BODIES for knots in (10, 15, 20)]

#: Bounds on the relative difference TowedSystem − MoorDyn with the motion built up, any case
#: and start step here (test_build_up_agreement). Measured on 28b609e, worst over the six
#: 0.1-s cases / the two 0.01-s ones: tow-point tension amplitude 1.56 % (light body, 10 kn)
#: / 0.07 %, its mean 0.19 % / 0.08 %, body tension amplitude 0.92 % / 0.58 %, its mean
#: 0.03 % / 0.004 %, heave amplitude 0.60 % / 0.19 %: the two models' differences (MoorDyn's
#: lumped masses, elasticity and half segments lumped into the end nodes; 40 against 20
#: segments). The bounds are those rounded up (by 1.3-3x).
BUILD_UP_AGREEMENT = {"top_amplitude": 0.02, "top_mean": 0.003, "body_amplitude": 0.015,
                      "body_mean": 0.001, "heave_amplitude": 0.01}
#: What an impulsive start may add to a case's built-up difference: the start's transient
#: left in the window, measured on each code alone as |impulsive / built-up − 1|: at most
#: 5e-4 (heave, light body) for either code, 1e-4 for the heavy body; twice the worst.
START_MARGIN = 1e-3
#: MoorDyn's smallest node tension during the first second of an impulsive start must stay
#: above this [N] for a case to be here: the start is then not a slack line. Measured:
#: 0.1-s starts 8.7 / 33.9 / 36.2 kN (heavy body, 10 / 15 / 20 kn), 2.6 / 6.3 / 6.0 kN
#: (light); 0.01-s starts 33.8 / 36.0 kN (heavy, 15 / 20 kn). Left out: the 0.01-s starts of
#: the heavy body at 10 kn (9 N) and of the light body (1-4 N): MoorDyn's elastic line goes
#: slack there (a snap load, outside an inextensible model), so a refusal could not be called
#: false.
MOORDYN_MIN_TENSION = 1000.0

#: Impulsive starts within a 0.1-s first step.
STARTS_WITHIN_A_TENTH = [(body, knots, 0.1) for body, knots in CASES]
#: Impulsive starts within the issue's 0.01-s first step, on MoorDyn's peer case (the heavy
#: body) at 15 and 20 kn: the false slack of issue 13.
STARTS_OF_THE_FALSE_SLACK_ISSUE = [("heavy", 15, 0.01), ("heavy", 20, 0.01)]


def velocity_samples(knots, dt, build_up):
    """v(k dt), our frame, (n + 1, 3): the paper motion, built up or switched on at t = 0."""
    speed = knots * KNOT
    t = np.arange(int(round(DURATION / dt)) + 1) * dt
    w = 2.0 * math.pi / PERIOD
    ramp = 1.0 - np.exp(-(t / PERIOD) ** 2) if build_up else np.ones_like(t)
    c = w * np.cos(w * t) * ramp
    v = np.column_stack([speed + peer.PAPER_AMPLITUDE[0] * c, peer.PAPER_AMPLITUDE[1] * c, np.zeros_like(t)])
    v[0] = (speed, 0.0, 0.0)
    return v


def response(t, top, body_tension, heave):
    """Amplitudes and means over the last WINDOW (see the module doc)."""
    t = np.asarray(t)
    t_from = t[-1] - WINDOW
    t_mid = t[-1] - 0.5 * WINDOW
    w = 2.0 * math.pi / PERIOD
    sel = t >= t_from - 1e-9
    basis = np.column_stack([np.ones(sel.sum()), t[sel], np.cos(w * t[sel]), np.sin(w * t[sel])])
    coef, *_ = np.linalg.lstsq(basis, np.column_stack([top, body_tension, heave])[sel], rcond=None)
    amp = np.hypot(coef[2], coef[3])
    mean = coef[0] + coef[1] * t_mid
    return {"top_amplitude": amp[0], "top_mean": mean[0], "body_amplitude": amp[1],
            "body_mean": mean[1], "heave_amplitude": amp[2]}


@pytest.fixture(scope="module")
def fmu(towed_fmu):
    return fmu_driver.Fmu(towed_fmu)


def ours(fmu, body, knots, dt, build_up):
    """TowedSystem's run: (response or None, FMU result)."""
    params = dict(BODIES[body], **{"cable.segments": OURS_SEGMENTS})
    r = fmu.run(velocity_samples(knots, dt, build_up), dt, params)
    if r["error"] is not None:
        return None, r
    return response(r["t"], r["towPoint.tension"], r["body.tension"], r["body.position.y"]), r


class MoorDynCases:
    """MoorDyn settled once per (body, speed), every run from that snapshot."""

    def __init__(self):
        self.models = {}

    def model(self, body, knots):
        key = (body, knots)
        if key not in self.models:
            params = dict(BODIES[body])
            m = peer.PeerModel(params, segments=MD_SEGMENTS, dt_m=MD_DT)
            peer.settle(m, np.array([knots * KNOT, 0.0, 0.0]), coupling_dt=0.1,
                        t_min=20.0, tol_pos=1e-3, tol_ten=1e-4)
            self.models[key] = (m, m.snapshot())
        m, snap = self.models[key]
        m.restore(snap)
        return m

    def run(self, body, knots, dt, build_up):
        """MoorDyn's response and the smallest node tension over the first second [N].

        MoorDyn's coupled point moves at a constant velocity within each call, so each
        coupling step is cut into calls of MD_SUB_STEP following the FMU's linear ramp (the
        mean of the ramp over each): held over a whole step, the velocity would jump by
        the tow point's acceleration × step at every step (0.19 m/s for the paper motion at
        0.1 s), and each jump sends an axial wave of sqrt(EA μ)·Δv (4 kN) down MoorDyn's
        elastic line, which would be compared as if it were the response."""
        m = self.model(body, knots)
        v = peer.to_md(velocity_samples(knots, dt, build_up))
        sub = max(1, int(round(dt / MD_SUB_STEP)))
        frac = (np.arange(sub) + 0.5) / sub
        v_sub = (v[:-1, None, :] + (v[1:] - v[:-1])[:, None, :] * frac[None, :, None]).reshape(-1, 3)
        k1 = int(round(1.0 / dt)) * sub
        first = m.drive(v_sub[:k1], dt / sub, probe=m.node_tension_min)
        rest = m.drive(v_sub[k1:], dt / sub, probe=lambda: np.linalg.norm(m.body_force()))
        top = np.linalg.norm(np.concatenate([first["force"], rest["force"][1:]])[::sub], axis=1)
        heave = np.concatenate([first["body"], rest["body"][1:]])[::sub, 2]
        body_ten = np.concatenate([np.full(k1 + 1, np.nan), rest["probe"]])[::sub]
        t = np.arange(len(top)) * dt
        return response(t, top, body_ten, heave), min(first["probe"])

    def close(self):
        for m, _ in self.models.values():
            m.close()


@pytest.fixture(scope="module")
def moordyn_cases():
    c = MoorDynCases()
    yield c
    c.close()


def relative(a, b):
    """Relative differences a vs b, key by key."""
    return {k: abs(a[k] / b[k] - 1.0) for k in a}


@pytest.fixture(scope="module")
def runs(fmu, moordyn_cases):
    """run(code, body, knots, dt, build_up) -> cached result (each run once per module)."""
    cache = {}

    def run(code, body, knots, dt, build_up):
        key = (code, body, knots, dt, build_up)
        if key not in cache:
            if code == "ours":
                cache[key] = ours(fmu, body, knots, dt, build_up)
            else:
                cache[key] = moordyn_cases.run(body, knots, dt, build_up)
        return cache[key]

    return run


def _id(case):
    body, knots, dt = case
    return f"{body}-{knots}kn-{dt}s"


BUILD_UP_CASES = sorted({(b, k, dt) for b, k, dt in STARTS_WITHIN_A_TENTH + STARTS_OF_THE_FALSE_SLACK_ISSUE})


@pytest.mark.parametrize("case", BUILD_UP_CASES, ids=_id)
def test_build_up_agreement(runs, case):
    """With the motion built up, TowedSystem and MoorDyn agree within BUILD_UP_AGREEMENT:
    the yardstick of the impulsive-start comparison."""
    ref, _ = runs("moordyn", *case, True)
    got, r = runs("ours", *case, True)
    assert got is not None, r["error"]
    diff = relative(got, ref)
    print(case, {k: f"{v:.2e}" for k, v in diff.items()})
    for k, bound in BUILD_UP_AGREEMENT.items():
        assert diff[k] < bound, (k, got[k], ref[k])


def check_impulsive_start(runs, case):
    ref, md_min = runs("moordyn", *case, False)
    ref_bu, _ = runs("moordyn", *case, True)
    got_bu, _ = runs("ours", *case, True)
    got, r = runs("ours", *case, False)
    # not a slack line: MoorDyn's elastic line keeps its tension through the start
    assert md_min > MOORDYN_MIN_TENSION, md_min
    # TowedSystem runs through the start
    assert got is not None, r["error"]
    # after the transient: the built-up response, on each code alone and against MoorDyn
    own = relative(got, got_bu)
    diff, diff_bu = relative(got, ref), relative(got_bu, ref_bu)
    print(case, "MoorDyn's smallest node tension", round(md_min), "N;", {k: f"{v:.2e}" for k, v in diff.items()})
    for k in BUILD_UP_AGREEMENT:
        assert own[k] < START_MARGIN, (k, got[k], got_bu[k])
        assert diff[k] < diff_bu[k] + START_MARGIN, (k, got[k], ref[k], diff_bu[k])
        assert diff[k] < BUILD_UP_AGREEMENT[k] + START_MARGIN, (k, got[k], ref[k])


@pytest.mark.parametrize("case", STARTS_WITHIN_A_TENTH, ids=_id)
def test_impulsive_start_matches_moordyn(runs, case):
    """The paper motion switched on within a 0.1-s first step: runs through and, after the
    transient, responds as MoorDyn does."""
    check_impulsive_start(runs, case)

@pytest.mark.parametrize("case", STARTS_OF_THE_FALSE_SLACK_ISSUE, ids=_id)
def test_impulsive_start_of_the_false_slack_issue_runs_through_and_matches_moordyn(runs, case):
    """The paper motion switched on within the issue's 0.01-s first step (MoorDyn's peer
    case at 15 and 20 kn, where MoorDyn's smallest node tension stays at 34 and 36 kN): runs
    through and, after the transient, responds as MoorDyn does."""
    check_impulsive_start(runs, case)
