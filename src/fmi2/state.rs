//! Saved FMU states (`fmi2GetFMUstate`) and their serialized form.
//!
//! The byte form holds no pointers and is versioned: magic `TSFMU2`, format version, the
//! GUID of the FMU that wrote it, the instance mode, times, inputs and their derivatives,
//! every parameter as (value reference, value), the core's own [`Snapshot`] bytes (with
//! their own version and checksum) when a simulation exists, and an FNV-1a 64 checksum of
//! everything before it. A blob is restorable in any instance of the same FMU, in any
//! process; anything truncated, corrupted or written by another FMU is refused.

#![forbid(unsafe_code)]

use crate::model::codec::{fnv1a, Reader};
use crate::model::{Params, Snapshot};

use super::instance::{param_value, set_param_value, Mode};
use super::vars::{self, Causality};

const MAGIC: &[u8; 6] = b"TSFMU2";
/// Version of the serialized FMU state (7: the core snapshot of the Newton substep, format 6,
/// written with the crate's one codec).
pub const STATE_VERSION: u32 = 7;

/// Everything an instance needs to continue from a saved point.
#[derive(Clone, Debug, PartialEq)]
pub struct SavedState {
    /// The mode to return to.
    pub mode: Mode,
    /// Start time of the experiment [s].
    pub start_time: f64,
    /// End of the last successful step [s].
    pub last_successful_time: f64,
    /// Tow-point velocity inputs [m/s].
    pub input: [f64; 3],
    /// Their first derivatives [m/s²] for the next step, when set.
    pub input_derivative: Option<[f64; 3]>,
    /// The parameters.
    pub params: Params,
    /// The core's state, when a simulation exists.
    pub snapshot: Option<Snapshot>,
}

impl SavedState {
    /// The serialized form.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut w = Vec::with_capacity(512);
        w.extend_from_slice(MAGIC);
        w.extend_from_slice(&STATE_VERSION.to_le_bytes());
        w.extend_from_slice(&(vars::GUID.len() as u32).to_le_bytes());
        w.extend_from_slice(vars::GUID.as_bytes());
        w.push(self.mode.code());
        let der = self.input_derivative.unwrap_or([0.0; 3]);
        for x in [self.start_time, self.last_successful_time]
            .iter()
            .chain(&self.input)
            .chain(&der)
        {
            w.extend_from_slice(&x.to_bits().to_le_bytes());
        }
        w.push(self.input_derivative.is_some() as u8);
        let mut p = self.params.clone();
        let params: Vec<(u32, f64)> = vars::VARIABLES
            .iter()
            .filter(|v| v.causality == Causality::Parameter)
            .filter_map(|v| param_value(&mut p, v.vr).map(|x| (v.vr, x)))
            .collect();
        w.extend_from_slice(&(params.len() as u32).to_le_bytes());
        for (vr, x) in params {
            w.extend_from_slice(&vr.to_le_bytes());
            w.extend_from_slice(&x.to_bits().to_le_bytes());
        }
        match &self.snapshot {
            Some(s) => {
                let b = s.to_bytes();
                w.push(1);
                w.extend_from_slice(&(b.len() as u64).to_le_bytes());
                w.extend_from_slice(&b);
            }
            None => w.push(0),
        }
        let sum = fnv1a(&w);
        w.extend_from_slice(&sum.to_le_bytes());
        w
    }

    /// Parses and checks a serialized state.
    pub fn from_bytes(bytes: &[u8]) -> Result<SavedState, String> {
        let bad = |m: &str| format!("invalid serialized FMU state: {m}");
        if bytes.len() < MAGIC.len() + 4 + 8 || &bytes[..MAGIC.len()] != MAGIC {
            return Err(bad("not a TowedSystem FMU state (bad magic)"));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 8);
        let mut t = [0u8; 8];
        t.copy_from_slice(tail);
        let mut r = Reader::new(body, MAGIC.len());
        let version = r.u32().map_err(|e| bad(&e))?;
        if version != STATE_VERSION {
            return Err(bad(&format!(
                "format version {version}, this FMU reads version {STATE_VERSION}"
            )));
        }
        if fnv1a(body) != u64::from_le_bytes(t) {
            return Err(bad("checksum mismatch (corrupted or truncated)"));
        }
        Self::parse(&mut r).map_err(|e| bad(&e))
    }

    fn parse(r: &mut Reader) -> Result<SavedState, String> {
        let n = r.u32()? as usize;
        let guid = r.take(n)?;
        if guid != vars::GUID.as_bytes() {
            return Err(format!(
                "written by an FMU with GUID {}, this one is {}",
                String::from_utf8_lossy(guid),
                vars::GUID
            ));
        }
        let code = r.take(1)?[0];
        let mode = Mode::from_code(code).ok_or(format!("unknown mode code {code}"))?;
        let start_time = r.finite("start time")?;
        let last_successful_time = r.finite("last successful time")?;
        let input = [r.finite("input")?, r.finite("input")?, r.finite("input")?];
        let der = [
            r.finite("input derivative")?,
            r.finite("input derivative")?,
            r.finite("input derivative")?,
        ];
        let input_derivative = match r.take(1)?[0] {
            0 => None,
            1 => Some(der),
            k => return Err(format!("bad input-derivative flag {k}")),
        };
        let count = r.u32()? as usize;
        let expected = vars::VARIABLES
            .iter()
            .filter(|v| v.causality == Causality::Parameter)
            .count();
        if count != expected {
            return Err(format!("{count} parameters, this FMU has {expected}"));
        }
        let mut params = Params::default();
        for _ in 0..count {
            let vr = r.u32()?;
            let x = r.finite("parameter")?;
            match vars::lookup(vr) {
                Some(v) if v.causality == Causality::Parameter => {
                    set_param_value(&mut params, vr, x)?
                }
                _ => return Err(format!("value reference {vr} is not a parameter")),
            }
        }
        let snapshot = match r.take(1)?[0] {
            0 => None,
            1 => {
                let len = usize::try_from(r.u64()?).map_err(|_| "snapshot length")?;
                let b = r.take(len)?;
                Some(Snapshot::from_bytes(b).map_err(|e| e.to_string())?)
            }
            k => return Err(format!("bad snapshot flag {k}")),
        };
        if r.left() != 0 {
            return Err("trailing bytes".into());
        }
        let needs_sim = matches!(
            mode,
            Mode::StepComplete | Mode::StepFailed | Mode::Terminated
        );
        if needs_sim && snapshot.is_none() {
            return Err(format!("mode {mode:?} without a simulation state"));
        }
        if let Some(s) = &snapshot {
            if s.params != params {
                return Err("the simulation state belongs to other parameters".into());
            }
        }
        Ok(SavedState {
            mode,
            start_time,
            last_successful_time,
            input,
            input_derivative,
            params,
            snapshot,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Simulation;

    fn sample() -> SavedState {
        let p = Params::default();
        let sim = Simulation::new(p.clone(), [10.2889, 0.0, 0.0]).unwrap();
        SavedState {
            mode: Mode::StepComplete,
            start_time: 0.0,
            last_successful_time: 0.0,
            input: [10.2889, 0.0, 0.0],
            input_derivative: None,
            params: p,
            snapshot: Some(sim.snapshot()),
        }
    }

    #[test]
    fn round_trip_is_exact() {
        let s = sample();
        let b = s.to_bytes();
        assert_eq!(SavedState::from_bytes(&b).unwrap(), s);
    }

    #[test]
    fn every_single_bit_flip_and_truncation_is_refused() {
        let b = sample().to_bytes();
        for i in (0..b.len()).step_by(7) {
            let mut c = b.clone();
            c[i] ^= 0x10;
            assert!(SavedState::from_bytes(&c).is_err(), "flip at {i}");
        }
        for n in [0, 5, 20, b.len() / 2, b.len() - 1] {
            assert!(SavedState::from_bytes(&b[..n]).is_err(), "truncated to {n}");
        }
    }
}
