"""The MoorDyn speed comparison keeps working: `scripts/bench_moordyn.py --quick` runs both
codes on the paper experiment and prints wall times, transfer functions and the ratios (no
timing is asserted: these machines are shared; the transfer functions must agree)."""

import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_bench_moordyn_quick_mode_prints_times_ratios_and_agreeing_transfer_functions(towed_fmu):
    out = subprocess.run([sys.executable, str(REPO / "scripts" / "bench_moordyn.py"), "--quick"],
                         cwd=REPO, check=True, capture_output=True, text=True, timeout=600).stdout
    print(out)
    tfs = [float(x) for x in re.findall(r"transfer function (\d+\.\d+)", out)]
    walls = [float(x) for x in re.findall(r"(\d+\.\d+) s wall", out)]
    ratios = [float(x) for x in re.findall(r"wall time \([^)]*\): (\d+\.\d+)", out)]
    assert len(tfs) == 3 and len(walls) == 3 and len(ratios) == 2, out
    assert all(w > 0 for w in walls) and all(r > 0 for r in ratios), out
    # the two ways of driving the FMU run the same model; MoorDyn is the peer (16 s: still
    # ramping up, so only a loose agreement is expected)
    assert tfs[0] == tfs[1], out
    assert abs(tfs[2] / tfs[0] - 1.0) < 0.05, out
