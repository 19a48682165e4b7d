//! Vectorizable f32 exp, sigmoid and tanh: burn-flex and libm evaluate these one scalar call
//! at a time, which took ~45 % of a training step and ~90 % of the real-time decoder.

/// e^x for f32, branch-free so loops over it vectorize: x = n·ln2 + r, |r| ≤ ln2/2, e^r by its
/// degree-6 Taylor polynomial (relative error < 1e-6, checked below), 2^n built in the exponent
/// bits. Arguments are clamped to [−87, 88] (no overflow to inf, no denormals).
#[inline(always)]
pub fn exp_f32(x: f32) -> f32 {
    const ROUND: f32 = 12_582_912.0; // 1.5·2^23: adding it rounds to an integer
    let x = x.clamp(-87.0, 88.0);
    let n = (x * std::f32::consts::LOG2_E + ROUND) - ROUND;
    // r = x − n·ln2 with ln2 split in two parts (Cody–Waite) to keep r exact.
    let r = x - n * 0.693_145_75 - n * 1.428_606_8e-6;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    p * f32::from_bits(((n as i32 + 127) as u32) << 23)
}

/// Logistic sigmoid in place.
#[inline(always)]
pub fn sigmoid_in_place(v: &mut [f32]) {
    for x in v {
        *x = 1.0 / (1.0 + exp_f32(-*x));
    }
}

/// tanh in place, as 2σ(2x) − 1 (absolute error < 3e-7).
#[inline(always)]
pub fn tanh_in_place(v: &mut [f32]) {
    for x in v {
        *x = 2.0 / (1.0 + exp_f32(-2.0 * *x)) - 1.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vectorizable_activations_match_libm() {
        let mut worst = (0.0f64, 0.0f64);
        for k in -40_000..=40_000 {
            let x = k as f32 * 1e-3;
            let e = exp_f32(x) as f64;
            let want = (x as f64).exp();
            worst.0 = worst.0.max((e - want).abs() / want);
            let (mut s, mut t) = ([x], [x]);
            sigmoid_in_place(&mut s);
            tanh_in_place(&mut t);
            let sw = 1.0 / (1.0 + (-(x as f64)).exp());
            worst.1 = worst
                .1
                .max((s[0] as f64 - sw).abs())
                .max((t[0] as f64 - (x as f64).tanh()).abs());
        }
        assert!(worst.0 < 1e-6, "exp relative error {:e}", worst.0);
        assert!(worst.1 < 3e-7, "sigmoid/tanh absolute error {:e}", worst.1);
        assert_eq!(exp_f32(-1000.0), exp_f32(-87.0));
        assert!(exp_f32(1000.0).is_finite());
    }
}
