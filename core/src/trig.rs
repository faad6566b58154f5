//! Single-precision sine and cosine that compute in `f32` throughout.
//!
//! A Cortex-M4F has a single-precision FPU only; `libm`'s `sinf`/`cosf`
//! evaluate in software `f64` there (about 2,460 instructions each). The
//! board's simulated plant calls these instead: Cody–Waite reduction by
//! `π/2` (`π/2` split into three `f32` parts, exact products for
//! `|j| < 2¹²`), then minimax polynomials on `[−π/4, π/4]` (degree 7 for
//! the sine, 8 for the cosine; the Cephes `sinf`/`cosf` coefficients).
//!
//! Measured maximum error against `f64` `sin`/`cos` of the same `f32`
//! argument, over 2²⁰ + 1 points each of `[−4π, 4π]` and of `[−64, 64]`
//! (the test below, `cargo test -p mintime-core trig -- --nocapture`):
//! `9.2e-8` absolute on both (under 1 ulp of 1, `1.19e-7`); the test fails
//! above `1.2e-7`. On the Cortex-M4F one call costs 48 instructions
//! (firmware selftest), against about 2,460 for `libm`'s `sinf`. Beyond `|x| = 2¹²·π/2 ≈ 6434` the reduction loses
//! accuracy; the acrobot's angles stay far below.

// The constants are written as published (Cephes); the f32 literals round
// to the same values.
#![allow(clippy::excessive_precision)]

/// `π/2 = PIO2_1 + PIO2_2 + PIO2_3`, each with few enough significant bits
/// that `j · PIO2_k` is exact for `|j| < 2¹²`.
const PIO2_1: f32 = 1.570_312_5;
const PIO2_2: f32 = 4.837_512_969_970_703e-4;
const PIO2_3: f32 = 7.549_789_948_768_648e-8;
const TWO_OVER_PI: f32 = core::f32::consts::FRAC_2_PI;

/// `(sin x, cos x)` in `f32`.
#[inline]
pub fn sincosf(x: f32) -> (f32, f32) {
    // Round to nearest quadrant without calling libm (no f64).
    let q = x * TWO_OVER_PI;
    let j = if q >= 0.0 {
        (q + 0.5) as i32
    } else {
        (q - 0.5) as i32
    };
    let jf = j as f32;
    let r = ((x - jf * PIO2_1) - jf * PIO2_2) - jf * PIO2_3;
    let z = r * r;
    let s = r + r * z * (-1.666_665_461_1e-1 + z * (8.332_160_873_6e-3 + z * -1.951_529_589_1e-4));
    let c = 1.0 - 0.5 * z
        + z * z
            * (4.166_664_568_298_827e-2
                + z * (-1.388_731_625_493_765e-3 + z * 2.443_315_711_809_948e-5));
    match j & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
mod tests {
    use super::sincosf;

    fn max_error(lo: f64, hi: f64, points: usize) -> f64 {
        let mut worst = 0.0f64;
        for i in 0..=points {
            let x = (lo + (hi - lo) * i as f64 / points as f64) as f32;
            let (s, c) = sincosf(x);
            let xd = x as f64;
            worst = worst
                .max((s as f64 - xd.sin()).abs())
                .max((c as f64 - xd.cos()).abs());
        }
        worst
    }

    #[test]
    fn sincosf_is_within_its_stated_error() {
        let near = max_error(
            -4.0 * core::f64::consts::PI,
            4.0 * core::f64::consts::PI,
            1 << 20,
        );
        let far = max_error(-64.0, 64.0, 1 << 20);
        println!("sincosf max error: {near:.3e} on [-4pi, 4pi], {far:.3e} on [-64, 64]");
        assert!(near <= 1.2e-7, "{near:e}");
        assert!(far <= 1.2e-7, "{far:e}");
        // Exact at zero.
        assert_eq!(sincosf(0.0), (0.0, 1.0));
    }
}
