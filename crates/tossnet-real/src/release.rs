//! The release dated by the F/T load drop.
//!
//! While a pad holds the object the wrist sensor carries its weight and inertia; when the
//! fingers let go that share of the reading vanishes within a physics step — a step in all
//! six channels at once, smoothed by the sensor's first-order low-pass (time constant
//! τ = 1/(2π f_c)). Around a candidate drop time s, over ±[`HALF_WINDOW_S`] (8 ms; not before
//! four time constants after the command, when the arm's stop there has decayed to 2 %), each channel c
//! of the stream after the command is fitted, by weighted least squares, as
//!
//! ```text
//! y_c(t) = a_c + b_c·(t − s) + d_c·u(t − s),   u(x) = 1 − exp(−x/τ) for x ≥ 0, else 0
//! ```
//!
//! and s is where the step explains most: the largest fall of the weighted residual against
//! the same window without the step (a change-point scan), on a grid and refined by golden
//! section. The window is local so that what happens at the command itself (the arm may
//! stop there, a step of its own) does not enter the fit of a drop 10 ms later, and the drop
//! is found wherever the logged command puts the stream. It counts when the residual falls by
//! more than [`MIN_DROP_CHI2`] (a 10σ step).
//!
//! `tossnet import` reports the drop of every toss (`quality.json`: the delay from the open
//! command, the force that left), and can take the release time from it where the logged
//! command is coarse (`[release] refine = true`).

use crate::align::minimize_1d;
use nalgebra::{SMatrix, SVector};
use serde::Serialize;

/// Least weighted-χ² reduction the drop must bring (a 10σ step).
pub const MIN_DROP_CHI2: f64 = 100.0;

/// A detected load drop.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct LoadDrop {
    /// When the load left, after the open command [s].
    pub t_s: f64,
    /// The force that left the sensor (|d| of Fx Fy Fz) [N].
    pub force_n: f64,
    /// χ² reduction against no drop (in units of the sensor noise).
    pub chi2_reduction: f64,
}

/// Half-width of the window a drop is fitted in [s].
pub const HALF_WINDOW_S: f64 = 0.008;

/// The weighted χ² reduction of a step at `s` in the samples within ±[`HALF_WINDOW_S`] of it,
/// and the step fitted per channel.
fn step_at(
    t: &[f64],
    w: &[[f64; 6]],
    sigma: &[f64; 6],
    tau: f64,
    s: f64,
    t_min: f64,
) -> Option<(f64, [f64; 6])> {
    let (a, b) = (
        t.partition_point(|&x| x < (s - HALF_WINDOW_S).max(t_min)),
        t.partition_point(|&x| x <= s + HALF_WINDOW_S),
    );
    let u = |x: f64| {
        if x < 0.0 {
            0.0
        } else if tau > 0.0 {
            1.0 - (-x / tau).exp()
        } else {
            1.0
        }
    };
    let basis = |ti: f64| SVector::<f64, 3>::new(1.0, ti - s, u(ti - s));
    let (mut full, mut line) = (SMatrix::<f64, 3, 3>::zeros(), SMatrix::<f64, 2, 2>::zeros());
    for &ti in &t[a..b] {
        let x = basis(ti);
        full += x * x.transpose();
        line += x.fixed_rows::<2>(0) * x.fixed_rows::<2>(0).transpose();
    }
    let (fi, li) = (full.try_inverse()?, line.try_inverse()?);
    let (mut reduction, mut drop) = (0.0, [0.0; 6]);
    for c in 0..6 {
        let (mut xf, mut xl) = (SVector::<f64, 3>::zeros(), SVector::<f64, 2>::zeros());
        for (ti, wi) in t[a..b].iter().zip(&w[a..b]) {
            let x = basis(*ti);
            xf += x * wi[c];
            xl += x.fixed_rows::<2>(0) * wi[c];
        }
        let (pf, pl) = (fi * xf, li * xl);
        // RSS = yᵀy − pᵀ(Aᵀy) for each model: the reduction is the difference of the last terms.
        reduction += (pf.dot(&xf) - pl.dot(&xl)) / (sigma[c] * sigma[c]);
        drop[c] = pf[2];
    }
    Some((reduction, drop))
}

/// The load drop in the F/T samples `t` (after the open command, in time order) and `w`
/// (N, N·m), with the sensor's per-channel noise `sigma` and low-pass time constant `tau_s`,
/// searched from four time constants after the command (the arm's stop there has decayed to
/// 2 %) to 3 ms before the samples end. None if no drop explains the data.
pub fn load_drop(t: &[f64], w: &[[f64; 6]], sigma: &[f64; 6], tau_s: f64) -> Option<LoadDrop> {
    let (t0, t1) = (*t.first()?, *t.last()?);
    let t_min = t0.max(4.0 * tau_s);
    let (lo, hi) = (t_min + 1.5e-3, t1 - 3e-3);
    if hi <= lo + 1e-3 {
        return None;
    }
    let (s, neg) = minimize_1d(
        |s| step_at(t, w, sigma, tau_s, s, t_min).map(|f| -f.0),
        lo,
        hi,
        1e-4,
        1e-6,
    )?;
    let (_, d) = step_at(t, w, sigma, tau_s, s, t_min)?;
    (-neg > MIN_DROP_CHI2).then(|| LoadDrop {
        t_s: s,
        force_n: (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt(),
        chi2_reduction: -neg,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2.1 N drop at 10.6 ms through a 200 Hz low-pass, on a drifting reading with the
    /// decaying step of the arm's stop at the command and 0.06 N of noise: dated to 0.2 ms;
    /// without the drop nothing is found.
    #[test]
    fn a_filtered_step_is_dated_and_noise_alone_is_not() {
        let tau = 1.0 / (std::f64::consts::TAU * 200.0);
        let mut rng = tossnet_sim::rng::Rng::derive(5, 2);
        let t: Vec<f64> = (1..=50).map(|k| k as f64 * 1e-3 - 3e-4).collect();
        let make = |drop_n: f64, rng: &mut tossnet_sim::rng::Rng| -> Vec<[f64; 6]> {
            t.iter()
                .map(|&ti| {
                    let u = if ti >= 0.0106 {
                        1.0 - (-(ti - 0.0106) / tau).exp()
                    } else {
                        0.0
                    };
                    let arm = 12.0 * (-ti / tau).exp();
                    std::array::from_fn(|c| {
                        let sigma = if c < 3 { 0.06 } else { 0.002 };
                        let scale = [0.3, -0.5, 1.0, 0.01, 0.02, 0.0][c];
                        scale * (5.0 + 20.0 * ti + arm - drop_n * u) + rng.gauss(sigma)
                    })
                })
                .collect()
        };
        let sigma = [0.06, 0.06, 0.06, 0.002, 0.002, 0.002];
        let w = make(2.1, &mut rng);
        let d = load_drop(&t, &w, &sigma, tau).unwrap();
        assert!((d.t_s - 0.0106).abs() < 2e-4, "{d:?}");
        let f = 2.1 * (0.3f64.powi(2) + 0.25 + 1.0).sqrt();
        assert!((d.force_n - f).abs() < 0.1 * f, "{d:?}");
        assert!(load_drop(&t, &make(0.0, &mut rng), &sigma, tau).is_none());
    }
}
