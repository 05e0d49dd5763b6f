"""Drive the packaged fmu/TowedSystem.fmu through fmpy as a performance-minded master would.

One instance per run: parameters set by name in initialization mode, the tow-point velocity
given as samples at the step ends, and a lean loop of the three C functions a co-simulation
step needs (fmi2SetReal, fmi2DoStep, fmi2GetReal): the ctypes functions fmpy loaded, with
fmpy's own argument types, called on preallocated ctypes arrays, the status checked in the
loop (as fmpy's wrapper does: above fmi2Warning ends the run) and each step's outputs kept
as a list (``x_out[:]``), turned into arrays after the timed loop. fmpy's bound methods
(``f.fmi2DoStep`` ...) call the same functions through a Python wrapper (a dictionary look-up,
its call logger and status checks): about 2 000 instructions more per call, 6 000 per step,
beside the ≈ 27 000 of the three ctypes calls and the loop themselves (callgrind, 10
segments). That Python side, 2–3 µs per step, is part of the wall time measured: ask only
for the outputs you use (``outputs``).

The FMU ramps the tow-point velocity linearly over each step from its value at the end of
the previous step to the value set before the step (README, "Communication step and
inputs"), so setting ``velocity[k + 1]`` before ``doStep(t_k, dt)`` makes it follow the
piecewise-linear interpolant of the samples; ``velocity[0]`` is the input at
initialisation (the steady tow it starts from).

A refused step (status Discard or Error, e.g. a slack line) ends the run: the arrays are
cut at the last completed step and the FMU's log messages are returned with it.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Real, fmi2True,
                       fmi2ValueReference, fmi2Warning)

REPO = Path(__file__).resolve().parents[2]
FMU = REPO / "fmu" / "TowedSystem.fmu"

#: Outputs recorded by default (one column each in the result).
OUTPUTS = ("body.position.x", "body.position.y", "body.position.z", "towPoint.tension",
           "body.tension", "towPoint.position.x", "towPoint.position.y", "towPoint.position.z")


class Fmu:
    """The FMU's model description and an extracted copy (extracted once, reused)."""

    def __init__(self, path=FMU, unzipped=None):
        self.path = Path(path)
        self.md = read_model_description(str(self.path))
        self.unzipped = str(unzipped) if unzipped is not None else extract(str(self.path))
        self.vars = {v.name: v for v in self.md.modelVariables}

    def run(self, velocity, dt, params=None, outputs=OUTPUTS, instance="driver"):
        """Step the FMU from t = 0 with the tow-point velocity samples ``velocity``
        ((n + 1, 3), our frame, at t_k = k dt) and fixed step ``dt``.

        Returns a dict: ``t`` (m + 1,), one array per output name (m + 1,) with m ≤ n the
        steps completed, ``wall`` (seconds spent in the stepping loop), ``error`` (None, or
        the refused step's time and the FMU's log messages)."""
        velocity = np.asarray(velocity, dtype=float)
        n = len(velocity) - 1
        messages = []

        def log(env, name, status, category, message):
            messages.append(message.decode(errors="replace"))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(0)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(0)
        f = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipped,
                      modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance)
        f.instantiate(callbacks=cb)
        try:
            f.setupExperiment(startTime=0.0)
            f.enterInitializationMode()
            for name, value in (params or {}).items():
                v = self.vars[name]
                if v.type == "Integer":
                    f.setInteger([v.valueReference], [int(value)])
                else:
                    f.setReal([v.valueReference], [float(value)])
            vin = [self.vars[f"towPoint.velocity.{a}"].valueReference for a in "xyz"]
            f.setReal(vin, [float(x) for x in velocity[0]])
            f.exitInitializationMode()
            vout = [self.vars[name].valueReference for name in outputs]
            m = len(vout)
            rows = [f.getReal(vout)]
            keep = rows.append
            c = f.component
            # fmpy's ctypes functions (argument types set by fmpy), without its Python wrapper
            set_real, do_step, get_real = f.dll.fmi2SetReal, f.dll.fmi2DoStep, f.dll.fmi2GetReal
            r_in, r_out = (fmi2ValueReference * 3)(*vin), (fmi2ValueReference * m)(*vout)
            x_in, x_out = (fmi2Real * 3)(), (fmi2Real * m)()
            v_next = velocity[1:].tolist()
            error = None
            start = time.perf_counter()
            for k in range(n):
                x_in[0], x_in[1], x_in[2] = v_next[k]
                status = set_real(c, r_in, 3, x_in)
                if status <= fmi2Warning:
                    status = do_step(c, k * dt, dt, fmi2True)
                if status <= fmi2Warning:
                    status = get_real(c, r_out, m, x_out)
                if status > fmi2Warning:
                    error = {"time": k * dt, "status": status, "messages": list(messages)}
                    break
                keep(x_out[:])
            wall = time.perf_counter() - start
            if error is None:
                f.terminate()
        finally:
            f.freeInstance()
        rows = np.array(rows, dtype=float).reshape(-1, m)
        done = len(rows) - 1
        out = {name: rows[:, i] for i, name in enumerate(outputs)}
        out.update(t=np.arange(done + 1) * dt, wall=wall, error=error)
        return out
