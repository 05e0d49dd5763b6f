"""Issue 4: the fast subset of the validation study (scripts/validation.py), through the
packaged FMU with fmpy and against MoorDyn v2.  The full study (docs/VALIDATION.md) runs from
the script; these tests re-check its key claims with real tolerances in well under 90 s:

* MoorDyn steady towing (top tension, top angle, body depth, layback) within 2 %;
* one dynamic transfer function (the default experiment) within 5 % of MoorDyn;
* the SecondOrder scheme's observed order on grids δh = 10, 5, 2.5 ft (two grid pairs) ≥ 1.5 —
  the full study measures 1.97 on these grids and 1.99 on 5/2.5/1.25 ft, and the Paper scheme
  1.2, so the band [1.5, 2.5] separates second from first order with margin;
* the default grid's TF error estimated from those three grids below 1 % (measured 0.03 %);
* the script's two ways of running the FMU (fmpy's simulate_fmu with input derivatives, and
  its own FMU2Slave step loop for the limits) give the same run to the bit;
* the report template renders every section, also from runs that failed.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "scripts"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

validation = pytest.importorskip("validation")


@pytest.fixture(scope="module")
def fmu_copy(towed_fmu):
    """A private copy of the FMU (other builds may replace fmu/TowedSystem.fmu meanwhile)."""
    path, _, _ = validation.snapshot_fmu(wait=120.0)
    return path


@pytest.fixture(scope="module")
def peer():
    pytest.importorskip("moordyn")
    import moordyn_peer
    return moordyn_peer


@pytest.fixture(scope="module")
def md_steady(peer):
    return peer.steady()


def test_steady_state_agrees_with_moordyn_within_2_percent(fmu_copy, md_steady):
    ours = validation.fmu_steady()
    # the known values of the default scenario
    assert ours["top_tension"] == pytest.approx(41226, rel=1e-3)
    assert math.degrees(ours["top_angle"]) == pytest.approx(26.11, abs=0.02)
    for k in ("top_tension", "top_angle", "body_depth", "layback"):
        rel = ours[k] / md_steady[k] - 1.0
        assert abs(rel) < 0.02, f"{k}: FMU {ours[k]} vs MoorDyn {md_steady[k]} ({100 * rel:+.2f} %)"
    assert md_steady["converged"] and abs(md_steady["stretch"]) < 1e-3


def test_transfer_function_agrees_with_moordyn_within_5_percent(fmu_copy, peer):
    period, dur = validation.PAPER_PERIOD, 8 * validation.PAPER_PERIOD
    vel = validation.motion(None, validation.PAPER_AMP, period)
    t_from = dur - 3 * period
    r = peer.run(vel, dur, coupling_dt=0.01)
    md_tf = validation.semi_major(validation.harmonic(r["t"], r["body"], period, t_from)) / \
        validation.semi_major(validation.harmonic(r["t"], r["tow"], period, t_from))
    ours = validation.fmu_run({}, vel, dur)
    assert ours["failed"] is None
    ab = validation.harmonic(ours["t"], ours["body"], period, t_from)
    tf = validation.semi_major(ab) / validation.semi_major(validation.harmonic(ours["t"], ours["tow"], period, t_from))
    assert tf == pytest.approx(0.696, abs=0.005)
    assert abs(tf / md_tf - 1.0) < 0.05, f"TF FMU {tf:.4f} vs MoorDyn {md_tf:.4f}"
    # the vertical body amplitude too (the dominant component)
    abm = validation.harmonic(r["t"], r["body"], period, t_from)
    assert abs(abs(ab[1]) / abs(abm[1]) - 1.0) < 0.05


def test_second_order_scheme_converges_at_second_order(fmu_copy):
    tfs = []
    for n in (40, 80, 160):  # δh = 10, 5, 2.5 ft
        p = {"cable.segments": n, "solver.scheme": 2, "solver.maxSubstep": 1.0}
        r = validation.fmu_transfer(p, periods=8, fit=3)
        assert r["failed"] is None
        tfs.append(r["transfer"])
    order, limit = validation.observed_order(*tfs)
    assert 1.5 <= order <= 2.5, f"observed order {order:.2f} from TF {tfs}"
    err_default = abs(tfs[1] / limit - 1.0)
    assert err_default < 0.01, f"default-grid TF error {100 * err_default:.3f} %"
    # steady depth: fourth order from the position reconstruction (cubic angles, 3.6 on these
    # grids, still short of the asymptotic 4)
    depths = [validation.fmu_steady({"cable.segments": n})["body_depth"] for n in (40, 80, 160)]
    p_depth, _ = validation.observed_order(*depths)
    assert 3.3 <= p_depth <= 4.5, f"depth order {p_depth:.2f} from {depths}"


def test_limits_are_refused_with_a_message(fmu_copy):
    with pytest.raises(validation.FmuError) as e:
        validation.Towed({"body.weightInWater": 500.0}, (0.0, 0.0, 10.0)).close()
    assert any("theta" in m for m in e.value.messages)
    r = validation.fmu_run({}, lambda t: np.array([0.0, -6.0 * min(t / 0.5, 1.0), 0.0]), 1.0)
    assert r["failed"] is not None and "slack" in r["failed"]["message"]


def test_simulate_fmu_and_the_step_loop_give_the_same_run(fmu_copy):
    vel = validation.motion(None, validation.PAPER_AMP, 6.0)
    a = validation.fmu_run({"cable.segments": 40}, vel, 24.0)
    b = validation.fmu_run({"cable.segments": 40}, vel, 24.0, stepwise=True)
    assert a["failed"] is None and b["failed"] is None
    np.testing.assert_array_equal(a["t"], b["t"])
    for k in ("tow", "body", "top_tension", "body_tension"):
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert (a["substep_min"], a["substep_max"]) == (b["substep_min"], b["substep_max"])
    # the input reached the FMU: the tow point moved as vel(t) (heave amplitude 10 ft)
    assert np.ptp(a["tow"][:, 1]) > 5.0


def test_report_renders_every_section_also_from_failed_runs(fmu_copy):
    results = validation.RESULTS
    if not results.is_file():
        pytest.skip(f"{results} missing (run scripts/validation.py)")
    import json
    R = json.loads(results.read_text())
    assert set(validation.SECTIONS) <= set(R)
    text = validation.render_report(R)
    for title in ("## Summary", "## 1. Analytic cases", "## 2. Grid convergence", "## 3. The paper's Table 1",
                  "## 4. The paper's Fig. 9", "## 5. Peer comparison with MoorDyn", "## 6. Limits", "## 7. Reproducing"):
        assert title in text
    ga = validation.grid_analysis(R["grid"])
    assert f"{100 * ga[2]['q']['transfer']['err_default']:+.3f} %" in text
    # the default scenario the prose states is the model description's
    assert f"({validation.start('cable.length')} m) faired towline, {validation.start('cable.segments')} segments" in text
    # a failed Table 1 run and a failed Fig. 9 run are reported as such
    R["table1"]["runs"][-1] = {k: R["table1"]["runs"][-1][k] for k in ("case", "period", "scheme")} | {
        "failed": {"t": 1.5, "message": "slack cable at node 3"}}
    f9 = R["fig9"]["runs"][0]
    f9.update(transfer=float("nan"), failed={"t": 2.0, "message": "slack"})
    text = validation.render_report(json.loads(json.dumps(R)))  # NaN survives the JSON round trip
    assert "| failed: slack cable at node 3 |" in text
    assert "| fail |" in text
