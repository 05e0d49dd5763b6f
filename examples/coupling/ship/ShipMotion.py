"""ShipMotion: a stand-in "ship-motion FMU from somebody else" for coupling tests.

A pythonfmu Fmi2Slave (FMI 2.0 Co-Simulation). Build it with

    pythonfmu build -f ShipMotion.py          # writes ShipMotion.fmu

The FMU packages this script; at run time it needs a Python interpreter with
pythonfmu installed, which is the case when it is loaded in-process by a
Python-hosted importer (fmpy, libcosimpy, ecospy) running in such an env.

Model
-----
A ship runs at constant speed U along +X in regular waves of period T_w,
amplitude zeta and heading beta (180 deg = head seas). The tow point moves with
surge (X), heave (Y, up) and sway (Z, lateral) displacements

    d_i(t) = r(t) * a_i * cos(omega t + phi_i),    r(t) = 1 - exp(-(t/T_r)^2)

with a_surge = zeta * RAO_surge(T_w) * |cos beta|, a_heave = zeta * RAO_heave(T_w),
a_sway = zeta * RAO_sway(T_w) * |sin beta|, the RAOs linearly interpolated in a
small table (heave 3.048 m/m and surge 0.762 m/m at 8 s). The outputs are the
tow-point velocity in the towed-system frame (X towing direction, Y up,
Z lateral):

    towPoint.velocity.x = u(t) + d/dt d_surge,  .y = d/dt d_heave,  .z = d/dt d_sway

One-way (twoWay = false, default): u(t) = U.
Two-way (twoWay = true): the input towForce.x [N] (the force the towline exerts
on the ship along X, negative when it pulls the ship back) acts on a ship of
mass ship.mass with calm-water resistance R(u) = k u|u|, k = ship.resistance/U^2,
and a constant thrust T chosen so that the ship is in equilibrium at U with the
tow force it receives at its first step (or ship.towForce0 when
ship.trimToInitialTowForce = false):

    m du/dt = T - k u|u| + F_tow,      T = k U^2 - F_tow(0)

integrated once per communication step, semi-implicitly (resistance linearised
about the old speed), which is unconditionally stable for this first-order
equation.

The inputs towForce.y and towForce.z [N] are the towline force on the ship in
heave (Y, up) and sway (Z, lateral), in the same earth frame and with the same
sign convention as towForce.x (the force on the ship). They make the three
towForce inputs and the three tow-point velocity outputs a full mechanical port
(the OSP-IS LinearMechanicalPort `towPoint`, to match TowedSystem's), but this
prescribed-motion ship does not respond to them: its heave and sway are the
wave motions above whatever their values, and they enter no output (also not
in two-way runs, which integrate the surge only).

Irregular seas (wave.spectrum = 1; the default 0 is the regular wave above)
--------------------------------------------------------------------------
Long-crested waves from a JONSWAP spectrum of significant wave height
H_s = wave.Hs, peak period T_p = wave.Tp (omega_p = 2 pi / T_p), peak
enhancement gamma = wave.gamma, travelling at wave.heading (180 deg = head
seas, 0 = following), in deep water:

    S(omega) = A * (5/16) H_s^2 omega_p^4 omega^-5 exp(-5/4 (omega_p/omega)^4)
               * gamma ** exp(-(omega - omega_p)^2 / (2 sigma^2 omega_p^2)),
    sigma = 0.07 (omega <= omega_p), 0.09 (omega > omega_p)   [DNV-RP-C205, JONSWAP]

The spectrum is cut to [0.6, 4] omega_p (it holds 99.5 % of the energy there)
and split into wave.components equal bins; component i has a frequency
omega_i drawn uniformly inside bin i, amplitude a_i = sqrt(2 S(omega_i) d_omega)
and a phase eps_i uniform in [0, 2 pi). A is the normalisation that makes the
discrete sum hold exactly sum a_i^2 / 2 = H_s^2 / 16 (DNV's closed form
A = 1 - 0.287 ln gamma, used by jonswap(), gives H_s within 1 %). Frequencies and phases come from
numpy.random.default_rng(wave.seed) with dtype float64 (frequency offsets
first, then phases), so a seed gives the same record bit for bit in every
process; the random frequencies make the record non-periodic (equal spacing
would repeat every 2 pi / d_omega).

The ship at speed U meets component i at the encounter frequency
omega_e,i = omega_i - omega_i^2 U cos(beta) / g (negative in fast following
seas, which the cosine does not mind). The wave elevation at the ship and the
tow-point displacements are

    eta(t)   = b(t) sum a_i cos(omega_e,i t + eps_i)
    d_j(t)   = b(t) sum a_i R_j(T_i) c_j(beta) cos(omega_e,i t + eps_i + phi_j)

with R_j the RAO table below at the wave period T_i = 2 pi / omega_i,
c_surge = |cos beta|, c_heave = 1, c_sway = |sin beta|, phi_j the phase.*
parameters, and the build-up b(t) = 10 s^3 - 15 s^4 + 6 s^5, s = t / T_b
(T_b = wave.buildup; b = 1 after it): b, b' and b'' are 0 at t = 0, so the
tow-point velocity starts at (U, 0, 0) with zero acceleration and never
jumps, and the displacement starts at 0 (the tow point starts where the ship
is; velocities are the exact time derivatives of the displacements). The
RAOs are the regular-wave table, used per component: an illustrative,
smooth stern-point response of a ~100 m vessel (heave tends to 1 m/m in long
waves, where the ship follows the surface, and is small in short ones, 0.2 m/m
at 4 s and held there below 4 s, with a pitch-heave peak near 8 s); its 8-s row is chosen so that a 1-m regular wave
at 8 s gives the 10-ft heave and 2.5-ft surge of Schram & Reyle's dynamic
experiment. It is not the output of a seakeeping code: replace _RAO_TABLE
with your ship's RAOs at its tow point. The encounter frequency uses the
constant U (also in two-way runs).
"""

import math
from xml.etree.ElementTree import SubElement

import numpy as np
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment

# RAO table at the tow point [wave period s, surge m/m, heave m/m, sway m/m]
# (illustrative stern-point RAOs of a ~100 m vessel; heave includes pitch lever).
_RAO_TABLE = (
    (4.0, 0.05, 0.20, 0.10),
    (6.0, 0.35, 1.40, 0.45),
    (8.0, 0.762, 3.048, 0.80),
    (10.0, 0.90, 2.20, 0.95),
    (12.0, 0.95, 1.60, 1.00),
    (16.0, 0.98, 1.15, 1.00),
    (25.0, 1.00, 1.02, 1.00),
)


def rao(period):
    """(surge, heave, sway) RAOs [m/m] at a wave period [s], linear interpolation,
    clamped at the table ends."""
    tab = _RAO_TABLE
    if period <= tab[0][0]:
        return tab[0][1:]
    if period >= tab[-1][0]:
        return tab[-1][1:]
    for lo, hi in zip(tab, tab[1:]):
        if lo[0] <= period <= hi[0]:
            w = (period - lo[0]) / (hi[0] - lo[0])
            return tuple(a + w * (b - a) for a, b in zip(lo[1:], hi[1:]))
    raise AssertionError("unreachable")


G = 9.80665  # gravity [m/s^2]
BAND = (0.6, 4.0)  # frequency range of the irregular sea, in units of omega_p


def jonswap(omega, hs, tp, gamma):
    """JONSWAP spectral density S(omega) [m^2 s/rad] with DNV-RP-C205's closed-form
    normalisation A = 1 - 0.287 ln(gamma) (the components use the exact one)."""
    omega = np.asarray(omega, dtype=np.float64)
    wp = 2.0 * math.pi / tp
    sigma = np.where(omega <= wp, 0.07, 0.09)
    peak = gamma ** np.exp(-((omega - wp) ** 2) / (2.0 * sigma**2 * wp**2))
    pm = 5.0 / 16.0 * hs**2 * wp**4 * omega**-5.0 * np.exp(-1.25 * (wp / omega) ** 4)
    return (1.0 - 0.287 * math.log(gamma)) * pm * peak


def sea_components(hs, tp, gamma, n, seed):
    """(omega, amplitude, phase) of the n components of a JONSWAP sea, each an array of
    float64: one frequency drawn uniformly in each of n equal bins of BAND * omega_p, the
    amplitudes sqrt(2 S d_omega) scaled so that sum a^2 / 2 = hs^2 / 16 exactly, phases
    uniform in [0, 2 pi). Deterministic in seed (numpy's default_rng, PCG64)."""
    rng = np.random.default_rng(int(seed))
    offsets = rng.random(n, dtype=np.float64)
    phases = 2.0 * math.pi * rng.random(n, dtype=np.float64)
    wp = 2.0 * math.pi / tp
    lo, hi = BAND[0] * wp, BAND[1] * wp
    dw = (hi - lo) / n
    omega = lo + (np.arange(n, dtype=np.float64) + offsets) * dw
    energy = jonswap(omega, hs, tp, gamma) * dw
    energy *= (hs * hs / 16.0) / energy.sum()
    return omega, np.sqrt(2.0 * energy), phases


def build_up(t, duration):
    """(b, db/dt): 10 s^3 - 15 s^4 + 6 s^5 for s = t / duration in [0, 1], then 1;
    b, b' and b'' vanish at t = 0, b' and b'' at t = duration."""
    if duration <= 0.0 or t >= duration:
        return 1.0, 0.0
    if t <= 0.0:
        return 0.0, 0.0
    x = t / duration
    return x * x * x * (10.0 + x * (-15.0 + 6.0 * x)), 30.0 * x * x * (1.0 - x) ** 2 / duration


class ShipMotion(Fmi2Slave):
    author = "TowedSystem coupling example"
    description = (
        "Ship at constant speed in regular waves: tow-point velocity from RAOs "
        "(X forward, Y up, Z lateral); optional two-way surge with tow force"
    )
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=120.0, step_size=0.05)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # parameters
        self.U = 10.2889
        self.wavePeriod = 8.0
        self.waveAmplitude = 1.0
        self.waveHeading = 180.0
        self.rampTime = 20.0
        self.phaseSurge = -90.0
        self.phaseHeave = 0.0
        self.phaseSway = -90.0
        self.twoWay = False
        self.shipMass = 5.0e6
        self.shipResistance = 3.0e5
        self.trimToInitialTowForce = True
        self.towForce0 = 0.0
        self.spectrum = 0
        self.hs = 2.0
        self.tp = 8.0
        self.gamma = 3.3
        self.seed = 1
        self.components = 400
        self.buildup = 20.0
        # inputs (towForceY, towForceZ: accepted, not used; see the module docstring)
        self.towForceX = 0.0
        self.towForceY = 0.0
        self.towForceZ = 0.0
        # outputs
        self.vx = self.U
        self.vy = 0.0
        self.vz = 0.0
        self.dx = 0.0
        self.dy = 0.0
        self.dz = 0.0
        self.speed = self.U
        self.shipX = 0.0
        self.thrust = 0.0
        self.eta = 0.0
        # state
        self._u = self.U
        self._x = 0.0
        self._trimmed = False
        self._initializing = False
        self._t0 = 0.0
        self._sea = None  # (omega_e, amplitude, phase, per-DOF amplitudes and phases) when irregular

        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        out = dict(causality=Fmi2Causality.output)

        def reg(cls, name, attr, desc, **kw):
            if kw.get("causality") == Fmi2Causality.output:
                getter = lambda: self._output(attr)  # noqa: E731
            else:
                getter = lambda: getattr(self, attr)  # noqa: E731
            self.register_variable(
                cls(name, description=desc, getter=getter, setter=lambda v: setattr(self, attr, v), **kw)
            )

        reg(Real, "U", "U", "ship speed along +X [m/s]", **fixed)
        reg(Real, "wave.period", "wavePeriod", "regular wave period [s]", **fixed)
        reg(Real, "wave.amplitude", "waveAmplitude", "wave amplitude [m]", **fixed)
        reg(Real, "wave.heading", "waveHeading", "wave heading [deg], 180 = head seas", **fixed)
        reg(Real, "wave.rampTime", "rampTime", "ramp time T_r of 1-exp(-(t/T_r)^2) [s]", **fixed)
        reg(Real, "phase.surge", "phaseSurge", "surge phase [deg]", **fixed)
        reg(Real, "phase.heave", "phaseHeave", "heave phase [deg]", **fixed)
        reg(Real, "phase.sway", "phaseSway", "sway phase [deg]", **fixed)
        reg(Boolean, "twoWay", "twoWay", "integrate ship surge with towForce.x", **fixed)
        reg(Real, "ship.mass", "shipMass", "ship mass incl. surge added mass [kg]", **fixed)
        reg(Real, "ship.resistance", "shipResistance", "calm-water resistance at U [N]", **fixed)
        reg(
            Boolean,
            "ship.trimToInitialTowForce",
            "trimToInitialTowForce",
            "thrust balances the tow force received at the first step",
            **fixed,
        )
        reg(Real, "ship.towForce0", "towForce0", "tow force used for the thrust when not trimming [N]", **fixed)
        reg(Integer, "wave.spectrum", "spectrum", "0 = regular wave (wave.period, .amplitude), 1 = JONSWAP irregular sea",
            **fixed)
        reg(Real, "wave.Hs", "hs", "significant wave height of the irregular sea [m]", **fixed)
        reg(Real, "wave.Tp", "tp", "peak period of the irregular sea [s]", **fixed)
        reg(Real, "wave.gamma", "gamma", "JONSWAP peak enhancement factor [-] (1 = Pierson-Moskowitz)", **fixed)
        reg(Integer, "wave.seed", "seed", "seed of the random frequencies and phases of the irregular sea", **fixed)
        reg(Integer, "wave.components", "components", "number of wave components of the irregular sea", **fixed)
        reg(Real, "wave.buildup", "buildup", "build-up time of the irregular sea (smooth amplitude ramp) [s]", **fixed)
        reg(Real, "towForce.x", "towForceX", "towline force on the ship along X [N]",
            causality=Fmi2Causality.input, variability=Fmi2Variability.continuous)
        reg(Real, "towPoint.velocity.x", "vx", "tow-point velocity X [m/s]", **out)
        reg(Real, "towPoint.velocity.y", "vy", "tow-point velocity Y (up) [m/s]", **out)
        reg(Real, "towPoint.velocity.z", "vz", "tow-point velocity Z (lateral) [m/s]", **out)
        reg(Real, "towPoint.displacement.x", "dx", "tow-point surge displacement [m]", **out)
        reg(Real, "towPoint.displacement.y", "dy", "tow-point heave displacement [m]", **out)
        reg(Real, "towPoint.displacement.z", "dz", "tow-point sway displacement [m]", **out)
        reg(Real, "ship.speed", "speed", "ship surge speed u [m/s]", **out)
        reg(Real, "ship.position.x", "shipX", "ship mean position along X [m]", **out)
        reg(Real, "ship.thrust", "thrust", "constant thrust [N] (two-way)", **out)
        reg(Real, "wave.elevation", "eta", "wave elevation at the ship [m] (with the ramp or build-up)", **out)
        # registered last so that the value references of the variables above stay as they were
        for c, axis in (("y", "Y (up, heave)"), ("z", "Z (lateral, sway)")):
            reg(Real, f"towForce.{c}", f"towForce{c.upper()}",
                f"towline force on the ship along {axis} [N]; not used (prescribed heave and sway)",
                causality=Fmi2Causality.input, variability=Fmi2Variability.continuous)

    def to_xml(self, model_options=dict()):
        # pythonfmu 0.7 lists the outputs under ModelStructure/Outputs only; FMI 2.0
        # requires outputs with initial="calculated" (the default) to be listed in
        # InitialUnknowns too (fmpy's validator flags it otherwise).
        root = super().to_xml(model_options)
        structure = root.find("ModelStructure")
        outputs = structure.find("Outputs")
        if outputs is not None and structure.find("InitialUnknowns") is None:
            initial = SubElement(structure, "InitialUnknowns")
            for unknown in outputs:
                SubElement(initial, "Unknown", attrib=dict(index=unknown.get("index")))
        return root

    # --- model -----------------------------------------------------------------
    def _amplitudes(self):
        surge, heave, sway = rao(self.wavePeriod)
        beta = math.radians(self.waveHeading)
        z = self.waveAmplitude
        return (
            (z * surge * abs(math.cos(beta)), math.radians(self.phaseSurge)),
            (z * heave, math.radians(self.phaseHeave)),
            (z * sway * abs(math.sin(beta)), math.radians(self.phaseSway)),
        )

    def _prepare_sea(self):
        """The irregular sea's components (encounter frequencies, amplitudes, phases) and
        the per-DOF amplitudes; None for the regular wave."""
        if self.spectrum == 0:
            return None
        if self.spectrum != 1:
            raise ValueError(f"wave.spectrum = {self.spectrum}: 0 (regular) or 1 (JONSWAP)")
        if not (self.hs > 0.0 and self.tp > 0.0 and self.gamma >= 1.0 and self.components >= 1
                and self.buildup >= 0.0):
            raise ValueError("irregular sea needs wave.Hs > 0, wave.Tp > 0, wave.gamma >= 1, "
                             "wave.components >= 1, wave.buildup >= 0")
        omega, amp, eps = sea_components(self.hs, self.tp, self.gamma, int(self.components), int(self.seed))
        beta = math.radians(self.waveHeading)
        omega_e = omega - omega * omega * self.U * math.cos(beta) / G
        # rao() per component, vectorised: np.interp interpolates linearly and clamps at the ends
        table = np.array(_RAO_TABLE, dtype=np.float64)
        periods = 2.0 * math.pi / omega
        raos = np.stack([np.interp(periods, table[:, 0], table[:, j]) for j in (1, 2, 3)], axis=1)
        dof = []
        for j, (c, phase) in enumerate(((abs(math.cos(beta)), self.phaseSurge), (1.0, self.phaseHeave),
                                        (abs(math.sin(beta)), self.phaseSway))):
            phi = math.radians(phase)
            dof.append((amp * raos[:, j] * c, math.cos(phi), math.sin(phi)))
        return omega_e, amp, eps, dof

    def _irregular_motion(self, t):
        omega_e, amp, eps, dof = self._sea
        b, db = build_up(t, self.buildup)
        theta = omega_e * t + eps
        c, sn = np.cos(theta), np.sin(theta)
        wc, ws = omega_e * c, omega_e * sn
        d, v = [], []
        for a, cphi, sphi in dof:
            # sum a cos(theta + phi) = cos(phi) sum a cos(theta) - sin(phi) sum a sin(theta)
            sc, ss = float(a @ c), float(a @ sn)
            dc, ds = float(a @ wc), float(a @ ws)
            x = cphi * sc - sphi * ss
            xdot = -(cphi * ds + sphi * dc)
            d.append(b * x)
            v.append(db * x + b * xdot)
        return d, v, b * float(amp @ c)

    def _motion(self, t):
        """Displacements and their time derivatives at time t (and the wave elevation)."""
        if self._sea is not None:
            return self._irregular_motion(t)
        w = 2.0 * math.pi / self.wavePeriod
        if self.rampTime > 0.0:
            s = t / self.rampTime
            e = math.exp(-s * s)
            r, dr = 1.0 - e, 2.0 * t / (self.rampTime * self.rampTime) * e
        else:
            r, dr = 1.0, 0.0
        d, v = [], []
        for a, phi in self._amplitudes():
            c, sn = math.cos(w * t + phi), math.sin(w * t + phi)
            d.append(r * a * c)
            v.append(dr * a * c - r * a * w * sn)
        return d, v, r * self.waveAmplitude * math.cos(w * t)

    def _update_outputs(self, t):
        d, v, self.eta = self._motion(t)
        self.dx, self.dy, self.dz = d
        self.vx = self._u + v[0]
        self.vy = v[1]
        self.vz = v[2]
        self.speed = self._u
        self.shipX = self._x

    def _output(self, attr):
        # In initialization mode the outputs follow the parameters set so far.
        if self._initializing:
            self._u = self.U
            self._sea = self._prepare_sea()
            self._update_outputs(self._t0)
        return getattr(self, attr)

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._t0 = start_time

    def enter_initialization_mode(self):
        self._initializing = True

    def exit_initialization_mode(self):
        self._initializing = False
        self._u = self.U
        self._x = 0.0
        self._trimmed = False
        self._sea = self._prepare_sea()
        self._update_outputs(self._t0)

    def do_step(self, current_time, step_size):
        h = step_size
        if self.twoWay:
            k = self.shipResistance / (self.U * self.U)
            if not self._trimmed:
                f0 = self.towForceX if self.trimToInitialTowForce else self.towForce0
                self.thrust = k * self.U * self.U - f0
                self._trimmed = True
            m = self.shipMass
            u = self._u
            # semi-implicit Euler: resistance k|u_n| u_{n+1}, forces at t_n
            u_new = (u + h * (self.thrust + self.towForceX) / m) / (1.0 + h * k * abs(u) / m)
            self._x += 0.5 * (u + u_new) * h
            self._u = u_new
        else:
            self._x += self._u * h
        self._update_outputs(current_time + h)
        return True
