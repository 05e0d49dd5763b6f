"""Issue 15 (parts 3 and 4): the OSP-IS model descriptions and the ECCO coupling example.

- fmu/TowedSystem_OspModelDescription.xml (written by build.rs) is what the FMU's own
  modelDescription.xml implies, re-derived here independently: the tow point as a
  LinearMechanicalPort (force outputs, velocity inputs), the position/velocity groups, every
  cable station, the units with the description's SI exponents.
- The ship FMU's sidecar (examples/coupling/coupling_common.write_ship_sidecar) names
  variables the ship FMU has, with the causality its groups need: a LinearMechanicalPort
  `towPoint` that pairs with TowedSystem's (Force with Force, LinearVelocity with
  LinearVelocity, outputs against inputs, same units) and a Generic `wave` group of every
  wave.* variable.
- examples/coupling/OspSystemStructure.xml connects the two by one VariableGroupConnection of
  the two ports, and libcosim gives results identical to the bit to those of the six single
  connections, one-way and two-way; one-way, the connected force changes nothing (identical to
  the velocity connections alone).
- The two-way system runs with libcosim's ECCO algorithm (examples/coupling/run_ecco.py), its
  step adapts, its bond energy residual stays within a stated bound, it matches the 0.01-s
  fixed-step run within stated tolerances, and the tow point's known drift against the ship
  (TowedSystem's step-dependent input delay) stays within its measured size.

About 5 s.
"""

from __future__ import annotations

import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
COUPLING = REPO / "examples" / "coupling"
sys.path.insert(0, str(COUPLING))

import coupling_common as common  # noqa: E402
import run_ecco  # noqa: E402
from run_libcosim import run_libcosim, write_osp_config  # noqa: E402

NS = {"osp": common.OSP_MD_NS}
EXPONENTS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@pytest.fixture(scope="session")
def osp_fmus(towed_fmu, tmp_path_factory):
    """(tow FMU, ship FMU) session copies, each with its sidecar beside it."""
    d = tmp_path_factory.mktemp("osp")
    tow = d / "TowedSystem.fmu"
    shutil.copy2(towed_fmu, tow)
    sidecar = towed_fmu.with_name("TowedSystem_OspModelDescription.xml")
    assert sidecar.is_file(), f"build.rs did not write {sidecar}"
    shutil.copy2(sidecar, d / sidecar.name)
    ship = common.build_ship_fmu(d / "ship")
    return tow, ship


def _groups(path):
    """{group name: (element tag, [variable refs], [units], [nested group names])}, all levels."""
    root = ET.parse(path).getroot()
    assert root.tag == f"{{{common.OSP_MD_NS}}}OspModelDescription"
    out = {}

    def walk(el):
        for g in el:
            tag = g.tag.split("}")[1]
            refs = [v.get("ref") for v in g.findall("osp:Variable", NS)]
            units = [v.get("unit") for v in g.findall("osp:Variable", NS)]
            nested = [c.get("name") for c in g if c.tag.split("}")[1] != "Variable"]
            assert g.get("name") not in out, f"group name {g.get('name')} twice"
            out[g.get("name")] = (tag, refs, units, nested)
            walk([c for c in g if c.tag.split("}")[1] != "Variable"])

    walk(root.find("osp:VariableGroups", NS))
    units = {u.get("name"): u.find("osp:BaseUnit", NS).attrib for u in root.find("osp:UnitDefinitions", NS)}
    return out, units


def test_tow_sidecar_is_what_the_model_description_implies(towed_fmu, md):
    groups, units = _groups(towed_fmu.with_name("TowedSystem_OspModelDescription.xml"))
    xyz = lambda p: [f"{p}.{c}" for c in "xyz"]  # noqa: E731
    assert groups["towPoint"] == ("LinearMechanicalPort", [], [], ["towPoint.force", "towPoint.velocity"])
    assert groups["towPoint.force"][:2] == ("Force", xyz("towPoint.force"))
    assert groups["towPoint.velocity"][:2] == ("LinearVelocity", xyz("towPoint.velocity"))
    assert groups["body.velocity"][:2] == ("LinearVelocity", xyz("body.velocity"))
    for g in ("towPoint.position", "body.position"):
        assert groups[g][:2] == ("Generic", xyz(g))
    stations = sorted({v.name.split("]")[0] + "]" for v in md.modelVariables if v.name.startswith("cable.station[")},
                      key=lambda s: int(s[len("cable.station["):-1]))
    assert len(stations) == 11
    assert groups["cable.station"][3] == stations
    for s in stations:
        assert groups[s][:2] == ("Generic", xyz(s))

    by_name = {v.name: v for v in md.modelVariables}
    want = {"Force": "output", "LinearVelocity": None, "Generic": "output"}
    for name, (tag, refs, unit_refs, _) in groups.items():
        for ref, unit in zip(refs, unit_refs):
            v = by_name[ref]  # every variable the sidecar names exists
            causality = want[tag] or ("input" if name == "towPoint.velocity" else "output")
            assert v.causality == causality, (name, ref, v.causality)
            assert unit == v.unit, (ref, unit, v.unit)
    # the sidecar's units are the description's, with the same SI exponents
    defined = {u.name: u.baseUnit for u in md.unitDefinitions}
    assert set(units) == {v.unit for g in groups.values() for v in map(by_name.get, g[1])}
    for name, attrib in units.items():
        for e in EXPONENTS:
            assert int(attrib[e]) == getattr(defined[name], e), (name, e)
        assert float(attrib["factor"]) == 1.0 and float(attrib["offset"]) == 0.0


def test_ship_sidecar_names_ship_variables(osp_fmus):
    from fmpy import read_model_description

    tow, ship = osp_fmus
    groups, units = _groups(common.sidecar_path(ship))
    tow_groups, _ = _groups(tow.with_name("TowedSystem_OspModelDescription.xml"))
    md = read_model_description(str(ship))
    by_name = {v.name: v for v in md.modelVariables}
    xyz = lambda p: [f"{p}.{c}" for c in "xyz"]  # noqa: E731
    assert groups["towPoint"] == ("LinearMechanicalPort", [], [], ["towForce", "towPoint.velocity"])
    assert groups["towForce"] == ("Force", xyz("towForce"), ["N"] * 3, [])
    assert groups["towPoint.velocity"] == ("LinearVelocity", xyz("towPoint.velocity"), ["m/s"] * 3, [])
    # the port pairs with TowedSystem's as libcosim pairs them (nested groups by position, then
    # their variables by position): the same kinds, sizes and units, every output against an input
    for mine, theirs in zip(groups["towPoint"][3], tow_groups["towPoint"][3], strict=True):
        (kind, refs, unit_refs, _), (tkind, trefs, tunits, _) = groups[mine], tow_groups[theirs]
        assert (kind, unit_refs) == (tkind, tunits)
        assert len(refs) == len(trefs) == 3
        want = "input" if kind == "Force" else "output"
        assert [by_name[r].causality for r in refs] == [want] * 3, (mine, refs)
    # every wave.* variable of the FMU is in the Generic group `wave`, with its causality
    wave = sorted(v.name for v in md.modelVariables if v.name.startswith("wave."))
    assert len(wave) == 12
    assert groups["wave"][0] == "Generic" and sorted(groups["wave"][1]) == wave
    for ref in groups["wave"][1]:
        assert by_name[ref].causality == ("output" if ref == "wave.elevation" else "parameter"), ref
    for name, (kind, refs, _, _) in groups.items():
        if kind == "LinearVelocity" or name == "towPoint.displacement":
            assert all(by_name[r].causality == "output" for r in refs), name
    # every unit a variable names is defined, with its SI exponents
    used = {u for g in groups.values() for u in g[2] if u is not None}
    assert used == set(units) == {"N", "m/s", "m", "s", "deg"}
    assert {k: v for k, v in units["N"].items() if v != "0"} == {"kg": "1", "m": "1", "s": "-2", "factor": "1"}
    assert units["deg"]["rad"] == "1" and float(units["deg"]["factor"]) == pytest.approx(0.0174532925199433)


# the ship's tow-force inputs and the tow's force outputs, recorded besides common.RECORDED
PORT_RECORDED = dict(common.RECORDED, **{f"tow.force.{c}": ("tow", f"towPoint.force.{c}") for c in "yz"},
                     **{f"ship.towForce.{c}": ("ship", f"towForce.{c}") for c in "xyz"})
# an oblique regular sea, so that all six connections carry a signal (sway for .z)
PORT_SHIP = {"wave.rampTime": 5.0, "wave.heading": 150.0}


@pytest.mark.parametrize("two_way", [False, True], ids=["one-way", "two-way"])
def test_group_connection_equals_single_connections(osp_fmus, two_way):
    """The VariableGroupConnection of the two towPoint ports is the six single connections:
    libcosim's results are identical to the bit (30 s at 0.05 s, oblique sea ramped in 5 s)."""
    tow, ship = osp_fmus
    run = dict(two_way=two_way, ship_params=PORT_SHIP, recorded=PORT_RECORDED)
    group = run_libcosim(tow, ship, 30.0, 0.05, connections="group", **run)
    single = run_libcosim(tow, ship, 30.0, 0.05, connections="single", **run)
    assert group.keys() == single.keys()
    for key in group:
        assert np.array_equal(group[key], single[key]), key
    # and the connection carries the ship motion: the tension answers the waves
    tension = group["towPoint.tension"][group["time"] > 10.0]
    assert np.ptp(tension) > 5e3, np.ptp(tension)
    assert np.ptp(group["ship.towPoint.velocity.y"]) > 3.0
    # and the forces, all three: the ship's input over step k is the tow's output at t_k
    force = {"x": group["towPoint.force.x"], "y": group["tow.force.y"], "z": group["tow.force.z"]}
    for c, f in force.items():
        assert np.array_equal(group[f"ship.towForce.{c}"][1:], f[:-1]), c
    assert np.ptp(force["y"]) > 1e3 and np.ptp(force["z"]) > 100.0, (np.ptp(force["y"]), np.ptp(force["z"]))
    # the ship integrates its surge in the two-way run only
    assert (np.ptp(group["ship.speed"]) > 1e-4) == two_way, np.ptp(group["ship.speed"])


def test_connected_force_changes_nothing_one_way(osp_fmus):
    """One-way (twoWay = false) the structure still connects the forces; the ship ignores them:
    every recorded output is identical to the bit to a run with the velocity connections only."""
    tow, ship = osp_fmus
    port = run_libcosim(tow, ship, 30.0, 0.05, ship_params=PORT_SHIP, recorded=PORT_RECORDED)
    bare = run_libcosim(tow, ship, 30.0, 0.05, ship_params=PORT_SHIP, recorded=PORT_RECORDED,
                        connections="velocity")
    for key in PORT_RECORDED:
        if key.startswith("ship.towForce."):  # the inputs: connected in one run, not in the other
            assert np.ptp(port[key][1:]) > 1.0 and not np.any(bare[key]), key
        else:
            assert np.array_equal(port[key], bare[key]), key


def test_group_connection_needs_the_sidecars(osp_fmus, tmp_path):
    tow, ship = osp_fmus
    bare = tmp_path / "TowedSystem.fmu"
    shutil.copy2(tow, bare)
    with pytest.raises(FileNotFoundError, match="TowedSystem_OspModelDescription.xml"):
        write_osp_config(tmp_path / "OspSystemStructure.xml", bare, ship)


# --- ECCO -------------------------------------------------------------------------------
# Measured (30 s, waves ramped in 5 s, ECCO_PARAMS): 1458 steps of 0.0100...0.0354 s (median
# 0.0197); signed residual E_tow - E_ship = -503 J = 4.4e-5 of the 11.45 MJ transferred;
# sum |P_tow - P_ship| h = 16.6 kJ = 1.45e-3 (fixed 0.05 s: 3.6e-3, 0.01 s: 7.2e-4); vs the
# 0.01-s fixed-step run: tension 75 N, body x 0.020 m, body y 0.027 m (fixed 0.05 s: 212 N,
# 0.031 m, 0.054 m). The bounds below are these with a margin of about 1.5 (the runs are
# reproducible to the bit; the margin is for other compilers and libcosim builds).
ECCO_STOP = 30.0
ECCO_SHIP = {"wave.rampTime": 5.0}
MAX_SIGNED_RESIDUAL = 7e-5  # of |E_tow|
MAX_ABS_RESIDUAL = 2.2e-3  # of |E_tow|
MAX_DEVIATION = {"towPoint.tension": 115.0, "body.position.x": 0.03, "body.position.y": 0.04}
# ECCO's step follows the wave phase, and so does TowedSystem's one-step input delay: the tow
# point it integrates drifts upward against the ship's (examples/coupling/README.md, "ECCO").
# Mean over the last wave period (22-30 s): measured 9.8 mm (fixed 0.01 s: 0.03 mm).
MAX_DRIFT = 0.015


@pytest.fixture(scope="module")
def ecco_runs(osp_fmus):
    tow, ship = osp_fmus
    return {
        "ecco": run_ecco.run(tow, ship, ECCO_STOP, ship_params=ECCO_SHIP),
        "fixed 0.01": run_ecco.run(tow, ship, ECCO_STOP, step=0.01, ship_params=ECCO_SHIP),
        "fixed 0.05": run_ecco.run(tow, ship, ECCO_STOP, step=0.05, ship_params=ECCO_SHIP),
    }


def test_ecco_step_adapts(ecco_runs):
    r = ecco_runs["ecco"]
    h = np.diff(r["time"])
    print(f"\nECCO: {len(h)} steps, h {h.min():.4f} / {np.median(h):.4f} / {h.max():.4f} s")
    assert r["time"][-1] >= ECCO_STOP
    assert np.all(np.isfinite(r["towPoint.tension"]))
    p = run_ecco.ECCO_PARAMS
    assert h.min() >= p["min_step_size"] - 1e-9 and h.max() <= p["max_step_size"] + 1e-9
    assert h.max() > 2.5 * h.min(), "the step does not adapt"
    # larger steps in the calm start than in the full waves: the largest step comes in the
    # calm start, and the typical step there (median over 2-4 s, measured 0.030 s) is well
    # above the typical step in full waves (median over 10-30 s, 0.018 s). (Medians, not the
    # extremes: a single step's size depends on where ECCO's 1 %-per-step growth happens to stop.)
    t = r["time"][1:]
    print(f"largest step at {t[np.argmax(h)]:.2f} s")
    assert 1.0 < t[np.argmax(h)] < 4.0
    calm, full = np.median(h[(t > 2.0) & (t <= 4.0)]), np.median(h[t > 10.0])
    print(f"median step 2-4 s {calm:.4f} s, after 10 s {full:.4f} s")
    assert calm > 1.4 * full
    assert len(h) < 0.6 * len(np.diff(ecco_runs["fixed 0.01"]["time"]))
    # the bond is exchanged: ECCO's two sides are the values the other FMU output
    assert np.array_equal(r["tow.velocity.x"][1:], r["ship.velocity.x"][:-1])
    assert np.array_equal(r["ship.towForce.x"][1:], r["tow.force.x"][:-1])


def test_ecco_tow_point_drift(ecco_runs):
    drift = {}
    for name, r in ecco_runs.items():
        t = r["time"]
        last = (t > ECCO_STOP - 8.0) & (t <= ECCO_STOP)
        drift[name] = float(np.mean((r["tow.position.y"] - r["ship.displacement.y"])[last]))
    print(f"\nmean towPoint.position.y - ship displacement over 22-30 s: {drift}")
    assert abs(drift["fixed 0.01"]) < 1e-4
    assert 0.0 < drift["ecco"] <= MAX_DRIFT


def test_ecco_energy_residual(ecco_runs):
    out = {}
    for name, r in ecco_runs.items():
        e = run_ecco.energy(r)
        out[name] = (e["residual"][-1] / abs(e["E_tow"][-1]), e["abs_residual"][-1] / abs(e["E_tow"][-1]))
    print("\n" + "\n".join(f"{k}: residual {a:.3g}, abs residual {b:.3g} of |E_tow|" for k, (a, b) in out.items()))
    signed, absolute = out["ecco"]
    assert abs(signed) <= MAX_SIGNED_RESIDUAL
    assert absolute <= MAX_ABS_RESIDUAL
    # ECCO controls |P_tow - P_ship| h: it stays below that of the fixed 0.05-s run
    assert absolute < out["fixed 0.05"][1]
    e = run_ecco.energy(ecco_runs["ecco"])
    assert -12e6 < e["E_tow"][-1] < -11e6  # the ship delivers about 380 kW to the line


def test_ecco_matches_fixed_step(ecco_runs):
    ref = ecco_runs["fixed 0.01"]
    dev = {k: run_ecco.deviation(ecco_runs["ecco"], ref, k) for k in MAX_DEVIATION}
    dev05 = {k: run_ecco.deviation(ecco_runs["fixed 0.05"], ref, k) for k in MAX_DEVIATION}
    print(f"\nECCO vs fixed 0.01: {dev}\nfixed 0.05 vs fixed 0.01: {dev05}")
    for k, bound in MAX_DEVIATION.items():
        assert dev[k] <= bound, (k, dev[k], bound)
