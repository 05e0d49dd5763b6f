"""Shared fixtures: the packaged FMU and the core library's reference run."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
FMU = REPO / "fmu" / "TowedSystem.fmu"


def _cargo_env() -> dict:
    env = dict(os.environ)
    env.pop("TOWED_SYSTEM_SKIP_FMU", None)  # the FMU must be packaged
    return env


@pytest.fixture(scope="session")
def towed_fmu() -> Path:
    """Path of fmu/TowedSystem.fmu, built with `cargo build --release` when missing."""
    if not FMU.is_file():
        subprocess.run(["cargo", "build", "--release"], cwd=REPO, check=True, env=_cargo_env())
    assert FMU.is_file(), f"cargo build --release did not produce {FMU}"
    return FMU


@pytest.fixture(scope="session")
def core_reference(tmp_path_factory):
    """run(steps, *args) -> {variable name: column}: the core library's outputs (examples/fmu_reference.rs)
    for steps = rows (t, h, v0x, v0y, v0z, v1x, v1y, v1z): communication point and step size as passed
    to fmi2DoStep, tow-point velocity at the start and at the end of the step."""
    subprocess.run(["cargo", "build", "--release", "-q", "--example", "fmu_reference"], cwd=REPO, check=True,
                   env=_cargo_env())
    tmp = tmp_path_factory.mktemp("reference")

    def run(steps, *args):
        f = tmp / "steps.csv"
        with open(f, "w") as fh:
            fh.write("t,h,v0x,v0y,v0z,v1x,v1y,v1z\n")
            for r in steps:
                fh.write(",".join(repr(float(x)) for x in r) + "\n")
        out = subprocess.run(["cargo", "run", "--release", "-q", "--example", "fmu_reference", "--", str(f), *args],
                             cwd=REPO, check=True, capture_output=True, text=True, env=_cargo_env()).stdout
        lines = out.strip().splitlines()
        names = lines[0].split(",")
        data = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
        return {n: data[:, i] for i, n in enumerate(names)}

    return run


@pytest.fixture(scope="session")
def md(towed_fmu):
    """The FMU's parsed model description."""
    from fmpy import read_model_description
    return read_model_description(str(towed_fmu))


@pytest.fixture(scope="session")
def unzipped(towed_fmu, tmp_path_factory):
    """The FMU extracted into a folder whose path has a space (the resource URI is then
    percent-encoded, which the FMU must decode)."""
    d = tmp_path_factory.mktemp("towed fmu with space")
    shutil.unpack_archive(str(towed_fmu), str(d), "zip")
    return d
