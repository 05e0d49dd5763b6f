//! SIMD with runtime dispatch: a data-parallel kernel runs compiled for AVX2 when the CPU has
//! it, compiled for baseline x86-64 (SSE2) otherwise, from one source.
//!
//! [`Simd::detect`] asks the CPU once, when a [`Stepper`](super::step::Stepper) is built (one
//! per instance); the answer lives in the stepper, never in the state or a snapshot. A kernel
//! is an `#[inline(always)]` function of plain `f64` loops that [`Simd::run`] calls: on the
//! AVX2 path inside a function compiled with the x86-64-v3 feature set (the `pulp` crate's
//! `V3` token: AVX, AVX2, FMA, BMI, …; its `vectorize` holds the `unsafe` of calling such a
//! function after the feature check), so that the compiler vectorises the loop four lanes
//! wide instead of two. The results are the same bits on both paths: a kernel uses only
//! correctly rounded operations (+, −, ×, ÷, √, comparisons, bit operations), the
//! vectoriser keeps each element's operations in their source order, and Rust never fuses
//! a·b + c into an FMA by itself (no `mul_add`: clippy.toml denies it). `tests/simd_paths.rs`
//! compares whole runs on both paths bit for bit; `tests/python/test_portable_binary.py` runs
//! the packaged library on an emulated CPU without AVX2 and compares it with the native run.
//!
//! A kernel written on explicit vectors instead is a [`pulp::WithSimd`] that
//! [`Simd::dispatch`] runs, generic over `pulp`'s [`Simd`](pulp::Simd) trait (safe
//! operations only, none fused).
//!
//! Kernels today: the new level's frames ([`frames`](super::frame::frames), called from
//! `step/output.rs` and, for a 3-D line, the output reconstruction in `sim/chords.rs`); the chords
//! of a line in the towing plane for the outputs (`Lanes::chords` in `sim/chords.rs`, once per
//! output evaluation); the old level's fields
//! ([`OldLevel::prepare_for`](super::scheme::OldLevel::prepare_for), once per substep); the
//! interior nodes' equations, a block of 16 nodes at a time
//! ([`Batch::block`](super::scheme::batch::Batch::block), called from `step/newton.rs`); the
//! same block's local eliminations, shares and cell rows (`reduce_block` in
//! `step/newton.rs`, in the plane by `run`, off it by `dispatch`); the reduced system's
//! partitioned solve, its four chunks in four lanes
//! ([`Staircase::solve_split`](super::solver::Staircase::solve_split)); the Newton update with
//! the checks' bounds (`apply` in `step/update.rs`, every iteration); the predictor
//! (`extrapolate` in `step/mod.rs`, once per substep) and the planar path's sweep
//! (`zeros` there); the output tension's tangential loads
//! (`tangential_loads` in `step/output.rs`, once per substep).

/// Which code a [`Simd`] runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimdPath {
    /// Baseline x86-64 (SSE2, two f64 lanes), or the target's baseline elsewhere.
    Baseline,
    /// x86-64-v3 (AVX2, four f64 lanes).
    Avx2,
}

/// The detected (or forced) SIMD path: a token that proves the CPU has the features of the
/// path it names.
#[derive(Clone, Copy, Debug)]
pub struct Simd(Token);

#[derive(Clone, Copy, Debug)]
enum Token {
    Baseline,
    #[cfg(target_arch = "x86_64")]
    Avx2(pulp::x86::V3),
}

impl Simd {
    /// The best path this CPU runs: AVX2 when it has the x86-64-v3 features, else baseline.
    pub fn detect() -> Simd {
        #[cfg(target_arch = "x86_64")]
        if let Some(v3) = pulp::x86::V3::try_new() {
            return Simd(Token::Avx2(v3));
        }
        Simd(Token::Baseline)
    }

    /// The baseline path on any CPU (for tests and the benchmark).
    pub fn baseline() -> Simd {
        Simd(Token::Baseline)
    }

    /// The path `path` if this CPU runs it.
    pub fn with_path(path: SimdPath) -> Option<Simd> {
        match path {
            SimdPath::Baseline => Some(Simd::baseline()),
            SimdPath::Avx2 => Some(Simd::detect()).filter(|s| s.path() == SimdPath::Avx2),
        }
    }

    /// Every path this CPU runs, the baseline first (the tests compare them bit for bit).
    pub fn available() -> Vec<Simd> {
        [SimdPath::Baseline, SimdPath::Avx2]
            .into_iter()
            .filter_map(Simd::with_path)
            .collect()
    }

    /// The path this token runs.
    pub fn path(self) -> SimdPath {
        match self.0 {
            Token::Baseline => SimdPath::Baseline,
            #[cfg(target_arch = "x86_64")]
            Token::Avx2(_) => SimdPath::Avx2,
        }
    }

    /// Runs `kernel` on this path. The kernel's loops must be inlined into it (a closure that
    /// calls an `#[inline(always)]` function) to be compiled for the path's features.
    #[inline(always)]
    pub fn run<R>(self, kernel: impl FnOnce() -> R) -> R {
        match self.0 {
            Token::Baseline => kernel(),
            #[cfg(target_arch = "x86_64")]
            Token::Avx2(v3) => v3.vectorize(kernel),
        }
    }

    /// Runs `op` on this path with explicit SIMD vectors (`pulp`'s [`Simd`](pulp::Simd)
    /// trait, its safe operations only): on the AVX2 path `V3`'s four f64 lanes inside a
    /// function compiled for x86-64-v3, on the baseline `pulp::Scalar`'s one (plain `f64`;
    /// its two-lane `Scalar128b` came out slower there). Each vector operation is the
    /// correctly rounded operation on every lane, so both paths give the same bits.
    #[inline(always)]
    pub fn dispatch<Op: pulp::WithSimd>(self, op: Op) -> Op::Output {
        match self.0 {
            Token::Baseline => pulp::Simd::vectorize(pulp::Scalar, op),
            #[cfg(target_arch = "x86_64")]
            Token::Avx2(v3) => pulp::Simd::vectorize(v3, op),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detection_matches_the_cpu_and_baseline_is_always_available() {
        assert_eq!(Simd::baseline().path(), SimdPath::Baseline);
        assert_eq!(
            Simd::with_path(SimdPath::Baseline).map(Simd::path),
            Some(SimdPath::Baseline)
        );
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            // pulp's V3: the x86-64-v3 level.
            let avx2 = has!("sse3")
                && has!("ssse3")
                && has!("sse4.1")
                && has!("sse4.2")
                && has!("popcnt")
                && has!("avx")
                && has!("avx2")
                && has!("bmi1")
                && has!("bmi2")
                && has!("fma")
                && has!("lzcnt");
            let want = if avx2 {
                SimdPath::Avx2
            } else {
                SimdPath::Baseline
            };
            assert_eq!(Simd::detect().path(), want);
            assert_eq!(Simd::with_path(SimdPath::Avx2).is_some(), avx2);
        }
        // A kernel's value comes back on either path.
        for s in [Simd::baseline(), Simd::detect()] {
            assert_eq!(s.run(|| 2.0 * 3.0), 6.0);
        }
    }
}
