"""Shared pieces of the coupling examples: paths, the connections, what is
recorded, building the ship FMU and capturing native log output."""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
TOW_FMU = REPO / "fmu" / "TowedSystem.fmu"
SHIP_SRC = HERE / "ship" / "ShipMotion.py"
SHIP_BUILD_DIR = HERE / "ship" / "build"  # git-ignored (examples/coupling/.gitignore)

STOP_TIME = 120.0
STEP = 0.05

# ship output -> tow input (one-way); the two-way run adds FORCE_CONNECTIONS.
VELOCITY_CONNECTIONS = [
    ("towPoint.velocity.x", "towPoint.velocity.x"),
    ("towPoint.velocity.y", "towPoint.velocity.y"),
    ("towPoint.velocity.z", "towPoint.velocity.z"),
]
# tow output -> ship input: the force on the ship, all three axes (the ship integrates the surge
# only, with twoWay = true; it takes towForce.y and .z and ignores them)
FORCE_CONNECTIONS = [(f"towPoint.force.{c}", f"towForce.{c}") for c in "xyz"]
# the surge axis: libcosim's ECCO power bond (run_ecco.py)
FORCE_CONNECTION = FORCE_CONNECTIONS[0]

# What each runner returns (besides "time"): name in the result -> (instance, variable)
RECORDED = {
    "body.position.x": ("tow", "body.position.x"),
    "body.position.y": ("tow", "body.position.y"),
    "body.position.z": ("tow", "body.position.z"),
    "towPoint.tension": ("tow", "towPoint.tension"),
    "towPoint.force.x": ("tow", "towPoint.force.x"),
    "body.depth": ("tow", "body.depth"),
    "body.layback": ("tow", "body.layback"),
    "ship.towPoint.velocity.x": ("ship", "towPoint.velocity.x"),
    "ship.towPoint.velocity.y": ("ship", "towPoint.velocity.y"),
    "ship.speed": ("ship", "ship.speed"),
}


class StepFailed(RuntimeError):
    """An FMU did not complete a communication step (e.g. fmi2Discard)."""

    def __init__(self, instance, time, message):
        super().__init__(f"{instance}: doStep at t = {time:.6g} s failed: {message}")
        self.instance = instance
        self.time = time


def n_steps(stop_time: float, step: float) -> int:
    n = round(stop_time / step)
    if abs(n * step - stop_time) > 1e-9 * max(1.0, stop_time):
        raise ValueError(f"stop time {stop_time} is not a multiple of the step {step}")
    return n


def build_ship_fmu(out_dir: str | os.PathLike = SHIP_BUILD_DIR, python: str | None = None) -> Path:
    """Build ShipMotion.fmu with pythonfmu (`pythonfmu build -f ShipMotion.py`)
    into out_dir and return its path. Uses the running interpreter's pythonfmu."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    python = python or sys.executable
    subprocess.run(
        [python, "-m", "pythonfmu", "build", "-f", str(SHIP_SRC), "-d", str(out_dir)],
        check=True,
        capture_output=True,
        text=True,
    )
    fmu = out_dir / "ShipMotion.fmu"
    if not fmu.is_file():
        raise RuntimeError(f"pythonfmu did not produce {fmu}")
    write_ship_sidecar(fmu)
    return fmu


# The ship FMU's OSP-IS groups: (element, group name, members), a member being a variable
# (name, causality, unit or None) or a nested group. The LinearMechanicalPort `towPoint` is the
# counterpart of TowedSystem's port of the same name: Force (the tow-force inputs, the force on the
# ship) first, then LinearVelocity (the tow-point velocity outputs), as the OSP-IS schema orders
# them and as libcosim pairs the nested groups of a VariableGroupConnection (by position).
# `wave` is a Generic group (no semantics in OSP-IS) of the sea-state parameters and the elevation.
SHIP_OSP_GROUPS = [
    ("LinearMechanicalPort", "towPoint", [
        ("Force", "towForce", [(f"towForce.{c}", "input", "N") for c in "xyz"]),
        ("LinearVelocity", "towPoint.velocity", [(f"towPoint.velocity.{c}", "output", "m/s") for c in "xyz"]),
    ]),
    ("Generic", "towPoint.displacement",
     [(f"towPoint.displacement.{c}", "output", "m") for c in "xyz"]),
    ("Generic", "wave", [
        ("wave.spectrum", "parameter", None),
        ("wave.period", "parameter", "s"),
        ("wave.amplitude", "parameter", "m"),
        ("wave.heading", "parameter", "deg"),
        ("wave.rampTime", "parameter", "s"),
        ("wave.Hs", "parameter", "m"),
        ("wave.Tp", "parameter", "s"),
        ("wave.gamma", "parameter", None),
        ("wave.seed", "parameter", None),
        ("wave.components", "parameter", None),
        ("wave.buildup", "parameter", "s"),
        ("wave.elevation", "output", "m"),
    ]),
]
# The units the groups use (OSP-IS Unit = FMI 2.0 fmi2Unit: SI exponents, factor, offset).
OSP_UNITS = {
    "m/s": {"m": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "m": {"m": 1},
    "s": {"s": 1},
    "deg": {"rad": 1, "factor": math.pi / 180.0},
}
OSP_MD_NS = "http://opensimulationplatform.com/MSMI/OSPModelDescription"


def sidecar_path(fmu: str | os.PathLike) -> Path:
    """`<modelName>_OspModelDescription.xml` beside the FMU, where libcosim looks for it."""
    from fmpy import read_model_description

    name = read_model_description(str(fmu)).modelName
    return Path(fmu).resolve().parent / f"{name}_OspModelDescription.xml"


def write_ship_sidecar(fmu: str | os.PathLike) -> Path:
    """Write the ship FMU's OSP-IS model description beside it, checked against its
    modelDescription.xml (every variable exists with the causality its group needs)."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    causality = {v.name: v.causality for v in md.modelVariables}
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             "<!-- Written by examples/coupling/coupling_common.py (write_ship_sidecar) from the ship FMU's",
             "     modelDescription.xml. Port towPoint: towForce.x/y/z, the force the towline exerts ON THE",
             "     SHIP (the ship integrates the X component in two-way runs and ignores Y and Z), and",
             "     towPoint.velocity, the tow point's velocity (X forward, Y up, Z lateral): the same",
             "     quantities as TowedSystem's port towPoint. -->",
             f'<OspModelDescription xmlns="{OSP_MD_NS}" version="0.1">',
             "    <UnitDefinitions>"]
    for unit, exps in OSP_UNITS.items():
        base = " ".join(f'{k}="{exps.get(k, 0)}"' for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"))
        factor = repr(exps["factor"]) if "factor" in exps else "1"
        lines += [f'        <Unit name="{unit}">', f'            <BaseUnit {base} factor="{factor}" offset="0"/>',
                  "        </Unit>"]
    lines += ["    </UnitDefinitions>", "    <VariableGroups>"]

    def group_lines(kind, group, members, depth):
        pad = "    " * depth
        lines.append(f'{pad}<{kind} name="{group}">')
        for member in members:
            if len(member) == 3 and isinstance(member[2], list):
                group_lines(*member, depth + 1)
                continue
            name, want, unit = member
            if causality.get(name) != want:
                raise RuntimeError(f"{fmu}: OSP group {group} needs {name} as an {want}, "
                                   f"the FMU has {causality.get(name, 'no such variable')}")
            attr = f' unit="{unit}"' if unit else ""
            lines.append(f'{pad}    <Variable ref="{name}"{attr}/>')
        lines.append(f"{pad}</{kind}>")

    for kind, group, members in SHIP_OSP_GROUPS:
        group_lines(kind, group, members, 2)
    lines += ["    </VariableGroups>", "</OspModelDescription>", ""]
    path = sidecar_path(fmu)
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


def ensure_ship_fmu() -> Path:
    fmu = SHIP_BUILD_DIR / "ShipMotion.fmu"
    stale = not fmu.is_file() or fmu.stat().st_mtime < SHIP_SRC.stat().st_mtime
    if stale or not sidecar_path(fmu).is_file() or sidecar_path(fmu).stat().st_mtime < Path(__file__).stat().st_mtime:
        build_ship_fmu(SHIP_BUILD_DIR)
    return fmu


def ensure_tow_fmu() -> Path:
    if not TOW_FMU.is_file():
        subprocess.run(["cargo", "build", "--release"], cwd=REPO, check=True)
    if not TOW_FMU.is_file():
        raise RuntimeError(f"cargo build --release did not produce {TOW_FMU}")
    return TOW_FMU


class CapturedOutput:
    text: str = ""


@contextlib.contextmanager
def capture_native_output():
    """Capture everything written to file descriptors 1 and 2 (also by native
    libraries such as libcosim's and ecos' loggers) while the block runs.
    Yields an object whose .text holds the captured output afterwards."""
    libc = ctypes.CDLL(None)
    result = CapturedOutput()
    sys.stdout.flush()
    sys.stderr.flush()
    libc.fflush(None)
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 1)
        os.dup2(tmp.fileno(), 2)
        try:
            yield result
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            libc.fflush(None)
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            tmp.seek(0)
            result.text = tmp.read().decode(errors="replace")


def cli(run, doc, argv=None):
    """The command line of the run_*.py masters: --stop, --step, --two-way, --tow-fmu; runs
    `run(tow_fmu, stop_time=, step=, two_way=)` and prints the final body position and
    tension with their range over the last 10 s."""
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop", type=float, default=STOP_TIME)
    ap.add_argument("--step", type=float, default=STEP)
    ap.add_argument("--two-way", action="store_true")
    ap.add_argument("--tow-fmu", default=str(TOW_FMU))
    args = ap.parse_args(argv)
    r = run(args.tow_fmu, stop_time=args.stop, step=args.step, two_way=args.two_way)
    last = slice(-int(round(10.0 / args.step)), None)
    for key in ("body.position.x", "body.position.y", "body.position.z", "towPoint.tension"):
        print(f"{key:20s} final {r[key][-1]: .6f}  last-10-s range [{r[key][last].min(): .6f}, {r[key][last].max(): .6f}]")
    return r
