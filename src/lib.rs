//! # TowedSystem
//!
//! A ship towing a submerged body on a long, flexible, inextensible cable, after Schram &
//! Reyle, "A Three-Dimensional Dynamic Analysis of a Towed System" (1968), solved by the
//! method of characteristics, and packaged as an FMI 2.0 Co-Simulation unit.
//!
//! - [`model`]: the physics in safe Rust (no FMI): parameters, steady state, stepper, snapshots.
//! - [`fmi2`]: the thin FMI 2.0 C-ABI layer over [`model::Simulation`]; all `unsafe` lives there.
//!
//! Frame: X towing direction, Y up, Z lateral (right-handed, earth-fixed); arc length s from
//! the body (s = 0) to the tow point (s = L). SI units throughout.

#![deny(missing_docs)]
// NaN-aware range checks (`!(x > 0.0)` is true for NaN) are deliberate throughout.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops over parallel structure-of-arrays buffers read better than zipped iterators.
#![allow(clippy::needless_range_loop)]

pub mod fmi2;
pub mod model;
pub mod scenario;
