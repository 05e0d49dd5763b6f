"""Issue 15 (parts 3 and 4): the OSP-IS model descriptions and the ECCO coupling example.

- fmu/TowedSystem_OspModelDescription.xml (written by build.rs) is what the FMU's own
  modelDescription.xml implies, re-derived here independently: the tow point as a
  LinearMechanicalPort (force outputs, velocity inputs), the position/velocity groups, every
  cable station, the units with the description's SI exponents.
- The ship FMU's sidecar (examples/coupling/coupling_common.write_ship_sidecar) names
  variables the ship FMU has, with the causality its groups need.
- examples/coupling/OspSystemStructure.xml connects the two by a VariableGroupConnection, and
  libcosim gives results identical to the bit to those of the single connections.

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

    _, ship = osp_fmus
    groups, _ = _groups(common.sidecar_path(ship))
    by_name = {v.name: v for v in read_model_description(str(ship)).modelVariables}
    assert groups["towPoint.velocity"][:2] == ("LinearVelocity", [f"towPoint.velocity.{c}" for c in "xyz"])
    assert groups["towForce"][:2] == ("Force", ["towForce.x"])
    for name, (_, refs, _, _) in groups.items():
        for ref in refs:
            assert by_name[ref].causality == ("input" if name == "towForce" else "output"), ref


@pytest.mark.parametrize("two_way", [False, True], ids=["one-way", "two-way"])
def test_group_connection_equals_single_connections(osp_fmus, two_way):
    """The VariableGroupConnection of the velocity groups is the three single connections:
    libcosim's results are identical to the bit (30 s at 0.05 s, waves ramped in 5 s)."""
    tow, ship = osp_fmus
    ship_params = {"wave.rampTime": 5.0}
    group = run_libcosim(tow, ship, 30.0, 0.05, two_way=two_way, ship_params=ship_params, connections="group")
    single = run_libcosim(tow, ship, 30.0, 0.05, two_way=two_way, ship_params=ship_params, connections="single")
    assert group.keys() == single.keys()
    for key in group:
        assert np.array_equal(group[key], single[key]), key
    # and the connection carries the ship motion: the tension answers the waves
    tension = group["towPoint.tension"][group["time"] > 10.0]
    assert np.ptp(tension) > 5e3, np.ptp(tension)
    assert np.ptp(group["ship.towPoint.velocity.y"]) > 3.0


def test_group_connection_needs_the_sidecars(osp_fmus, tmp_path):
    tow, ship = osp_fmus
    bare = tmp_path / "TowedSystem.fmu"
    shutil.copy2(tow, bare)
    with pytest.raises(FileNotFoundError, match="TowedSystem_OspModelDescription.xml"):
        write_osp_config(tmp_path / "OspSystemStructure.xml", bare, ship)
