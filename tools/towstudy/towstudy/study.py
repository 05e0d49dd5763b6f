"""The study file (TOML): reading, checking and expanding it into runs.

Every problem is a StudyError whose message is one sentence naming the key, raised
before any run starts. The FMU-level checks (parameter names, ranges and the FMU's
own verdict on the parameter set) are in `check_against_fmus`."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

KNOT = 1852.0 / 3600.0  # m/s

REPO = Path(__file__).resolve().parents[3]
DEFAULT_TOW_FMU = REPO / "fmu" / "TowedSystem.fmu"
DEFAULT_SHIP_SRC = REPO / "examples" / "coupling" / "ship" / "ShipMotion.py"

# The ship FMU parameters the study itself sets from [tow], [sea] and [run].
SHIP_CONTROLLED = ("U", "wave.spectrum", "wave.Hs", "wave.Tp", "wave.gamma", "wave.heading", "wave.seed",
                   "wave.components", "wave.buildup", "twoWay")

# section -> key -> (kind, required, default); kind "list" = a number or a non-empty list of numbers
SCHEMA = {
    "tow": {"speed_kn": ("list", True, None)},
    "sea": {
        "hs_m": ("list", True, None),
        "tp_s": ("list", True, None),
        "gamma": ("list", False, [3.3]),
        "heading_deg": ("list", False, [180.0]),
        "components": ("int", False, 400),
    },
    "run": {
        "seeds": ("int", True, None),
        "first_seed": ("int", False, 1),
        "duration_s": ("float", True, None),
        "step_s": ("float", False, 0.05),
        "buildup_s": ("float", False, 20.0),
    },
    "parameters": None,  # any TowedSystem parameter, checked against the FMU
    "ship": None,  # any other ShipMotion parameter, checked against the FMU
    "output": {
        "dir": ("str", True, None),
        "exposure_h": ("float", False, 3.0),
        "confidence": ("float", False, 0.90),
    },
    "fmu": {"towed": ("str", False, None), "ship": ("str", False, None)},
}


class StudyError(ValueError):
    """A study file that cannot be run, with a sentence naming the key."""


@dataclass
class Study:
    path: Path
    speed_kn: list
    hs_m: list
    tp_s: list
    gamma: list
    heading_deg: list
    components: int
    seeds: int
    first_seed: int
    duration_s: float
    step_s: float
    buildup_s: float
    parameters: dict
    ship: dict
    out_dir: Path
    exposure_h: float
    confidence: float
    tow_fmu: Path
    ship_fmu: Path | None  # None: built from DEFAULT_SHIP_SRC into out_dir/fmu/
    fingerprints: dict = field(default_factory=dict)  # filled by check_against_fmus

    @property
    def n_steps(self) -> int:
        return round(self.duration_s / self.step_s)

    def runs(self):
        """The runs in study order: dicts of the varied inputs (speed, sea state, heading, seed)."""
        seeds = range(self.first_seed, self.first_seed + self.seeds)
        for v, hs, tp, g, hd, seed in itertools.product(self.speed_kn, self.hs_m, self.tp_s, self.gamma,
                                                      self.heading_deg, seeds):
            yield {"speed_kn": v, "hs_m": hs, "tp_s": tp, "gamma": g, "heading_deg": hd, "seed": seed}

    def run_key(self, inputs: dict) -> str:
        """A hash of everything a run's result depends on: its inputs, the run settings, the
        parameters and the FMUs' binaries (fingerprints)."""
        blob = {
            "inputs": inputs,
            "components": self.components,
            "duration_s": self.duration_s,
            "step_s": self.step_s,
            "buildup_s": self.buildup_s,
            "parameters": sorted(self.parameters.items()),
            "ship": sorted(self.ship.items()),
            "fmus": self.fingerprints,
        }
        text = json.dumps(blob, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:20]


def _number(where, v, integer=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise StudyError(f"{where} must be a number, not {v!r}.")
    if integer and not isinstance(v, int):
        raise StudyError(f"{where} must be an integer, not {v!r}.")
    if not math.isfinite(v):
        raise StudyError(f"{where} must be finite, not {v!r}.")
    return v


def _value(where, kind, v):
    if kind == "list":
        vals = v if isinstance(v, list) else [v]
        if not vals:
            raise StudyError(f"{where} is an empty list: give at least one value.")
        out = [float(_number(f"{where}[{i}]", x)) for i, x in enumerate(vals)]
        if len(set(out)) != len(out):
            raise StudyError(f"{where} lists a value twice.")
        return out
    if kind == "int":
        return _number(where, v, integer=True)
    if kind == "float":
        return float(_number(where, v))
    if kind == "str":
        if not isinstance(v, str) or not v:
            raise StudyError(f"{where} must be a non-empty string, not {v!r}.")
        return v
    raise AssertionError(kind)


def load(path) -> Study:
    """Read and check a study file (everything that does not need the FMUs)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise StudyError(f"study file {path} does not exist.") from None
    except tomllib.TOMLDecodeError as e:
        raise StudyError(f"{path} is not valid TOML: {e}.") from None
    vals = {}
    for section, body in data.items():
        if section not in SCHEMA:
            raise StudyError(f"unknown section [{section}] (known: {', '.join('[' + s + ']' for s in SCHEMA)}).")
        if not isinstance(body, dict):
            raise StudyError(f"[{section}] must be a table.")
    for section, keys in SCHEMA.items():
        body = data.get(section, {})
        if keys is None:
            for k, v in body.items():
                if isinstance(v, bool):
                    vals[(section, k)] = v
                else:
                    vals[(section, k)] = _number(f"[{section}] \"{k}\"", v)
            continue
        for k in body:
            if k not in keys:
                raise StudyError(f"unknown key {k!r} in [{section}] (known: {', '.join(keys)}).")
        for k, (kind, required, default) in keys.items():
            where = f"[{section}] {k}"
            if k not in body:
                if required:
                    raise StudyError(f"{where} is missing.")
                vals[(section, k)] = default
            else:
                vals[(section, k)] = _value(where, kind, body[k])

    def get(s, k):
        return vals[(s, k)]

    for k in ("speed_kn", ):
        if any(v <= 0.0 for v in get("tow", k)):
            raise StudyError(f"[tow] {k} must be positive (the ship tows forward).")
        if any(v * KNOT > 50.0 for v in get("tow", k)):
            raise StudyError(f"[tow] {k} exceeds the towed system's input range (50 m/s).")
    for k, lo in (("hs_m", 0.0), ("tp_s", 0.0)):
        if any(v <= lo for v in get("sea", k)):
            raise StudyError(f"[sea] {k} must be positive.")
    if any(g < 1.0 or g > 20.0 for g in get("sea", "gamma")):
        raise StudyError("[sea] gamma must be in [1, 20] (1 = Pierson-Moskowitz).")
    if get("sea", "components") < 10:
        raise StudyError("[sea] components must be at least 10.")
    if get("run", "seeds") < 1:
        raise StudyError("[run] seeds must be at least 1.")
    if get("run", "first_seed") < 0:
        raise StudyError("[run] first_seed must not be negative.")
    step, dur, bu = get("run", "step_s"), get("run", "duration_s"), get("run", "buildup_s")
    if not 0.0 < step <= 1.0:
        raise StudyError("[run] step_s must be in (0, 1] s.")
    if bu < 0.0:
        raise StudyError("[run] buildup_s must not be negative.")
    if dur <= bu + 10.0 * step:
        raise StudyError("[run] duration_s must exceed buildup_s by at least 10 steps (the statistics follow the "
                         "build-up).")
    n = round(dur / step)
    if abs(n * step - dur) > 1e-9 * dur:
        raise StudyError(f"[run] duration_s = {dur} is not a whole number of steps step_s = {step}.")
    if get("output", "exposure_h") <= 0.0:
        raise StudyError("[output] exposure_h must be positive.")
    if not 0.0 < get("output", "confidence") < 1.0:
        raise StudyError("[output] confidence must be in (0, 1).")
    for k in data.get("ship", {}):
        if k in SHIP_CONTROLLED:
            raise StudyError(f"[ship] \"{k}\" is set by the study itself ([tow], [sea], [run]); remove it.")

    towed = get("fmu", "towed")
    ship = get("fmu", "ship")
    tow_fmu = Path(towed).resolve() if towed else DEFAULT_TOW_FMU
    if not tow_fmu.is_file():
        hint = " (build it with `cargo build --release`)" if not towed else ""
        raise StudyError(f"[fmu] towed: {tow_fmu} does not exist{hint}.")
    ship_fmu = Path(ship).resolve() if ship else None
    if ship_fmu is not None and not ship_fmu.is_file():
        raise StudyError(f"[fmu] ship: {ship_fmu} does not exist.")
    return Study(
        path=path,
        speed_kn=get("tow", "speed_kn"),
        hs_m=get("sea", "hs_m"),
        tp_s=get("sea", "tp_s"),
        gamma=get("sea", "gamma"),
        heading_deg=get("sea", "heading_deg"),
        components=get("sea", "components"),
        seeds=get("run", "seeds"),
        first_seed=get("run", "first_seed"),
        duration_s=dur,
        step_s=step,
        buildup_s=bu,
        parameters={k: v for (s, k), v in vals.items() if s == "parameters"},
        ship={k: v for (s, k), v in vals.items() if s == "ship"},
        out_dir=Path(get("output", "dir")),
        exposure_h=get("output", "exposure_h"),
        confidence=get("output", "confidence"),
        tow_fmu=tow_fmu,
        ship_fmu=ship_fmu,
    )
