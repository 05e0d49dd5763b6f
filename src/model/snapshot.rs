//! Snapshots of the dynamic state and their byte form.
//!
//! The byte form is versioned and holds no pointers: magic `TOWSYS`, a format version, the
//! parameters, the state, and an FNV-1a 64 checksum of everything before it (the crate's one
//! codec, [`codec`](super::codec)). Any truncated, bit-flipped, foreign or wrong-version blob
//! is refused with a [`SnapshotError`].

use std::fmt;

use super::codec::{unseal, Reader, Writer};
use super::params::{BodyParams, CableParams, Params, Scheme, SolverParams, WaterParams};
use super::state::State;

const MAGIC: &[u8; 6] = b"TOWSYS";
/// Version of the byte form written by [`Snapshot::to_bytes`] (7: the Newton substep's state,
/// `docs/NUMERICS.md` §7: τ of the last two substeps, level n−1 and the level's response to
/// the last kink of the input; no iteration memory).
pub const FORMAT_VERSION: u32 = 7;

/// Parameters and dynamic state: everything a run needs to continue bit for bit.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// The parameters the state belongs to.
    pub params: Params,
    /// The dynamic state.
    pub state: State,
}

/// Why a snapshot was refused.
#[derive(Clone, Debug, PartialEq)]
pub struct SnapshotError(pub String);

impl fmt::Display for SnapshotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "invalid state snapshot: {}", self.0)
    }
}

impl std::error::Error for SnapshotError {}

impl From<String> for SnapshotError {
    fn from(s: String) -> Self {
        SnapshotError(s)
    }
}

/// Per-node scalar arrays of the state in the byte form ([`State::arrays`]).
const ARRAYS: usize = 22;

impl Snapshot {
    /// The versioned byte form.
    pub fn to_bytes(&self) -> Vec<u8> {
        let st = &self.state;
        let mut w = Writer::with_capacity(512 + st.nodes() * (ARRAYS + 3) * 8);
        w.bytes(MAGIC);
        w.u32(FORMAT_VERSION);
        let p = &self.params;
        let c = &p.cable;
        w.u64(c.segments as u64);
        w.f64s(&[
            c.length,
            c.mass_per_length,
            c.weight_per_length,
            c.normal_drag_width,
            c.normal_drag_coefficient,
            c.normal_lift_coefficient,
            c.tangential_drag_perimeter,
            c.tangential_drag_coefficient,
        ]);
        let b = &p.body;
        w.f64s(&[
            b.mass,
            b.added_mass,
            b.weight_in_water,
            b.reference_area,
            b.drag_coefficient,
            b.lift_coefficient,
        ]);
        w.f64(p.water.density);
        w.f64s(&p.water.current);
        let s = &p.solver;
        w.u64(s.scheme.code() as u64);
        w.f64s(&[s.max_substep, s.courant_number, s.min_tension, s.tolerance]);
        w.u64(st.nodes() as u64);
        w.f64(st.time);
        for a in st.arrays() {
            w.f64s(a);
        }
        for v in &st.prev_velocity {
            w.f64s(v);
        }
        w.f64(st.prev_dt);
        w.f64s(&st.tow_position);
        w.f64s(&st.tow_velocity);
        w.f64s(&st.prev_tow_velocity);
        w.f64s(&st.kink_input);
        w.u64(st.kink_last as u64);
        w.f64s(&st.kink_after_input);
        w.f64s(&[st.kink_dt, st.kink_after_dt]);
        w.u64(st.last_substeps as u64);
        w.u64(st.last_newton_iterations as u64);
        w.f64(st.min_tension);
        w.seal()
    }

    /// Parses and checks a byte form written by [`Snapshot::to_bytes`].
    pub fn from_bytes(bytes: &[u8]) -> Result<Snapshot, SnapshotError> {
        if bytes.len() < MAGIC.len() + 4 + 8 || &bytes[..MAGIC.len()] != MAGIC {
            return Err(SnapshotError("not a TowedSystem state (bad magic)".into()));
        }
        let mut r = Reader::new(bytes, MAGIC.len());
        let version = r.u32()?;
        if version != FORMAT_VERSION {
            return Err(SnapshotError(format!(
                "format version {version}, this build reads version {FORMAT_VERSION} only \
                 (a state saved by another build of TowedSystem cannot be restored: rerun \
                 from the start with this build)"
            )));
        }
        let body = unseal(bytes)?;
        let mut r = Reader::new(body, MAGIC.len() + 4);
        let params = read_params(&mut r)?;
        params
            .validate()
            .map_err(|e| SnapshotError(e.to_string()))?;
        let segments = params.cable.segments;
        let nodes = r.u64()? as usize;
        if nodes != segments + 1 {
            return Err(SnapshotError(format!(
                "{nodes} nodes for {segments} segments"
            )));
        }
        if nodes
            .checked_mul((ARRAYS + 3) * 8)
            .map_or(true, |b| b > r.left())
        {
            return Err(SnapshotError("truncated".into()));
        }
        let mut state = State::zeros(nodes);
        state.time = r.f64()?;
        for a in state.arrays_mut() {
            *a = r.f64s(nodes)?;
        }
        for v in state.prev_velocity.iter_mut() {
            *v = [r.f64()?, r.f64()?, r.f64()?];
        }
        state.prev_dt = r.f64()?;
        let mut three = || -> Result<[f64; 3], String> { Ok([r.f64()?, r.f64()?, r.f64()?]) };
        state.tow_position = three()?;
        state.tow_velocity = three()?;
        state.prev_tow_velocity = three()?;
        state.kink_input = three()?;
        state.kink_last = match r.u64()? {
            0 => false,
            1 => true,
            k => return Err(SnapshotError(format!("kink flag {k} is neither 0 nor 1"))),
        };
        state.kink_after_input = [r.f64()?, r.f64()?, r.f64()?];
        state.kink_dt = r.f64()?;
        state.kink_after_dt = r.f64()?;
        let count = |x: u64, what: &str| u32::try_from(x).map_err(|_| SnapshotError(what.into()));
        state.last_substeps = count(r.u64()?, "substep count")?;
        state.last_newton_iterations = count(r.u64()?, "iteration count")?;
        state.min_tension = r.f64()?;
        if r.left() != 0 {
            return Err(SnapshotError("trailing bytes".into()));
        }
        let snap = Snapshot { params, state };
        snap.check()?;
        Ok(snap)
    }

    /// Checks that parameters are valid and the state is consistent and finite.
    pub fn check(&self) -> Result<(), SnapshotError> {
        self.params
            .validate()
            .map_err(|e| SnapshotError(e.to_string()))?;
        let s = &self.state;
        let nodes = self.params.cable.segments + 1;
        if s.arrays().iter().any(|a| a.len() != nodes) || s.prev_velocity.len() != nodes {
            return Err(SnapshotError(format!("arrays do not have {nodes} nodes")));
        }
        let finite = s.arrays().iter().all(|a| a.iter().all(|x| x.is_finite()))
            && s.prev_velocity
                .iter()
                .all(|v| v.iter().all(|x| x.is_finite()))
            && s.tow_position
                .iter()
                .chain(&s.tow_velocity)
                .chain(&s.prev_tow_velocity)
                .chain(&s.kink_input)
                .chain(&s.kink_after_input)
                .all(|x| x.is_finite())
            && s.time.is_finite()
            && s.prev_dt.is_finite()
            && s.prev_dt >= 0.0
            && [s.kink_dt, s.kink_after_dt]
                .iter()
                .all(|x| x.is_finite() && *x >= 0.0);
        if !finite {
            return Err(SnapshotError("non-finite values".into()));
        }
        if s.tau.iter().chain(&s.tau_prev).any(|&t| !(t > 0.0)) {
            return Err(SnapshotError("non-positive tension".into()));
        }
        Ok(())
    }
}

/// The parameters in the order [`Snapshot::to_bytes`] writes them.
fn read_params(r: &mut Reader) -> Result<Params, SnapshotError> {
    let segments = r.u64()? as usize;
    let cf = r.f64s(8)?;
    let bf = r.f64s(6)?;
    let density = r.f64()?;
    let current = [r.f64()?, r.f64()?, r.f64()?];
    let scheme_code = r.u64()?;
    let scheme = i32::try_from(scheme_code)
        .ok()
        .and_then(Scheme::from_code)
        .ok_or_else(|| SnapshotError(format!("unknown scheme code {scheme_code}")))?;
    let sf = r.f64s(4)?;
    Ok(Params {
        cable: CableParams {
            length: cf[0],
            segments,
            mass_per_length: cf[1],
            weight_per_length: cf[2],
            normal_drag_width: cf[3],
            normal_drag_coefficient: cf[4],
            normal_lift_coefficient: cf[5],
            tangential_drag_perimeter: cf[6],
            tangential_drag_coefficient: cf[7],
        },
        body: BodyParams {
            mass: bf[0],
            added_mass: bf[1],
            weight_in_water: bf[2],
            reference_area: bf[3],
            drag_coefficient: bf[4],
            lift_coefficient: bf[5],
        },
        water: WaterParams { density, current },
        solver: SolverParams {
            scheme,
            max_substep: sf[0],
            courant_number: sf[1],
            min_tension: sf[2],
            tolerance: sf[3],
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Simulation;

    /// A snapshot after `steps` 0.1-s steps of a heaving tow point on a line of `segments`.
    fn heaved(segments: usize, steps: usize) -> Snapshot {
        let p = Params {
            cable: CableParams {
                segments,
                ..Default::default()
            },
            ..Default::default()
        };
        let mut sim = Simulation::new(p, [10.0, 0.0, 0.0]).unwrap();
        for k in 0..steps {
            let t = k as f64 * 0.1;
            sim.step(
                0.1,
                [10.0, libm::sin(3.0 * t), 0.0],
                [10.0, libm::sin(3.0 * (t + 0.1)), 0.0],
            )
            .unwrap();
        }
        sim.snapshot()
    }

    /// The predictor's history travels with the state: a snapshot taken mid-run round-trips
    /// through bytes with it, and an inconsistent or non-finite one is refused.
    #[test]
    fn the_history_round_trips_and_inconsistent_states_are_refused() {
        let snap = heaved(12, 5);
        let st = &snap.state;
        assert!(st.prev_dt > 0.0 && st.tau != st.tau_prev);
        // (The heave kinks the input at every step: the predictor has learned a response.)
        assert!(st.kink_input != [0.0; 3] && st.kink_dt > 0.0);
        assert!(st.kink[5].iter().any(|&x| x != 0.0));
        let back = Snapshot::from_bytes(&snap.to_bytes()).unwrap();
        assert_eq!(back, snap);
        for bad in [
            |s: &mut State| s.kink[5][3] = f64::NAN,
            |s: &mut State| s.kink_after[0][1] = f64::INFINITY,
            |s: &mut State| s.kink_input[1] = f64::NAN,
            |s: &mut State| s.kink_after_dt = -1.0,
            |s: &mut State| s.prev[3][2] = f64::NAN,
            |s: &mut State| s.tau_prev[0] = -1.0,
            |s: &mut State| s.prev_dt = -0.1,
            |s: &mut State| s.prev_tow_velocity[1] = f64::INFINITY,
            |s: &mut State| {
                s.tau.pop();
            },
        ] {
            let mut wrong = snap.clone();
            bad(&mut wrong.state);
            assert!(wrong.check().is_err());
            if wrong.state.tau.len() == wrong.state.nodes() {
                assert!(Snapshot::from_bytes(&wrong.to_bytes()).is_err());
            }
        }
        // A kink flag other than 0 or 1, re-sealed: refused with the reason.
        let bytes = snap.to_bytes();
        let body = &bytes[..bytes.len() - 8];
        // (After the flag: the response's kink, the two lengths, two counts, the tension.)
        let at = body.len() - 8 * (1 + 3 + 2 + 2 + 1);
        assert_eq!(
            &body[at..at + 8],
            &(snap.state.kink_last as u64).to_le_bytes()
        );
        let mut w = crate::model::codec::Writer::default();
        w.bytes(&body[..at]);
        w.u64(2);
        w.bytes(&body[at + 8..]);
        let e = Snapshot::from_bytes(&w.seal()).unwrap_err();
        assert!(e.to_string().contains("kink flag"), "{e}");
        // A blob of the previous format version is refused with a sentence naming both.
        let mut old = bytes.clone();
        old[6..10].copy_from_slice(&6u32.to_le_bytes());
        let e = Snapshot::from_bytes(&old).unwrap_err().to_string();
        assert!(
            e.contains("format version 6") && e.contains("reads version 7"),
            "{e}"
        );
    }
}
