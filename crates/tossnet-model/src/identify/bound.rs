//! The Cramér–Rao bound of the identification: how well any unbiased estimator could know the
//! held object's mass from the samples a toss gives, whatever it does with them.
//!
//! The reading model is the estimator's (see [`estimator`](super::estimator)): each F/T sample
//! k is y_k = A_k·φ_object − b + e_k, with e_k white, of variance σ² = noise² + resolution²/12
//! per axis (the sensor's white noise and its quantization), the bias b drawn with the
//! tare's spread σ_b per axis (its prior), and an unloaded sample after the release
//! ([`release::unloaded_samples`](super::release::unloaded_samples)) informing b alone. The
//! Fisher information of θ = [φ; b] is then
//!
//! ```text
//! J = Σ_k H_kᵀ Σ⁻¹ H_k + diag(0, 1/σ_b²),   H_k = [A_k  −I₆] (loaded),  [0  −I₆] (unloaded)
//! ```
//!
//! and cov(θ̂) ⪰ J⁻¹ for any unbiased θ̂. Here the regressor A_k is that of every F/T sample
//! (not one per robot sample, nor smoothed readings: the bound counts each sample once), built
//! from the robot stream's smoothed motion at the sample's time less the reading's delay, the
//! best estimate of the true motion the robot has; the regressor's own noise is left out, so
//! the bound is, if anything, optimistic.
//!
//! The mass's bound is √(J⁻¹)₀₀; with the bias known exactly it is that of φ's block alone,
//! which shows how much the bias costs. An estimator whose errors spread as the bound says
//! extracts what the samples hold.

use super::estimator::N_UNKNOWNS;
use super::kinematics::SensorMotion;
use super::regressor::{regressor_from_outer, N_PARAMS};
use nalgebra::{DMatrix, SMatrix, SymmetricEigen};
use serde::Serialize;
use tossnet_sim::config::SensorConfig;

type Info = SMatrix<f64, N_UNKNOWNS, N_UNKNOWNS>;

/// The accumulated Fisher information of one toss.
#[derive(Clone, Debug)]
pub struct InformationBound {
    info: Info,
    /// 1/σ² of a force and a torque axis.
    precision: [f64; 2],
    /// Loaded samples added.
    samples: usize,
    /// Unloaded samples added.
    unloaded: usize,
}

/// The bound of one toss.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MassBound {
    /// Smallest standard deviation of an unbiased mass estimate [kg].
    pub mass_std_kg: f64,
    /// The same with the bias known exactly [kg].
    pub mass_std_bias_known_kg: f64,
    /// Loaded F/T samples counted.
    pub samples: usize,
    /// Unloaded F/T samples counted.
    pub unloaded: usize,
}

impl InformationBound {
    /// The information before any sample: the bias prior of `sensor` (`ft_bias_*`). None
    /// when the sensor has no white noise or quantization (the bound is then zero: no
    /// information limit to speak of).
    pub fn new(sensor: &SensorConfig) -> Option<Self> {
        let var = |noise: f64, res: f64| noise * noise + res * res / 12.0;
        let vf = var(sensor.ft_noise_force_n, sensor.ft_resolution_force_n);
        let vt = var(sensor.ft_noise_torque_nm, sensor.ft_resolution_torque_nm);
        if !(vf > 0.0 && vt > 0.0) {
            return None;
        }
        let mut info = Info::zeros();
        let prior = [sensor.ft_bias_force_n, sensor.ft_bias_torque_nm];
        for r in 0..6 {
            let sb = prior[r / 3];
            // A bias without spread is known: an information far above any sample's.
            info[(N_PARAMS + r, N_PARAMS + r)] = if sb > 0.0 {
                1.0 / (sb * sb)
            } else {
                1e6 / vf.min(vt)
            };
        }
        Some(Self {
            info,
            precision: [1.0 / vf, 1.0 / vt],
            samples: 0,
            unloaded: 0,
        })
    }

    /// Count one loaded F/T sample taken while the sensor moved as `motion` (sensor frame).
    pub fn push(&mut self, motion: &SensorMotion) {
        let a = regressor_from_outer(&motion.a_minus_g, &motion.alpha, &motion.w_outer);
        let mut h = SMatrix::<f64, 6, N_UNKNOWNS>::zeros();
        h.fixed_view_mut::<6, N_PARAMS>(0, 0).copy_from(&a);
        self.add(&h);
        self.samples += 1;
    }

    /// Count one F/T sample taken once the object had left: the bias alone.
    pub fn push_unloaded(&mut self) {
        self.add(&SMatrix::<f64, 6, N_UNKNOWNS>::zeros());
        self.unloaded += 1;
    }

    fn add(&mut self, h: &SMatrix<f64, 6, N_UNKNOWNS>) {
        let mut h = *h;
        for r in 0..6 {
            h[(r, N_PARAMS + r)] = -1.0;
        }
        let mut hw = h.transpose();
        for r in 0..6 {
            let mut col = hw.column_mut(r);
            col *= self.precision[r / 3];
        }
        self.info += hw * h;
    }

    /// The information so far.
    pub fn information(&self) -> &Info {
        &self.info
    }

    /// The bound on the mass (None before any loaded sample). Directions no sample excited
    /// (the inertia of a toss that does not turn) carry no information; they are left out
    /// of the inverse rather than invented, so they do not leak into the mass's bound.
    pub fn mass(&self) -> Option<MassBound> {
        if self.samples == 0 {
            return None;
        }
        let full = pseudo_inverse_00(&self.info)?;
        let phi = self
            .info
            .fixed_view::<N_PARAMS, N_PARAMS>(0, 0)
            .into_owned();
        let known = pseudo_inverse_00(&phi)?;
        Some(MassBound {
            mass_std_kg: full.sqrt(),
            mass_std_bias_known_kg: known.sqrt(),
            samples: self.samples,
            unloaded: self.unloaded,
        })
    }
}

/// (M⁺)₀₀ of a symmetric positive semi-definite M, eigenvalues below 1e-12 of the largest
/// taken as zero (M scaled to unit diagonal first, so that kg and kg·m² columns compare).
fn pseudo_inverse_00<const N: usize>(m: &SMatrix<f64, N, N>) -> Option<f64> {
    let d: Vec<f64> = (0..N).map(|j| m[(j, j)]).collect();
    if d.iter().any(|x| !x.is_finite()) || d[0] <= 0.0 {
        return None;
    }
    let s: Vec<f64> = d
        .iter()
        .map(|&x| if x > 0.0 { 1.0 / x.sqrt() } else { 0.0 })
        .collect();
    let scaled = DMatrix::<f64>::from_fn(N, N, |i, j| m[(i, j)] * s[i] * s[j]);
    let eig = SymmetricEigen::new(scaled);
    let top = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
    let mut v00 = 0.0;
    for (k, &l) in eig.eigenvalues.iter().enumerate() {
        if l > 1e-12 * top {
            let u = eig.eigenvectors[(0, k)];
            v00 += u * u / l;
        }
    }
    Some(v00 * s[0] * s[0])
}

/// The q-quantile of |e| when each toss i's error is e_i ~ N(0, σ_i²) (the pooled mixture):
/// the median (q = 0.5) and 90th percentile an estimator at the bound would score.
pub fn mixture_abs_quantile(sigmas: &[f64], q: f64) -> f64 {
    if sigmas.is_empty() {
        return f64::NAN;
    }
    let cdf = |x: f64| {
        sigmas
            .iter()
            .map(|&s| {
                if s > 0.0 {
                    libm::erf(x / (s * std::f64::consts::SQRT_2))
                } else {
                    1.0
                }
            })
            .sum::<f64>()
            / sigmas.len() as f64
    };
    let (mut lo, mut hi) = (0.0, 10.0 * sigmas.iter().copied().fold(0.0, f64::max));
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid) < q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::estimator::{Estimator, EstimatorConfig};
    use crate::identify::regressor::params;
    use nalgebra::{Matrix3, Vector3, Vector6};
    use tossnet_sim::rng::Rng;

    fn sensor(noise_n: f64, bias_n: f64) -> SensorConfig {
        SensorConfig {
            ft_noise_force_n: noise_n,
            ft_noise_torque_nm: noise_n / 40.0,
            ft_resolution_force_n: 0.0,
            ft_resolution_torque_nm: 0.0,
            ft_bias_force_n: bias_n,
            ft_bias_torque_nm: bias_n / 50.0,
            ..SensorConfig::default()
        }
    }

    /// A still sensor reads m·g + b on its vertical axis: the weight and the bias are one
    /// number, so the mass is known only as well as the bias prior and the samples' mean
    /// allow, σ_m² = (σ_b² + σ²/N)/g², and unloaded samples shrink σ_b² to
    /// 1/(1/σ_b² + N_u/σ²). The unexcited inertia does not leak in.
    #[test]
    fn a_still_sensor_knows_the_mass_as_well_as_its_bias() {
        let (sigma, sb, g) = (0.06, 0.01, 9.80665);
        let still = SensorMotion::instant(
            Vector3::new(0.0, 0.0, g),
            Vector3::zeros(),
            Vector3::zeros(),
        );
        let mut b = InformationBound::new(&sensor(sigma, sb)).unwrap();
        let n = 800;
        for _ in 0..n {
            b.push(&still);
        }
        let m = b.mass().unwrap();
        let expect = ((sb * sb + sigma * sigma / n as f64) / (g * g)).sqrt();
        assert!(
            (m.mass_std_kg / expect - 1.0).abs() < 1e-9,
            "{m:?} {expect}"
        );
        let known = sigma / (g * (n as f64).sqrt());
        assert!((m.mass_std_bias_known_kg / known - 1.0).abs() < 1e-9);
        let nu = 30;
        for _ in 0..nu {
            b.push_unloaded();
        }
        let sb2 = 1.0 / (1.0 / (sb * sb) + nu as f64 / (sigma * sigma));
        let expect = ((sb2 + sigma * sigma / n as f64) / (g * g)).sqrt();
        let m = b.mass().unwrap();
        assert!(
            (m.mass_std_kg / expect - 1.0).abs() < 1e-9,
            "{m:?} {expect}"
        );
        assert_eq!((m.samples, m.unloaded), (n, nu));
    }

    /// The estimator fed each raw sample once (no smoothing, no Huber, the prior at face
    /// value) is the Gaussian posterior mean: over repeated noisy tosses its mass errors
    /// spread as the bound says, here within the 10 % a 300-toss standard deviation allows.
    #[test]
    fn the_least_squares_mass_spreads_as_the_bound_on_a_moving_sensor() {
        let (sigma, sb) = (0.06, 0.01);
        let sensor = sensor(sigma, sb);
        let cfg = EstimatorConfig {
            force_sigma_n: sigma,
            torque_sigma_nm: sigma / 40.0,
            rows_per_sample: 1.0,
            estimate_bias: true,
            bias_prior: [sb, sb / 50.0],
            bias_prior_weight: 1.0,
            forgetting: 1.0,
            huber_k: 0.0,
            unloaded_weight: 1.0,
        };
        let tool = params(0.9, &Vector3::new(0.0, 0.0, 0.06), &Matrix3::identity());
        let phi = params(
            0.08,
            &Vector3::new(0.01, -0.005, 0.16),
            &(Matrix3::identity() * 1e-4),
        );
        let motion = |k: usize| {
            let t = k as f64 * 0.001;
            SensorMotion::instant(
                Vector3::new(1.5 * (4.0 * t).sin(), 0.8 * t, 9.81 + 3.0 * t * t),
                Vector3::new(0.5 * t, -0.3, 0.6 * (3.0 * t).cos()),
                Vector3::new(0.5, 0.0, -1.8 * (3.0 * t).sin()),
            )
        };
        let n = 600;
        let mut bound = InformationBound::new(&sensor).unwrap();
        for k in 0..n {
            bound.push(&motion(k));
        }
        let b = bound.mass().unwrap();
        assert!(b.mass_std_kg > 2.0 * b.mass_std_bias_known_kg, "{b:?}");
        let mut rng = Rng::new(3);
        let reps = 300;
        let mut sq = 0.0;
        for _ in 0..reps {
            let bias = Vector6::from_fn(|r, _| rng.gauss(if r < 3 { sb } else { sb / 50.0 }));
            let mut est = Estimator::new(cfg, tool);
            for k in 0..n {
                let m = motion(k);
                let a = regressor_from_outer(&m.a_minus_g, &m.alpha, &m.w_outer);
                let noise =
                    Vector6::from_fn(|r, _| rng.gauss(if r < 3 { sigma } else { sigma / 40.0 }));
                est.push(&m, &(-(a * (phi + tool)) + bias + noise));
            }
            let e = est.estimate().unwrap().mass_kg() - phi[0];
            sq += e * e;
        }
        let spread = (sq / reps as f64).sqrt();
        assert!(
            (spread / b.mass_std_kg - 1.0).abs() < 0.1,
            "spread {spread} bound {}",
            b.mass_std_kg
        );
    }

    /// The pooled quantile of one Gaussian is its own: median 0.6745 σ, p90 1.6449 σ; of
    /// two it lies between theirs.
    #[test]
    fn the_mixture_quantile_of_one_gaussian_is_its_own() {
        assert!((mixture_abs_quantile(&[2.0], 0.5) / 2.0 - 0.674_489_75).abs() < 1e-7);
        assert!((mixture_abs_quantile(&[2.0], 0.9) / 2.0 - 1.644_853_63).abs() < 1e-7);
        let two = mixture_abs_quantile(&[1.0, 3.0], 0.5);
        assert!(two > 0.6745 && two < 3.0 * 0.6745, "{two}");
        assert!(mixture_abs_quantile(&[], 0.5).is_nan());
    }
}
