"""Ship-motion FMU + TowedSystem FMU co-simulated with a plain fmpy master.

Master algorithm (the same fixed-step Jacobi scheme libcosim and ecos use):

  * instantiate, setupExperiment(0), parameters, enterInitializationMode;
  * in initialization mode pass outputs -> inputs (repeated once per FMU, as
    libcosim/ecos do), exitInitializationMode, pass outputs -> inputs again;
  * for k = 0..N-1: every FMU does doStep(t_k, h) with the inputs taken from
    the outputs at t_k; only then are outputs(t_{k+1}) passed to the inputs.

Usage:  python run_fmpy.py [--stop 120] [--step 0.05] [--two-way]
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi2 import defaultCallbacks

sys.path.insert(0, str(Path(__file__).resolve().parent))
import coupling_common as common  # noqa: E402

_LABELS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"]


class _Instance:
    """One FMU instance with name -> (type, value reference) look-up."""

    def __init__(self, fmu_path, name, log):
        self.name = name
        self.md = read_model_description(str(fmu_path), validate=True)
        self.dir = extract(str(fmu_path))
        self.vars = {v.name: v for v in self.md.modelVariables}

        def logger(component, instance_name, status, category, message):
            log.append(
                f"[{_LABELS[status] if 0 <= status < 6 else status}] "
                f"{instance_name.decode(errors='replace') if instance_name else name}: "
                f"{message.decode(errors='replace') if message else ''}"
            )

        self._logger = fmi2CallbackLoggerTYPE(logger)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self.callbacks.freeMemory = defaultCallbacks.freeMemory
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )

    def vr(self, var):
        return self.vars[var].valueReference

    def set(self, var, value):
        v = self.vars[var]
        if v.type == "Real":
            self.fmu.setReal([v.valueReference], [float(value)])
        elif v.type == "Boolean":
            self.fmu.setBoolean([v.valueReference], [bool(value)])
        elif v.type in ("Integer", "Enumeration"):
            self.fmu.setInteger([v.valueReference], [int(value)])
        else:
            self.fmu.setString([v.valueReference], [str(value)])

    def get_real(self, var):
        return self.fmu.getReal([self.vr(var)])[0]

    def close(self):
        try:
            self.fmu.terminate()
        finally:
            self.fmu.freeInstance()
            shutil.rmtree(self.dir, ignore_errors=True)


def communication_points(n, step, time_arithmetic="fixed"):
    """Communication points t_0..t_n and step sizes h_0..h_{n-1} passed to doStep.

    "fixed" (ecos, and most hand-written masters): h_k = step exactly,
        t_{k+1} = t_k + step accumulated in double, as ecos does.
    "libcosim": libcosim keeps time as integer nanoseconds and converts with
        t_k = (k * step_ns) / 1e9 and h_k = t_{k+1} - t_k, so h_k differs from
        0.05 by an ulp at many steps.
    """
    if time_arithmetic == "fixed":
        times = [0.0]
        for _ in range(n):
            times.append(times[-1] + step)
        return times, [step] * n
    if time_arithmetic == "libcosim":
        step_ns = int(round(step * 1e9))
        times = [(k * step_ns) / 1e9 for k in range(n + 1)]
        return times, [times[k + 1] - times[k] for k in range(n)]
    raise ValueError(f"unknown time_arithmetic {time_arithmetic!r}")


def run_fmpy(
    tow_fmu=common.TOW_FMU,
    ship_fmu=None,
    stop_time=common.STOP_TIME,
    step=common.STEP,
    two_way=False,
    ship_params=None,
    tow_params=None,
    log=None,
    time_arithmetic="fixed",
):
    """Run the coupled system; return a dict of numpy arrays: "time" and
    common.RECORDED (tow.body.position.{x,y,z}, tow.towPoint.tension, ...),
    sampled at t_k = k*step, k = 0..N (index 0 is the state after initialization).
    FMU log messages are appended to `log` (a list) when given.
    time_arithmetic: see communication_points()."""
    ship_fmu = ship_fmu or common.ensure_ship_fmu()
    log = [] if log is None else log
    n = common.n_steps(stop_time, step)
    ship = _Instance(ship_fmu, "ship", log)
    tow = _Instance(tow_fmu, "tow", log)
    inst = {"ship": ship, "tow": tow}
    connections = [(ship, a, tow, b) for a, b in common.VELOCITY_CONNECTIONS]
    if two_way:
        connections += [(tow, a, ship, b) for a, b in common.FORCE_CONNECTIONS]
    params = {"ship": dict(ship_params or {}), "tow": dict(tow_params or {})}
    params["ship"].setdefault("twoWay", bool(two_way))

    def transfer():
        values = [src.get_real(a) for src, a, _, _ in connections]
        for (_, _, dst, b), value in zip(connections, values):
            dst.set(b, value)

    out = {"time": np.empty(n + 1)}
    out.update({k: np.empty(n + 1) for k in common.RECORDED})

    def record(k, t):
        out["time"][k] = t
        for key, (who, var) in common.RECORDED.items():
            out[key][k] = inst[who].get_real(var)

    try:
        for i in (ship, tow):
            i.fmu.instantiate(callbacks=i.callbacks, loggingOn=False)
            i.fmu.setupExperiment(startTime=0.0)
            for name, value in params[i.name].items():
                i.set(name, value)
            i.fmu.enterInitializationMode()
        for _ in inst:  # propagate initial values, as libcosim / ecos do
            transfer()
        for i in (ship, tow):
            i.fmu.exitInitializationMode()
        transfer()
        times, sizes = communication_points(n, step, time_arithmetic)
        record(0, times[0])
        for k in range(n):
            for i in (ship, tow):  # Jacobi: both step with inputs from t_k
                try:
                    i.fmu.doStep(currentCommunicationPoint=times[k], communicationStepSize=sizes[k])
                except Exception as e:
                    raise common.StepFailed(i.name, times[k], f"{e}; FMU log: {' | '.join(log[-3:])}") from e
            transfer()
            record(k + 1, times[k + 1])
    finally:
        for i in (tow, ship):
            i.close()
    return out


def main(argv=None):
    common.cli(run_fmpy, __doc__, argv)


if __name__ == "__main__":
    main()
