//! The tow point: its velocity is the input (`docs/NUMERICS.md` §6.2). A winch (the top end's
//! arc length changing in time) would add its pay-out speed to the tangential row here.

use crate::model::scheme::NodeEval;
use crate::model::solver::Dual;

/// The prescribed velocity as rows u^{n+1}(U, V, W, φ, θ) − u_s = 0 (X, Y, Z).
pub fn rows<const K: usize>(e: &NodeEval<K>, tow_velocity: [f64; 3]) -> [Dual<K>; 3] {
    [
        e.vel[0] - tow_velocity[0],
        e.vel[1] - tow_velocity[1],
        e.vel[2] - tow_velocity[2],
    ]
}
