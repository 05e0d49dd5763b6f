//! The physics of the towed system, independent of FMI.
//!
//! - [`params`]: parameters with units, defaults and validation;
//! - [`frame`]: the local frame (e_x, e_y, e_z) of the line;
//! - [`hydro`]: hydrodynamic loading of cable and body;
//! - [`steady`]: the steady towing equilibrium (initial condition);
//! - [`scheme`]: the method of characteristics' equations of a substep (old level, feet,
//!   characteristic relations, cell equations);
//! - [`boundary`]: the towed body and the tow point;
//! - [`solver`]: numerics with no physics (dual numbers, small dense solves, the staircase solve);
//! - [`step`]: the substep, Newton's method on the new level assembled from those;
//! - [`sim`]: [`Simulation`], the facade that owns parameters, state and stepper;
//! - [`simd`]: the SIMD path (AVX2 or baseline) detected once per instance, and its dispatch;
//! - [`snapshot`]: copies of the dynamic state, and their versioned byte form.

#![forbid(unsafe_code)]

pub mod boundary;
pub mod codec;
pub mod error;
pub mod fastmath;
pub mod frame;
pub mod hydro;
pub mod params;
pub mod scheme;
pub mod sim;
pub mod simd;
pub mod snapshot;
pub mod solver;
pub mod state;
pub mod steady;
pub mod step;

pub use error::{FailureKind, InitError, StepError};
pub use params::{BodyParams, CableParams, ParamError, Params, Scheme, SolverParams, WaterParams};
pub use sim::{communication_step, Outputs, Simulation, StepReport, STATIONS};
pub use snapshot::{Snapshot, SnapshotError};
pub use state::State;

/// Largest |θ| accepted [rad] (85°): near ±90° the angle φ is undefined and the
/// characteristic relations become singular (`docs/NUMERICS.md` §1).
pub const THETA_LIMIT: f64 = 85.0 * std::f64::consts::PI / 180.0;

/// Values derived once from the parameters for the hot loop.
#[derive(Clone, Debug)]
pub struct Derived {
    /// Segments N.
    pub n: usize,
    /// Mesh size δh [m].
    pub h: f64,
    /// μ [kg/m]
    pub mu: f64,
    /// 1/μ
    pub inv_mu: f64,
    /// W_t [N/m]
    pub wt: f64,
    /// W_B [N]
    pub wb: f64,
    /// M_B + m_a [kg]
    pub m_body: f64,
    /// Cable loading.
    pub cable: hydro::CableLoad,
    /// Body loading.
    pub body: hydro::BodyLoad,
    /// Current (X, Y, Z) [m/s].
    pub current: [f64; 3],
    /// No current at all (skips the relative-velocity transforms).
    pub still_water: bool,
    /// Scheme.
    pub scheme: Scheme,
    /// T_min [N].
    pub min_tension: f64,
    /// Force scale of the body residual [N].
    pub f_ref: f64,
    /// `solver.tolerance`: the Newton iteration's tolerance (see [`step::Stepper::newton_tolerance`]).
    pub tension_tol: f64,
}

impl Derived {
    /// Derives the hot-loop constants from validated parameters.
    pub fn new(p: &Params) -> Derived {
        Derived {
            n: p.cable.segments,
            h: p.ds(),
            mu: p.cable.mass_per_length,
            inv_mu: 1.0 / p.cable.mass_per_length,
            wt: p.cable.weight_per_length,
            wb: p.body.weight_in_water,
            m_body: p.body_inertia(),
            cable: hydro::CableLoad {
                rn: p.normal_drag_factor(),
                rl: p.normal_lift_factor(),
                rt: p.tangential_drag_factor(),
            },
            body: hydro::BodyLoad {
                kd: p.body_drag_factor(),
                kl: p.body_lift_factor(),
            },
            current: p.water.current,
            still_water: p.water.current == [0.0; 3],
            scheme: p.solver.scheme,
            min_tension: p.solver.min_tension,
            f_ref: p
                .body
                .weight_in_water
                .max(p.body_inertia() * 9.80665)
                .max(1.0),
            tension_tol: p.solver.tolerance,
        }
    }
}
