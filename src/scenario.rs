//! The paper's dynamic experiment: sinusoidal tow-point motion about steady towing, and the
//! transfer function (resultant body amplitude / resultant ship amplitude).

#![forbid(unsafe_code)]

use crate::model::{InitError, Params, Simulation, StepError};

/// Sinusoidal tow-point motion superposed on steady towing at `speed` along +X.
///
/// Tow-point displacement about the steady motion: (a_x, a_y, a_z)·sin(Ωt), all in phase,
/// started smoothly: the velocity is (a·Ω)·cos(Ωt)·(1 − exp(−(t/τ)²)), τ = one period, which
/// has zero value, slope and curvature at t = 0 (the paper's experiment).
#[derive(Clone, Debug, PartialEq)]
pub struct ShipMotion {
    /// Steady tow speed C along +X [m/s].
    pub speed: f64,
    /// Displacement amplitudes (X, Y, Z) [m].
    pub amplitude: [f64; 3],
    /// Period [s].
    pub period: f64,
}

impl ShipMotion {
    /// The paper's experiment: X 2.5 ft, Y 10 ft (vertical four times horizontal), in phase, 8 s.
    pub fn paper(speed: f64) -> ShipMotion {
        ShipMotion {
            speed,
            amplitude: [0.762, 3.048, 0.0],
            period: 8.0,
        }
    }

    /// Tow-point velocity at time t [m/s].
    pub fn velocity(&self, t: f64) -> [f64; 3] {
        let om = 2.0 * std::f64::consts::PI / self.period;
        let x = t / self.period;
        let ramp = 1.0 - libm::exp(-(x * x));
        let f = om * libm::cos(om * t) * ramp;
        [
            self.speed + self.amplitude[0] * f,
            self.amplitude[1] * f,
            self.amplitude[2] * f,
        ]
    }
}

/// One sample of a time history.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Time [s].
    pub t: f64,
    /// Tow-point position [m].
    pub tow: [f64; 3],
    /// Body position [m].
    pub body: [f64; 3],
    /// Body velocity [m/s].
    pub body_velocity: [f64; 3],
    /// Top tension [N].
    pub tow_tension: f64,
    /// Tension at the body [N].
    pub body_tension: f64,
    /// Top angle φ_L [rad].
    pub tow_phi: f64,
}

/// Why a run failed.
#[derive(Debug)]
pub enum RunError {
    /// Set-up failed.
    Init(InitError),
    /// A step failed.
    Step(StepError),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Init(e) => e.fmt(f),
            RunError::Step(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for RunError {}

/// Runs `motion` for `duration` [s] with communication step `dt` [s], sampling every step;
/// `progress` is called with the fraction done.
pub fn run(
    params: &Params,
    motion: &ShipMotion,
    duration: f64,
    dt: f64,
    mut progress: impl FnMut(f64),
) -> Result<Vec<Sample>, RunError> {
    let mut sim = Simulation::new(params.clone(), motion.velocity(0.0)).map_err(RunError::Init)?;
    let steps = (duration / dt).round() as usize;
    let mut out = Vec::with_capacity(steps + 1);
    let sample = |sim: &Simulation| {
        let o = sim.outputs();
        Sample {
            t: o.time,
            tow: o.tow_position,
            body: o.body_position,
            body_velocity: o.body_velocity,
            tow_tension: o.tow_tension,
            body_tension: o.body_tension,
            tow_phi: o.tow_elevation_angle,
        }
    };
    out.push(sample(&sim));
    for k in 0..steps {
        let t0 = k as f64 * dt;
        let t1 = (k + 1) as f64 * dt;
        sim.step(t1 - sim.time(), motion.velocity(t0), motion.velocity(t1))
            .map_err(RunError::Step)?;
        out.push(sample(&sim));
        progress((k + 1) as f64 / steps as f64);
    }
    Ok(out)
}

/// Least-squares fit of x(t) ≈ m + a cos Ωt + b sin Ωt + r·t over the samples; returns (a, b).
pub fn harmonic(ts: &[f64], xs: &[f64], omega: f64) -> (f64, f64) {
    // Normal equations of a 4-parameter linear fit (mean, cos, sin, linear drift).
    let mut ata = nalgebra::Matrix4::<f64>::zeros();
    let mut atb = nalgebra::Vector4::<f64>::zeros();
    let t_mid = 0.5 * (ts[0] + ts[ts.len() - 1]);
    for (&t, &x) in ts.iter().zip(xs) {
        let (s, c) = libm::sincos(omega * t);
        let row = nalgebra::Vector4::new(1.0, c, s, t - t_mid);
        ata += row * row.transpose();
        atb += row * x;
    }
    match ata.lu().solve(&atb) {
        Some(c) => (c[1], c[2]),
        None => (f64::NAN, f64::NAN),
    }
}

/// Resultant amplitude of a 3-D harmonic motion a·cos Ωt + b·sin Ωt: the largest distance
/// from the mean (the semi-major axis of the ellipse traced).
pub fn resultant_amplitude(a: [f64; 3], b: [f64; 3]) -> f64 {
    let aa: f64 = a.iter().map(|x| x * x).sum();
    let bb: f64 = b.iter().map(|x| x * x).sum();
    let ab: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
    let mean = 0.5 * (aa + bb);
    let dev = (0.25 * (aa - bb) * (aa - bb) + ab * ab).sqrt();
    (mean + dev).sqrt()
}

/// Resultant amplitudes of ship (tow point) and body over the samples with t ≥ `from`
/// (harmonic fit at the forcing frequency; the steady drift C·t is removed by the fit's
/// linear term) and their ratio, the transfer function.
pub fn transfer_function(samples: &[Sample], omega: f64, from: f64) -> (f64, f64, f64) {
    let sel: Vec<&Sample> = samples.iter().filter(|s| s.t >= from).collect();
    let ts: Vec<f64> = sel.iter().map(|s| s.t).collect();
    let fit = |get: &dyn Fn(&Sample) -> [f64; 3]| {
        let mut a = [0.0; 3];
        let mut b = [0.0; 3];
        for k in 0..3 {
            let xs: Vec<f64> = sel.iter().map(|s| get(s)[k]).collect();
            let (ak, bk) = harmonic(&ts, &xs, omega);
            a[k] = ak;
            b[k] = bk;
        }
        resultant_amplitude(a, b)
    };
    let ship = fit(&|s: &Sample| s.tow);
    let body = fit(&|s: &Sample| s.body);
    (ship, body, body / ship)
}
