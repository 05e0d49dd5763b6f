"""Issue 14: sea-state studies on Dask (`python -m towstudy run STUDY.toml`, tools/towstudy).

A 6-run study (20 segments, 60-s runs) on a local cluster of 2 workers through the command line;
the same study through a `dask scheduler` and two `dask worker` processes on 127.0.0.1, with one
local worker, after a worker is killed mid-study, and finished after an interruption: the rows are
the same bits every time. A rerun of a finished study does no work. A refused step is a result
row; a reset instance gives the same bits as a fresh one. Bad study files and an unreachable
scheduler are refused before any run with a sentence naming the key. The statistics are checked
against closed forms. About a minute on 2 cores.
"""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from towstudy import runner, stats, worker
from towstudy.study import StudyError

PY = Path(sys.executable)

STUDY = """
[tow]
speed_kn = 10.0
[sea]
hs_m = [1.0, 1.5]
tp_s = 8.0
gamma = 3.3
heading_deg = 180.0
[run]
seeds = 3
duration_s = 60.0
step_s = 0.05
buildup_s = 10.0
[parameters]
"cable.segments" = 20
[output]
dir = "{out}"
{extra}
"""


def write_study(folder, name="study", extra="", ship=None, **replace):
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / f"out-{name}"
    text = STUDY
    for k, v in replace.items():
        text = text.replace(k, v)
    if ship is not None:
        extra = f'[fmu]\nship = "{ship}"\n' + extra
    path = folder / f"{name}.toml"
    path.write_text(text.format(out=out, extra=extra))
    return path, out


def same_rows(a, b):
    """Rows equal to the bit (NaN equal to NaN): compares the CSV text of every value."""
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        assert {k: runner._fmt(v) for k, v in ra.items()} == {k: runner._fmt(v) for k, v in rb.items()}


@pytest.fixture(scope="module")
def reference(tmp_path_factory, towed_fmu):
    """The 6-run study on a local cluster of 2 workers, through the command line."""
    folder = tmp_path_factory.mktemp("study")
    path, out = write_study(folder, "reference")
    r = subprocess.run([str(PY), "-m", "towstudy", "run", str(path), "--workers", "2"], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "6 runs done now, 0 already" in r.stdout
    assert "runs: 100%" in r.stderr  # the progress bar
    return {"folder": folder, "path": path, "out": out, "rows": runner.read_rows(out / "results.csv"),
            "ship": out / "fmu" / "ShipMotion.fmu"}


def test_six_runs_on_two_local_workers(reference):
    rows, out = reference["rows"], reference["out"]
    assert len(rows) == 6 and len({r["key"] for r in rows}) == 6
    assert sorted((r["hs_m"], r["seed"]) for r in rows) == [(h, s) for h in (1.0, 1.5) for s in (1, 2, 3)]
    for r in rows:
        assert r["status"] == "ok", r["message"]
        for c in stats.RUN_COLUMNS:
            assert math.isfinite(r[c]), c
        assert r["tension_min_N"] <= r["tension_mean_N"] <= r["tension_max_N"]
        assert r["body_depth_min_m"] <= r["body_depth_mean_m"]
        assert r["tension_std_N"] > 0 and r["body_depth_std_m"] > 0 and r["body_vy_max_mps"] > r["body_vy_std_mps"]
        assert 0 < r["layback_mean_m"] < 121.92
    # the larger sea pulls harder
    mx = {h: np.mean([r["tension_max_N"] for r in rows if r["hs_m"] == h]) for h in (1.0, 1.5)}
    assert mx[1.5] > mx[1.0]
    agg = runner.read_rows(out / "aggregate.csv", keyed=False)
    assert len(agg) == 2
    for a in agg:
        assert a["ok"] == 3 and a["mpm_lo_N"] <= a["mpm_N"] <= a["mpm_hi_N"]
        assert a["mpm_N"] > a["tension_max_mean_N"]  # 3 h is longer than one 50-s record
    summary = (out / "summary.md").read_text()
    from towstudy.plots import FIGURES

    for png in FIGURES:
        assert (out / png).stat().st_size > 10_000
        assert f"({png})" in summary


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_external_scheduler_and_workers_give_the_same_rows(reference, tmp_path):
    port = _free_port()
    dask = str(PY.parent / "dask")
    procs = []
    try:
        procs.append(subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                       "--dashboard-address", ":0"], stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
        for _ in range(2):
            procs.append(subprocess.Popen([dask, "worker", f"tcp://127.0.0.1:{port}", "--host", "127.0.0.1",
                                           "--nthreads", "1", "--no-nanny", "--dashboard-address", ":0"],
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        t0 = time.perf_counter()
        with Client(f"tcp://127.0.0.1:{port}", timeout=60) as c:
            c.wait_for_workers(2, timeout=60)
        print(f"scheduler and 2 workers up after {time.perf_counter() - t0:.1f} s")
        path, out = write_study(tmp_path, "external", ship=reference["ship"])
        res = runner.run_study(path, scheduler=f"tcp://127.0.0.1:{port}", progress=False, plots=False)
        print(f"study done after {time.perf_counter() - t0:.1f} s")
        assert res["ran"] == 6
        pids = {m["pid"] for m in runner.read_rows(out / "runs-meta.csv", keyed=False)}
        assert len(pids) == 2  # both external workers ran
        same_rows(runner.read_rows(out / "results.csv"), reference["rows"])
    finally:
        try:  # the cluster's own shutdown (scheduler and workers) is the quickest clean stop
            from distributed import Client

            with Client(f"tcp://127.0.0.1:{port}", timeout=5) as c:
                c.shutdown()
        except Exception:
            pass
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_killed_worker_run_is_redone(reference, tmp_path):
    path, out = write_study(tmp_path, "killed", ship=reference["ship"])
    killed = {}

    def on_result(client, row, meta):
        if killed:
            return
        pids = client.run(os.getpid)  # worker address -> process id
        processing = client.processing()  # worker address -> the tasks the scheduler has given it
        busy = [a for a, keys in processing.items() if keys and a in pids]
        addr = next((a for a in busy if pids[a] != meta["pid"]), busy[0])
        killed.update(pid=pids[addr], keys={k.removeprefix("towrun-") for k in processing[addr]})
        os.kill(killed["pid"], signal.SIGKILL)

    res = runner.run_study(path, workers=2, progress=False, plots=False, on_result=on_result)
    assert killed and killed["keys"]
    assert res["ran"] == 6 and res["missing"] == 0
    meta = {m["key"]: m for m in runner.read_rows(out / "runs-meta.csv", keyed=False)}
    assert len(meta) == 6
    # the runs the dead worker held were run again by another process
    assert all(meta[k]["pid"] != killed["pid"] for k in killed["keys"])
    same_rows(runner.read_rows(out / "results.csv"), reference["rows"])


def test_resume(reference, tmp_path):
    # a finished study does no work (and starts no cluster)
    before = (reference["out"] / "results.csv").read_bytes()
    t0 = time.perf_counter()
    r = subprocess.run([str(PY), "-m", "towstudy", "run", str(reference["path"]), "--no-progress"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "0 runs done now, 6 already in results.csv" in r.stdout
    assert (reference["out"] / "results.csv").read_bytes() == before
    # a study interrupted after two rows keeps them and finishes the other four only (on one worker)
    path, out = write_study(tmp_path, "resume", ship=reference["ship"])
    seen = []

    def stop(client, row, meta):
        seen.append(row)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        runner.run_study(path, workers=1, progress=False, plots=False, on_result=stop)
    partial = runner.read_rows(out / "results.csv")
    assert [r["key"] for r in partial] == [r["key"] for r in seen]
    res = runner.run_study(path, workers=1, progress=False, plots=False)
    assert res["ran"] == 4 and res["skipped"] == 2
    same_rows(runner.read_rows(out / "results.csv"), reference["rows"])
    print(f"rerun of a finished study: {time.perf_counter() - t0:.1f} s")


def test_refused_step_is_a_result_and_reset_equals_fresh(reference, tmp_path):
    # a light body (weight in water 500 N) cannot follow the tow point down: the line goes slack and
    # the run ends with the FMU's message, not an exception
    path, _ = write_study(tmp_path, "slack", ship=reference["ship"],
                          **{'"cable.segments" = 20': '"cable.segments" = 20\n"body.weightInWater" = 500.0'})
    from towstudy import study as study_mod

    def study_tasks(p):
        st = study_mod.load(p)
        return runner.tasks(st, runner.check_against_fmus(st))

    calm = study_tasks(reference["path"])[0]
    light = study_tasks(path)
    first = worker.run_one(calm)
    assert first["meta"]["fresh_tow"] and first["row"]["status"] == "ok"
    bad = worker.run_one(light[3])  # Hs 1.5 m, seed 1
    assert not bad["meta"]["fresh_tow"]
    assert bad["row"]["status"] == "slack", bad["row"]
    assert "slack cable" in bad["row"]["message"] and bad["row"]["message"].startswith("TowedSystem at t = ")
    assert 0.0 < bad["row"]["end_s"] < 60.0 and math.isnan(bad["row"]["tension_max_N"])
    # Hs 1 m, seed 1: another refusal of the FMU (here the body's Newton solve); a result row as well
    other = worker.run_one(light[0])["row"]
    assert other["status"] in ("slack", "failed") and "discarded" in other["message"]
    again = worker.run_one(calm)  # on the instance reset after the refused steps and the other parameters
    assert not again["meta"]["fresh_tow"]
    same_rows([again["row"]], [first["row"]])
    same_rows([first["row"]], [reference["rows"][0]])  # and the same as the cluster's fresh instances
    agg = stats.aggregate([first["row"], bad["row"]], 50.0, 3.0, 0.9)
    assert [(a["ok"], a["slack"]) for a in agg] == [(1, 0), (0, 1)]  # one condition each (weights differ)


@pytest.mark.parametrize("change, key", [
    ({"tp_s = 8.0": "tp_s = 8.0\nheight = 3"}, "'height' in [sea]"),
    ({'"cable.segments" = 20': '"cable.segmentz" = 20'}, '[parameters] "cable.segmentz" is not a parameter'),
    ({'"cable.segments" = 20': '"cable.segments" = 20\n"body.mass" = -5.0'}, '[parameters] "body.mass" = -5.0 is '
                                                                              'outside the range'),
    # the FMU's own check (weight in water <= weight), naming the key of the study file that broke it
    ({'"cable.segments" = 20': '"cable.segments" = 20\n"body.mass" = 100.0'}, '[parameters] "body.mass": '
                                                                               'TowedSystem.fmu refused'),
    ({'"cable.segments" = 20': '"cable.segments" = 20.5'}, '[parameters] "cable.segments" must be an integer'),
    ({"hs_m = [1.0, 1.5]": "hs_m = []"}, "[sea] hs_m is an empty list"),
    ({"[tow]\nspeed_kn = 10.0": "[tow]\nspeed_kn = 10.0\n[towz]\na = 1"}, "unknown section [towz]"),
])
def test_bad_input_is_refused_before_any_run(reference, tmp_path, change, key):
    path, out = write_study(tmp_path, "bad", ship=reference["ship"], **change)
    with pytest.raises(StudyError) as e:
        runner.run_study(path, workers=1, progress=False, plots=False)
    assert key in str(e.value)
    assert not (out / "results.csv").exists()
    print(e.value)


def test_bad_input_on_the_command_line(reference, tmp_path):
    path, out = write_study(tmp_path, "badcli", ship=reference["ship"],
                            **{'"cable.segments" = 20': '"cable.segments" = 20\n"body.mass" = 100.0'})
    r = subprocess.run([str(PY), "-m", "towstudy", "run", str(path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    # the key of the study file, then the FMU's own message
    assert r.stderr.startswith('towstudy: [parameters] "body.mass": TowedSystem.fmu refused the parameters: ')
    assert "body.weightInWater = 35590.0 is invalid" in r.stderr
    assert not (out / "results.csv").exists()


def test_unreachable_scheduler_is_a_clear_error_within_seconds(reference, tmp_path):
    path, _ = write_study(tmp_path, "unreachable", ship=reference["ship"])
    addr = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.perf_counter()
    with pytest.raises(StudyError) as e:
        runner.run_study(path, scheduler=addr, progress=False, plots=False, connect_timeout=3.0)
    assert time.perf_counter() - t0 < 15.0
    assert f"--scheduler {addr}: no Dask scheduler answered within 3 s" in str(e.value)


# --- statistics against closed forms ---------------------------------------------------------
def test_rayleigh_mpm_is_the_mode_of_the_largest_of_n_peaks():
    sigma = 2.5
    for n in (10, 1000, 10**6):
        # the exact density of the largest of n Rayleigh(sigma) peaks, n F^(n-1) f, on a fine grid
        x = np.linspace(0.5 * sigma, 8.0 * sigma, 2_000_001)
        y = x**2 / (2 * sigma**2)
        logpdf = math.log(n) + (n - 1) * np.log(-np.expm1(-y)) + np.log(x / sigma**2) - y
        mode = x[np.argmax(logpdf)]
        assert stats.rayleigh_mpm(sigma, n) == pytest.approx(mode, abs=2 * (x[1] - x[0]))
    # the classical closed form sigma sqrt(2 ln N), with its first correction 1 / (4 ln^2 N)
    for n in (1e4, 1e6, 1e9):
        ln = math.log(n)
        assert stats.rayleigh_mpm(sigma, n) / (sigma * math.sqrt(2 * ln)) == pytest.approx(
            1 + 1 / (4 * ln * ln), abs=0.2 / ln**3)


def test_gumbel_fit_recovers_known_parameters():
    rng = np.random.default_rng(1)
    mu, beta, n = 80e3, 4e3, 4000
    x = mu - beta * np.log(-np.log(rng.random(n)))  # Gumbel(mu, beta) by inversion
    m, b = stats.gumbel_fit(x)
    # asymptotic standard errors of the maximum-likelihood estimates: 1.05 beta / sqrt(n), 0.78 beta / sqrt(n)
    assert abs(m - mu) < 3 * 1.05 * beta / math.sqrt(n)
    assert abs(b - beta) < 3 * 0.78 * beta / math.sqrt(n)
    # the MPM over k blocks is the mode of Gumbel(mu + beta ln k, beta)
    mpm, lo, hi = stats.gumbel_mpm_interval(x[:50], 200.0, 0.9, draws=300)
    assert lo < mu + beta * math.log(200.0) < hi


def test_mpm_from_block_maxima_of_rayleigh_peaks():
    """Per-run maxima of N Rayleigh peaks, Gumbel-fitted and scaled to k runs, give the mode of the
    largest of k N peaks (the Gumbel law is the maxima's asymptote: about 1 % bias at N = 1000)."""
    rng = np.random.default_rng(2)
    sigma, n_peaks, runs, k = 10e3, 1000, 400, 20.0
    peaks = sigma * np.sqrt(-2.0 * np.log(rng.random((runs, n_peaks))))
    mpm, lo, hi = stats.gumbel_mpm_interval(peaks.max(axis=1), k, 0.9, draws=200)
    exact = stats.rayleigh_mpm(sigma, k * n_peaks)
    assert mpm == pytest.approx(exact, rel=0.02)
    assert lo < mpm < hi and (hi - lo) < 0.05 * mpm
