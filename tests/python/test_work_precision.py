"""The work-precision benchmark against MoorDyn (scripts/work_precision.py) keeps working:
its quick mode runs both codes, writes a well-formed table into a Markdown file (replacing
its own block, keeping the rest), and each code's error falls as its mesh is refined. No
timing is asserted (these machines are shared): costs must only be positive, and the
ratio column must be the quotient of the cost columns."""

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("moordyn")

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "scripts"))
import work_precision as wp  # noqa: E402


def test_cost_interpolation_is_log_log_and_marks_extrapolation():
    errs, costs = [1e-2, 1e-3, 1e-4], [1.0, 10.0, 40.0]
    c, out = wp.cost_at(10 ** -2.5, errs, costs)
    assert c == pytest.approx(math.sqrt(10.0), rel=1e-12) and not out
    c, out = wp.cost_at(1e-3, errs, costs)
    assert c == pytest.approx(10.0, rel=1e-12) and not out
    c, out = wp.cost_at(1e-5, errs, costs)  # beyond our finest: the last segment's slope
    assert c == pytest.approx(160.0, rel=1e-12) and out
    c, out = wp.cost_at(1e-1, errs, costs)
    assert c == pytest.approx(0.1, rel=1e-12) and out


def _rows(text):
    rows = []
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0] in ("TowedSystem", "MoorDyn"):
            rows.append(cells)
    return rows


def test_quick_mode_writes_a_table_whose_errors_fall_with_resolution(towed_fmu, tmp_path):
    md = tmp_path / "PERF.md"
    md.write_text("# Title\n\nbefore\n\n" + wp.BEGIN + "\nstale\n" + wp.END + "\n\nafter\n")
    out = subprocess.run([sys.executable, str(REPO / "scripts" / "work_precision.py"), "--quick",
                          "--markdown", str(md)], cwd=REPO, check=True, capture_output=True, text=True,
                         timeout=600).stdout
    print(out)
    text = md.read_text()
    assert text.startswith("# Title\n\nbefore\n\n" + wp.BEGIN) and text.endswith(wp.END + "\n\nafter\n")
    assert "stale" not in text and text.count(wp.BEGIN) == 1
    block = text.split(wp.BEGIN)[1].split(wp.END)[0]
    assert block.strip() in out
    rows = _rows(block)
    ours = [r for r in rows if r[0] == "TowedSystem"]
    theirs = [r for r in rows if r[0] == "MoorDyn"]
    assert [int(r[1]) for r in ours] == list(wp.QUICK["ours"])
    assert [int(r[1]) for r in theirs] == list(wp.QUICK["moordyn"])
    for code in (ours, theirs):
        measured = [r for r in code if r[3] != "reference"]
        assert len(measured) == len(code) - 1 and code[-1][3] == "reference"
        errs = [float(r[3]) for r in measured]
        amp_errs = [float(r[4]) for r in measured]
        costs = [float(r[5]) for r in code]
        assert all(math.isfinite(e) and e > 0 for e in errs + amp_errs + costs), code
        # refining the mesh at least halves both errors (both codes are about second order)
        assert all(b < 0.5 * a for a, b in zip(errs, errs[1:])), errs
        assert all(b < 0.5 * a for a, b in zip(amp_errs, amp_errs[1:])), amp_errs
    # MoorDyn's step: a ladder rung, within its axial stability limit, smaller on finer meshes
    dts = [float(r[2]) for r in theirs]
    assert all(any(abs(d / rung - 1) < 1e-2 for rung in wp.LADDER) for d in dts), dts
    assert all(b < a for a, b in zip(dts, dts[1:])), dts
    for r in theirs[:-1]:
        ours_cost, ratio = float(r[6].split()[0]), float(r[7].split()[0])
        assert ours_cost > 0 and ratio == pytest.approx(float(r[5]) / ours_cost, rel=2e-3), r
    for n in wp.QUICK["moordyn"]:
        assert re.search(rf"- {n} segments: .*chosen", block), block
