"""One coupled run (ship FMU -> TowedSystem FMU) in a Dask worker process.

Each worker thread keeps one instance of each FMU (fmpy FMU2Slave) for the life of
the process and resets it between runs (`fmi2Reset`), instantiating again only when
reset fails (e.g. after a fatal error). Every run sets every parameter it depends
on, so a run's result does not depend on what the instance ran before: a fresh
instance and a reset one give the same bits (tested). A refused step (fmi2Discard
or fmi2Error, e.g. a slack cable) ends the run with status "slack" or "failed" and
the FMU's own message; it is a result, not an exception.

Coupling: Gauss-Seidel, ship first. Step k: the ship steps t_k -> t_k+1, its
tow-point velocity at t_k+1 is set on TowedSystem, which steps t_k -> t_k+1 and
ramps its input linearly from v(t_k) to v(t_k+1) over the step. The one-way
coupling has no feedback, so this is exact up to the linear interpolation of the
velocity within a step (no one-step delay, unlike a Jacobi master)."""

from __future__ import annotations

import atexit
import hashlib
import os
import re
import shutil
import threading
import time
import zipfile

import numpy as np

from . import stats

KNOT = 1852.0 / 3600.0
_LOCAL = threading.local()
_STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]


def fingerprint(path) -> str:
    """sha256 of an FMU's binaries, resources and model description (without the
    guid and generation time, which pythonfmu draws anew at every build)."""
    h = hashlib.sha256()
    with zipfile.ZipFile(path) as z:
        for name in sorted(z.namelist()):
            if name.endswith("/") or not (name.startswith(("binaries/", "resources/")) or name == "modelDescription.xml"):
                continue
            data = z.read(name)
            if name == "modelDescription.xml":
                data = re.sub(rb'\s(guid|generationDateAndTime)="[^"]*"', b"", data)
            h.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    return h.hexdigest()


class FmuInstance:
    """An FMU2Slave with its logger, name look-up and lifecycle (instantiate once, reset later)."""

    def __init__(self, path, name):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, defaultCallbacks

        self.path = str(path)
        self.md = read_model_description(self.path)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.dir = extract(self.path)
        atexit.register(shutil.rmtree, self.dir, True)
        self.messages = []

        def logger(component, instance_name, status, category, message):
            text = message.decode(errors="replace") if message else ""
            self.messages.append((status, text))

        self._logger = fmi2CallbackLoggerTYPE(logger)  # kept alive with the instance
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self.callbacks.freeMemory = defaultCallbacks.freeMemory
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.instantiated = False
        self.used = False
        self.instantiations = 0
        self.resets = 0

    def prepare(self):
        """Make the instance ready for setupExperiment: instantiate the first time, reset later.
        Returns True when it was (re)instantiated."""
        self.messages.clear()
        if self.instantiated and self.used:
            try:
                self.fmu.reset()
                self.resets += 1
                self.used = False
                return False
            except Exception:
                try:
                    self.fmu.freeInstance()
                except Exception:
                    pass
                self.instantiated = False
        if not self.instantiated:
            self.fmu.instantiate(callbacks=self.callbacks, loggingOn=False)
            self.instantiated = True
            self.instantiations += 1
        self.used = False
        return True

    def vr(self, name):
        return self.vars[name].valueReference

    def set(self, name, value):
        v = self.vars[name]
        if v.type == "Real":
            self.fmu.setReal([v.valueReference], [float(value)])
        elif v.type == "Integer" or v.type == "Enumeration":
            self.fmu.setInteger([v.valueReference], [int(value)])
        elif v.type == "Boolean":
            self.fmu.setBoolean([v.valueReference], [bool(value)])
        else:
            self.fmu.setString([v.valueReference], [str(value)])

    def last_error(self, default):
        """The FMU's last message at Discard level or above (else at any level), else default."""
        for level in (2, 0):
            for status, text in reversed(self.messages):
                if status >= level and text:
                    return text
        return default


def _instances(tow_path, tow_sha, ship_path, ship_sha):
    cache = getattr(_LOCAL, "fmus", None)
    if cache is None:
        cache = _LOCAL.fmus = {}
    out = []
    for role, path, sha in (("tow", tow_path, tow_sha), ("ship", ship_path, ship_sha)):
        key = (role, path, sha)
        if key not in cache:
            if not os.path.isfile(path):
                raise FileNotFoundError(f"{role} FMU {path} is not on this worker (host {os.uname().nodename}): "
                                        "the FMUs must be on a file system every worker sees")
            if fingerprint(path) != sha:
                raise RuntimeError(f"{role} FMU {path} on host {os.uname().nodename} differs from the client's")
            for k in [k for k in cache if k[0] == role]:
                del cache[k]  # one instance per FMU kind and thread
            cache[key] = FmuInstance(path, f"{role}-{os.getpid()}")
        out.append(cache[key])
    return out


def ship_parameters(task) -> dict:
    inp = task["inputs"]
    p = dict(task["ship_parameters"])
    p.update({
        "U": inp["speed_kn"] * KNOT,
        "twoWay": False,
        "wave.spectrum": 1,
        "wave.Hs": inp["hs_m"],
        "wave.Tp": inp["tp_s"],
        "wave.gamma": inp["gamma"],
        "wave.heading": inp["heading_deg"],
        "wave.seed": inp["seed"],
        "wave.components": task["components"],
        "wave.buildup": task["buildup_s"],
    })
    return p


VELOCITY = ("towPoint.velocity.x", "towPoint.velocity.y", "towPoint.velocity.z")
RECORDED = ("towPoint.tension", "body.position.y", "body.velocity.y", "body.layback")


def coupled_run(tow: FmuInstance, ship: FmuInstance, task, record=(), record_tow=()):
    """Run one study run on prepared instances. Returns (status, message, end time, arrays)
    with arrays = {name: values at t_0..t_n} of RECORDED and record_tow (TowedSystem outputs)
    and of `record` (ship outputs, prefixed "ship."); NaN after a refused step."""
    from fmpy.fmi1 import FMICallException

    h = task["step_s"]
    n = task["n_steps"]
    tow_names = list(RECORDED) + [x for x in record_tow if x not in RECORDED]
    ship_names = list(record)
    tow_out = [tow.vr(x) for x in tow_names]
    ship_out = [ship.vr(x) for x in ship_names]
    ship_vel = [ship.vr(x) for x in VELOCITY]
    tow_in = [tow.vr(x) for x in VELOCITY]
    nt = len(tow_out)
    data = np.full((n + 1, nt + len(ship_out)), np.nan)
    tow.used = ship.used = True
    stage, t = "ship", 0.0
    try:
        ship.fmu.setupExperiment(startTime=0.0, stopTime=n * h)
        ship.fmu.enterInitializationMode()
        for k, v in ship_parameters(task).items():
            ship.set(k, v)
        ship.fmu.exitInitializationMode()
        stage = "tow"
        tow.fmu.setupExperiment(startTime=0.0, stopTime=n * h)
        tow.fmu.enterInitializationMode()
        for k, v in task["parameters"].items():
            tow.set(k, v)
        tow.fmu.setReal(tow_in, ship.fmu.getReal(ship_vel))
        tow.fmu.exitInitializationMode()
        data[0, :nt] = tow.fmu.getReal(tow_out)
        if ship_out:
            data[0, nt:] = ship.fmu.getReal(ship_out)
        for k in range(n):
            t = k * h
            stage = "ship"
            ship.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            tow.fmu.setReal(tow_in, ship.fmu.getReal(ship_vel))
            stage = "tow"
            tow.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            data[k + 1, :nt] = tow.fmu.getReal(tow_out)
            if ship_out:
                data[k + 1, nt:] = ship.fmu.getReal(ship_out)
        status, message, end = "ok", "", n * h
    except FMICallException as e:
        inst = tow if stage == "tow" else ship
        what = f"{e.function} returned {_STATUS[e.status] if 0 <= e.status < 6 else e.status}"
        message = f"{'TowedSystem' if stage == 'tow' else 'ShipMotion'} at t = {t:.6g} s: {inst.last_error(what)}"
        status = "slack" if "slack" in message.lower() else "failed"
        end = t
    arrays = {name: data[:, i] for i, name in enumerate(tow_names)}
    arrays.update({"ship." + name: data[:, nt + i] for i, name in enumerate(ship_names)})
    return status, message, end, arrays


def run_one(task):
    """The Dask task: one run. Returns {"row": the results.csv row, "meta": timing and
    instance information (not part of the results)}."""
    t0 = time.perf_counter()
    tow, ship = _instances(task["tow_fmu"], task["tow_sha"], task["ship_fmu"], task["ship_sha"])
    fresh_tow = tow.prepare()
    fresh_ship = ship.prepare()
    t1 = time.perf_counter()
    status, message, end, arrays = coupled_run(tow, ship, task)
    t2 = time.perf_counter()
    row = dict(key=task["key"], **task["inputs"], status=status, message=message, end_s=end)
    if status == "ok":
        k0 = int(np.ceil(task["buildup_s"] / task["step_s"] - 1e-9))
        row.update(stats.run_statistics(arrays["towPoint.tension"][k0:], arrays["body.position.y"][k0:],
                                        arrays["body.velocity.y"][k0:], arrays["body.layback"][k0:],
                                        task["step_s"]))
    else:
        row.update({c: float("nan") for c in stats.RUN_COLUMNS})
    meta = dict(key=task["key"], pid=os.getpid(), host=os.uname().nodename, prepare_s=t1 - t0, run_s=t2 - t1,
                fresh_tow=fresh_tow, fresh_ship=fresh_ship, simulated_s=end)
    return {"row": row, "meta": meta}


def worker_memory():
    """Resident set size of this process [bytes] (for the benchmark)."""
    import psutil

    return psutil.Process().memory_info().rss
