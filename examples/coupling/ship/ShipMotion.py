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
"""

import math
from xml.etree.ElementTree import SubElement

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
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
        # input
        self.towForceX = 0.0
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
        # state
        self._u = self.U
        self._x = 0.0
        self._trimmed = False
        self._initializing = False
        self._t0 = 0.0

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

    def _motion(self, t):
        """Displacements and their time derivatives at time t."""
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
        return d, v

    def _update_outputs(self, t):
        d, v = self._motion(t)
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
