//! Numerics with no physics: dual numbers for exact local Jacobians, small dense solves, and
//! the staircase solve of the reduced system (each tested alone).

#![forbid(unsafe_code)]

pub mod dense;
pub mod dual;
pub mod stair;

pub use dual::Dual;
pub use stair::{StairError, Staircase};
