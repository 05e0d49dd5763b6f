//! A sine-cosine pair for the hot loop, without a library call.
//!
//! The stepper needs sin and cos of both line angles at every node in every pass. The C
//! library's `sincos` is accurate but is an opaque call the compiler cannot inline or
//! vectorise (it was 11 % of the run time). This is the classic fdlibm construction: a
//! Cody–Waite reduction by π/2 in three parts and the fdlibm minimax kernels on [−π/4, π/4],
//! evaluated for both functions at once, without branches on the data (the quadrant is
//! selected by bit arithmetic, so that a loop over it vectorises:
//! [`super::frame::Frames::eval`]).
//! Only correctly rounded operations, so its values are the same bits in every lane of a
//! vector as in scalar code (`super::simd`). Error ≤ 1
//! ulp-ish on |x| ≤ 1e5 (tested against the platform's library to 2 ulp); outside that
//! range, and for non-finite x, it defers to the `libm` crate (musl's algorithms in Rust: the
//! same bits on every host, unlike the platform's library).

// The constants are written as fdlibm publishes them (more digits than an f64 holds).
#![allow(clippy::excessive_precision)]

/// π/2 split in three parts (fdlibm `pio2_1`, `pio2_2`, `pio2_2t`): the first two have
/// 33 significant bits, so k·part is exact for |k| < 2²⁰.
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00;
const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
const PIO2_2T: f64 = 2.022_266_248_795_950_631_54e-21;

/// fdlibm `__kernel_sin` coefficients.
const S1: f64 = -1.666_666_666_666_663_243_48e-01;
const S2: f64 = 8.333_333_333_322_489_461_24e-03;
const S3: f64 = -1.984_126_982_985_794_931_34e-04;
const S4: f64 = 2.755_731_370_707_006_767_89e-06;
const S5: f64 = -2.505_076_025_340_686_341_95e-08;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;
/// fdlibm `__kernel_cos` coefficients.
const C1: f64 = 4.166_666_666_666_660_190_37e-02;
const C2: f64 = -1.388_888_888_887_410_957_49e-03;
const C3: f64 = 2.480_158_728_947_672_941_78e-05;
const C4: f64 = -2.755_731_435_139_066_330_35e-07;
const C5: f64 = 2.087_572_321_298_174_827_90e-09;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// 1.5·2⁵²: adding and subtracting it rounds |y| < 2⁵¹ to the nearest integer.
const ROUNDER: f64 = 6_755_399_441_055_744.0;

/// Largest |x| handled by the reduction here.
const LIMIT: f64 = 1e5;

/// (sin x, cos x).
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if !(x.abs() <= LIMIT) {
        return libm::sincos(x);
    }
    kernel(x)
}

/// Whether [`kernel`] takes every element of `x` (|x| ≤ [`LIMIT`], no NaN): a branch-free
/// sweep, so that a loop over `kernel` needs no range check inside.
#[inline]
pub fn in_range(x: &[f64]) -> bool {
    x.iter().fold(true, |ok, &v| ok & takes(v))
}

/// Whether [`kernel`] takes `x` (|x| ≤ [`LIMIT`], not NaN): [`in_range`] of one value.
#[inline(always)]
pub fn takes(x: f64) -> bool {
    x.abs() <= LIMIT
}

/// The reduction and the kernels for |x| ≤ [`LIMIT`], without branches: the quadrant is
/// selected by bit arithmetic. [`sin_cos`]'s values where [`in_range`] holds.
#[inline(always)]
pub fn kernel(x: f64) -> (f64, f64) {
    // Round to nearest by the 1.5·2⁵² trick (baseline x86-64 has no rounding instruction:
    // `f64::round` is a library call there). y's last mantissa bits hold k mod 4.
    let y = x * std::f64::consts::FRAC_2_PI + ROUNDER;
    let k = y - ROUNDER;
    let r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_2T;
    let z = r * r;
    let s = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let c =
        w + (((1.0 - w) - hz) + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6))))));
    // Quadrant q: (sin, cos) = (s, c), (c, −s), (−s, −c), (−c, s) for q = 0, 1, 2, 3.
    let q = y.to_bits();
    let (a, b) = if q & 1 == 0 { (s, c) } else { (c, s) };
    let sign_sin = (q & 2) << 62;
    let sign_cos = ((q + 1) & 2) << 62;
    (
        f64::from_bits(a.to_bits() ^ sign_sin),
        f64::from_bits(b.to_bits() ^ sign_cos),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> f64 {
        (a - b).abs() / (f64::EPSILON * b.abs().max(f64::MIN_POSITIVE))
    }

    #[test]
    // The platform's sin_cos as an independent oracle; it reaches no result (clippy.toml).
    #[allow(clippy::disallowed_methods)]
    fn agrees_with_the_library_to_two_ulp() {
        // Dense sweep of the angles the line takes, plus large and awkward arguments.
        let mut worst: f64 = 0.0;
        let mut xs: Vec<f64> = (-200_000..=200_000)
            .map(|i| i as f64 * 1e-4 * std::f64::consts::PI)
            .collect();
        xs.extend([
            0.0,
            -0.0,
            1e-300,
            1e-8,
            std::f64::consts::FRAC_PI_4,
            std::f64::consts::FRAC_PI_2,
            99_999.7,
            -12_345.678,
        ]);
        for &x in &xs {
            let (s, c) = sin_cos(x);
            let (sr, cr) = x.sin_cos();
            // Relative error in ulp of the larger of the pair (near a zero of one function
            // the absolute error is what matters, as for any argument reduction).
            let scale = sr.abs().max(cr.abs());
            worst = worst.max(ulps(s, sr).min((s - sr).abs() / (f64::EPSILON * scale)));
            worst = worst.max(ulps(c, cr).min((c - cr).abs() / (f64::EPSILON * scale)));
            assert!((s * s + c * c - 1.0).abs() < 4.0 * f64::EPSILON, "x = {x}");
        }
        assert!(worst <= 2.0, "worst error {worst} ulp");
        assert!(in_range(&xs));
        for x in [1.000_000_1e5, -1e7, f64::NAN, f64::INFINITY] {
            assert!(!in_range(&[0.0, x, 1.0]), "{x}");
        }
        // Outside the reduction range and for non-finite input: libm's answer.
        assert_eq!(sin_cos(1e7), libm::sincos(1e7));
        assert!(sin_cos(f64::NAN).0.is_nan() && sin_cos(f64::INFINITY).1.is_nan());
    }
}
