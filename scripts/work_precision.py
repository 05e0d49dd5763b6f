"""Work-precision table against MoorDyn, in one run: error of the transfer function against
cost per simulated second, for TowedSystem (the built fmu/TowedSystem.fmu through fmpy) and
MoorDyn v2 (its Python package), on MoorDyn's peer case of tests/python/moordyn_peer.py.

  .venv/bin/python scripts/work_precision.py [--quick] [--repeats N] [--markdown FILE]

The case: the default scenario (400-ft faired line, 4082-kg body, 20 kn), the paper's motion
(tow point 2.5 ft in X and 10 ft in Y, period 8 s) built up over the first period
(moordyn_peer.paper_velocity: amplitude × (1 − exp(−(t/8 s)²))), 60 s simulated, both codes
driven from Python at the same 0.1-s coupling step from the same velocity samples v_k =
v(k·0.1 s): the FMU ramps linearly between them (its input convention), MoorDyn holds
(v_k + v_k+1)/2 over each step, so the two tow points are at the same place at every step end.

Error: the transfer function TF = (semi-major axis of the ellipse the body traces, fitted
as c0 + c1·t + a·cos ωt + b·sin ωt per component over the last 3 periods) / (nominal tow
amplitude hypot(2.5 ft, 10 ft)); a run's error is |TF − TF_ref| with TF_ref the same code's
finest run (TowedSystem 320 segments, MoorDyn 80 segments; the quick mode 80 and 40), so the
finest run has no row and, for a code of order p, the next one's error is underestimated by
the factor 1 − 2^−p (1/4 at p = 2). The second error column is the same against the complex
amplitudes (|A − A_ref| over both body components / nominal tow amplitude: phase included).

TowedSystem: SecondOrder, solver.maxSubstep = 1 s (the substep set by the Courant number
0.8 alone, as in the grid-convergence study), every other parameter at its default.
MoorDyn: moordyn_peer.PeerModel (EA 1e8 N, ζ = 0.5, RK2), settled once per mesh (its static
IC, then towing until steady, at dtM = 0.5·δh·sqrt(μ/EA); the quick mode settles to 1 mm and 1e-4 instead of 0.1 mm
and 1e-5) and snapshotted; every run
of that mesh starts from the snapshot. Its dtM is the largest rung of the ladder
3.2 ms · 2^(−k/2) whose 60-s run neither diverges nor leaves the TF more than 1e-4·TF away
from the rung two below it (dtM/2: a visibly unsettled rung) - printed per mesh.

Cost: wall time of the stepping loop per simulated second, median of the repeats, the two
codes' runs interleaved (repeat after repeat) so that a shared machine's load falls on both.
Both loops are equally lean and ask for what the comparison uses, the body's position:
TowedSystem's loop (tests/python/fmu_driver.py) calls fmi2SetReal, fmi2DoStep and fmi2GetReal
of body.position.x/y/z through the ctypes functions fmpy loaded (not fmpy's Python wrapper
around them) on preallocated ctypes arrays and keeps each row as a list; MoorDyn's
(PeerModel.drive) calls moordyn.Step and GetPointPos and keeps their lists. MoorDyn's settling
is not counted. Python's share of TowedSystem's step (callgrind, 10 segments: the same loop
with the FMU's work taken out, fmi2SetReal and fmi2GetReal of no variable and a status query
in place of fmi2DoStep) is ≈ 27 000 instructions, 2.4 µs, of the step's ≈ 107 000 (fmpy's
wrapper would add 6 000, the eight outputs and a NumPy row copy 3 000 more). It bounds the
coarsest level's cost ratio, whatever the FMU costs: at most MoorDyn's step cost there over
2.4 µs (over 3.1 µs through fmpy's wrapper), ≈ 35–39× for its 10-segment step of 84–93 µs.
The ratio at MoorDyn's error levels divides MoorDyn's cost by ours interpolated (log-log,
piecewise linear) on our error-cost curve at the same error; outside our range it is
extrapolated from the nearest two points and marked so.

``--markdown FILE`` writes the table (with the date, the commit and the machine) into FILE
between the lines ``<!-- work-precision:begin -->`` and ``<!-- work-precision:end -->``
(appended with them when FILE has none). ``--quick`` is a smoke-test size (TowedSystem 10,
20, 40 against 80 segments; MoorDyn 10, 20 against 40; 32 s simulated, 2 periods fitted, a
short ladder, one repeat).
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import platform
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "python"))
import fmu_driver  # noqa: E402
import moordyn_peer as peer  # noqa: E402

BEGIN, END = "<!-- work-precision:begin -->", "<!-- work-precision:end -->"
COUPLING = 0.1
BODY = tuple(f"body.position.{a}" for a in "xyz")  # TowedSystem's outputs that the table uses
LADDER = tuple(3.2e-3 * 2.0 ** (-k / 2) for k in range(13))  # 3.2 ms ... 50 µs

FULL = {"ours": (6, 8, 10, 20, 40, 80, 160, 320), "moordyn": (10, 20, 40, 80), "duration": 60.0,
        "periods": 3, "repeats": 5, "settle": {}}
QUICK = {"ours": (10, 20, 40, 80), "moordyn": (10, 20, 40), "duration": 32.0,
         "periods": 2, "repeats": 1, "settle": {"t_min": 20.0, "tol_pos": 1e-3, "tol_ten": 1e-4}}


def axial_time(segments):
    """MoorDyn's axial wave time of one segment, δh·sqrt(μ/EA) [s]: its RK2 step limit's scale."""
    dh = peer.DEFAULTS["cable.length"] / segments
    return dh * math.sqrt(peer.DEFAULTS["cable.massPerLength"] / peer.NUMERICS["ea"])


def samples(duration):
    """Tow-point velocity samples v(k·COUPLING), our frame, (n + 1, 3)."""
    vel = peer.paper_velocity()
    n = int(round(duration / COUPLING))
    return np.array([vel(k * COUPLING) for k in range(n + 1)])


def transfer(t, body, t_from):
    """(TF, complex amplitudes of the body's X and Y) of a run (see the module doc)."""
    nominal = math.hypot(*peer.PAPER_AMPLITUDE)
    semi, amp = peer.fit_transfer(np.asarray(t), np.asarray(body), peer.PAPER_PERIOD, t_from)
    return semi / nominal, amp[:2] / nominal


class Ours:
    """TowedSystem through fmpy: one mesh."""

    def __init__(self, fmu, segments, v, max_substep):
        self.fmu, self.segments, self.v = fmu, segments, v
        self.params = {"cable.segments": segments, "solver.scheme": 2, "solver.maxSubstep": max_substep}
        self.walls, self.tf, self.amp = [], None, None

    def run(self, t_from):
        r = self.fmu.run(self.v, COUPLING, self.params, outputs=BODY, instance=f"wp{self.segments}")
        if r["error"] is not None:
            raise SystemExit(f"TowedSystem {self.segments} segments refused a step: {r['error']}")
        body = np.column_stack([r[f"body.position.{a}"] for a in "xyz"])
        tf, amp = transfer(r["t"], body, t_from)
        if self.tf is not None and (tf, list(amp)) != (self.tf, list(self.amp)):
            raise SystemExit(f"TowedSystem {self.segments} segments: repeats differ ({tf} != {self.tf})")
        self.tf, self.amp = tf, amp
        self.walls.append(r["wall"])


class Theirs:
    """MoorDyn: one mesh, settled once, every run from the snapshot."""

    def __init__(self, segments, v, settle_kw):
        self.segments = segments
        # MoorDyn's tow point holds the mean of the two ramp ends over each coupling step
        self.v_md = peer.to_md(0.5 * (v[:-1] + v[1:]))
        self.model = peer.PeerModel(segments=segments, dt_m=0.5 * axial_time(segments))
        peer.settle(self.model, v[0] * np.array([1.0, 0.0, 1.0]), coupling_dt=COUPLING, **settle_kw)
        self.snap = self.model.snapshot()
        self.walls, self.tf, self.amp, self.dt_m, self.ladder = [], None, None, None, []

    def once(self, dt_m, t_from):
        """(TF, amplitudes, wall) of one run at dtM from the snapshot; raises MoorDynDiverged."""
        self.model.restore(self.snap)
        self.model.set_dt_m(dt_m)
        with peer.silenced():
            d = self.model.drive(self.v_md, COUPLING)
        body_md, wall = d["body"], d["wall"]
        t = np.arange(len(body_md)) * COUPLING
        tf, amp = transfer(t, peer.pos_from_md(body_md), t_from)
        return tf, amp, wall

    def choose_dt(self, t_from, ladder):
        """The largest rung that runs and agrees with the rung two below (dtM / 2)."""
        results = {}

        def at(k):
            if k not in results:
                try:
                    results[k] = self.once(ladder[k], t_from)
                except peer.MoorDynDiverged:
                    results[k] = None
            return results[k]

        for k in range(len(ladder) - 2):
            a = at(k)
            if a is None:
                self.ladder.append((ladder[k], "diverged"))
                continue
            b = at(k + 2)
            if b is None:
                self.ladder.append((ladder[k], "runs, but dtM/2 diverges"))
                continue
            rel = abs(a[0] / b[0] - 1.0)
            verdict = "chosen" if rel <= 1e-4 else "unsettled"
            self.ladder.append((ladder[k], f"TF {a[0]:.7f}, {rel:.1e} from dtM/2 ({b[0]:.7f}): {verdict}"))
            if rel <= 1e-4:
                self.dt_m = ladder[k]
                return
        raise SystemExit(f"MoorDyn {self.segments} segments: no stable rung: {self.ladder}")

    def run(self, t_from):
        tf, amp, wall = self.once(self.dt_m, t_from)
        if self.tf is not None and tf != self.tf:
            raise SystemExit(f"MoorDyn {self.segments} segments: repeats differ ({tf} != {self.tf})")
        self.tf, self.amp = tf, amp
        self.walls.append(wall)


def errors(meshes):
    """Per mesh except the finest: (|ΔTF|, |ΔA|) against the finest."""
    ref = meshes[-1]
    return [(abs(m.tf - ref.tf), float(np.linalg.norm(m.amp - ref.amp))) for m in meshes[:-1]]


def cost_at(err, ours_err, ours_cost):
    """Our cost at the error ``err``, log-log piecewise linear on our curve; (cost, extrapolated)."""
    pts = sorted(zip(np.log(ours_err), np.log(ours_cost)))
    x = math.log(err)
    xs = [p[0] for p in pts]
    if x < xs[0]:
        (x0, y0), (x1, y1), out = pts[0], pts[1], True
    elif x > xs[-1]:
        (x0, y0), (x1, y1), out = pts[-2], pts[-1], True
    else:
        i = max(j for j in range(len(xs) - 1) if xs[j] <= x)
        (x0, y0), (x1, y1), out = pts[i], pts[i + 1], False
    return math.exp(y0 + (y1 - y0) * (x - x0) / (x1 - x0)), out


def commit():
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO,
                               capture_output=True, text=True, check=True).stdout.strip()
        return head + (" + uncommitted changes" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def table(cfg, ours, theirs, max_substep):
    """The report as Markdown lines."""
    e_ours, e_md = errors(ours), errors(theirs)
    c_ours = [statistics.median(m.walls) / cfg["duration"] * 1e3 for m in ours]
    c_md = [statistics.median(m.walls) / cfg["duration"] * 1e3 for m in theirs]
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        f"Measured {now} on commit {commit()}, {platform.machine()} "
        f"({os.cpu_count()} cores), `scripts/work_precision.py{' --quick' if cfg is QUICK else ''}`: "
        f"{cfg['duration']:.0f} s simulated, {COUPLING} s coupling, TF fitted over the last {cfg['periods']} "
        f"periods, cost = median of {cfg['repeats']} interleaved repeats. TowedSystem SecondOrder "
        f"(solver.maxSubstep = {max_substep} s, Courant 0.8), reference {ours[-1].segments} segments "
        f"(TF {ours[-1].tf:.8f}); MoorDyn v2 RK2, reference {theirs[-1].segments} segments at dtM "
        f"{theirs[-1].dt_m:.3g} s (TF {theirs[-1].tf:.8f}).",
        "",
        "| code | segments | dtM [s] | error in TF | complex-amplitude error | ms per simulated s |"
        " TowedSystem's cost at this error [ms/s] | cost ratio MoorDyn / TowedSystem |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for m, (e, ea), c in zip(ours, e_ours, c_ours):
        lines.append(f"| TowedSystem | {m.segments} | | {e:.2e} | {ea:.2e} | {c:.4g} | | |")
    lines.append(f"| TowedSystem | {ours[-1].segments} | | reference | reference | {c_ours[-1]:.4g} | | |")
    good = [(e, c) for (e, _), c in zip(e_ours, c_ours) if e > 0]
    for m, (e, ea), c in zip(theirs, e_md, c_md):
        ours_c, out = cost_at(e, [g[0] for g in good], [g[1] for g in good])
        mark = " (extrapolated)" if out else ""
        lines.append(f"| MoorDyn | {m.segments} | {m.dt_m:.3g} | {e:.2e} | {ea:.2e} | {c:.4g} | "
                     f"{ours_c:.4g}{mark} | {c / ours_c:.4g}{mark} |")
    lines.append(f"| MoorDyn | {theirs[-1].segments} | {theirs[-1].dt_m:.3g} | reference | reference | "
                 f"{c_md[-1]:.4g} | | |")
    lines.append("")
    for name, meshes, errs in (("TowedSystem", ours, e_ours), ("MoorDyn", theirs, e_md)):
        orders = [math.log(a[0] / b[0]) / math.log(n2.segments / n1.segments)
                  for (a, b, n1, n2) in zip(errs, errs[1:], meshes, meshes[1:]) if a[0] > 0 and b[0] > 0]
        lines.append(f"Observed order of {name}'s TF error between successive meshes: "
                     + ", ".join(f"{p:.2f}" for p in orders)
                     + " (the last against the reference's neighbour, so biased high).")
        lines.append("")
    lines.append("MoorDyn's dtM ladder (largest first; chosen: runs and within 1e-4 of the TF at dtM/2):")
    lines.append("")
    for m in theirs:
        lines.append(f"- {m.segments} segments: " + "; ".join(f"{dt:.3g} s {what}" for dt, what in m.ladder))
    return lines


def write_markdown(path, lines):
    path = Path(path)
    block = "\n".join([BEGIN, *lines, END])
    text = path.read_text() if path.exists() else ""
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        text = head + block + rest.split(END, 1)[1]
    else:
        text = (text.rstrip("\n") + "\n\n" if text else "") + block + "\n"
    path.write_text(text)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smoke-test size")
    ap.add_argument("--repeats", type=int, help="timing repeats (default 5, quick 1)")
    ap.add_argument("--max-substep", type=float, default=1.0, help="TowedSystem's solver.maxSubstep [s]")
    ap.add_argument("--markdown", help="write the table into this Markdown file")
    args = ap.parse_args(argv)
    cfg = QUICK if args.quick else FULL
    if args.repeats:
        cfg = dict(cfg, repeats=args.repeats)
    t_from = cfg["duration"] - cfg["periods"] * peer.PAPER_PERIOD
    v = samples(cfg["duration"])
    fmu = fmu_driver.Fmu()
    ours = [Ours(fmu, n, v, args.max_substep) for n in cfg["ours"]]
    theirs = []
    for n in cfg["moordyn"]:
        m = Theirs(n, v, cfg["settle"])
        # the quick ladder starts near the known limit, at most 1.5 axial times
        ladder = LADDER if not args.quick else tuple(d for d in LADDER if d <= 1.5 * axial_time(n))
        m.choose_dt(t_from, ladder)
        print(f"MoorDyn {n} segments: dtM {m.dt_m:.3g} s", flush=True)
        theirs.append(m)
    for _ in range(cfg["repeats"]):
        for m in ours + theirs:
            m.run(t_from)
    lines = table(cfg, ours, theirs, args.max_substep)
    print("\n".join(lines))
    if args.markdown:
        write_markdown(args.markdown, lines)
    for m in theirs:
        m.model.close()


if __name__ == "__main__":
    main()
