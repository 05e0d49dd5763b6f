"""A vertical plunge of the tow point compared with MoorDyn: the top of the line whips round taut.

From the default steady tow (20 kn, 80 segments, the 4082-kg body) the tow point's velocity
ramps linearly to a downward (−Y) plunge of ``speed`` over 1 s (X stays at the tow speed).
Pushing the line's end toward the body (the plunge has a component sin φ ≈ 0.44 along the
line) could slacken an inextensible line; turning the line's top round instead carries
tension. The inextensible model follows the 100-m/s plunge taut: its top tension dips from
41 kN to 4.4 kN in the first 0.02 s (4.10 / 4.39 / 4.46 / 4.45 kN with 40 / 80 / 160 / 320
segments: a positive limit), then grows to 389 kN at t = 1 s with the top angle at −68.8°.

MoorDyn (EA 1e8 N, lumped masses) is driven with the same input (tow point velocity
following the piecewise-linear ramp in 2-ms calls, as in test_impulsive_start.py).

* Where MoorDyn's line stays taut (every segment stretched, by at least ``MOORDYN_TAUT`` in
  EA·strain): the mild 30-m/s plunge, and the 100-m/s plunge whose acceleration is itself
  ramped over the first ``ROUNDED_ONSET`` s, TowedSystem runs through and its top tension
  and angle follow MoorDyn's (``HISTORY_TOLERANCE``).
* The 100-m/s plunge as ramped (acceleration switched on at t = 0): MoorDyn's line is
  compressed in one segment (EA·strain < 0, slack) during the onset only (t = 0.052–0.136 /
  0.052–0.168 / 0.054–0.094 s with 40 / 80 / 160 segments), and less so the finer its
  segments: smallest EA·strain −312 / −167 / −65 / −32 kN with 20 / 40 / 80 / 160 segments
  (measured), i.e. the compression vanishes at first order in δh: a lumped-mass artefact at
  the acceleration step, not a slack of the continuum line (EA 1e9 N does not remove it: the
  elastic line's ringing after an acceleration step does not shrink with EA). From
  ``WHIP_FROM`` on both codes follow the same whip; at t = 1 s TowedSystem's top tension is
  389.3 kN, 1.5 % above MoorDyn's 383.7 kN, the angles −68.8° and −69.1°. TowedSystem must
  run through this plunge taken as one 1-s communication step (the case the fixed-point
  scheme refused as slack).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("moordyn")

import fmu_driver  # noqa: E402
import moordyn_peer as peer  # noqa: E402

RAMP = 1.0
DT = 0.01
MD_SUB_STEP = 2e-3
MD_SEGMENTS = {20: 8e-4, 40: 4e-4}  # segments: dtM (scaled with δh, moordyn_peer.NUMERICS)
ROUNDED_ONSET = 0.4
OUTPUTS = ("towPoint.tension", "towPoint.elevationAngle", "body.tension")
#: MoorDyn's line is taut when every segment's EA·strain [N] stays above this. Measured
#: smallest: 15.6 kN (30 m/s), 10.3 kN (100 m/s, rounded onset); 3.2 kN with the onset
#: rounded over 0.2 s only, which is why the rounded case takes 0.4 s.
MOORDYN_TAUT = 5000.0
#: TowedSystem's top tension must stay above this [N] through the 100-m/s plunge (measured
#: 4.39 kN smallest, 80 segments; 4.45 kN converged in the grid).
OURS_MIN_TENSION = 2000.0
#: The whip is compared from WHIP_FROM [s] on: before it MoorDyn's elastic line rings at its
#: axial period 2L/c = 0.05 s after the acceleration step (±12-18 % of the top tension at
#: 30 m/s at t = 0.05-0.10 s), which the inextensible model does not have.
WHIP_FROM = 0.3
#: Bounds on TowedSystem vs MoorDyn over [WHIP_FROM, 1 s] (0.01-s samples): the two taut
#: cases' worst, measured 5.1 % / 0.77 deg (30 m/s) and 6.1 % / 2.19 deg (100 m/s rounded),
#: times 1.5. (The 100-m/s plunge as ramped, measured: 7.0 % / 3.15 deg, near t = 0.3 s.)
WHIP_TOLERANCE = {"tension": 0.09, "angle_deg": 3.3}
#: ... and at t = 1 s: measured 1.3 % / 0.63 deg and 2.0 % / 0.47 deg (1.5 % / 0.26 deg for
#: the plunge as ramped), rounded up (as the model differences of moordyn_peer's module doc:
#: lumped masses, half segments lumped into the end nodes, 40 against 80 segments).
END_TOLERANCE = {"tension": 0.03, "angle_deg": 1.0}


def velocity(speed, dt, onset=0.0):
    """v(k dt) over the ramp, our frame: the plunge's share of the ramp, linear in t after an
    acceleration ramped over ``onset`` (0: the acceleration steps at t = 0)."""
    t = np.arange(int(round(RAMP / dt)) + 1) * dt
    share = np.where(t < onset, t**2 / (2.0 * onset) if onset > 0 else t, t - onset / 2.0) / RAMP
    v = np.zeros((len(t), 3))
    v[:, 0] = peer.TOW_SPEED
    v[:, 1] = -speed * np.clip(share, 0.0, 1.0)
    return v


@pytest.fixture(scope="module")
def fmu(towed_fmu):
    return fmu_driver.Fmu(towed_fmu)


class MoorDynPlunges:
    """MoorDyn settled in the steady tow once per segment count, every plunge from there."""

    def __init__(self):
        self.models = {}

    def run(self, speed, onset=0.0, segments=40):
        if segments not in self.models:
            m = peer.PeerModel({}, segments=segments, dt_m=MD_SEGMENTS[segments])
            peer.settle(m, np.array([peer.TOW_SPEED, 0.0, 0.0]), coupling_dt=0.1, t_min=20.0,
                        tol_pos=1e-3, tol_ten=1e-4)
            self.models[segments] = (m, m.snapshot())
        m, snap = self.models[segments]
        m.restore(snap)
        sub = int(round(DT / MD_SUB_STEP))
        v = peer.to_md(velocity(speed, DT, onset))
        frac = (np.arange(sub) + 0.5) / sub
        v_sub = (v[:-1, None, :] + (v[1:] - v[:-1])[:, None, :] * frac[None, :, None]).reshape(-1, 3)
        seg = m.params["cable.length"] / segments

        def elastic_tensions():
            q = np.array([peer.moordyn.GetLineNodePos(m._line, i) for i in range(segments + 1)])
            return m.ea * (np.linalg.norm(np.diff(q, axis=0), axis=1) / seg - 1.0)

        r = m.drive(v_sub, MD_SUB_STEP, probe=elastic_tensions)
        f = peer.from_md(r["force"])
        t = np.arange(len(f)) * MD_SUB_STEP
        ea_strain = np.array(r["probe"]).min(axis=1)
        return {"t": t[::sub], "T": np.linalg.norm(f, axis=1)[::sub],
                "phi": np.arctan2(-f[:, 1], np.hypot(f[:, 0], f[:, 2]))[::sub],
                "t_fine": t[1:], "min_ea_strain": ea_strain}

    def close(self):
        for m, _ in self.models.values():
            m.close()


@pytest.fixture(scope="module")
def moordyn_plunges():
    c = MoorDynPlunges()
    yield c
    c.close()


def ours(fmu, speed, onset=0.0, dt=DT):
    r = fmu.run(velocity(speed, dt, onset), dt, outputs=OUTPUTS)
    return r


def check_agreement(got, ref):
    """TowedSystem's top tension and angle against MoorDyn's over the whip (WHIP_FROM to the
    end of the ramp) and at the ramp's end."""
    assert got["error"] is None, got["error"]
    assert np.allclose(got["t"], ref["t"])
    whip = got["t"] >= WHIP_FROM - 1e-9
    rel = np.abs(got["towPoint.tension"] / ref["T"] - 1.0)
    dphi = np.degrees(np.abs(got["towPoint.elevationAngle"] - ref["phi"]))
    print(f"top tension {rel[whip].max():.3f} (t = 1 s: {rel[-1]:.4f}), top angle {dphi[whip].max():.2f} deg "
          f"(t = 1 s: {dphi[-1]:.2f}); T(1) {got['towPoint.tension'][-1]:.0f} N vs {ref['T'][-1]:.0f} N")
    assert rel[whip].max() < WHIP_TOLERANCE["tension"]
    assert dphi[whip].max() < WHIP_TOLERANCE["angle_deg"]
    assert rel[-1] < END_TOLERANCE["tension"]
    assert dphi[-1] < END_TOLERANCE["angle_deg"]


@pytest.mark.parametrize("speed, onset", [(30.0, 0.0), (100.0, ROUNDED_ONSET)],
                         ids=["30-m/s", "100-m/s-rounded"])
def test_taut_plunge_follows_moordyn(fmu, moordyn_plunges, speed, onset):
    """Where MoorDyn's line stays taut throughout, TowedSystem runs through and follows it."""
    ref = moordyn_plunges.run(speed, onset)
    print(f"MoorDyn's smallest EA*strain {ref['min_ea_strain'].min():.0f} N")
    assert ref["min_ea_strain"].min() > MOORDYN_TAUT
    got = ours(fmu, speed, onset)
    check_agreement(got, ref)


def test_plunge_whips_round_taut(fmu, moordyn_plunges):
    """The 100-m/s plunge ramped over one 1-s step: TowedSystem runs through (tau > 0); MoorDyn's
    compressed segment is confined to the onset and shrinks with its segments; the whip after
    it agrees."""
    one = ours(fmu, 100.0, dt=RAMP)
    assert one["error"] is None, one["error"]
    got = ours(fmu, 100.0)
    assert got["error"] is None, got["error"]
    # the one 1-s step and the hundred 0.01-s steps follow the same piecewise-linear input
    assert abs(one["towPoint.tension"][-1] / got["towPoint.tension"][-1] - 1.0) < 1e-3
    assert abs(one["towPoint.elevationAngle"][-1] - got["towPoint.elevationAngle"][-1]) < 1e-3
    assert got["towPoint.tension"].min() > OURS_MIN_TENSION
    ref = moordyn_plunges.run(100.0)
    coarse = moordyn_plunges.run(100.0, segments=20)
    slack = ref["t_fine"][ref["min_ea_strain"] <= 0.0]
    print(f"MoorDyn compressed over {slack.min():.3f}..{slack.max():.3f} s, smallest EA*strain "
          f"{ref['min_ea_strain'].min():.0f} N (40 segments), {coarse['min_ea_strain'].min():.0f} N (20)")
    assert slack.max() < WHIP_FROM
    assert ref["min_ea_strain"][ref["t_fine"] >= WHIP_FROM].min() > MOORDYN_TAUT
    assert coarse["min_ea_strain"].min() < 1.5 * ref["min_ea_strain"].min() < 0.0
    check_agreement(got, ref)
