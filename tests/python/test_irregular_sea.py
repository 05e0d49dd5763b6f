"""Issue 14: the irregular (JONSWAP) sea of the ship-motion FMU (examples/coupling/ship/ShipMotion.py).

Through the built FMU (fmpy): over a long record 4 sigma of the wave elevation is Hs within 5 %;
the tow-point heave spectrum matches RAO^2 S(omega) mapped to the encounter frequency within its
sampling scatter; a seed gives the same record bit for bit in another process; the velocity
starts at (U, 0, 0) without a jump; the regular wave (the default) is unchanged; and, coupled to
TowedSystem.fmu, the tow point stays where the ship is. The spectrum formula itself is checked
against its published normalisation. About 20 s.
"""

from __future__ import annotations

import hashlib
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate, signal

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "examples" / "coupling"))
sys.path.insert(0, str(REPO / "examples" / "coupling" / "ship"))

import coupling_common as common  # noqa: E402
import ShipMotion as sm  # noqa: E402

KNOT = 1852.0 / 3600.0
OUTPUTS = ("wave.elevation", "towPoint.velocity.x", "towPoint.velocity.y", "towPoint.velocity.z",
           "towPoint.displacement.x", "towPoint.displacement.y", "towPoint.displacement.z")
SEA = {"wave.spectrum": 1, "wave.Hs": 3.0, "wave.Tp": 9.0, "wave.gamma": 3.3, "wave.heading": 180.0,
       "wave.seed": 7, "wave.buildup": 20.0, "U": 10.0 * KNOT}

RECORD_SCRIPT = r"""
import hashlib, json, sys
sys.path.insert(0, sys.argv[1])
from test_irregular_sea import ship_record
rec = ship_record(sys.argv[2], json.loads(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5]))
print(hashlib.sha256(rec.tobytes()).hexdigest())
"""


@pytest.fixture(scope="module")
def ship_fmu(tmp_path_factory):
    return common.build_ship_fmu(tmp_path_factory.mktemp("ship"))


def ship_record(fmu, params, n, h):
    """Outputs OUTPUTS at t_k = k h, k = 0..n, of the ship FMU alone, as an (n + 1, 7) array."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    vr = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
    d = extract(str(fmu))
    f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="ship")
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    for k, v in params.items():
        ref, typ = vr[k]
        (f.setInteger if typ == "Integer" else f.setReal)([ref], [v])
    f.exitInitializationMode()
    refs = [vr[k][0] for k in OUTPUTS]
    out = np.empty((n + 1, len(refs)))
    out[0] = f.getReal(refs)
    for k in range(n):
        f.doStep(k * h, h)
        out[k + 1] = f.getReal(refs)
    f.terminate()
    f.freeInstance()
    return out


H_LONG = 0.25
N_LONG = 28800  # two hours


@pytest.fixture(scope="module")
def long_record(ship_fmu):
    return ship_record(ship_fmu, SEA, N_LONG, H_LONG)


def test_spectrum_formula_against_its_published_normalisation():
    # DNV-RP-C205: with A = 1 - 0.287 ln(gamma) the spectrum holds Hs^2/16 to about 1 %; the peak is
    # at omega_p, and gamma is the ratio of the peak to the Pierson-Moskowitz spectrum's peak there.
    for hs, tp, gamma in ((3.0, 9.0, 3.3), (2.0, 6.0, 1.0), (5.0, 12.0, 5.0)):
        m0, _ = integrate.quad(lambda w: float(sm.jonswap(w, hs, tp, gamma)), 0.05, 50.0, limit=400, points=[
            2 * math.pi / tp])
        assert abs(4.0 * math.sqrt(m0) / hs - 1.0) < 0.01, (hs, tp, gamma, m0)
        wp = 2 * math.pi / tp
        w = np.linspace(0.5 * wp, 2.0 * wp, 30001)
        assert abs(w[np.argmax(sm.jonswap(w, hs, tp, gamma))] / wp - 1.0) < 1e-3
        pm = float(sm.jonswap(wp, hs, tp, 1.0))
        assert float(sm.jonswap(wp, hs, tp, gamma)) / pm == pytest.approx(gamma * (1 - 0.287 * math.log(gamma)),
                                                                          rel=1e-12)
    # the components: one frequency in each bin, energies that sum to Hs^2/16 exactly
    omega, amp, eps = sm.sea_components(3.0, 9.0, 3.3, 400, 7)
    wp = 2 * math.pi / 9.0
    edges = np.linspace(sm.BAND[0] * wp, sm.BAND[1] * wp, 401)
    assert np.all((omega >= edges[:-1]) & (omega < edges[1:]))
    assert 4.0 * math.sqrt(np.sum(amp**2) / 2.0) == pytest.approx(3.0, rel=1e-12)
    assert np.all((eps >= 0.0) & (eps < 2 * math.pi))
    # not equally spaced: the record does not repeat after 2 pi / d_omega
    assert np.std(np.diff(omega)) > 0.2 * (edges[1] - edges[0])


def test_four_sigma_of_the_elevation_is_hs(long_record):
    k0 = int(SEA["wave.buildup"] / H_LONG)
    eta = long_record[k0:, 0]
    assert abs(4.0 * eta.std() / SEA["wave.Hs"] - 1.0) < 0.05, 4.0 * eta.std()
    assert abs(eta.mean()) < 0.05 * SEA["wave.Hs"]


def _heave_theory(omega_e_edges):
    """Variance of the tow-point heave in encounter-frequency bands: int RAO^2 S d omega over the wave
    frequencies that head seas at U map into each band (omega_e = omega + omega^2 U / g), with the
    components' normalisation of S."""
    hs, tp, gamma, U = SEA["wave.Hs"], SEA["wave.Tp"], SEA["wave.gamma"], SEA["U"]
    wp = 2 * math.pi / tp
    lo, hi = sm.BAND[0] * wp, sm.BAND[1] * wp
    m0, _ = integrate.quad(lambda w: float(sm.jonswap(w, hs, tp, gamma)), lo, hi, limit=400)
    norm = hs * hs / 16.0 / m0

    def heave_rao(w):
        return sm.rao(2 * math.pi / w)[1]

    def to_wave(we):  # inverse of omega_e = omega + omega^2 U / g
        return (-1.0 + math.sqrt(1.0 + 4.0 * U * we / sm.G)) / (2.0 * U / sm.G)

    out = []
    for a, b in zip(omega_e_edges[:-1], omega_e_edges[1:]):
        wa, wb = max(to_wave(a), lo), min(to_wave(b), hi)
        if wb <= wa:
            out.append(0.0)
            continue
        v, _ = integrate.quad(lambda w: norm * float(sm.jonswap(w, hs, tp, gamma)) * heave_rao(w) ** 2, wa, wb,
                              limit=200)
        out.append(v)
    return np.array(out)


def test_heave_spectrum_is_rao_squared_times_the_wave_spectrum(long_record):
    k0 = int(SEA["wave.buildup"] / H_LONG)
    heave = long_record[k0:, 5]
    nper = 2048  # 512-s segments
    f, p = signal.welch(heave, fs=1.0 / H_LONG, nperseg=nper, noverlap=nper // 2, window="hann", detrend=False)
    w, pw = 2 * math.pi * f, p / (2 * math.pi)  # one-sided PSD per rad/s
    dw = w[1] - w[0]
    wp = 2 * math.pi / SEA["wave.Tp"]
    we_p = wp + wp * wp * SEA["U"] / sm.G
    edges = we_p * np.array([0.6, 0.8, 0.95, 1.1, 1.3, 1.6, 2.2])
    theory = _heave_theory(edges)
    measured = np.array([np.sum(pw[(w >= a) & (w < b)]) * dw for a, b in zip(edges[:-1], edges[1:])])
    # total: the record's variance against int RAO^2 S
    assert heave.var() == pytest.approx(_heave_theory(np.array([1e-3, 50.0]))[0], rel=0.06)
    # per band: Welch's estimate has nu = 2 K M degrees of freedom (K segments, M bins in the band;
    # Hann at 50 % overlap keeps ~0.9 of each segment independent): relative scatter sqrt(2 / nu).
    # Bands are wide against the components' spacing (400 in [0.6, 4] omega_p) and against the
    # window's leakage across a band edge (two bins of 0.012 rad/s out of 12 or more).
    segments = 0.9 * (2 * len(heave) / nper - 1)
    for a, b, th, me in zip(edges[:-1], edges[1:], theory, measured):
        bins = max(1, int(np.count_nonzero((w >= a) & (w < b))))
        scatter = math.sqrt(2.0 / (2.0 * segments * bins))
        assert abs(me / th - 1.0) < 3.0 * scatter, (a, b, th, me, scatter)


def test_same_seed_same_record_bit_for_bit_in_another_process(ship_fmu):
    import json

    rec = ship_record(ship_fmu, SEA, 400, 0.05)
    here = hashlib.sha256(rec.tobytes()).hexdigest()
    other = subprocess.run([sys.executable, "-c", RECORD_SCRIPT, str(Path(__file__).parent), str(ship_fmu),
                            json.dumps(SEA), "400", "0.05"], check=True, capture_output=True, text=True)
    assert other.stdout.strip() == here
    assert not np.array_equal(ship_record(ship_fmu, dict(SEA, **{"wave.seed": 8}), 400, 0.05), rec)


def test_no_velocity_jump_at_the_start(ship_fmu):
    h = 0.05
    rec = ship_record(ship_fmu, SEA, int(60.0 / h), h)
    # at t = 0: the calm-water velocity exactly, the tow point where the ship is
    assert rec[0, 1:4].tolist() == [SEA["U"], 0.0, 0.0]
    assert rec[0, 4:7].tolist() == [0.0, 0.0, 0.0]
    dv = np.abs(np.diff(rec[:, 1:4], axis=0)).max(axis=1)
    kb = int(SEA["wave.buildup"] / h)
    sea = dv[kb:].max()  # the largest velocity change per step of the built-up sea
    assert sea > 0.01
    # the build-up's acceleration starts at zero: the first step changes the velocity by a tiny fraction
    assert dv[0] < 1e-3 * sea
    # and no step of the build-up changes it more than the sea itself does
    assert dv[:kb].max() <= sea
    # the second difference (acceleration change) is as smooth during the build-up as after it
    d2 = np.abs(np.diff(rec[:, 1:4], n=2, axis=0)).max(axis=1)
    assert d2[:kb].max() <= 1.5 * d2[kb:].max()


def test_regular_wave_is_the_default_and_unchanged(ship_fmu):
    # the regular-wave formula of the docstring, evaluated here independently
    h = 0.05
    rec = ship_record(ship_fmu, {}, 200, h)
    t = np.arange(201) * h
    r = 1.0 - np.exp(-((t / 20.0) ** 2))
    w = 2 * math.pi / 8.0
    assert np.allclose(rec[:, 5], r * 3.048 * np.cos(w * t), rtol=0, atol=1e-12)
    assert np.allclose(rec[:, 4], r * 0.762 * np.cos(w * t - math.pi / 2), rtol=0, atol=1e-12)
    assert np.allclose(rec[:, 0], r * np.cos(w * t), rtol=0, atol=1e-12)
    assert np.abs(rec[:, [3, 6]]).max() < 1e-15  # head seas: sway amplitude |sin 180 deg| ~ 1e-16


def test_tow_point_follows_the_ship(ship_fmu, towed_fmu):
    """Coupled (towstudy's Gauss-Seidel master): TowedSystem integrates the ship's tow-point velocity,
    ramped linearly over each step, and its tow point stays on the ship's: the difference is the
    trapezoidal rule's error, at most sum h^3 / 12 |v''| over the steps."""
    from towstudy import worker

    h, n = 0.05, 1200
    task = {"inputs": {"speed_kn": 10.0, "hs_m": 2.0, "tp_s": 9.0, "gamma": 3.3, "heading_deg": 150.0, "seed": 3},
            "ship_parameters": {}, "parameters": {"cable.segments": 20}, "components": 400, "step_s": h,
            "n_steps": n, "buildup_s": 20.0}
    tow = worker.FmuInstance(towed_fmu, "tow")
    ship = worker.FmuInstance(ship_fmu, "ship")
    tow.prepare()
    ship.prepare()
    status, message, end, a = worker.coupled_run(
        tow, ship, task, record=("towPoint.velocity.x", "towPoint.velocity.y", "towPoint.velocity.z",
                                 "towPoint.displacement.x", "towPoint.displacement.y", "towPoint.displacement.z"),
        record_tow=("towPoint.position.x", "towPoint.position.y", "towPoint.position.z"))
    assert status == "ok", message
    t = np.arange(n + 1) * h
    U = 10.0 * KNOT
    ship_pos = np.stack([U * t + a["ship.towPoint.displacement.x"], a["ship.towPoint.displacement.y"],
                         a["ship.towPoint.displacement.z"]], axis=1)
    tow_pos = np.stack([a[f"towPoint.position.{c}"] for c in "xyz"], axis=1)
    vel = np.stack([a[f"ship.towPoint.velocity.{c}"] for c in "xyz"], axis=1)
    assert np.abs(vel[:, 1]).max() > 0.5 and np.abs(vel[:, 2]).max() > 0.05  # heave and sway both move
    v2 = np.abs(np.diff(vel, n=2, axis=0)).max(axis=0) / h**2  # max |v''| per component
    bound = np.arange(n + 1)[:, None] * h**3 / 12.0 * v2[None, :]
    err = np.abs(tow_pos - ship_pos)
    assert np.all(err <= 2.0 * bound + 1e-9), (err.max(axis=0), bound[-1])
    assert err.max() < 1e-3
