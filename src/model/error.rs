//! Typed errors of the dynamics core.

use std::fmt;

use super::params::ParamError;

/// Why a step (or the steady-state solve) failed. The state is left exactly as it was.
#[derive(Clone, Debug, PartialEq)]
pub enum FailureKind {
    /// The tension fell below `solver.minTension` (or the Newton solve was driving it there
    /// at the finest substeps): the characteristics vanish (slack cable).
    Slack {
        /// The offending tension [N] (the lowest the solve reached).
        tension: f64,
        /// The configured minimum [N].
        min_tension: f64,
        /// The tow point's acceleration over the substep [m/s²]: the input that made the line
        /// go slack (a line cannot follow a tow point that falls faster than the body sinks).
        tow_acceleration: [f64; 3],
    },
    /// The line is going slack: the Newton solve lost convergence while the tension fell
    /// toward zero (where the characteristic wave speed vanishes).
    SlackOnset {
        /// The tension the solve had reached [N].
        tension: f64,
        /// The tension at the start of the substep [N].
        from: f64,
        /// The tow point's acceleration over the substep [m/s²].
        tow_acceleration: [f64; 3],
    },
    /// A boundary Newton solve did not converge.
    NewtonDiverged {
        /// Which boundary: `"tow point"` or `"body"`.
        boundary: &'static str,
        /// Final residual norm (scaled).
        residual: f64,
    },
    /// The Newton solve of a substep's new level did not converge.
    CorrectorDiverged {
        /// The last scaled correction in units of its tolerance √`solver.tolerance`.
        change: f64,
    },
    /// A quantity became NaN or infinite.
    NonFinite {
        /// What was not finite (e.g. `"phi"`, `"tension"`, `"tow-point velocity"`).
        quantity: &'static str,
    },
    /// The out-of-plane angle θ came too close to ±90°, where φ is undefined.
    ThetaSingular {
        /// The angle θ [rad].
        theta: f64,
    },
    /// The Courant condition could not be met inside the step even after refining the substeps.
    Courant {
        /// The Courant number reached.
        courant: f64,
    },
    /// A step input was unusable (non-positive or non-finite step size, non-finite velocity, ...).
    InvalidInput {
        /// What was wrong.
        reason: String,
    },
}

impl FailureKind {
    /// Whether a shorter substep can cure it (Courant violation, an iteration that did not converge).
    pub fn is_retryable(&self) -> bool {
        matches!(
            self,
            FailureKind::Courant { .. }
                | FailureKind::NewtonDiverged { .. }
                | FailureKind::CorrectorDiverged { .. }
                | FailureKind::SlackOnset { .. }
        )
    }
}

/// A failed step: what went wrong, where (mesh node, if any) and when (simulated time).
#[derive(Clone, Debug, PartialEq)]
pub struct StepError {
    /// What went wrong.
    pub kind: FailureKind,
    /// The mesh node (0 = body, N = tow point), when the failure has a place.
    pub node: Option<usize>,
    /// The simulated time [s] of the substep that failed.
    pub time: f64,
}

impl fmt::Display for StepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.kind {
            FailureKind::Slack {
                tension,
                min_tension,
                tow_acceleration: a,
            } => {
                if tension < min_tension {
                    write!(
                        f,
                        "slack cable: the tension falls to {tension:.6} N, below solver.minTension = \
                         {min_tension} N"
                    )?;
                } else {
                    write!(
                        f,
                        "slack cable: the tension falls to {tension:.6} N and the line cannot stay \
                         taut (the Newton solve loses convergence as the tension falls toward zero; \
                         solver.minTension = {min_tension} N)"
                    )?;
                }
                write!(
                    f,
                    "; the tow point's acceleration over the substep was ({:.3}, {:.3}, {:.3}) m/s², \
                     more than the line can follow (ramp the input more gently)",
                    a[0], a[1], a[2]
                )?
            }
            FailureKind::SlackOnset {
                tension,
                from,
                tow_acceleration: a,
            } => write!(
                f,
                "slack cable: the tension fell from {from:.1} N toward zero ({tension:.1} N when the \
                 Newton solve lost convergence); the tow point's acceleration over the substep was \
                 ({:.3}, {:.3}, {:.3}) m/s²",
                a[0], a[1], a[2]
            )?,
            FailureKind::NewtonDiverged { boundary, residual } => {
                write!(f, "the {boundary} Newton solve did not converge (residual {residual:.3e})")?
            }
            FailureKind::CorrectorDiverged { change } => {
                write!(f, "the Newton solve of the substep did not converge (last correction {change:.3e} times its tolerance, from solver.tolerance)")?
            }
            FailureKind::NonFinite { quantity } => write!(f, "{quantity} became non-finite")?,
            FailureKind::ThetaSingular { theta } => write!(
                f,
                "out-of-plane angle theta = {:.3} deg is too close to +-90 deg (limit {:.1} deg)",
                theta.to_degrees(),
                super::THETA_LIMIT.to_degrees()
            )?,
            FailureKind::Courant { courant } => {
                write!(f, "Courant number {courant:.3} > 1 could not be avoided by refining the substep")?
            }
            FailureKind::InvalidInput { reason } => write!(f, "invalid step input: {reason}")?,
        }
        if let Some(n) = self.node {
            write!(f, " at node {n}")?;
        }
        write!(f, " at t = {:.6} s", self.time)
    }
}

impl std::error::Error for StepError {}

/// Why a simulation could not be set up.
#[derive(Clone, Debug, PartialEq)]
pub enum InitError {
    /// A parameter is out of range.
    Param(ParamError),
    /// The steady towing equilibrium does not exist or could not be computed.
    Steady(StepError),
}

impl fmt::Display for InitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InitError::Param(e) => e.fmt(f),
            InitError::Steady(e) => write!(f, "no steady towing state: {e}"),
        }
    }
}

impl std::error::Error for InitError {}

impl From<ParamError> for InitError {
    fn from(e: ParamError) -> Self {
        InitError::Param(e)
    }
}
