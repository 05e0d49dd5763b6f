"""Self-test of the MoorDyn peer model (tests/python/moordyn_peer.py).

Checks only that the MoorDyn model itself is sane - parameter mapping, frame mapping,
hanging equilibrium, steady-towing force balance - not the agreement with the FMU.
"""

import math
import os
import sys

import numpy as np
import pytest

pytest.importorskip("moordyn")

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import moordyn_peer as mp  # noqa: E402

P = mp.DEFAULTS
RHO = P["water.density"]


def test_property_mapping_reproduces_our_laws():
    m = mp.md_properties()
    area = math.pi * m["d"] ** 2 / 4.0
    # weight in water from MoorDyn's (mass - buoyancy)*g, inertia = mass per length exactly
    assert (m["mass_per_length"] - RHO * area) * mp.G == pytest.approx(P["cable.weightPerLength"], rel=1e-12)
    assert m["mass_per_length"] == P["cable.massPerLength"]
    # normal drag 1/2 rho d Cd |vn| vn == 1/2 rho w Cn |vn| vn, tangential with pi d CdAx == P Ct
    assert m["d"] * m["cdn"] == pytest.approx(P["cable.normalDragWidth"] * P["cable.normalDragCoefficient"], rel=1e-12)
    assert math.pi * m["d"] * m["cdt"] == pytest.approx(
        P["cable.tangentialDragPerimeter"] * P["cable.tangentialDragCoefficient"], rel=1e-12)
    # body: weight in water and drag area
    assert (m["body_mass"] - RHO * m["body_volume"]) * mp.G == pytest.approx(P["body.weightInWater"], rel=1e-12)
    assert m["body_cda"] == pytest.approx(P["body.dragCoefficient"] * P["body.referenceArea"], rel=1e-12)
    assert m["body_ca"] == 0.0


def test_frame_mapping_is_a_proper_rotation():
    rot = mp.to_md(np.eye(3))  # rows: images of X, Y, Z
    assert np.allclose(rot @ rot.T, np.eye(3))
    assert np.linalg.det(rot) == pytest.approx(1.0)
    assert np.allclose(mp.to_md([0.0, 1.0, 0.0]), [0.0, 0.0, 1.0])  # our up = MoorDyn up
    v = np.array([1.2, -3.4, 5.6])
    assert np.allclose(mp.from_md(mp.to_md(v)), v)
    assert np.allclose(mp.pos_from_md(mp.pos_to_md(v)), v)


def test_hanging_cable_static():
    """Tow point at rest: top tension = W_B + W_t L, body straight below, tiny stretch.

    MoorDyn's static IC leaves a small residual that excites the (almost undamped) vertical
    bounce of the body on the elastic cable (period ~0.45 s, ~0.2 % tension amplitude), so
    the tensions are checked right after the IC and as means over 2 s of dynamics at rest."""
    expected = P["body.weightInWater"] + P["cable.weightPerLength"] * P["cable.length"]
    with mp.PeerModel() as m:
        ic = m.summary()
        top, bottom, stretch = [], [], []
        for k in range(500):
            m.step_md(m.tow_md, np.zeros(3), 0.01)
            if k >= 300:
                s = m.summary()
                top.append(s["top_tension"])
                bottom.append(s["body_tension"])
                stretch.append(s["stretch"])
        f = m.top_force()
        body = m.body_pos()
        vel = m.body_vel()
    assert ic["top_tension"] == pytest.approx(expected, rel=5e-3)
    assert np.mean(top) == pytest.approx(expected, rel=5e-3)
    assert np.mean(bottom) == pytest.approx(P["body.weightInWater"], rel=5e-3)
    assert f[1] < 0.0 and abs(f[0]) < 1e-6 * expected and abs(f[2]) < 1e-6 * expected
    assert 0.0 < np.mean(stretch) < 1e-3
    assert np.mean(stretch) == pytest.approx(expected / mp.NUMERICS["ea"], rel=0.1)  # ~T/EA
    assert abs(body[0]) < 1e-6 and abs(body[2]) < 1e-6
    assert P["cable.length"] < m_depth(body) < P["cable.length"] * (1.0 + 1e-3)
    assert np.linalg.norm(vel) < 0.05


def m_depth(body):
    return -body[1]  # tow point at our origin


def _our_cable_drag(nodes, velocity):
    """Our continuous drag law integrated over the MoorDyn polyline (still water)."""
    total = np.zeros(3)
    for a, b in zip(nodes[:-1], nodes[1:]):
        seg = b - a
        ds = np.linalg.norm(seg)
        tau = seg / ds
        v_t = np.dot(velocity, tau) * tau
        v_n = velocity - v_t
        total -= 0.5 * RHO * P["cable.normalDragWidth"] * P["cable.normalDragCoefficient"] \
            * np.linalg.norm(v_n) * v_n * ds
        total -= 0.5 * RHO * P["cable.tangentialDragPerimeter"] * P["cable.tangentialDragCoefficient"] \
            * np.linalg.norm(v_t) * v_t * ds
    return total


def test_steady_towing_force_balance():
    """Settled towing at 20 kn: the force on the tow point balances weights and our drag
    laws evaluated on MoorDyn's shape; the cable rises toward the ship, stretch < 0.1 %."""
    u = np.array([mp.TOW_SPEED, 0.0, 0.0])
    s = mp.steady()
    assert s["converged"]
    assert 0.0 < s["stretch"] < 1e-3
    weight = np.array([0.0, -(P["body.weightInWater"] + P["cable.weightPerLength"] * P["cable.length"]), 0.0])
    body_drag = -0.5 * RHO * P["body.referenceArea"] * P["body.dragCoefficient"] * np.linalg.norm(u) * u
    predicted = weight + body_drag + _our_cable_drag(s["nodes"], u)
    assert np.linalg.norm(s["top_force"] - predicted) < 5e-3 * np.linalg.norm(predicted)
    # geometry: body behind and below the ship, nothing lateral, angle consistent
    d = s["tow"] - s["body"]
    assert d[0] > 0.0 and d[1] > 0.0 and abs(d[2]) < 1e-6
    assert 0.0 < s["top_angle"] < math.pi / 2
    assert s["top_angle"] == pytest.approx(s["top_angle_segment"], abs=math.radians(0.5))
    assert s["top_tension"] > s["body_tension"] > P["body.weightInWater"]
