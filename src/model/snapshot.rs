//! Snapshots of the dynamic state and their byte form.
//!
//! The byte form is versioned and holds no pointers: magic `TOWSYS`, a format version, the
//! parameters, the state, and an FNV-1a 64 checksum of everything before it. Any truncated,
//! bit-flipped, foreign or wrong-version blob is refused with a [`SnapshotError`].

use std::fmt;

use super::anderson::{AndersonMemory, DEPTH};
use super::params::{BodyParams, CableParams, Params, Scheme, SolverParams, WaterParams};
use super::state::{Lagged, Phase, State, LAGGED_CAPACITY, LAGGED_FIELDS};

const MAGIC: &[u8; 6] = b"TOWSYS";
/// Version of the byte form written by [`Snapshot::to_bytes`].
/// (2: the tension iteration's memory, [`State::anderson`], is part of the state; 3: so are
/// the previous time levels, [`State::lagged`]; 4: the previous level's tension,
/// [`State::prev_tension`]; 5: up to [`LAGGED_CAPACITY`] previous levels with their phases in
/// the communication step, and the current level's, [`State::phase`].)
pub const FORMAT_VERSION: u32 = 5;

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

fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

struct Writer(Vec<u8>);

impl Writer {
    fn f(&mut self, x: f64) {
        self.0.extend_from_slice(&x.to_bits().to_le_bytes());
    }
    fn u(&mut self, x: u64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn fs(&mut self, xs: &[f64]) {
        for &x in xs {
            self.f(x);
        }
    }
}

struct Reader<'a> {
    b: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], SnapshotError> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.b.len())
            .ok_or_else(|| SnapshotError("truncated".into()))?;
        let s = &self.b[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn u(&mut self) -> Result<u64, SnapshotError> {
        let mut a = [0u8; 8];
        a.copy_from_slice(self.take(8)?);
        Ok(u64::from_le_bytes(a))
    }
    fn f(&mut self) -> Result<f64, SnapshotError> {
        Ok(f64::from_bits(self.u()?))
    }
    fn fs(&mut self, n: usize) -> Result<Vec<f64>, SnapshotError> {
        (0..n).map(|_| self.f()).collect()
    }
}

impl Snapshot {
    /// The versioned byte form.
    pub fn to_bytes(&self) -> Vec<u8> {
        let levels = self.state.lagged.count as usize;
        let mut w = Writer(Vec::with_capacity(
            64 + self.state.nodes() * (10 + 2 * DEPTH + levels * LAGGED_FIELDS) * 8
                + 24 * levels
                + 512,
        ));
        w.0.extend_from_slice(MAGIC);
        w.0.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        let p = &self.params;
        let c = &p.cable;
        w.u(c.segments as u64);
        w.fs(&[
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
        w.fs(&[
            b.mass,
            b.added_mass,
            b.weight_in_water,
            b.reference_area,
            b.drag_coefficient,
            b.lift_coefficient,
        ]);
        w.f(p.water.density);
        w.fs(&p.water.current);
        let s = &p.solver;
        w.u(s.scheme.code() as u64);
        w.fs(&[s.max_substep, s.courant_number, s.min_tension, s.tolerance]);
        let st = &self.state;
        w.u(st.nodes() as u64);
        w.f(st.time);
        for a in [&st.u, &st.v, &st.w, &st.phi, &st.theta, &st.tension] {
            w.fs(a);
        }
        for v in &st.prev_velocity {
            w.fs(v);
        }
        w.fs(&st.prev_tension);
        w.f(st.prev_dt);
        w.fs(&st.tow_position);
        w.fs(&st.tow_velocity);
        w.u(st.last_substeps as u64);
        w.u(st.last_corrector_passes as u64);
        w.f(st.min_tension);
        let a = &st.anderson;
        w.u(a.len as u64);
        w.u(a.head as u64);
        for row in &a.gram {
            w.fs(row);
        }
        w.fs(&a.df);
        w.fs(&a.dg);
        // The valid previous levels, n−1 first: time, phase, then the fields.
        let lag = &st.lagged;
        w.u(lag.count as u64);
        for back in 1..=lag.count as usize {
            w.f(lag.time(back));
            let ph = lag.phase(back);
            w.u(ph.k as u64);
            w.u(ph.n as u64);
            for f in 0..LAGGED_FIELDS {
                w.fs(lag.field(back, f));
            }
        }
        w.u(st.phase.k as u64);
        w.u(st.phase.n as u64);
        let sum = fnv1a(&w.0);
        w.u(sum);
        w.0
    }

    /// Parses and checks a byte form written by [`Snapshot::to_bytes`].
    pub fn from_bytes(bytes: &[u8]) -> Result<Snapshot, SnapshotError> {
        if bytes.len() < MAGIC.len() + 4 + 8 || &bytes[..MAGIC.len()] != MAGIC {
            return Err(SnapshotError("not a TowedSystem state (bad magic)".into()));
        }
        let mut v = [0u8; 4];
        v.copy_from_slice(&bytes[6..10]);
        let version = u32::from_le_bytes(v);
        if version != FORMAT_VERSION {
            return Err(SnapshotError(format!(
                "format version {version}, this build reads version {FORMAT_VERSION}"
            )));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 8);
        let mut t = [0u8; 8];
        t.copy_from_slice(tail);
        if fnv1a(body) != u64::from_le_bytes(t) {
            return Err(SnapshotError(
                "checksum mismatch (corrupted or truncated)".into(),
            ));
        }
        let mut r = Reader { b: body, pos: 10 };
        let segments = r.u()? as usize;
        let cf = r.fs(8)?;
        let bf = r.fs(6)?;
        let density = r.f()?;
        let current = [r.f()?, r.f()?, r.f()?];
        let scheme_code = r.u()?;
        let scheme = i32::try_from(scheme_code)
            .ok()
            .and_then(Scheme::from_code)
            .ok_or_else(|| SnapshotError(format!("unknown scheme code {scheme_code}")))?;
        let sf = r.fs(4)?;
        let params = Params {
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
        };
        params
            .validate()
            .map_err(|e| SnapshotError(e.to_string()))?;
        let nodes = r.u()? as usize;
        if nodes != segments + 1 {
            return Err(SnapshotError(format!(
                "{nodes} nodes for {segments} segments"
            )));
        }
        let need = nodes
            .checked_mul(10 * 8)
            .ok_or_else(|| SnapshotError("size overflow".into()))?;
        if body.len().saturating_sub(r.pos) < need {
            return Err(SnapshotError("truncated".into()));
        }
        let time = r.f()?;
        let mut arrays = Vec::with_capacity(6);
        for _ in 0..6 {
            arrays.push(r.fs(nodes)?);
        }
        let mut prev_velocity = Vec::with_capacity(nodes);
        for _ in 0..nodes {
            prev_velocity.push([r.f()?, r.f()?, r.f()?]);
        }
        let prev_tension = r.fs(nodes)?;
        let prev_dt = r.f()?;
        let tow_position = [r.f()?, r.f()?, r.f()?];
        let tow_velocity = [r.f()?, r.f()?, r.f()?];
        let last_substeps =
            u32::try_from(r.u()?).map_err(|_| SnapshotError("substep count".into()))?;
        let last_corrector_passes =
            u32::try_from(r.u()?).map_err(|_| SnapshotError("pass count".into()))?;
        let min_tension = r.f()?;
        let len = r.u()?;
        let head = r.u()?;
        if len > DEPTH as u64 || head >= DEPTH as u64 {
            return Err(SnapshotError(format!(
                "iteration memory of {len} slots at slot {head} (at most {DEPTH})"
            )));
        }
        let mut gram = [[0.0; DEPTH]; DEPTH];
        for row in gram.iter_mut() {
            for x in row.iter_mut() {
                *x = r.f()?;
            }
        }
        let mem_need = nodes
            .checked_mul(2 * DEPTH * 8)
            .ok_or_else(|| SnapshotError("size overflow".into()))?;
        if body.len().saturating_sub(r.pos) < mem_need {
            return Err(SnapshotError("truncated".into()));
        }
        let anderson = AndersonMemory {
            df: r.fs(DEPTH * nodes)?,
            dg: r.fs(DEPTH * nodes)?,
            gram,
            len: len as usize,
            head: head as usize,
        };
        let count = r.u()?;
        if count > LAGGED_CAPACITY as u64 {
            return Err(SnapshotError(format!(
                "{count} previous time levels (at most {LAGGED_CAPACITY})"
            )));
        }
        let lag_need = nodes
            .checked_mul(count as usize * LAGGED_FIELDS * 8)
            .ok_or_else(|| SnapshotError("size overflow".into()))?;
        if body.len().saturating_sub(r.pos) < lag_need {
            return Err(SnapshotError("truncated".into()));
        }
        let phase = |r: &mut Reader| -> Result<Phase, SnapshotError> {
            let (k, n) = (r.u()?, r.u()?);
            if k > n || n > u32::MAX as u64 {
                return Err(SnapshotError(format!("phase {k} of {n} substeps")));
            }
            Ok(Phase {
                k: k as u32,
                n: n as u32,
            })
        };
        let mut lagged = Lagged::new(nodes);
        lagged.count = count as u32;
        for back in 1..=count as usize {
            let (t, ph) = (r.f()?, phase(&mut r)?);
            lagged.set_meta(back, t, ph);
            for f in 0..LAGGED_FIELDS {
                for (x, v) in lagged.field_mut(back, f).iter_mut().zip(r.fs(nodes)?) {
                    *x = v;
                }
            }
        }
        let current_phase = phase(&mut r)?;
        if r.pos != body.len() {
            return Err(SnapshotError("trailing bytes".into()));
        }
        let mut it = arrays.into_iter();
        let mut next = || it.next().unwrap_or_default();
        let state = State {
            time,
            u: next(),
            v: next(),
            w: next(),
            phi: next(),
            theta: next(),
            tension: next(),
            prev_velocity,
            prev_tension,
            prev_dt,
            tow_position,
            tow_velocity,
            last_substeps,
            last_corrector_passes,
            min_tension,
            anderson,
            lagged,
            phase: current_phase,
        };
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
        let lens = [
            s.u.len(),
            s.v.len(),
            s.w.len(),
            s.phi.len(),
            s.theta.len(),
            s.tension.len(),
            s.prev_velocity.len(),
            s.prev_tension.len(),
        ];
        let a = &s.anderson;
        if lens.iter().any(|&l| l != nodes)
            || a.df.len() != DEPTH * nodes
            || a.dg.len() != a.df.len()
            || a.len > DEPTH
            || a.head >= DEPTH
            || s.lagged.values.len() != LAGGED_CAPACITY * LAGGED_FIELDS * nodes
        {
            return Err(SnapshotError(format!("arrays do not have {nodes} nodes")));
        }
        if s.lagged.head >= LAGGED_CAPACITY {
            return Err(SnapshotError(format!(
                "previous levels start at slot {} of {LAGGED_CAPACITY}",
                s.lagged.head
            )));
        }
        if s.lagged.count > LAGGED_CAPACITY as u32 {
            return Err(SnapshotError(format!(
                "{} previous time levels (at most {LAGGED_CAPACITY})",
                s.lagged.count
            )));
        }
        let finite = [&s.u, &s.v, &s.w, &s.phi, &s.theta, &s.tension]
            .iter()
            .all(|a| a.iter().all(|x| x.is_finite()))
            && s.prev_velocity
                .iter()
                .all(|v| v.iter().all(|x| x.is_finite()))
            && s.prev_tension.iter().all(|x| x.is_finite())
            && s.tow_position
                .iter()
                .chain(s.tow_velocity.iter())
                .all(|x| x.is_finite())
            && s.time.is_finite()
            && s.prev_dt.is_finite()
            && s.prev_dt >= 0.0
            && s.anderson
                .df
                .iter()
                .chain(&s.anderson.dg)
                .chain(s.anderson.gram.iter().flatten())
                .all(|x| x.is_finite())
            && (1..=s.lagged.count as usize).all(|b| {
                s.lagged.time(b).is_finite()
                    && (0..LAGGED_FIELDS)
                        .all(|f| s.lagged.field(b, f).iter().all(|x| x.is_finite()))
            });
        if !finite {
            return Err(SnapshotError("non-finite values".into()));
        }
        let lag = &s.lagged;
        let mut later = s.time;
        for back in 1..=lag.count as usize {
            let t = lag.time(back);
            if !(t < later) {
                return Err(SnapshotError("previous time levels out of order".into()));
            }
            later = t;
        }
        if (1..=lag.count as usize)
            .map(|b| lag.phase(b))
            .chain([s.phase])
            .any(|p| p.k > p.n)
        {
            return Err(SnapshotError(
                "a time level's phase is past its step's substeps".into(),
            ));
        }
        if s.tension.iter().any(|&t| !(t > 0.0)) {
            return Err(SnapshotError("non-positive tension".into()));
        }
        Ok(())
    }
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
                [10.0, (3.0 * t).sin(), 0.0],
                [10.0, (3.0 * (t + 0.1)).sin(), 0.0],
            )
            .unwrap();
        }
        sim.snapshot()
    }

    /// The tension iteration's memory travels with the state: a snapshot taken mid-run
    /// round-trips through bytes with it, and one whose memory is inconsistent is refused.
    #[test]
    fn iteration_memory_round_trips_and_inconsistent_memory_is_refused() {
        let snap = heaved(12, 5);
        assert!(
            snap.state.anderson.len > 0,
            "a dynamic run fills the memory"
        );
        assert!(
            snap.state.lagged.count as usize >= crate::model::state::LAGGED_LEVELS,
            "and keeps the previous levels"
        );
        assert!(
            snap.state.phase.n > 0 && snap.state.lagged.phase(1).n > 0,
            "with their phases"
        );
        let back = Snapshot::from_bytes(&snap.to_bytes()).unwrap();
        assert_eq!(back, snap);
        for bad in [
            |s: &mut State| s.anderson.len = DEPTH + 1,
            |s: &mut State| s.anderson.head = DEPTH,
            |s: &mut State| s.anderson.df.pop().map(|_| ()).unwrap_or(()),
            |s: &mut State| s.anderson.dg[3] = f64::NAN,
            |s: &mut State| s.anderson.gram[0][1] = f64::INFINITY,
            |s: &mut State| s.lagged.count = LAGGED_CAPACITY as u32 + 1,
            |s: &mut State| s.lagged.field_mut(1, 0)[7] = f64::NAN,
            |s: &mut State| s.lagged.values.truncate(5),
            |s: &mut State| {
                let (t, ph) = (s.lagged.time(1), s.lagged.phase(2));
                s.lagged.set_meta(2, t, ph)
            },
            |s: &mut State| {
                let ph = s.lagged.phase(1);
                s.lagged.set_meta(1, s.time, ph)
            },
            |s: &mut State| s.phase = Phase { k: 3, n: 2 },
            |s: &mut State| {
                let t = s.lagged.time(1);
                s.lagged.set_meta(1, t, Phase { k: 2, n: 1 })
            },
        ] {
            let mut wrong = snap.clone();
            bad(&mut wrong.state);
            assert!(wrong.check().is_err());
            // the byte form of an inconsistent memory is refused as well
            if wrong.state.anderson.df.len() == DEPTH * wrong.state.nodes()
                && wrong.state.lagged.nodes() == wrong.state.nodes()
            {
                assert!(Snapshot::from_bytes(&wrong.to_bytes()).is_err());
            }
        }
        // A slot index out of the ring has no byte form (the bytes hold the levels in order).
        let mut wrong = snap.clone();
        wrong.state.lagged.head = LAGGED_CAPACITY;
        assert!(wrong.check().is_err());
    }

    /// The ring of previous levels compares and round-trips by its valid levels, whichever
    /// slots hold them: a restored snapshot fills the slots from the first.
    #[test]
    fn previous_levels_round_trip_wherever_their_slots_are() {
        let snap = heaved(6, 40);
        assert!(snap.state.lagged.head != 0, "the ring has turned");
        let back = Snapshot::from_bytes(&snap.to_bytes()).unwrap();
        assert_eq!(back.state.lagged.head, 0);
        assert_eq!(back, snap);
        let mut other = back.clone();
        other.state.lagged.field_mut(2, 5)[3] += 1e-9;
        assert_ne!(other, snap);
    }
}
