//! Numerics with no physics: dual numbers for exact local Jacobians, small dense solves, and
//! the banded solve of the reduced system (each tested alone).

#![forbid(unsafe_code)]

pub mod band;
pub mod dense;
pub mod dual;

pub use band::{Band, BandError};
pub use dual::Dual;
