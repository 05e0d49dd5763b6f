"""Issue 3: the packaged fmu/TowedSystem.fmu driven with fmpy as a user would: validation,
simulate_fmu against the core library, FMU state, several instances, variable steps, reset,
and every kind of wrong call (error status, a log message, the process survives)."""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE,
                       fmi2CallbackFreeMemoryTYPE, fmi2LastSuccessfulTime, fmi2Terminated, fmi2DoStepStatus)
from fmpy.validation import validate_fmu

V0 = 10.2889
STOP = 60.0
DT = 0.1


def velocity(t):
    """A smooth manoeuvre: surge and heave oscillation (0.3 m, 0.8 m, period 8 s) plus a slow
    lateral drift. Mild enough for inputs held constant over 0.1-s steps: every step is a jump
    of the tow-point velocity, which an inextensible line answers with a tension spike (the
    paper's 3-m heave at 0.1-s zero-order hold makes the cable go slack)."""
    ramp = 1.0 - math.exp(-(t / 8.0) ** 2)
    w = 2 * math.pi / 8.0
    return (V0 + 0.3 * w * math.cos(w * t) * ramp, 0.8 * w * math.cos(w * t) * ramp, 0.2 * ramp)


@pytest.fixture(scope="module")
def vr(md):
    return {v.name: v.valueReference for v in md.modelVariables}


@pytest.fixture(scope="module")
def outputs(md):
    """The Real outputs (solver.substeps, the Integer one, is checked separately)."""
    return [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]


class Messages(list):
    """Records (status, category, message) from the FMU's logger."""

    def callbacks(self):
        def log(env, name, status, category, message):
            self.append((status, category.decode(), message.decode()))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(0)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(0)
        self._keep = cb  # keep the ctypes callback alive
        return cb


def slave(md, unzipped, name="inst", log=None, logging_on=False, init=True, start=None):
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier="TowedSystem", instanceName=name)
    fmu.instantiate(callbacks=log.callbacks() if log is not None else None, loggingOn=logging_on)
    if init:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        vr = {v.name: v.valueReference for v in md.modelVariables}
        for k, v in (start or {}).items():
            fmu.setReal([vr[k]], [v])
        fmu.exitInitializationMode()
    return fmu


def run_steps(fmu, vr, out_vrs, t0, steps, velocities, slopes=None):
    """Steps from t0 with sizes `steps`, inputs velocities(t) held over each step (or varying
    with the derivatives slopes(t) when given); returns the outputs (and solver.substeps last)."""
    rows, t = [], t0
    vin = [vr["towPoint.velocity.x"], vr["towPoint.velocity.y"], vr["towPoint.velocity.z"]]
    for h in steps:
        fmu.setReal(vin, list(velocities(t)))
        if slopes is not None:
            fmu.setRealInputDerivatives(vin, [1, 1, 1], list(slopes(t)))
        fmu.doStep(t, h)
        t += h
        rows.append(fmu.getReal(out_vrs) + fmu.getInteger([vr["solver.substeps"]]))
    return np.array(rows), t


# --- the description ----------------------------------------------------------
def test_validate_fmu_finds_no_problems(towed_fmu):
    assert validate_fmu(str(towed_fmu)) == []


def test_archive_layout_and_interface(towed_fmu, md):
    import zipfile
    names = set(zipfile.ZipFile(towed_fmu).namelist())
    assert {"modelDescription.xml", "binaries/linux64/TowedSystem.so", "documentation/index.html"} <= names
    cs = md.coSimulation
    assert cs.modelIdentifier == "TowedSystem" and cs.canHandleVariableCommunicationStepSize
    assert cs.canInterpolateInputs and cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert not cs.canBeInstantiatedOnlyOncePerProcess and cs.canNotUseMemoryManagementFunctions
    byname = {v.name: v for v in md.modelVariables}
    assert [byname[f"towPoint.velocity.{a}"].start for a in "xyz"] == ["10.2889", "0", "0"]
    assert all(v.description for v in md.modelVariables)
    assert byname["solver.scheme"].type == "Integer" and byname["solver.scheme"].start == "2"
    assert len([n for n in byname if n.startswith("cable.station[")]) == 33
    doc = zipfile.ZipFile(towed_fmu).read("documentation/index.html").decode()
    assert "cable.station[10].z" in doc and "Frame" in doc


def test_only_fmi2_symbols_are_exported(unzipped):
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm (binutils) is not installed")
    out = subprocess.run([nm, "-D", "--defined-only", str(unzipped / "binaries/linux64/TowedSystem.so")],
                         check=True, capture_output=True, text=True).stdout
    names = {ln.split()[-1] for ln in out.splitlines() if ln.strip()}
    assert names and all(n.startswith("fmi2") for n in names), sorted(names)
    assert len(names) == 34


# --- against the core ------------------------------------------------------------
def test_simulate_fmu_equals_the_core_library(towed_fmu, outputs, core_reference):
    t = np.arange(int(round(STOP / DT)) + 1) * DT
    v = np.array([velocity(x) for x in t])
    signals = np.array([tuple([x, *row]) for x, row in zip(t, v)],
                       dtype=[("time", float), ("towPoint.velocity.x", float), ("towPoint.velocity.y", float),
                              ("towPoint.velocity.z", float)])
    res = simulate_fmu(str(towed_fmu), stop_time=STOP, output_interval=DT, input=signals,
                       output=outputs + ["solver.substeps"])
    assert len(res) == len(t)
    # Without input derivatives the FMU ramps the velocity from the end of the last step
    # (at t = 0: the initial input) to the newly set value; NaN tells the reference to start
    # from its own end-of-step velocity, as the FMU does (it can differ from the last input
    # in the last bit, which the tension iteration's stopping point can amplify to 1e-7).
    nan = [float("nan")] * 3
    steps = [(t[k], t[k + 1] - t[k], *(v[0] if k == 0 else nan), *v[k]) for k in range(len(t) - 1)]
    ref = core_reference(steps)
    assert np.allclose(res["time"], ref["time"], rtol=0, atol=1e-9)
    for name in outputs + ["solver.substeps"]:
        np.testing.assert_array_equal(res[name], ref[name], err_msg=name)
    # the manoeuvre did something
    assert np.ptp(res["body.depth"]) > 0.1 and np.ptp(res["towPoint.tension"]) > 100


def test_input_derivatives_vary_the_input_linearly(md, unzipped, vr, outputs, core_reference):
    out_vrs = [vr[n] for n in outputs]
    fmu = slave(md, unzipped)
    vin = [vr[f"towPoint.velocity.{a}"] for a in "xyz"]
    t, rows, steps = 0.0, [], []
    for k in range(100):
        u, d = velocity(t), [0.5 * math.sin(0.3 * k), -0.8 * math.cos(0.2 * k), 0.1]
        fmu.setReal(vin, list(u))
        fmu.setRealInputDerivatives(vin, [1, 1, 1], d)
        fmu.doStep(t, DT)
        steps.append((t, DT, *u, *[u[i] + d[i] * DT for i in range(3)]))
        t += DT
        rows.append(fmu.getReal(out_vrs) + fmu.getInteger([vr["solver.substeps"]]))
    fmu.terminate()
    fmu.freeInstance()
    ref = core_reference(steps)
    got = np.array(rows)
    for i, name in enumerate(outputs + ["solver.substeps"]):
        np.testing.assert_array_equal(got[:, i], ref[name][1:], err_msg=name)


# --- FMU state -----------------------------------------------------------------------
def test_state_get_serialize_deserialize_set_is_bit_identical(md, unzipped, vr, outputs, tmp_path):
    out_vrs = [vr[n] for n in outputs]
    fmu = slave(md, unzipped)
    _, t = run_steps(fmu, vr, out_vrs, 0.0, [DT] * 50, velocity)
    state = fmu.getFMUstate()
    blob = fmu.serializeFMUstate(state)
    fmu.freeFMUstate(state)
    a, _ = run_steps(fmu, vr, out_vrs, t, [DT] * 40, velocity)

    # same instance, deserialized
    s2 = fmu.deSerializeFMUstate(blob)
    fmu.setFMUstate(s2)
    fmu.freeFMUstate(s2)
    b, _ = run_steps(fmu, vr, out_vrs, t, [DT] * 40, velocity)
    np.testing.assert_array_equal(a, b)

    # another instance
    other = slave(md, unzipped, name="other")
    s3 = other.deSerializeFMUstate(blob)
    other.setFMUstate(s3)
    c, _ = run_steps(other, vr, out_vrs, t, [DT] * 40, velocity)
    np.testing.assert_array_equal(a, c)
    other.freeFMUstate(s3)
    for f in (fmu, other):
        f.terminate()
        f.freeInstance()

    # another process
    (tmp_path / "state.bin").write_bytes(bytes(blob))
    script = textwrap.dedent(f"""
        import sys, numpy as np
        sys.path.insert(0, {str(__import__('pathlib').Path(__file__).parent)!r})
        from fmpy import read_model_description
        import test_fmu as T
        md = read_model_description({str(unzipped)!r})
        vr = {{v.name: v.valueReference for v in md.modelVariables}}
        outs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        f = T.slave(md, {str(unzipped)!r}, name="elsewhere")
        s = f.deSerializeFMUstate(open({str(tmp_path / 'state.bin')!r}, 'rb').read())
        f.setFMUstate(s)
        rows, _ = T.run_steps(f, vr, [vr[n] for n in outs], {t!r}, [{DT!r}] * 40, T.velocity)
        np.save({str(tmp_path / 'rows.npy')!r}, rows)
    """)
    subprocess.run([sys.executable, "-c", script], check=True)
    np.testing.assert_array_equal(a, np.load(tmp_path / "rows.npy"))


def test_two_instances_interleaved_equal_two_runs_apart(md, unzipped, vr, outputs):
    out_vrs = [vr[n] for n in outputs]
    slow = lambda t: (8.0, 0.2 * math.sin(t), 0.0)  # noqa: E731
    apart = []
    for i, vel in enumerate((velocity, slow)):
        f = slave(md, unzipped, name=f"apart{i}", start={"towPoint.velocity.x": vel(0.0)[0]})
        rows, _ = run_steps(f, vr, out_vrs, 0.0, [DT] * 60, vel)
        apart.append(rows)
        f.freeInstance()
    fa = slave(md, unzipped, name="a")
    fb = slave(md, unzipped, name="b", start={"towPoint.velocity.x": 8.0})
    ra, rb, t = [], [], 0.0
    for _ in range(60):
        r, _ = run_steps(fa, vr, out_vrs, t, [DT], velocity)
        ra.append(r[0])
        r, _ = run_steps(fb, vr, out_vrs, t, [DT], slow)
        rb.append(r[0])
        t += DT
    np.testing.assert_array_equal(apart[0], np.array(ra))
    np.testing.assert_array_equal(apart[1], np.array(rb))
    fa.freeInstance()
    fb.freeInstance()


def plin(t):
    """velocity() interpolated linearly between whole seconds."""
    k = math.floor(t + 1e-9)
    a, b = velocity(k), velocity(k + 1)
    f = t - k
    return tuple(a[i] + f * (b[i] - a[i]) for i in range(3))


def plin_slope(t):
    k = math.floor(t + 1e-9)
    a, b = velocity(k), velocity(k + 1)
    return tuple(b[i] - a[i] for i in range(3))


def test_variable_step_sizes_agree_with_fixed_ones(md, unzipped, vr):
    names = ["towPoint.tension", "body.depth", "body.layback", "body.position.z"]
    out_vrs = [vr[n] for n in names]
    # the same piecewise-linear input (breaks on whole seconds, never inside a step), given as
    # values and input derivatives, in fixed steps of 0.01 s and in steps of 0.01 ... 1 s
    fixed = slave(md, unzipped, name="fixed")
    ref, _ = run_steps(fixed, vr, out_vrs, 0.0, [0.01] * 3000, plin, plin_slope)
    pattern = [0.01, 0.09, 0.2, 0.7, 1.0, 0.5, 0.25, 0.25, 0.05, 0.95]
    steps = pattern * 7
    var = slave(md, unzipped, name="variable")
    vrows, t_end = run_steps(var, vr, out_vrs, 0.0, steps, plin, plin_slope)
    assert abs(t_end - 28.0) < 1e-9
    # positions to 1e-4 of their scale; the tension (which answers the kinks of the input's
    # acceleration at whole seconds instantly) to 1e-2 of its maximum
    scale = np.array([ref[:, 0].max(), ref[:, 1].max(), ref[:, 2].max(), 1.0])
    tol = np.array([1e-2, 1e-4, 1e-4, 1e-4])
    for i, te in enumerate(np.cumsum(steps)):
        k = int(round(te / 0.01)) - 1
        err = np.abs(vrows[i, :4] - ref[k, :4]) / scale
        assert np.all(err < tol), (te, err)
    assert vrows[:, 4].max() > 50 and ref[:, 4].max() == 1  # substeps follow the step size
    for f in (fixed, var):
        f.freeInstance()


def test_reset_then_rerun_equals_a_fresh_instance(md, unzipped, vr, outputs):
    out_vrs = [vr[n] for n in outputs]
    f = slave(md, unzipped, start={"body.mass": 6000.0, "water.current.z": 0.5})
    run_steps(f, vr, out_vrs, 0.0, [0.3] * 10, velocity)
    f.reset()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    again, _ = run_steps(f, vr, out_vrs, 0.0, [DT] * 30, velocity)
    fresh = slave(md, unzipped, name="fresh")
    ref, _ = run_steps(fresh, vr, out_vrs, 0.0, [DT] * 30, velocity)
    np.testing.assert_array_equal(again, ref)
    for x in (f, fresh):
        x.freeInstance()


def test_log_all_reports_each_step(md, unzipped, vr):
    log = Messages()
    f = slave(md, unzipped, log=log, logging_on=True)
    n0 = len(log)
    run_steps(f, vr, [vr["body.depth"]], 0.0, [DT] * 5, velocity)
    steps = [m for m in log[n0:] if "substeps" in m[2]]
    assert len(steps) == 5 and all(m[1] == "logAll" and "min tension" in m[2] for m in steps)
    f.setDebugLogging(False, [])
    run_steps(f, vr, [vr["body.depth"]], 0.5, [DT], velocity)
    assert len([m for m in log if "substeps" in m[2]]) == 5
    f.freeInstance()


# --- wrong calls -------------------------------------------------------------------------
def expect_error(log, call, *words):
    n = len(log)
    with pytest.raises(FMICallException) as e:
        call()
    assert e.value.status >= 2
    new = log[n:]
    assert new, "no log message"
    text = new[-1][2]
    for w in words:
        assert w in text, text
    return text


def test_each_wrong_call_is_refused_with_a_message(md, unzipped, vr):
    log = Messages()

    def fresh(init=True, **kw):
        return slave(md, unzipped, log=log, init=init, **kw)

    f = fresh(init=False)
    expect_error(log, lambda: f.doStep(0.0, 0.1), "fmi2DoStep", "Instantiated")
    # after fmi2Error only the calls the standard allows
    expect_error(log, lambda: f.enterInitializationMode(), "Error")
    f.reset()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()

    expect_error(log, lambda: f.getReal([9999]), "unknown value reference 9999")
    f.freeInstance()

    f = fresh()
    expect_error(log, lambda: f.fmi2GetReal(f.component, None, 3, None), "NULL")
    f.freeInstance()
    f = fresh()
    expect_error(log, lambda: f.doStep(0.0, -0.1), "communicationStepSize = -0.1")
    f.freeInstance()
    f = fresh()
    expect_error(log, lambda: f.doStep(1.0, 0.1), "currentCommunicationPoint = 1")
    f.freeInstance()
    f = fresh()
    f.doStep(0.0, 0.1)
    f.doStep(0.1 * (1 + 1e-12), 0.1)  # accumulated floating-point time is accepted
    expect_error(log, lambda: f.setReal([vr["towPoint.velocity.x"]], [float("nan")]), "not a finite number")
    f.freeInstance()
    f = fresh()
    f.doStep(0.0, 0.1)
    expect_error(log, lambda: f.setReal([vr["towPoint.velocity.z"]], [100.25]),
                 "towPoint.velocity.z = 100.25 is out of range: allowed [-100, 100] m/s")
    f.freeInstance()
    f = fresh()
    expect_error(log, lambda: f.setReal([vr["cable.length"]], [50.0]), "fixed parameter")
    f.freeInstance()
    f = fresh()
    expect_error(log, lambda: f.setReal([vr["body.depth"]], [1.0]), "is an output")
    f.freeInstance()
    f = fresh()
    expect_error(log, lambda: f.setReal([vr["cable.segments"]], [10.0]), "Integer")
    f.freeInstance()
    f = fresh()
    expect_error(log, lambda: f.getStatus(fmi2DoStepStatus), "fmi2Pending")
    expect_error(log, lambda: f.cancelStep(), "fmi2CancelStep")
    f.freeInstance()

    # invalid parameter values: at the set call (integers) or at exitInitializationMode
    f = fresh(init=False)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    expect_error(log, lambda: f.setInteger([vr["cable.segments"]], [-3]), "cable.segments = -3", "[2, 100000]")
    f.reset()
    f.enterInitializationMode()
    expect_error(log, lambda: f.setInteger([vr["solver.scheme"]], [7]), "solver.scheme = 7")
    f.reset()
    f.enterInitializationMode()
    f.setReal([vr["cable.length"]], [-5.0])
    expect_error(log, f.exitInitializationMode, "cable.length", "allowed", "(0, 20000]")
    f.reset()
    f.enterInitializationMode()
    f.setReal([vr["solver.courantNumber"]], [1.5])
    expect_error(log, f.exitInitializationMode, "solver.courantNumber")
    f.freeInstance()

    # corrupted state bytes
    f = fresh()
    s = f.getFMUstate()
    blob = bytearray(f.serializeFMUstate(s))
    blob[len(blob) // 2] ^= 0x40
    expect_error(log, lambda: f.deSerializeFMUstate(bytes(blob)), "checksum")
    f.setFMUstate(s)  # the way out of the error state: a state saved before
    f.doStep(0.0, 0.1)
    expect_error(log, lambda: f.deSerializeFMUstate(bytes(blob[:40])), "FMU state")
    f.freeInstance()

    f = fresh()
    expect_error(log, lambda: f.setDebugLogging(True, ["logNonsense"]), "logNonsense")
    f.freeInstance()

    # wrong GUID: no instance, a message
    g = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=str(unzipped),
                  modelIdentifier="TowedSystem", instanceName="wrong")
    n = len(log)
    with pytest.raises(Exception):
        g.instantiate(callbacks=log.callbacks())
    assert any("GUID" in m[2] for m in log[n:])
    assert all("%%" not in m[2] or "%" in m[2] for m in log)


def test_refused_step_is_discarded_with_the_state_unchanged(md, unzipped, vr, outputs):
    log = Messages()
    out_vrs = [vr[n] for n in outputs]
    f = slave(md, unzipped, log=log)
    run_steps(f, vr, out_vrs, 0.0, [DT] * 10, velocity)
    before = f.getReal(out_vrs)
    state = f.getFMUstate()
    # the ship's velocity ramps to 100 m/s astern (the input's bound) within the step: the
    # cable goes slack
    f.setReal([vr["towPoint.velocity.x"]], [-100.0])
    with pytest.raises(FMICallException) as e:
        f.doStep(1.0, 1.0)
    assert e.value.status == 2  # fmi2Discard
    assert any("slack" in m[2] or "discarded" in m[2] for m in log)
    assert f.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(1.0, abs=1e-12)
    assert f.getBooleanStatus(fmi2Terminated) is False
    assert f.getReal(out_vrs) == before
    f.setFMUstate(state)
    f.setReal([vr["towPoint.velocity.y"]], [0.0])
    f.doStep(1.0, DT)
    f.freeInstance()
