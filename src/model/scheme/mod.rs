//! The scheme: what the substep's equations are, with no solver in them
//! (`docs/NUMERICS.md` §3–5).
//!
//! - [`old`]: the old level's data the new level's equations read (feet rows, wave speeds,
//!   velocities, frames), prepared once per substep;
//! - [`node`]: at one node, the characteristic relations (with their feet) and the node's
//!   share of the cell equations, with their derivatives written out by hand (tested against
//!   the dual-number evaluation kept in `oracle.rs`, test code only);
//! - [`batch`]: the node equations of all interior nodes at once, a SIMD kernel with
//!   [`node`]'s arithmetic and bits, into a structure of arrays;
//! - [`cell`]: the cell equations K_y (tangential compatibility, chord form) and E_y
//!   (tangential equation of motion) between two nodes, linearised.

#![forbid(unsafe_code)]

pub mod batch;
pub mod cell;
pub mod node;
pub mod old;
#[cfg(test)]
mod oracle;

pub use node::{NodeEval, Unknowns};
pub use old::OldLevel;
