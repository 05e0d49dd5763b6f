"""The two-way coupled system (ship surge driven by the tow force) run by libcosim's ECCO
algorithm (energy-conservation-based adaptive step control; libcosimpy
CosimAlgorithm.create_ecco_algorithm / add_power_bond) with the tow point's surge as the
power bond, against libcosim's fixed-step algorithm at 0.01, 0.05 and 0.1 s.

The power bond: TowedSystem's output towPoint.force.x (the force the towline exerts on the
ship) and input towPoint.velocity.x (the tow point's velocity), ShipMotion's output
towPoint.velocity.x and input towForce.x. Both products force x velocity are the power the
towline delivers to the ship (about -380 kW while towing at 20 kn: the ship delivers it to
the line). Per step k (t_k -> t_k+1, h_k) ECCO compares the two sides' powers with the
values each FMU used and produced over the step:

    P_tow,k  = F_x(t_k+1) u_x(t_k)        (TowedSystem: its new output x the input it used)
    P_ship,k = v_x(t_k+1) F_in(t_k)       (ShipMotion: the same)

and sets the next step from |P_tow,k - P_ship,k| h_k (a PI controller). `energy()` here sums
the same products into E_tow = sum P_tow,k h_k and E_ship = sum P_ship,k h_k; their
difference is the energy residual of the bond (zero for an exact exchange).

The system has the six connections of the full tow-point port (velocities ship -> tow, forces
tow -> ship, as OspSystemStructure.xml), but the power bond is the surge axis only. libcosim's
bonds are scalar (add_power_bond takes one input and one output of each side), so the heave and
sway would be two more bonds. They are left out: X is the only axis along which the ship's motion
depends on the force it receives (ShipMotion's heave and sway are prescribed and ignore
towForce.y and .z), so a heave or sway bond would measure the sampling of the force against a
motion that does not answer it, not an exchange of energy between two models.

libcosim's ECCO never rejects or repeats a step: it only chooses the next step size. It
needs from the FMUs variable communication steps (TowedSystem: canHandleVariableCommunication-
StepSize="true"; its step ends are rounded to whole nanoseconds, as libcosim's clock) and
nothing else (no fmi2GetFMUstate, no step rejection).

The ECCO parameters are those of ECCO_PARAMS (see examples/coupling/README.md, "ECCO").

Usage:  python run_ecco.py [--stop 120]      (prints the comparison table)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import coupling_common as common  # noqa: E402
from run_libcosim import _real_samples  # noqa: E402

# libcosim's ECCO error estimate per step is e / (abs_tolerance + rel_tolerance * e), e = the
# largest bond's energy residual |P_a - P_b| h of the step [J]: with rel_tolerance << 1 the
# absolute tolerance is the residual per step the controller steers to.
ECCO_PARAMS = dict(
    safety_factor=0.8,
    step_size=0.01,
    min_step_size=0.005,
    max_step_size=0.1,
    min_change_rate=0.99,
    max_change_rate=1.01,
    abs_tolerance=50.0,
    rel_tolerance=1e-6,
    p_gain=0.2,
    i_gain=0.15,
)
FIXED_STEPS = (0.01, 0.02, 0.05, 0.1)  # 0.02 s: about ECCO's median step
# rate_sweep(): the same tolerance with wider bounds on the step's change per step
RATE_SWEEP = ((0.95, 1.05), (0.98, 1.02), (0.99, 1.01))

# what is recorded: key -> (instance, variable)
RECORDED = {
    "tow.force.x": ("tow", "towPoint.force.x"),
    "tow.velocity.x": ("tow", "towPoint.velocity.x"),  # an input: read back after each step
    "ship.velocity.x": ("ship", "towPoint.velocity.x"),
    "ship.velocity.y": ("ship", "towPoint.velocity.y"),
    "ship.towForce.x": ("ship", "towForce.x"),  # the input
    "towPoint.tension": ("tow", "towPoint.tension"),
    "body.position.x": ("tow", "body.position.x"),
    "body.position.y": ("tow", "body.position.y"),
    "ship.speed": ("ship", "ship.speed"),
    "tow.position.y": ("tow", "towPoint.position.y"),  # the tow point TowedSystem integrates
    "ship.displacement.y": ("ship", "towPoint.displacement.y"),  # the ship's (exact)
}
MAX_SAMPLES = 200_000


def run(tow_fmu=common.TOW_FMU, ship_fmu=None, stop_time=common.STOP_TIME, step=None, ecco=None,
        ship_params=None, log_level="WARNING"):
    """Run the two-way system in libcosim for stop_time seconds, either fixed-step (`step` in s)
    or with ECCO (`ecco`: a dict of EccoParams fields, ECCO_PARAMS by default when step is
    None). Returns {"time": s, key: values for RECORDED}, one sample per communication point."""
    from libcosimpy.CosimAlgorithm import CosimAlgorithm, EccoParams
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy._internal import get_last_error_message

    log_output_level(CosimLogLevel[log_level])
    ship_fmu = ship_fmu or common.ensure_ship_fmu()
    algorithm = None
    if step is None:
        algorithm = CosimAlgorithm.create_ecco_algorithm(EccoParams(**(ecco or ECCO_PARAMS)))
        execution = CosimExecution.from_algorithm(algorithm)
    else:
        execution = CosimExecution.from_step_size(int(round(step * 1e9)))
    slaves = {"ship": CosimLocalSlave(fmu_path=str(ship_fmu), instance_name="ship"),
              "tow": CosimLocalSlave(fmu_path=str(tow_fmu), instance_name="tow")}
    index = {name: execution.add_local_slave(s) for name, s in slaves.items()}
    refs = {name: {v.name.decode(): v.reference for v in execution.slave_variables(i)}
            for name, i in index.items()}
    for var, value in {"twoWay": True, **(ship_params or {})}.items():
        setter = execution.boolean_initial_value if isinstance(value, bool) else execution.real_initial_value
        if not setter(index["ship"], refs["ship"][var], value):
            raise RuntimeError(f"cannot set ship {var}: {get_last_error_message()}")

    def connect(src, src_var, dst, dst_var):
        rc = execution.connect_real_variables(index[src], refs[src][src_var], index[dst], refs[dst][dst_var])
        if rc < 0:
            raise RuntimeError(f"cannot connect {src}.{src_var} -> {dst}.{dst_var}: {get_last_error_message()}")

    for ship_var, tow_var in common.VELOCITY_CONNECTIONS:
        connect("ship", ship_var, "tow", tow_var)
    for tow_var, ship_var in common.FORCE_CONNECTIONS:
        connect("tow", tow_var, "ship", ship_var)
    if algorithm is not None:
        rc = algorithm.add_power_bond(index["tow"], refs["tow"]["towPoint.force.x"],
                                      refs["tow"]["towPoint.velocity.x"], index["ship"],
                                      refs["ship"]["towPoint.velocity.x"], refs["ship"]["towForce.x"])
        if rc < 0:
            raise RuntimeError(f"cannot add the power bond: {get_last_error_message()}")
    observer = CosimObserver.create_time_series(buffer_size=MAX_SAMPLES)
    execution.add_observer(observer)
    for who, var in RECORDED.values():
        observer.start_time_series(index[who], refs[who][var], CosimVariableType.REAL)
    if not execution.simulate_until(int(round(stop_time * 1e9))):
        raise RuntimeError(f"libcosim simulation failed: {get_last_error_message()}")
    out = {}
    for key, (who, var) in RECORDED.items():
        times, steps, values = _real_samples(observer, index[who], refs[who][var], MAX_SAMPLES, exact=False)
        if len(times) >= MAX_SAMPLES or not np.array_equal(steps, np.arange(len(steps))):
            raise RuntimeError(f"unexpected samples from libcosim for {key}")
        out["time"] = times * 1e-9
        out[key] = values
    del observer, execution, algorithm
    return out


def energy(r):
    """The bond's energies from a run's samples: per step k the two sides' powers (module
    docstring), their sums E_tow, E_ship [J] (cumulative, one value per step), the residual
    E_tow - E_ship and the absolute residual sum |P_tow - P_ship| h (what ECCO controls)."""
    t = r["time"]
    h = np.diff(t)
    # An input read back after a step (sample k+1) is the value the FMU used over it, which the
    # other FMU output at t_k: sample k+1 holds both of a side's factors, as ECCO reads them.
    p_tow = r["tow.force.x"][1:] * r["tow.velocity.x"][1:]
    p_ship = r["ship.velocity.x"][1:] * r["ship.towForce.x"][1:]
    return {
        "h": h,
        "p_tow": p_tow,
        "p_ship": p_ship,
        "E_tow": np.cumsum(p_tow * h),
        "E_ship": np.cumsum(p_ship * h),
        "residual": np.cumsum((p_tow - p_ship) * h),
        "abs_residual": np.cumsum(np.abs(p_tow - p_ship) * h),
    }


def deviation(r, ref, key, after=0.0):
    """max |r - ref| over r's sample times from `after` s to ref's end (ECCO's last step may
    pass the stop time), ref linearly interpolated."""
    t = r["time"]
    sel = (t >= after) & (t <= ref["time"][-1])
    return float(np.max(np.abs(r[key][sel] - np.interp(t[sel], ref["time"], ref[key]))))


def study(tow_fmu=common.TOW_FMU, ship_fmu=None, stop_time=common.STOP_TIME, ship_params=None):
    """ECCO and the fixed steps: {name: (run, energy)}."""
    ship_fmu = ship_fmu or common.ensure_ship_fmu()
    runs = {"ecco": run(tow_fmu, ship_fmu, stop_time, ship_params=ship_params)}
    for h in FIXED_STEPS:
        runs[f"fixed {h}"] = run(tow_fmu, ship_fmu, stop_time, step=h, ship_params=ship_params)
    return {k: (r, energy(r)) for k, r in runs.items()}


def rate_sweep(tow_fmu=common.TOW_FMU, ship_fmu=None, stop_time=60.0):
    """ECCO_PARAMS with the change-rate bounds of RATE_SWEEP: prints steps and the deviation
    from the fixed 0.01-s run."""
    ship_fmu = ship_fmu or common.ensure_ship_fmu()
    ref = run(tow_fmu, ship_fmu, stop_time, step=0.01)
    print("| min / max change rate | steps | vs fixed 0.01: tension [N] / body y [m] |\n| --- | --- | --- |")
    for lo, hi in RATE_SWEEP:
        r = run(tow_fmu, ship_fmu, stop_time, ecco=dict(ECCO_PARAMS, min_change_rate=lo, max_change_rate=hi))
        print(f"| {lo} / {hi} | {len(r['time']) - 1} | {deviation(r, ref, 'towPoint.tension'):.0f} / "
              f"{deviation(r, ref, 'body.position.y'):.3f} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop", type=float, default=common.STOP_TIME)
    ap.add_argument("--tow-fmu", default=str(common.TOW_FMU))
    ap.add_argument("--sweep", action="store_true", help="also run rate_sweep() (60 s)")
    args = ap.parse_args(argv)
    res = study(args.tow_fmu, stop_time=args.stop)
    ref = res["fixed 0.01"][0]
    print("| run | steps | step min / median / max [s] | E_tow [MJ] | residual E_tow - E_ship [J] "
          "| sum abs residual [J] | vs fixed 0.01: tension [N] / body x [m] / body y [m] |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, (r, e) in res.items():
        h = e["h"]
        dev = " / ".join(f"{deviation(r, ref, k):.3g}" for k in ("towPoint.tension", "body.position.x",
                                                                  "body.position.y"))
        print(f"| {name} | {len(h)} | {h.min():.4f} / {np.median(h):.4f} / {h.max():.4f} | "
              f"{e['E_tow'][-1] * 1e-6:.4f} | {e['residual'][-1]:.1f} | {e['abs_residual'][-1]:.1f} | {dev} |")
    r, e = res["ecco"]
    t = r["time"][1:]
    print("\n| window | ECCO steps | step min / mean / max [s] | abs residual [J] | vs fixed 0.01: tension [N] / body y [m] |"
          "\n| --- | --- | --- | --- | --- |")
    for a in np.arange(0.0, args.stop, 10.0):
        w = (t > a) & (t <= a + 10.0)
        if w.any():
            win = {k: v[1:][w] for k, v in r.items()}
            dev = (f"{deviation(win, ref, 'towPoint.tension'):.0f} / {deviation(win, ref, 'body.position.y'):.3f}"
                   if (win["time"] <= ref["time"][-1]).any() else "")
            print(f"| {a:.0f}-{a + 10:.0f} s | {w.sum()} | {e['h'][w].min():.4f} / {e['h'][w].mean():.4f} / "
                  f"{e['h'][w].max():.4f} | {np.sum(np.abs(e['p_tow'] - e['p_ship'])[w] * e['h'][w]):.0f} | {dev} |")
    if args.sweep:
        print()
        rate_sweep(args.tow_fmu, stop_time=min(args.stop, 60.0))
    return res


if __name__ == "__main__":
    main()
