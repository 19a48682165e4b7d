//! e-GPR (Sec. IV-B): Gaussian-process regression from TossNet's embedding e to the trajectory,
//! one GP per output dimension (n waypoints × 6), hyperparameters fitted by marginal likelihood.
//!
//! Kernel per output d: k_d(x, x') = s_d² exp(−|x − x'|² / 2ℓ_d²) + σ_d² δ, on standardized
//! inputs, with a constant mean (the training mean). Exact GP inference costs O(m³) per
//! lengthscale, so the training set is a documented **subset of data** approximation: m random
//! training tosses (default 1000 of the ≈2800 in O_s's training split). For each ℓ on a
//! log grid the kernel matrix is eigendecomposed once, K = Q Λ Qᵀ; then for every output the
//! log marginal likelihood of (s², r = σ²/s²) is O(m) per evaluation — s² has the closed-form
//! optimum s² = (1/m) Σ ỹ_i² / (λ_i + r) with ỹ = Qᵀ(y − μ) — so each output's (ℓ, s², σ²)
//! is the maximum over the ℓ grid of a 1-D search over r (log grid, then golden section).
//! The predictive mean is k_ℓ(x*, X) (K_ℓ + r I)⁻¹ (y − μ) + μ.

use nalgebra::{DMatrix, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// Hyperparameter search settings.
#[derive(burn::config::Config, Debug, PartialEq)]
pub struct GpConfig {
    /// Training tosses used (subset of data); all of them when the split is smaller.
    #[config(default = 1000)]
    pub subset: usize,
    /// Lengthscale grid as multiples of √D (D = input dimension): 2^k for k in this range.
    #[config(default = -3)]
    pub lengthscale_log2_min: i32,
    /// Upper end of the lengthscale grid (inclusive).
    #[config(default = 3)]
    pub lengthscale_log2_max: i32,
    /// Smallest noise ratio σ²/s² searched (a jitter that keeps K + rI well conditioned).
    #[config(default = 1e-8)]
    pub min_noise_ratio: f64,
}

/// One output dimension's GP.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct GpOutput {
    /// Index into [`Gp::lengthscales`].
    pub lengthscale: usize,
    /// Signal variance s².
    pub signal_var: f64,
    /// Noise variance σ².
    pub noise_var: f64,
    /// Constant mean μ.
    pub mean: f64,
    /// Log marginal likelihood at the optimum.
    pub log_likelihood: f64,
    /// (K_ℓ + r I)⁻¹ (y − μ) over the m training inputs.
    pub weights: Vec<f64>,
}

/// A fitted set of independent GPs sharing training inputs.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Gp {
    /// Input dimension D.
    pub dim: usize,
    /// Training inputs `[m, D]`.
    pub inputs: Vec<f64>,
    /// Lengthscale grid.
    pub lengthscales: Vec<f64>,
    /// One GP per output dimension.
    pub outputs: Vec<GpOutput>,
}

fn sq_dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Profile log marginal likelihood of noise ratio r (s² at its optimum), and that s².
fn profile(ytil: &[f64], lambda: &[f64], r: f64) -> (f64, f64) {
    let m = ytil.len() as f64;
    let s2 = ytil
        .iter()
        .zip(lambda)
        .map(|(y, l)| y * y / (l + r))
        .sum::<f64>()
        / m;
    let logdet: f64 = lambda.iter().map(|l| (l + r).ln()).sum();
    let ll =
        -0.5 * m * (1.0 + s2.max(1e-300).ln() + (2.0 * std::f64::consts::PI).ln()) - 0.5 * logdet;
    (ll, s2)
}

/// Maximize [`profile`] over log r ∈ [log r_min, log 10]: grid, then golden section.
fn best_ratio(ytil: &[f64], lambda: &[f64], r_min: f64) -> (f64, f64, f64) {
    let (lo, hi) = (r_min.ln(), 10f64.ln());
    let grid = 40;
    let at = |k: usize| lo + (hi - lo) * k as f64 / grid as f64;
    let f = |lr: f64| profile(ytil, lambda, lr.exp()).0;
    let mut k_best = 0;
    let mut f_best = f64::NEG_INFINITY;
    for k in 0..=grid {
        let v = f(at(k));
        if v > f_best {
            (k_best, f_best) = (k, v);
        }
    }
    let (mut a, mut b) = (at(k_best.saturating_sub(1)), at((k_best + 1).min(grid)));
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..30 {
        let (c, d) = (b - g * (b - a), a + g * (b - a));
        if f(c) > f(d) {
            b = d;
        } else {
            a = c;
        }
    }
    let mut lr = 0.5 * (a + b);
    if f(at(k_best)) > f(lr) {
        lr = at(k_best);
    }
    let r = lr.exp();
    let (ll, s2) = profile(ytil, lambda, r);
    (r, s2, ll)
}

impl Gp {
    /// Fit one GP per column of `targets` (`[m, k]`) on `inputs` (`[m, dim]`).
    pub fn fit(inputs: &[f64], dim: usize, targets: &[f64], k_out: usize, cfg: &GpConfig) -> Self {
        let m = inputs.len() / dim;
        assert_eq!(targets.len(), m * k_out, "targets must be [m, k]");
        let row = |i: usize| &inputs[i * dim..(i + 1) * dim];
        let lengthscales: Vec<f64> = (cfg.lengthscale_log2_min..=cfg.lengthscale_log2_max)
            .map(|k| (dim as f64).sqrt() * 2f64.powi(k))
            .collect();
        let means: Vec<f64> = (0..k_out)
            .map(|d| (0..m).map(|i| targets[i * k_out + d]).sum::<f64>() / m as f64)
            .collect();
        let centred = DMatrix::from_fn(m, k_out, |i, d| targets[i * k_out + d] - means[d]);
        let d2 = DMatrix::from_fn(m, m, |i, j| sq_dist(row(i), row(j)));
        let mut best: Vec<Option<GpOutput>> = vec![None; k_out];
        for (li, &ell) in lengthscales.iter().enumerate() {
            let kmat = d2.map(|x| (-0.5 * x / (ell * ell)).exp());
            let eig = SymmetricEigen::new(kmat);
            let lambda: Vec<f64> = eig.eigenvalues.iter().map(|&l| l.max(0.0)).collect();
            let ytil = eig.eigenvectors.transpose() * &centred;
            for (d, slot) in best.iter_mut().enumerate() {
                let col: Vec<f64> = ytil.column(d).iter().copied().collect();
                let (r, s2, ll) = best_ratio(&col, &lambda, cfg.min_noise_ratio);
                if slot.as_ref().is_none_or(|b| ll > b.log_likelihood) {
                    let scaled = nalgebra::DVector::from_iterator(
                        m,
                        col.iter().zip(&lambda).map(|(y, l)| y / (l + r)),
                    );
                    let w = &eig.eigenvectors * scaled;
                    *slot = Some(GpOutput {
                        lengthscale: li,
                        signal_var: s2,
                        noise_var: r * s2,
                        mean: means[d],
                        log_likelihood: ll,
                        weights: w.iter().copied().collect(),
                    });
                }
            }
        }
        let outputs = best
            .into_iter()
            .map(|b| b.expect("at least one lengthscale"))
            .collect();
        Gp {
            dim,
            inputs: inputs.to_vec(),
            lengthscales,
            outputs,
        }
    }

    /// Predictive means `[n, k]` at `queries` (`[n, dim]`).
    pub fn predict(&self, queries: &[f64]) -> Vec<f64> {
        let m = self.inputs.len() / self.dim;
        let n = queries.len() / self.dim;
        let k_out = self.outputs.len();
        let mut out = vec![0.0; n * k_out];
        for (li, &ell) in self.lengthscales.iter().enumerate() {
            let used: Vec<usize> = (0..k_out)
                .filter(|&d| self.outputs[d].lengthscale == li)
                .collect();
            if used.is_empty() {
                continue;
            }
            let kstar = DMatrix::from_fn(n, m, |i, j| {
                let q = &queries[i * self.dim..(i + 1) * self.dim];
                let x = &self.inputs[j * self.dim..(j + 1) * self.dim];
                (-0.5 * sq_dist(q, x) / (ell * ell)).exp()
            });
            let w = DMatrix::from_fn(m, used.len(), |j, c| self.outputs[used[c]].weights[j]);
            let y = kstar * w;
            for (c, &d) in used.iter().enumerate() {
                for i in 0..n {
                    out[i * k_out + d] = y[(i, c)] + self.outputs[d].mean;
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let mut rng = tossnet_sim::rng::Rng::new(seed);
        let x: Vec<f64> = (0..n * 3).map(|_| rng.range(-1.5, 1.5)).collect();
        let y = (0..n)
            .flat_map(|i| {
                let v = &x[3 * i..3 * i + 3];
                [v[0].sin() + 0.5 * v[1] * v[2], (v[1] - v[0]).cos()]
            })
            .collect();
        (x, y)
    }

    #[test]
    fn noise_free_gp_interpolates_its_training_points_and_generalizes() {
        let (x, y) = data(80, 1);
        let gp = Gp::fit(&x, 3, &y, 2, &GpConfig::new());
        let at_train = gp.predict(&x);
        let worst = at_train
            .iter()
            .zip(&y)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-3, "training points missed by {worst:e}");
        // Smooth noise-free targets: marginal likelihood picks a tiny noise ratio.
        for o in &gp.outputs {
            assert!(o.noise_var < 1e-3 * o.signal_var, "{o:?}");
        }
        let (xq, yq) = data(200, 2);
        let pred = gp.predict(&xq);
        let rmse = (pred
            .iter()
            .zip(&yq)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            / pred.len() as f64)
            .sqrt();
        let spread = (yq.iter().map(|v| v * v).sum::<f64>() / yq.len() as f64).sqrt();
        assert!(rmse < 0.05 * spread, "held-out RMSE {rmse} vs RMS {spread}");
    }

    #[test]
    fn marginal_likelihood_finds_the_noise_level() {
        // y = f(x) + N(0, 0.1²): the fitted noise variance is near 0.01.
        let (x, mut y) = data(300, 3);
        let mut rng = tossnet_sim::rng::Rng::new(9);
        for v in &mut y {
            *v += 0.1 * rng.normal();
        }
        let gp = Gp::fit(&x, 3, &y, 2, &GpConfig::new());
        for o in &gp.outputs {
            assert!((0.005..0.02).contains(&o.noise_var), "{o:?}");
        }
    }
}
