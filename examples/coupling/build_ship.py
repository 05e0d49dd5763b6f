"""Build the example ship-motion FMU: `pythonfmu build -f ship/ShipMotion.py`
into ship/build/ (git-ignored), or into the folder given as argument, and write
its OSP-IS model description ShipMotion_OspModelDescription.xml beside it."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import coupling_common as common  # noqa: E402

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else common.SHIP_BUILD_DIR
    fmu = common.build_ship_fmu(out)
    print(fmu)
    print(common.sidecar_path(fmu))
