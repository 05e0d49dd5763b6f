"""Issue 5: the TowedSystem FMU couples with a separate ship-motion FMU
(examples/coupling/ship/ShipMotion.py, built with pythonfmu) in three importers
-- fmpy (own master loop), OSP libcosim (libcosimpy) and ecos (ecospy) -- which
agree to 1e-9 relative, log nothing at warning level or above, and the two-way
coupling (tow force -> ship surge) is stable at communication steps 0.01 and 0.1 s.

The importer comparison runs the full 120-s system (as
examples/coupling/compare_importers.py); the two-way runs are 30 s (the 120-s
study at four steps is examples/coupling/two_way_study.py). About 1 minute.

System requirement: ecospy's native library links Intel TBB (Debian package
libtbb12). The session fixture `_libtbb` installs it with apt-get when it is
missing and we are root; otherwise the ecos test fails with the exact command.
"""

from __future__ import annotations

import ctypes
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
COUPLING = REPO / "examples" / "coupling"
sys.path.insert(0, str(COUPLING))

import coupling_common as common  # noqa: E402
from compare_importers import COMPARED, differences  # noqa: E402
from run_fmpy import run_fmpy  # noqa: E402
from run_libcosim import run_libcosim  # noqa: E402
from two_way_study import stability_metrics  # noqa: E402

STOP = 120.0  # the importer comparison runs the full documented system
STOP_TWO_WAY = 30.0  # the two-way runs are shortened (0.01 s steps)
STEP = 0.05
RTOL = 1e-9
# The tension is the implicit constraint force, solved to a relative tolerance of 1e-7
# (solver.tolerance, default 1e-7): inputs that differ by an ulp between importers (the ship FMU's
# outputs at t + h in two time arithmetics) can move the iteration's stopping point, so the
# tension agrees to the solver tolerance, not to rounding. Ten times that is asked.
RTOL_TENSION = 1e-6


def _rtol(quantity):
    return RTOL_TENSION if quantity == "towPoint.tension" else RTOL
# head seas (sway = 0) for the default system, and an oblique heading so that
# the lateral connection carries a signal too
SHIP_CASES = {"head": {}, "oblique": {"wave.heading": 150.0}}
WARN_RE = re.compile(r"\[(warn|warning|error|err|critical|fatal)\]", re.IGNORECASE)


# --- system requirement -----------------------------------------------------
def _tbb_loadable() -> bool:
    try:
        ctypes.CDLL("libtbb.so.12")
        return True
    except OSError:
        return False


def ensure_libtbb12() -> None:
    """Make libtbb.so.12 (Debian: libtbb12) loadable for ecospy; installs it
    with apt-get when missing and running as root."""
    if _tbb_loadable():
        return
    apt = shutil.which("apt-get")
    if apt is None or os.geteuid() != 0:
        raise RuntimeError("ecospy needs libtbb.so.12: run `apt-get update && apt-get install -y libtbb12` as root")
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    subprocess.run([apt, "update", "-qq"], check=True, env=env, capture_output=True)
    subprocess.run([apt, "install", "-y", "-qq", "libtbb12"], check=True, env=env, capture_output=True)
    if not _tbb_loadable():
        raise RuntimeError("libtbb12 installed but libtbb.so.12 still not loadable")


@pytest.fixture(scope="session")
def _libtbb():
    ensure_libtbb12()


# --- FMUs ---------------------------------------------------------------------
@pytest.fixture(scope="session")
def coupling_tow_fmu(tmp_path_factory) -> Path:
    """A session copy of fmu/TowedSystem.fmu and its OSP-IS sidecar (built with `cargo build
    --release` when missing), so that a rebuild during the session does not change it
    under the tests. COUPLING_TOW_FMU=path uses another FMU (with its sidecar) instead."""
    fmu = Path(os.environ.get("COUPLING_TOW_FMU") or REPO / "fmu" / "TowedSystem.fmu")
    if not fmu.is_file() and not os.environ.get("COUPLING_TOW_FMU"):
        subprocess.run(["cargo", "build", "--release"], cwd=REPO, check=True)
    assert fmu.is_file(), f"no FMU at {fmu} (cargo build --release writes fmu/TowedSystem.fmu)"
    copy = tmp_path_factory.mktemp("tow_fmu") / "TowedSystem.fmu"
    shutil.copy2(fmu, copy)
    # libcosim's system structure connects by OSP-IS groups: the sidecar goes with the archive
    sidecar = fmu.with_name("TowedSystem_OspModelDescription.xml")
    assert sidecar.is_file(), f"no OSP-IS sidecar beside {fmu} (build.rs writes it)"
    shutil.copy2(sidecar, copy.with_name(sidecar.name))
    return copy


@pytest.fixture(scope="session")
def coupling_ship_fmu(tmp_path_factory) -> Path:
    """ShipMotion.fmu built from examples/coupling/ship/ShipMotion.py with pythonfmu."""
    return common.build_ship_fmu(tmp_path_factory.mktemp("ship_fmu"))


# --- runs -----------------------------------------------------------------------
@pytest.fixture(scope="session")
def one_way(coupling_tow_fmu, coupling_ship_fmu, _libtbb):
    """{case: (results by importer, logs by importer)} for 120-s one-way runs.
    "fmpy" passes h = 0.05 exactly (as ecos does), "fmpy-ns" uses libcosim's
    integer-nanosecond time arithmetic (see run_fmpy.communication_points)."""
    from run_ecos import run_ecos  # imports ecospy: needs libtbb12

    out = {}
    for case, ship_params in SHIP_CASES.items():
        results, logs = {}, {}
        for name, arithmetic in (("fmpy", "fixed"), ("fmpy-ns", "libcosim")):
            fmpy_log = []
            results[name] = run_fmpy(coupling_tow_fmu, coupling_ship_fmu, STOP, STEP, ship_params=ship_params,
                                     log=fmpy_log, time_arithmetic=arithmetic)
            logs[name] = "\n".join(fmpy_log)
        with common.capture_native_output() as cap:
            results["libcosim"] = run_libcosim(coupling_tow_fmu, coupling_ship_fmu, STOP, STEP,
                                               ship_params=ship_params, log_level="INFO")
        logs["libcosim"] = cap.text
        with common.capture_native_output() as cap:
            results["ecos"] = run_ecos(coupling_tow_fmu, coupling_ship_fmu, STOP, STEP,
                                       ship_params=ship_params, log_level="info")
        logs["ecos"] = cap.text
        out[case] = (results, logs)
    return out


def _check_results(results):
    n = int(round(STOP / STEP)) + 1
    for name, r in results.items():
        assert len(r["time"]) == n, name
        for q in COMPARED:
            assert np.all(np.isfinite(r[q])), (name, q)


@pytest.mark.parametrize("case", list(SHIP_CASES))
@pytest.mark.parametrize("pair", [("ecos", "fmpy"), ("libcosim", "fmpy-ns")], ids=lambda p: f"{p[0]}-{p[1]}")
def test_importer_equals_fmpy_master(one_way, case, pair):
    """Each importer reproduces the fmpy Jacobi master that passes it the same
    doStep arguments: the connections and the exchange points are the same."""
    results, _ = one_way[case]
    _check_results(results)
    diffs = differences(results, [pair])
    print(f"\n{case}: " + ", ".join(f"{k[0]}/{k[1]} {k[2]} {v:.2e}" for k, v in diffs.items()))
    bad = {k: v for k, v in diffs.items() if not v <= RTOL}
    assert not bad, f"importers disagree (relative to signal size): {bad}"


@pytest.mark.parametrize("case", list(SHIP_CASES))
def test_libcosim_agrees_with_ecos(one_way, case):
    """libcosim vs ecos to 1e-9 in the body position and to the solver tolerance in the
    tension (see RTOL_TENSION). They differ only in the step sizes passed to the FMUs:
    libcosim's h_k = t_{k+1} - t_k from integer nanoseconds is 0.05 +- 1 ulp at many steps.
    TowedSystem rounds the end of each step to whole nanoseconds, so the two agree; the fmpy
    masters with the two time arithmetics are printed alongside."""
    results, _ = one_way[case]
    _check_results(results)
    diffs = differences(results, [("libcosim", "ecos"), ("fmpy-ns", "fmpy")])
    cross = {k[2]: v for k, v in diffs.items() if k[0] == "libcosim"}
    twins = {k[2]: v for k, v in diffs.items() if k[0] == "fmpy-ns"}
    print(f"\n{case}: libcosim/ecos {cross}\n{case}: fmpy-ns/fmpy {twins}")
    bad = {q: v for q, v in cross.items() if not v <= _rtol(q)}
    assert not bad, f"libcosim and ecos disagree: {bad}"


def test_coupled_response_is_physical(one_way):
    """The coupling actually transmits the ship motion: the body moves forward
    at the ship speed, the tension responds to the 8-s heave, and the lateral
    connection carries the oblique-sea sway."""
    head = one_way["head"][0]["fmpy"]
    obl = one_way["oblique"][0]["fmpy"]
    t = head["time"]
    vx = np.gradient(head["body.position.x"], t)
    assert abs(np.mean(vx[t > 10]) - 10.2889) < 0.5
    T = head["towPoint.tension"]
    assert T.min() > 0
    assert (T[t > 20].max() - T[t > 20].min()) > 0.01 * T[0], "tension does not respond to the waves"
    assert np.max(np.abs(head["body.position.z"])) < 1e-6
    assert np.max(np.abs(obl["body.position.z"])) > 1e-4


def test_fmpy_validates_both_fmus(coupling_tow_fmu, coupling_ship_fmu):
    from fmpy.validation import validate_fmu

    for fmu in (coupling_tow_fmu, coupling_ship_fmu):
        problems = validate_fmu(str(fmu))
        assert problems == [], f"{fmu.name}: {problems}"


@pytest.mark.parametrize("importer", ["fmpy", "libcosim", "ecos"])
def test_no_warnings_in_importer_logs(one_way, importer):
    for case, (_, logs) in one_way.items():
        text = logs[importer] + (("\n" + logs["fmpy-ns"]) if importer == "fmpy" else "")
        if importer == "fmpy":
            bad = [line for line in text.splitlines() if line.strip() and not line.startswith("[OK]")]
        else:
            bad = [line for line in text.splitlines() if WARN_RE.search(line)]
        assert not bad, f"{importer} ({case}) logged:\n" + "\n".join(bad)
    if importer == "libcosim":
        # the capture works: libcosim's info lines about loading the FMUs are there
        assert "FMI Library" in one_way["head"][1]["libcosim"]


@pytest.mark.parametrize("step", [0.01, 0.1])
def test_two_way_stable(coupling_tow_fmu, coupling_ship_fmu, step):
    """Two-way coupling (tow force -> ship surge) is stable at this step and
    adds no instability to the one-way response."""
    ship = {"wave.rampTime": 5.0}  # reach the full waves early in the 30-s run
    one = run_fmpy(coupling_tow_fmu, coupling_ship_fmu, STOP_TWO_WAY, step, ship_params=ship)
    two = run_fmpy(coupling_tow_fmu, coupling_ship_fmu, STOP_TWO_WAY, step, two_way=True, ship_params=ship)
    m1 = stability_metrics(one, step, ramp_time=5.0)
    m2 = stability_metrics(two, step, ramp_time=5.0)
    print(f"\nstep {step} one-way: {m1}\nstep {step} two-way: {m2}")
    assert m2["finite"]
    assert m2["tension_min"] > 0
    assert 0 < m2["max_speed_dev"] < 0.05, "ship speed does not react / drifts"
    assert m2["growth"] < 1.3, "tension oscillation grows"
    # no step-to-step (period 2h) oscillation beyond what the one-way run has
    assert m2["sawtooth"] <= m1["sawtooth"] + 0.05, "coupling adds a step-to-step oscillation"
    # the heavy ship barely reacts: two-way stays close to one-way at the same step
    T1, T2 = one["towPoint.tension"], two["towPoint.tension"]
    assert np.max(np.abs(T2 - T1)) < 0.05 * (T1.max() - T1.min()) + 1e-6 * T1.max()
    for q in ("body.position.x", "body.position.y"):
        assert np.max(np.abs(two[q] - one[q])) < 0.5
