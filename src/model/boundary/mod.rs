//! The two ends of the line (`docs/NUMERICS.md` §6): the towed body at s = 0 and the tow point
//! at s = L. Each gives the rows that, with its characteristic relations, fix the end node's
//! (U, V, W, φ, θ) given its τ; a 6-DOF body (more unknowns, the end velocity v + ω × r) or a
//! winch (a moving top end) would add rows and unknowns here, not in the scheme or the solver.

#![forbid(unsafe_code)]

pub mod body;
pub mod top;
