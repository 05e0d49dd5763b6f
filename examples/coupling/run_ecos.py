"""Ship-motion FMU + TowedSystem FMU co-simulated with ecos (ecospy).

The system is built with ecospy's structure API (EcosSimulationStructure):
two models, three real connections ship.towPoint.velocity.{x,y,z} ->
tow.towPoint.velocity.{x,y,z} (plus tow.towPoint.force.{x,y,z} -> ship.towForce.{x,y,z}
when two_way=True) and a parameter set.

ecos' fixed-step algorithm is the same Jacobi scheme as libcosim's: each step
every model steps from t_k with inputs from outputs at t_k, then the
connections transfer. Before the first step ecos transfers the connections in
initialization mode (once per model), exits initialization mode and transfers
once more, exactly like run_fmpy.py and libcosim.

ecospy's native library needs Intel TBB at run time (Debian: libtbb12).

Usage:  python run_ecos.py [--stop 120] [--step 0.05] [--two-way]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import coupling_common as common  # noqa: E402


def run_ecos(
    tow_fmu=common.TOW_FMU,
    ship_fmu=None,
    stop_time=common.STOP_TIME,
    step=common.STEP,
    two_way=False,
    ship_params=None,
    tow_params=None,
    log_level="warn",
):
    """Run the coupled system in ecos; return the same dict as run_fmpy()."""
    from ecospy import EcosSimulation, EcosSimulationStructure
    from ecospy.lib import EcosLib

    ship_fmu = ship_fmu or common.ensure_ship_fmu()
    n = common.n_steps(stop_time, step)
    EcosLib.set_log_level(log_level)

    params = {f"ship::{k}": v for k, v in {"twoWay": bool(two_way), **(ship_params or {})}.items()}
    params.update({f"tow::{k}": v for k, v in (tow_params or {}).items()})

    out = {"time": np.empty(n + 1)}
    out.update({k: np.empty(n + 1) for k in common.RECORDED})
    with EcosSimulationStructure() as ss:
        ss.add_model("ship", str(Path(ship_fmu).resolve()))
        ss.add_model("tow", str(Path(tow_fmu).resolve()))
        for a, b in common.VELOCITY_CONNECTIONS:
            ss.make_real_connection(f"ship::{a}", f"tow::{b}")
        if two_way:
            for a, b in common.FORCE_CONNECTIONS:
                ss.make_real_connection(f"tow::{a}", f"ship::{b}")
        if not ss.add_parameter_set("initial", params):
            raise RuntimeError("ecos: could not add the parameter set")

        with EcosSimulation(structure=ss, step_size=step) as sim:

            def record(k):
                out["time"][k] = sim.get_time()
                for key, (who, var) in common.RECORDED.items():
                    out[key][k] = sim.get_real(f"{who}::{var}")

            if sim.init(0, "initial") is False:
                raise RuntimeError("ecos: init failed")
            record(0)
            for k in range(n):
                sim.step(1)
                record(k + 1)
            sim.terminate()
    return out


def main(argv=None):
    common.cli(run_ecos, __doc__, argv)


if __name__ == "__main__":
    main()
