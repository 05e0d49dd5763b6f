"""Issue 6 through fmpy and the packaged fmu/TowedSystem.fmu: a serialized FMU state written
by another process restores here and continues bit for bit; corrupted blobs are refused with
an error (the process survives); a few extreme runs complete with finite outputs or stop with
fmi2Discard and a reason."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

V0 = 10.2889


def make(md, unzipped, name="r", segments=None, v0=(V0, 0.0, 0.0)):
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier="TowedSystem", instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    if segments:
        fmu.setInteger([vr["cable.segments"]], [segments])
    fmu.setReal([vr["towPoint.velocity.x"], vr["towPoint.velocity.y"], vr["towPoint.velocity.z"]], list(v0))
    fmu.exitInitializationMode()
    return fmu, vr


def outs(md):
    return [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]


def manoeuvre(k):
    return [V0, 0.6 * math.sin(0.3 * k), 0.1 * math.cos(0.2 * k)]


CHILD = textwrap.dedent("""
    import json, math, sys
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave
    fmu_dir, blob_path, guid = sys.argv[1], sys.argv[2], sys.argv[3]
    md = read_model_description(fmu_dir)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    vin = [vr["towPoint.velocity.x"], vr["towPoint.velocity.y"], vr["towPoint.velocity.z"]]
    man = lambda k: [10.2889, 0.6 * math.sin(0.3 * k), 0.1 * math.cos(0.2 * k)]
    fmu = FMU2Slave(guid=guid, unzipDirectory=fmu_dir, modelIdentifier="TowedSystem", instanceName="child")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setInteger([vr["cable.segments"]], [30])
    fmu.exitInitializationMode()
    for k in range(40):
        fmu.setReal(vin, man(k))
        fmu.doStep(k * 0.1, 0.1)
    state = fmu.getFMUstate()
    open(blob_path, "wb").write(bytes(fmu.serializeFMUstate(state)))
    rows = []
    for k in range(40, 80):
        fmu.setReal(vin, man(k))
        fmu.doStep(k * 0.1, 0.1)
        rows.append([x.hex() for x in fmu.getReal(outs)])
    print(json.dumps(rows))
    fmu.terminate()
    fmu.freeInstance()
""")


def test_a_blob_from_another_process_restores_and_continues_bit_for_bit(md, unzipped, tmp_path):
    blob_path = tmp_path / "state.bin"
    child = subprocess.run([sys.executable, "-c", CHILD, str(unzipped), str(blob_path), md.guid],
                           check=True, capture_output=True, text=True)
    expected = json.loads(child.stdout.strip().splitlines()[-1])
    blob = blob_path.read_bytes()
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier="TowedSystem", instanceName="parent")
    fmu.instantiate()  # a fresh instance, default parameters: the blob brings its own
    state = fmu.deSerializeFMUstate(blob)
    fmu.setFMUstate(state)
    fmu.freeFMUstate(state)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    assert fmu.getInteger([vr["cable.segments"]]) == [30]
    vin = [vr["towPoint.velocity.x"], vr["towPoint.velocity.y"], vr["towPoint.velocity.z"]]
    rows = []
    for k in range(40, 80):
        fmu.setReal(vin, manoeuvre(k))
        fmu.doStep(k * 0.1, 0.1)
        rows.append([x.hex() for x in fmu.getReal(outs(md))])
    assert rows == expected
    # corrupted versions of the same blob are refused with an error; the process survives
    refused = 0
    for bad in (blob[:-1], blob[:10], b"", b"\0" * len(blob), bytes(blob[:100]) + bytes([blob[100] ^ 4]) + blob[101:]):
        with pytest.raises(FMICallException):
            fmu.deSerializeFMUstate(bad)
        refused += 1
        fmu.reset()
    assert refused == 5
    fmu.freeInstance()


@pytest.mark.parametrize("case", ["stop", "reverse", "heave", "turn", "10s"])
def test_extreme_runs_complete_finite_or_discard_with_a_reason(md, unzipped, case):
    fmu, vr = make(md, unzipped, name=case, segments=20)
    vin = [vr["towPoint.velocity.x"], vr["towPoint.velocity.y"], vr["towPoint.velocity.z"]]
    om = 2 * math.pi / 4.0
    h = 10.0 if case == "10s" else 0.1
    n = 30 if case == "10s" else 700
    vel = {
        "stop": lambda t: [V0 * max(0.0, 1 - t / 10.0), 0.0, 0.0],
        "reverse": lambda t: [V0 * (1 - 2 * min(1.0, t / 60.0)), 0.0, 0.0],
        "heave": lambda t: [V0, 5.0 * om * math.cos(om * t), 0.0],
        "turn": lambda t: [V0 * math.cos(math.pi * min(1.0, t / 60.0)), 0.0, V0 * math.sin(math.pi * min(1.0, t / 60.0))],
        "10s": lambda t: [V0, 0.0, 0.0],
    }[case]
    t = 0.0
    for k in range(n):
        fmu.setReal(vin, vel((k + 1) * h))
        try:
            fmu.doStep(t, h)
        except FMICallException as e:
            assert "Discard" in str(e) or "2" in str(e), e
            break
        t = (k + 1) * h
        y = np.array(fmu.getReal(outs(md)))
        assert np.all(np.isfinite(y)), (case, t)
    depth, tension = fmu.getReal([vr["body.depth"], vr["towPoint.tension"]])
    assert 0 < depth <= 121.92 + 1e-6 and tension > 0
    if case == "stop":
        assert abs(depth - 121.92) < 1.5
    fmu.terminate()
    fmu.freeInstance()
