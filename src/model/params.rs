//! Model parameters: one struct per concern, SI units, defaults = the built-in scenario.
//!
//! The built-in scenario is an estimate of the paper's U.S. Navy system: a 400-ft faired
//! towline at 20 knots, discretised with δh = 5 ft (80 segments).
//!
//! Every field documents its unit, its default and its allowed range; [`Params::validate`]
//! rejects anything outside those ranges with a [`ParamError`] that names the parameter.

use std::fmt;

/// One knot in m/s.
pub const KNOT: f64 = 1852.0 / 3600.0;
/// Standard gravity [m/s²], for the weight-in-water consistency checks.
pub const G: f64 = 9.80665;
/// One foot in m.
pub const FOOT: f64 = 0.3048;

/// Which discretisation of the characteristic relations the stepper uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Scheme {
    /// The published first-order scheme: coefficients frozen at the old point directly below
    /// the new one, linear interpolation of the foot points, backward-Euler time derivatives.
    /// Anti-dissipative in undamped tests (see `docs/NUMERICS.md` §4.3).
    Paper,
    /// Coefficients averaged along each characteristic, cubic foot-point interpolation,
    /// the tension taken once per substep at t^{n+½} (midpoint rule), the new level solved
    /// by Newton's method (`docs/NUMERICS.md` §4.1, §7). The default.
    SecondOrder,
}

impl Scheme {
    /// The integer code used by the FMU parameter `solver.scheme` (1 = Paper, 2 = SecondOrder).
    pub fn code(self) -> i32 {
        match self {
            Scheme::Paper => 1,
            Scheme::SecondOrder => 2,
        }
    }
    /// Inverse of [`Scheme::code`].
    pub fn from_code(code: i32) -> Option<Scheme> {
        match code {
            1 => Some(Scheme::Paper),
            2 => Some(Scheme::SecondOrder),
            _ => None,
        }
    }
}

/// The towline.
#[derive(Clone, Debug, PartialEq)]
pub struct CableParams {
    /// Towline length L [m]; default 121.92 (400 ft); allowed (0, 20000].
    pub length: f64,
    /// Number of segments N of the arc-length mesh (N + 1 nodes); default 80; allowed [2, 100000].
    pub segments: usize,
    /// Mass per unit length μ [kg/m]; default 4.241; allowed (0, 1e4].
    pub mass_per_length: f64,
    /// Weight in water per unit length W_t [N/m] (weight − buoyancy, acts along −Y);
    /// default 24.81; allowed [0, 1e5] and at most μ·g (buoyancy is not negative).
    pub weight_per_length: f64,
    /// Reference width w of the normal drag [m] (fairing chord, or diameter of a bare cable);
    /// default 0.1143; allowed [0, 1].
    pub normal_drag_width: f64,
    /// Normal (cross-flow) drag coefficient C_n [-]; default 0.10; allowed [0, 2].
    pub normal_drag_coefficient: f64,
    /// Fairing lift coefficient C_L [-]; default 0; allowed [-0.5, 0.5]. A positive value gives a
    /// force ½ρ·w·C_L·|v_n|·(e_y × v_n) per unit length, v_n the normal velocity relative to the water.
    pub normal_lift_coefficient: f64,
    /// Wetted perimeter P of the tangential friction [m]; default 0.240; allowed [0, 10].
    pub tangential_drag_perimeter: f64,
    /// Tangential friction coefficient C_t [-]; default 0.003; allowed [0, 1].
    pub tangential_drag_coefficient: f64,
}

/// The towed body (a point at the tow point: the cable is attached at its centre of mass).
#[derive(Clone, Debug, PartialEq)]
pub struct BodyParams {
    /// Body mass M_B [kg]; default 4082; allowed (0, 1e5].
    pub mass: f64,
    /// Added mass m_a [kg], isotropic; default 0; allowed [0, 1e5].
    pub added_mass: f64,
    /// Weight in water W_B [N] (weight − buoyancy, acts along −Y); default 35 590; allowed
    /// [0, 1e9] and at most M_B·g (buoyancy is not negative).
    pub weight_in_water: f64,
    /// Reference area A_B of drag and lift [m²]; default 3.716; allowed [0, 1e4].
    pub reference_area: f64,
    /// Drag coefficient C_D [-]: force ½ρ·A_B·C_D·|v|·v opposite the relative velocity; default 0.044; allowed [0, 100].
    pub drag_coefficient: f64,
    /// Depressing lift coefficient C_L [-]: force ½ρ·A_B·C_L·|v|² along −Y; default 0; allowed [0, 100].
    pub lift_coefficient: f64,
}

/// The water.
#[derive(Clone, Debug, PartialEq)]
pub struct WaterParams {
    /// Density ρ [kg/m³]; default 1025; allowed (0, 1e4].
    pub density: f64,
    /// Uniform current velocity (X, Y, Z) [m/s], earth frame; default 0; each component allowed [-50, 50].
    pub current: [f64; 3],
}

/// The numerical method.
#[derive(Clone, Debug, PartialEq)]
pub struct SolverParams {
    /// Scheme; default [`Scheme::SecondOrder`].
    pub scheme: Scheme,
    /// Largest substep δK [s]; default 0.02; allowed (0, 10].
    pub max_substep: f64,
    /// Courant number ν = max c·δK/δh [-]; default 0.8; allowed (0, 1].
    pub courant_number: f64,
    /// Smallest tension T_min [N] allowed anywhere on the line; below it the step fails as slack;
    /// default 1; allowed (0, 1e9].
    pub min_tension: f64,
    /// Tolerance ε of the Newton solve in each substep [-]: the bound on its estimated
    /// remainder. After a correction δ (scaled: τ against the largest τ, the angles in
    /// radians, the velocities against 1 + |value|) the remainder is about K·δ², and the solve
    /// stops when K·δ² ≤ ε (K = 0.15·τ_max/τ_min after the first iteration from the linear
    /// predictor, τ_max/τ_min otherwise; `docs/NUMERICS.md` §7.3). Default 1e-7 (one
    /// iteration for nearly every substep; the remainder is far below the discretisation
    /// error of the default mesh and of 10–20 segments); allowed [1e-12, 1e-4]. Tighter
    /// values cost iterations.
    pub tolerance: f64,
}

/// All parameters of the towed system.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Params {
    /// The towline.
    pub cable: CableParams,
    /// The towed body.
    pub body: BodyParams,
    /// The water.
    pub water: WaterParams,
    /// The numerical method.
    pub solver: SolverParams,
}

/// The default tow speed of the built-in scenario: 20 knots along +X [m/s].
pub const DEFAULT_TOW_SPEED: f64 = 10.2889;

impl Default for CableParams {
    fn default() -> Self {
        CableParams {
            length: 121.92,
            segments: 80,
            mass_per_length: 4.241,
            weight_per_length: 24.81,
            normal_drag_width: 0.1143,
            normal_drag_coefficient: 0.10,
            normal_lift_coefficient: 0.0,
            tangential_drag_perimeter: 0.240,
            tangential_drag_coefficient: 0.003,
        }
    }
}

impl Default for BodyParams {
    fn default() -> Self {
        BodyParams {
            mass: 4082.0,
            added_mass: 0.0,
            weight_in_water: 35_590.0,
            reference_area: 3.716,
            drag_coefficient: 0.044,
            lift_coefficient: 0.0,
        }
    }
}

impl Default for WaterParams {
    fn default() -> Self {
        WaterParams {
            density: 1025.0,
            current: [0.0; 3],
        }
    }
}

impl Default for SolverParams {
    fn default() -> Self {
        SolverParams {
            scheme: Scheme::SecondOrder,
            max_substep: 0.02,
            courant_number: 0.8,
            min_tension: 1.0,
            tolerance: 1e-7,
        }
    }
}

/// A parameter outside its allowed range.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamError {
    /// The parameter's name, as the FMU calls it (e.g. `cable.length`).
    pub name: &'static str,
    /// The rejected value, formatted.
    pub value: String,
    /// The allowed range, e.g. `(0, 20000] m`.
    pub allowed: String,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "parameter {} = {} is invalid: allowed {}",
            self.name, self.value, self.allowed
        )
    }
}

impl std::error::Error for ParamError {}

/// Interval kinds used by the validation table.
#[derive(Clone, Copy)]
enum Range {
    /// (lo, hi]
    OpenClosed(f64, f64),
    /// [lo, hi]
    Closed(f64, f64),
}

fn check(
    name: &'static str,
    value: f64,
    range: Range,
    allowed: &'static str,
) -> Result<(), ParamError> {
    let ok = value.is_finite()
        && match range {
            Range::OpenClosed(lo, hi) => value > lo && value <= hi,
            Range::Closed(lo, hi) => value >= lo && value <= hi,
        };
    if ok {
        Ok(())
    } else {
        Err(ParamError {
            name,
            value: format!("{value:?}"),
            allowed: allowed.to_string(),
        })
    }
}

/// Smallest and largest mesh size accepted for `cable.segments`.
pub const SEGMENTS_RANGE: (usize, usize) = (2, 100_000);

impl Params {
    /// The built-in scenario (same as `Default`).
    pub fn builtin() -> Params {
        Params::default()
    }

    /// Checks every parameter against its allowed range; the first violation is returned.
    pub fn validate(&self) -> Result<(), ParamError> {
        use Range::*;
        let c = &self.cable;
        check(
            "cable.length",
            c.length,
            OpenClosed(0.0, 20_000.0),
            "(0, 20000] m",
        )?;
        if c.segments < SEGMENTS_RANGE.0 || c.segments > SEGMENTS_RANGE.1 {
            return Err(ParamError {
                name: "cable.segments",
                value: c.segments.to_string(),
                allowed: "[2, 100000] (integer)".to_string(),
            });
        }
        check(
            "cable.massPerLength",
            c.mass_per_length,
            OpenClosed(0.0, 1e4),
            "(0, 1e4] kg/m",
        )?;
        check(
            "cable.weightPerLength",
            c.weight_per_length,
            Closed(0.0, 1e5),
            "[0, 1e5] N/m",
        )?;
        check(
            "cable.normalDragWidth",
            c.normal_drag_width,
            Closed(0.0, 1.0),
            "[0, 1] m",
        )?;
        check(
            "cable.normalDragCoefficient",
            c.normal_drag_coefficient,
            Closed(0.0, 2.0),
            "[0, 2]",
        )?;
        check(
            "cable.normalLiftCoefficient",
            c.normal_lift_coefficient,
            Closed(-0.5, 0.5),
            "[-0.5, 0.5]",
        )?;
        check(
            "cable.tangentialDragPerimeter",
            c.tangential_drag_perimeter,
            Closed(0.0, 10.0),
            "[0, 10] m",
        )?;
        check(
            "cable.tangentialDragCoefficient",
            c.tangential_drag_coefficient,
            Closed(0.0, 1.0),
            "[0, 1]",
        )?;
        let b = &self.body;
        check("body.mass", b.mass, OpenClosed(0.0, 1e5), "(0, 1e5] kg")?;
        check(
            "body.addedMass",
            b.added_mass,
            Closed(0.0, 1e5),
            "[0, 1e5] kg",
        )?;
        check(
            "body.weightInWater",
            b.weight_in_water,
            Closed(0.0, 1e9),
            "[0, 1e9] N",
        )?;
        check(
            "body.referenceArea",
            b.reference_area,
            Closed(0.0, 1e4),
            "[0, 1e4] m2",
        )?;
        check(
            "body.dragCoefficient",
            b.drag_coefficient,
            Closed(0.0, 100.0),
            "[0, 100]",
        )?;
        check(
            "body.liftCoefficient",
            b.lift_coefficient,
            Closed(0.0, 100.0),
            "[0, 100]",
        )?;
        // Weights in water cannot exceed the weights in air (buoyancy is not negative).
        if c.weight_per_length > c.mass_per_length * G {
            return Err(ParamError {
                name: "cable.weightPerLength",
                value: format!("{:?}", c.weight_per_length),
                allowed: format!(
                    "[0, cable.massPerLength × g = {:.6}] N/m (weight in water ≤ weight)",
                    c.mass_per_length * G
                ),
            });
        }
        if b.weight_in_water > b.mass * G {
            return Err(ParamError {
                name: "body.weightInWater",
                value: format!("{:?}", b.weight_in_water),
                allowed: format!(
                    "[0, body.mass × g = {:.6}] N (weight in water ≤ weight)",
                    b.mass * G
                ),
            });
        }
        let w = &self.water;
        check(
            "water.density",
            w.density,
            OpenClosed(0.0, 1e4),
            "(0, 1e4] kg/m3",
        )?;
        const CURRENT: [&str; 3] = ["water.current.x", "water.current.y", "water.current.z"];
        for (name, &v) in CURRENT.iter().zip(w.current.iter()) {
            check(name, v, Closed(-50.0, 50.0), "[-50, 50] m/s")?;
        }
        let s = &self.solver;
        check(
            "solver.maxSubstep",
            s.max_substep,
            OpenClosed(0.0, 10.0),
            "(0, 10] s",
        )?;
        check(
            "solver.courantNumber",
            s.courant_number,
            OpenClosed(0.0, 1.0),
            "(0, 1]",
        )?;
        check(
            "solver.minTension",
            s.min_tension,
            OpenClosed(0.0, 1e9),
            "(0, 1e9] N",
        )?;
        check(
            "solver.tolerance",
            s.tolerance,
            Closed(1e-12, 1e-4),
            "[1e-12, 1e-4]",
        )?;
        Ok(())
    }

    /// Mesh size δh = L / N [m].
    pub fn ds(&self) -> f64 {
        self.cable.length / self.cable.segments as f64
    }

    /// Normal drag factor R_n = ½ρ·w·C_n [kg/m²]: force per length R_n·|v_n|·v_n.
    pub fn normal_drag_factor(&self) -> f64 {
        0.5 * self.water.density * self.cable.normal_drag_width * self.cable.normal_drag_coefficient
    }

    /// Fairing lift factor ½ρ·w·C_L [kg/m²].
    pub fn normal_lift_factor(&self) -> f64 {
        0.5 * self.water.density * self.cable.normal_drag_width * self.cable.normal_lift_coefficient
    }

    /// Tangential friction factor R_t = ½ρ·P·C_t [kg/m²].
    pub fn tangential_drag_factor(&self) -> f64 {
        0.5 * self.water.density
            * self.cable.tangential_drag_perimeter
            * self.cable.tangential_drag_coefficient
    }

    /// Body drag factor ½ρ·A_B·C_D [kg/m].
    pub fn body_drag_factor(&self) -> f64 {
        0.5 * self.water.density * self.body.reference_area * self.body.drag_coefficient
    }

    /// Body lift factor ½ρ·A_B·C_L [kg/m].
    pub fn body_lift_factor(&self) -> f64 {
        0.5 * self.water.density * self.body.reference_area * self.body.lift_coefficient
    }

    /// Body inertia M_B + m_a [kg].
    pub fn body_inertia(&self) -> f64 {
        self.body.mass + self.body.added_mass
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_match_the_scenario() {
        let p = Params::default();
        p.validate().unwrap();
        assert!((p.cable.length - 400.0 * FOOT).abs() < 1e-9);
        assert!((p.ds() - 5.0 * FOOT).abs() < 1e-9);
        assert!((DEFAULT_TOW_SPEED - 20.0 * KNOT).abs() < 1e-4);
    }

    #[test]
    fn every_invalid_value_names_its_parameter() {
        type Setter = fn(&mut Params, f64);
        let cases: &[(&str, Setter, &[f64])] = &[
            (
                "cable.length",
                |p, v| p.cable.length = v,
                &[0.0, -1.0, f64::NAN, f64::INFINITY, 1e9],
            ),
            (
                "cable.massPerLength",
                |p, v| p.cable.mass_per_length = v,
                &[0.0, -4.0, f64::NAN],
            ),
            (
                "cable.weightPerLength",
                |p, v| p.cable.weight_per_length = v,
                &[-1.0, f64::NEG_INFINITY, 4.241 * 9.80665 * 1.0001],
            ),
            (
                "cable.normalDragWidth",
                |p, v| p.cable.normal_drag_width = v,
                &[-0.1, f64::NAN],
            ),
            (
                "cable.normalDragCoefficient",
                |p, v| p.cable.normal_drag_coefficient = v,
                &[-0.1],
            ),
            (
                "cable.normalLiftCoefficient",
                |p, v| p.cable.normal_lift_coefficient = v,
                &[f64::NAN, 0.6, -0.6],
            ),
            (
                "cable.tangentialDragPerimeter",
                |p, v| p.cable.tangential_drag_perimeter = v,
                &[-1.0],
            ),
            (
                "cable.tangentialDragCoefficient",
                |p, v| p.cable.tangential_drag_coefficient = v,
                &[-1e-3],
            ),
            (
                "body.mass",
                |p, v| p.body.mass = v,
                &[0.0, -1.0, f64::NAN, 1.1e5],
            ),
            ("body.addedMass", |p, v| p.body.added_mass = v, &[-1.0]),
            (
                "body.weightInWater",
                |p, v| p.body.weight_in_water = v,
                &[-1.0, f64::INFINITY, 4082.0 * 9.80665 * 1.0001],
            ),
            (
                "body.referenceArea",
                |p, v| p.body.reference_area = v,
                &[-1.0],
            ),
            (
                "body.dragCoefficient",
                |p, v| p.body.drag_coefficient = v,
                &[-0.01],
            ),
            (
                "body.liftCoefficient",
                |p, v| p.body.lift_coefficient = v,
                &[-0.01],
            ),
            ("water.density", |p, v| p.water.density = v, &[0.0, -1025.0]),
            (
                "water.current.x",
                |p, v| p.water.current[0] = v,
                &[f64::NAN, 100.0],
            ),
            (
                "water.current.y",
                |p, v| p.water.current[1] = v,
                &[f64::INFINITY],
            ),
            ("water.current.z", |p, v| p.water.current[2] = v, &[-51.0]),
            (
                "solver.maxSubstep",
                |p, v| p.solver.max_substep = v,
                &[0.0, -0.01, 11.0],
            ),
            (
                "solver.courantNumber",
                |p, v| p.solver.courant_number = v,
                &[0.0, 1.0001, f64::NAN],
            ),
            (
                "solver.minTension",
                |p, v| p.solver.min_tension = v,
                &[0.0, -5.0],
            ),
            (
                "solver.tolerance",
                |p, v| p.solver.tolerance = v,
                &[0.0, 1e-13, 2e-4, f64::NAN],
            ),
        ];
        for (name, set, values) in cases {
            for &v in values.iter() {
                let mut p = Params::default();
                set(&mut p, v);
                let e = p.validate().expect_err(name);
                assert_eq!(e.name, *name, "value {v}");
                let msg = e.to_string();
                assert!(msg.contains(name) && msg.contains("allowed"), "{msg}");
            }
        }
        for n in [0usize, 1, 100_001] {
            let mut p = Params::default();
            p.cable.segments = n;
            assert_eq!(p.validate().unwrap_err().name, "cable.segments");
        }
    }
}
