"""Ship-motion FMU + TowedSystem FMU co-simulated with OSP libcosim (libcosimpy).

The system is OspSystemStructure.xml beside this script (fixed-step algorithm,
base step 0.05 s; the two FMUs connected by one VariableGroupConnection of their OSP-IS
LinearMechanicalPorts `towPoint`: velocities ship -> tow, forces tow -> ship). run_libcosim()
writes a copy with absolute FMU paths, the chosen step and parameters (twoWay from two_way:
the one-way system is the same structure, the ship ignoring the force), and runs it.

libcosim's fixed-step algorithm is a Jacobi scheme: all simulators step from
t_k with the inputs they received from outputs at t_k, then outputs are
transferred. Before the first step it iterates the connections in
initialization mode (once per simulator), exits initialization mode and
transfers once more. run_fmpy.py does exactly the same.

Usage:  python run_libcosim.py [--stop 120] [--step 0.05] [--two-way]
"""

from __future__ import annotations

import sys
import tempfile
import xml.etree.ElementTree as ET
from ctypes import POINTER, c_double, c_int, c_int64, c_size_t, c_uint32
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import coupling_common as common  # noqa: E402

OSP_TEMPLATE = common.HERE / "OspSystemStructure.xml"
NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"


def _q(tag):
    return f"{{{NS}}}{tag}"


def _value_element(value):
    if isinstance(value, bool):
        return "Boolean", "true" if value else "false"
    if isinstance(value, int):
        return "Integer", str(value)
    if isinstance(value, float):
        return "Real", repr(value)
    return "String", str(value)


def write_osp_config(path, tow_fmu, ship_fmu, step=common.STEP, two_way=False, ship_params=None, tow_params=None,
                     connections="group"):
    """Write an OspSystemStructure.xml for the coupled system to `path`.

    connections="group" keeps the template's VariableGroupConnection of the two `towPoint` ports
    (libcosim then needs both OSP-IS model descriptions beside the FMUs: checked here);
    "single" replaces it by the six equivalent VariableConnections (three velocities ship -> tow,
    three forces tow -> ship); "velocity" by the three velocity connections only (no force
    connection: the one-way system as it was wired before the ship had a full port).
    two_way sets the ship's twoWay; the connections do not depend on it."""
    ET.register_namespace("", NS)
    tree = ET.parse(OSP_TEMPLATE)
    root = tree.getroot()
    conns = root.find(_q("Connections"))
    if connections in ("single", "velocity"):
        for group in conns.findall(_q("VariableGroupConnection")):
            conns.remove(group)
        pairs = [("ship", a, "tow", b) for a, b in common.VELOCITY_CONNECTIONS]
        if connections == "single":
            pairs += [("tow", a, "ship", b) for a, b in common.FORCE_CONNECTIONS]
        for src, src_var, dst, dst_var in pairs:
            vc = ET.SubElement(conns, _q("VariableConnection"))
            ET.SubElement(vc, _q("Variable"), simulator=src, name=src_var)
            ET.SubElement(vc, _q("Variable"), simulator=dst, name=dst_var)
    elif connections == "group":
        for fmu in (tow_fmu, ship_fmu):
            if not common.sidecar_path(fmu).is_file():
                raise FileNotFoundError(f"{common.sidecar_path(fmu)} is missing: libcosim needs it beside {fmu} "
                                        "for the VariableGroupConnection (cargo build --release / build_ship.py write it)")
    else:
        raise ValueError(f"connections must be 'group', 'single' or 'velocity', not {connections!r}")
    root.find(_q("BaseStepSize")).text = repr(float(step))
    params = {"ship": {"twoWay": bool(two_way), **(ship_params or {})}, "tow": dict(tow_params or {})}
    sources = {"ship": ship_fmu, "tow": tow_fmu}
    for sim in root.find(_q("Simulators")):
        name = sim.get("name")
        sim.set("source", Path(sources[name]).resolve().as_uri())
        ivs = sim.find(_q("InitialValues"))
        if ivs is None:
            ivs = ET.SubElement(sim, _q("InitialValues"))
        for iv in list(ivs):
            ivs.remove(iv)
        for var, value in params[name].items():
            iv = ET.SubElement(ivs, _q("InitialValue"), variable=var)
            kind, text = _value_element(value)
            ET.SubElement(iv, _q(kind), value=text)
        if len(ivs) == 0:
            sim.remove(ivs)
    tree.write(path, encoding="utf-8", xml_declaration=True)
    return Path(path)


def _real_samples(observer, slave, ref, n, exact=True):
    """The first n real samples of a time-series observer, from step 0 (libcosimpy 0.0.6 drops
    the step-0 sample in its own wrapper, so call libcosimc directly); exact=False returns
    those there are (at most n) instead of failing when there are fewer."""
    from libcosimpy._internal import libcosimc, wrap_function
    from libcosimpy.CosimObserver import CosimObserver

    fn = wrap_function(
        lib=libcosimc(),
        funcname="cosim_observer_slave_get_real_samples",
        argtypes=[POINTER(CosimObserver), c_int, c_uint32, c_int64, c_size_t,
                  c_double * n, c_int64 * n, c_int64 * n],
        restype=c_int64,
    )
    values, steps, times = (c_double * n)(), (c_int64 * n)(), (c_int64 * n)()
    got = fn(observer._CosimObserver__ptr, slave, ref, 0, n, values, steps, times)
    if got < 0 or (exact and got != n):
        raise RuntimeError(f"libcosim returned {got} of {n} samples")
    return (np.array(times[:got], dtype=np.int64), np.array(steps[:got], dtype=np.int64),
            np.array(values[:got]))


def run_libcosim(
    tow_fmu=common.TOW_FMU,
    ship_fmu=None,
    stop_time=common.STOP_TIME,
    step=common.STEP,
    two_way=False,
    ship_params=None,
    tow_params=None,
    log_level="WARNING",
    connections="group",
    recorded=None,
):
    """Run the coupled system in libcosim; return the same dict as run_fmpy().
    connections: "group" (the VariableGroupConnection), "single" or "velocity" (see
    write_osp_config). recorded: {key: (instance, variable)} to record instead of
    common.RECORDED (inputs read back after each step are the values the FMU used over it)."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    ship_fmu = ship_fmu or common.ensure_ship_fmu()
    n = common.n_steps(stop_time, step)
    log_output_level(CosimLogLevel[log_level])
    with tempfile.TemporaryDirectory() as tmp:
        cfg = write_osp_config(Path(tmp) / "OspSystemStructure.xml", tow_fmu, ship_fmu, step, two_way,
                               ship_params, tow_params, connections)
        execution = CosimExecution.from_osp_config_file(str(cfg))
        observer = CosimObserver.create_time_series(buffer_size=n + 10)
        execution.add_observer(observer)
        index = {name: execution.slave_index_from_instance_name(name) for name in ("ship", "tow")}
        refs = {
            name: {v.name.decode(): v.reference for v in execution.slave_variables(i)}
            for name, i in index.items()
        }
        recorded = common.RECORDED if recorded is None else recorded
        for who, var in recorded.values():
            observer.start_time_series(index[who], refs[who][var], CosimVariableType.REAL)
        step_ns = int(round(step * 1e9))
        if not execution.simulate_until(n * step_ns):
            from libcosimpy._internal import get_last_error_message

            raise RuntimeError(f"libcosim simulation failed: {get_last_error_message()}")
        out = {}
        for key, (who, var) in recorded.items():
            times, steps, values = _real_samples(observer, index[who], refs[who][var], n + 1)
            if not np.array_equal(steps, np.arange(n + 1)):
                raise RuntimeError(f"unexpected step numbers from libcosim for {key}")
            out["time"] = times * 1e-9
            out[key] = values
        del observer, execution
    return out


def main(argv=None):
    common.cli(run_libcosim, __doc__, argv)


if __name__ == "__main__":
    main()
