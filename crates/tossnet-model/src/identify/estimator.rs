//! Streaming weighted least squares for the held object's inertial parameters.
//!
//! Each F/T sample k gives six equations y_k = H_k·θ + e_k with
//!
//! ```text
//! y_k = −S[reading]_k − S[A]_k·φ_tool,      H_k = [S[A]_k  −I₆],      θ = [φ_object; b]
//! ```
//!
//! (S[A] the [`regressor`](super::regressor) of the smoothed inputs and S[reading] the reading
//! smoothed by the same filter, see [`kinematics`](super::kinematics); φ_tool the gripper's
//! known parameters, b the residual F/T bias, estimated only if asked). The rows are weighted by the sensor's noise (force in N and torque in N·m would
//! otherwise mix at the scale of their units) and, optionally, by Huber weights against the
//! running estimate so a contact-solver force jump does not drag the fit. The normal equations
//! Σ λ^(K−k) H_kᵀ W_k H_k accumulate in fixed-size matrices (λ ≤ 1 a forgetting factor per
//! sample): one sample costs a 6×16 product, nothing is allocated.
//!
//! The information matrix N tells what the toss excited: the covariance of θ is σ̂²·N⁻¹ with
//! σ̂² the weighted residual variance. A toss without rotation leaves the inertia columns zero;
//! a tiny relative ridge keeps N invertible and the inertia is then reported unobserved.

use super::kinematics::SensorMotion;
use super::regressor::{origin_inertia, regressor_from_outer, Params, N_PARAMS};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3, Vector6};

/// Unknowns: the object's ten parameters and the six bias components.
pub const N_UNKNOWNS: usize = N_PARAMS + 6;

type Info = SMatrix<f64, N_UNKNOWNS, N_UNKNOWNS>;
type Theta = SVector<f64, N_UNKNOWNS>;

/// Settings of the estimator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorConfig {
    /// Force-row noise [N] (row weight 1/σ²).
    pub force_sigma_n: f64,
    /// Torque-row noise [N·m].
    pub torque_sigma_nm: f64,
    /// Rows per statistically independent sample (the smoothing window overlaps
    /// neighbouring rows); the covariance is scaled by it.
    pub rows_per_sample: f64,
    /// Estimate the F/T bias together with φ.
    pub estimate_bias: bool,
    /// Prior standard deviation of the bias (force [N], torque [N·m]), e.g. the tare's
    /// accuracy; 0 pins that part at zero.
    pub bias_prior: [f64; 2],
    /// Weight of the bias prior against the rows (1: its precision 1/σ_b² as it stands).
    pub bias_prior_weight: f64,
    /// Forgetting factor per sample (1: the whole window counts equally).
    pub forgetting: f64,
    /// Huber threshold in residual standard deviations (0: plain least squares).
    pub huber_k: f64,
    /// Weight of a raw reading without the object ([`Estimator::push_unloaded`]) against
    /// the smoothed rows, one per robot sample, each of which stands for the F/T samples
    /// between robot samples: robot rate / F/T rate (0.5 at 500 Hz / 1 kHz).
    pub unloaded_weight: f64,
}

/// Streaming estimator state (fixed size).
#[derive(Clone, Debug)]
pub struct Estimator {
    cfg: EstimatorConfig,
    tool: Params,
    info: Info,
    rhs: Theta,
    yy: f64,
    rows: f64,
    samples: usize,
    /// Running estimate for the Huber weights, refreshed every `REFRESH` samples.
    theta: Option<Theta>,
    since_refresh: usize,
    /// Running robust scale of the normalized residuals (force, torque).
    scale: [f64; 2],
}

const REFRESH: usize = 25;
const HUBER_START: usize = 100;

impl Estimator {
    /// A new estimator; `tool` is the gripper's φ about the sensor origin (sensor axes).
    pub fn new(cfg: EstimatorConfig, tool: Params) -> Self {
        Self {
            cfg,
            tool,
            info: Info::zeros(),
            rhs: Theta::zeros(),
            yy: 0.0,
            rows: 0.0,
            samples: 0,
            theta: None,
            since_refresh: 0,
            scale: [1.0, 1.0],
        }
    }

    /// Forget everything (a new toss).
    pub fn reset(&mut self) {
        *self = Self::new(self.cfg, self.tool);
    }

    /// Samples used so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Add one (smoothed) F/T `reading` (sensor frame) taken while the sensor moved as
    /// `motion`.
    pub fn push(&mut self, motion: &SensorMotion, reading: &Vector6<f64>) {
        self.push_row(motion, reading, true);
    }

    /// Add one F/T `reading` taken after the object has left the hand (sensor motion
    /// `motion`): the gripper and the bias alone, so the row informs the bias only. Not
    /// counted in [`Estimator::samples`].
    pub fn push_unloaded(&mut self, motion: &SensorMotion, reading: &Vector6<f64>) {
        self.push_row(motion, reading, false);
    }

    fn push_row(&mut self, motion: &SensorMotion, reading: &Vector6<f64>, loaded: bool) {
        let af = regressor_from_outer(&motion.a_minus_g, &motion.alpha, &motion.w_outer);
        let y: Vector6<f64> = -reading - af * self.tool;
        let mut h = SMatrix::<f64, 6, N_UNKNOWNS>::zeros();
        if loaded {
            h.fixed_view_mut::<6, N_PARAMS>(0, 0).copy_from(&af);
        }
        if self.cfg.estimate_bias {
            for r in 0..6 {
                h[(r, N_PARAMS + r)] = -1.0;
            }
        }
        let sig = [self.cfg.force_sigma_n, self.cfg.torque_sigma_nm];
        let mut w = [0.0; 6];
        let scale = if loaded {
            1.0
        } else {
            self.cfg.unloaded_weight
        };
        for r in 0..6 {
            w[r] = scale / (sig[r / 3] * sig[r / 3]);
        }
        // Huber's scale is that of the smoothed rows; an unloaded row is raw, its noise the
        // sensor's own, and it is taken at that weight.
        if let (Some(theta), true) = (self.theta, self.cfg.huber_k > 0.0 && loaded) {
            let res = y - h * theta;
            let mut abs_sum = [0.0; 2];
            for r in 0..6 {
                let z = res[r].abs() / sig[r / 3];
                abs_sum[r / 3] += z;
                let zs = z / self.scale[r / 3];
                if zs > self.cfg.huber_k {
                    w[r] *= self.cfg.huber_k / zs;
                }
            }
            // Mean |z| of a Gaussian is 0.80 σ: a slowly adapting scale per row type.
            for (s, a) in self.scale.iter_mut().zip(abs_sum) {
                *s = 0.98 * *s + 0.02 * (a / 3.0 / 0.80).max(1e-6);
            }
        }
        let lam = self.cfg.forgetting;
        let mut hw = h.transpose();
        for (r, wr) in w.iter().enumerate() {
            let mut col = hw.column_mut(r);
            col *= *wr;
        }
        self.info = self.info * lam + hw * h;
        self.rhs = self.rhs * lam + hw * y;
        self.yy = self.yy * lam + (0..6).map(|r| w[r] * y[r] * y[r]).sum::<f64>();
        self.rows = self.rows * lam + 6.0;
        if !loaded {
            return;
        }
        self.samples += 1;
        if self.cfg.huber_k > 0.0 && self.samples >= HUBER_START {
            self.since_refresh += 1;
            if self.theta.is_none() || self.since_refresh >= REFRESH {
                self.since_refresh = 0;
                if let Some((theta, _)) = self.solve() {
                    if self.theta.is_none() {
                        // Start the scale from the residuals of the first fit.
                        let s = self.residual_variance(&theta).sqrt();
                        self.scale = [s.max(1e-6); 2];
                    }
                    self.theta = Some(theta);
                }
            }
        }
    }

    fn n_unknowns(&self) -> usize {
        if self.cfg.estimate_bias {
            N_UNKNOWNS
        } else {
            N_PARAMS
        }
    }

    /// Weighted residual variance per row of `theta` (σ̂²).
    fn residual_variance(&self, theta: &Theta) -> f64 {
        // yᵀWy − 2θᵀb + θᵀNθ, the weighted residual sum.
        let rss = self.yy - 2.0 * theta.dot(&self.rhs) + (theta.transpose() * self.info * theta)[0];
        let dof = (self.rows - self.n_unknowns() as f64).max(1.0);
        (rss.max(0.0) / dof).max(1e-300)
    }

    /// Solve the normal equations: θ and N⁻¹ (None if the system is singular even with the
    /// ridge, i.e. no samples).
    fn solve(&self) -> Option<(Theta, Info)> {
        // The prior's weight is relative to the rows' real scatter (σ̂² per unit row weight,
        // which model errors can make far from the sensor's spec): fit, measure, refit.
        let (theta, _) = self.solve_with(1.0)?;
        self.solve_with(self.residual_variance(&theta))
    }

    /// Solve with the bias prior in units of `row_variance` (σ̂²).
    fn solve_with(&self, row_variance: f64) -> Option<(Theta, Info)> {
        let n = self.n_unknowns();
        let mut info = self.info;
        let max_diag = (0..n).map(|j| info[(j, j)]).fold(0.0, f64::max);
        if max_diag.is_nan() || max_diag <= 0.0 || !max_diag.is_finite() {
            return None;
        }
        // The rows overcount their information by their overlap κ, so a prior of precision
        // 1/σ_b² enters the normal equations as κ·σ̂²/σ_b².
        let kappa = self.cfg.rows_per_sample.max(1.0) * row_variance * self.cfg.bias_prior_weight;
        for j in 0..N_UNKNOWNS {
            if j < n {
                info[(j, j)] += 1e-12 * max_diag;
                if j >= N_PARAMS {
                    let sb = self.cfg.bias_prior[(j >= N_PARAMS + 3) as usize];
                    // A zero spread pins the component at zero.
                    info[(j, j)] += if sb > 0.0 {
                        kappa / (sb * sb)
                    } else {
                        1e6 * max_diag
                    };
                }
            } else {
                // Unused unknowns (bias off) pinned at zero.
                info[(j, j)] = 1.0;
            }
        }
        let chol = info.cholesky()?;
        let inv = chol.inverse();
        let theta = inv * self.rhs;
        Some((theta, inv))
    }

    /// The current estimate (raw, before the physical projection) and its covariance.
    pub fn estimate(&self) -> Option<RawEstimate> {
        let (theta, inv) = self.solve()?;
        let var = self.residual_variance(&theta);
        Some(RawEstimate {
            phi: theta.fixed_rows::<N_PARAMS>(0).into_owned(),
            bias: theta.fixed_rows::<6>(N_PARAMS).into_owned(),
            covariance: inv * (var * self.cfg.rows_per_sample.max(1.0)),
            residual_sigma: var.sqrt(),
            samples: self.samples,
        })
    }

    /// The accumulated information matrix Σ HᵀWH (unknowns φ then bias).
    pub fn information(&self) -> &Info {
        &self.info
    }
}

/// A least-squares estimate straight from the normal equations.
#[derive(Clone, Debug)]
pub struct RawEstimate {
    /// φ of the object about the sensor origin, sensor axes.
    pub phi: Params,
    /// Residual bias of the reading (zeros if not estimated).
    pub bias: Vector6<f64>,
    /// Covariance of [φ; bias].
    pub covariance: Info,
    /// Residual standard deviation in units of the row noise (1 = the sensor's noise alone).
    pub residual_sigma: f64,
    /// F/T samples used.
    pub samples: usize,
}

impl RawEstimate {
    /// Mass [kg].
    pub fn mass_kg(&self) -> f64 {
        self.phi[0]
    }
    /// CoM in the sensor frame [m].
    pub fn com_m(&self) -> Vector3<f64> {
        Vector3::new(self.phi[1], self.phi[2], self.phi[3]) / self.phi[0]
    }
    /// Standard deviation of the mass [kg].
    pub fn mass_std_kg(&self) -> f64 {
        self.covariance[(0, 0)].sqrt()
    }
    /// Standard deviation of the CoM per axis [m] (linearized c = m·c / m).
    pub fn com_std_m(&self) -> Vector3<f64> {
        let m = self.phi[0];
        let c = self.com_m();
        let mut out = Vector3::zeros();
        for i in 0..3 {
            // ∂c_i/∂m = −c_i/m, ∂c_i/∂(mc_i) = 1/m.
            let j = [-c[i] / m, 1.0 / m];
            let idx = [0, 1 + i];
            let mut v = 0.0;
            for a in 0..2 {
                for b in 0..2 {
                    v += j[a] * j[b] * self.covariance[(idx[a], idx[b])];
                }
            }
            out[i] = v.max(0.0).sqrt();
        }
        out
    }
    /// Inertia about the CoM, sensor axes (raw: may be unphysical).
    pub fn inertia_com(&self) -> Matrix3<f64> {
        let (m, c) = (self.phi[0], self.com_m());
        origin_inertia(&self.phi) - m * (Matrix3::identity() * c.norm_squared() - c * c.transpose())
    }
    /// Largest standard deviation of the six inertia parameters [kg·m²].
    pub fn inertia_std_kg_m2(&self) -> f64 {
        (4..N_PARAMS)
            .map(|j| self.covariance[(j, j)].max(0.0).sqrt())
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::regressor::params;
    use tossnet_sim::rng::Rng;

    fn config(widen: f64, weight: f64) -> EstimatorConfig {
        EstimatorConfig {
            force_sigma_n: 0.06,
            torque_sigma_nm: 0.0015,
            rows_per_sample: 10.0,
            estimate_bias: true,
            bias_prior: [0.01 * widen, 2e-4 * widen],
            bias_prior_weight: weight,
            forgetting: 1.0,
            huber_k: 0.0,
            unloaded_weight: 0.5,
        }
    }

    /// A held object's readings while the sensor tilts a little and accelerates: weight and
    /// bias are hard to tell apart, so the bias prior matters.
    fn fit(cfg: EstimatorConfig) -> RawEstimate {
        fit_with(cfg, 0).0
    }

    /// As [`fit`], then `unloaded` noisy readings of the gripper alone (the object gone, the
    /// sensor still); also the true mass.
    fn fit_with(cfg: EstimatorConfig, unloaded: usize) -> (RawEstimate, f64) {
        let tool = params(0.9, &Vector3::new(0.0, 0.0, 0.06), &Matrix3::identity());
        let phi = params(
            0.2,
            &Vector3::new(0.01, -0.005, 0.16),
            &(Matrix3::identity() * 1e-4),
        );
        let bias = Vector6::new(0.012, -0.008, 0.015, 1e-4, -2e-4, 1e-4);
        let mut est = Estimator::new(cfg, tool);
        let mut rng = Rng::new(7);
        for k in 0..500 {
            let t = k as f64 * 0.002;
            let a_minus_g = Vector3::new(0.4 * (3.0 * t).sin(), 0.3 * t, 9.81 + 2.0 * t * t);
            let w = Vector3::new(0.2 * t, -0.1, 0.3 * (2.0 * t).cos());
            let alpha = Vector3::new(0.2, 0.0, -0.6 * (2.0 * t).sin());
            let motion = SensorMotion::instant(a_minus_g, w, alpha);
            let a = regressor_from_outer(&motion.a_minus_g, &motion.alpha, &motion.w_outer);
            let noise = Vector6::from_fn(|r, _| rng.gauss(if r < 3 { 0.02 } else { 5e-4 }));
            let reading = -(a * (phi + tool)) + bias + noise;
            est.push(&motion, &reading);
        }
        let still = SensorMotion::instant(
            Vector3::new(0.0, 0.0, 9.81),
            Vector3::zeros(),
            Vector3::zeros(),
        );
        let a = regressor_from_outer(&still.a_minus_g, &still.alpha, &still.w_outer);
        for _ in 0..unloaded {
            let noise = Vector6::from_fn(|r, _| rng.gauss(if r < 3 { 0.02 } else { 5e-4 }));
            est.push_unloaded(&still, &(-(a * tool) + bias + noise));
        }
        (est.estimate().unwrap(), phi[0])
    }

    /// Readings of the gripper alone after the object has left inform the bias only: they do
    /// not count as samples, and with enough of them the bias is the reading's own and the
    /// mass no longer pays for the window's confusion of weight and bias.
    #[test]
    fn readings_without_the_object_pin_the_bias_and_free_the_mass() {
        let (window, m) = fit_with(config(1.0, 1.0), 0);
        let (pinned, _) = fit_with(config(1.0, 1.0), 2000);
        assert_eq!(window.samples, pinned.samples);
        let bias_z = 0.015;
        assert!(
            (pinned.bias[2] - bias_z).abs() < 0.2 * (window.bias[2] - bias_z).abs(),
            "bias z: window {} pinned {}",
            window.bias[2],
            pinned.bias[2]
        );
        let err = |e: &RawEstimate| (e.mass_kg() - m).abs();
        assert!(
            err(&pinned) < 0.5 * err(&window),
            "mass error: window {} pinned {}",
            err(&window),
            err(&pinned)
        );
        assert!(pinned.mass_std_kg() < window.mass_std_kg());
    }

    /// The prior's weight scales its precision: a weight w with spread σ_b is the spread
    /// σ_b/√w taken at face value, to rounding. The stiffer the prior, the closer to zero the
    /// fitted bias.
    #[test]
    fn the_bias_priors_weight_scales_its_precision() {
        let weighted = fit(config(1.0, 0.35));
        let widened = fit(config(1.0 / 0.35f64.sqrt(), 1.0));
        let d = (weighted.phi - widened.phi).norm() + (weighted.bias - widened.bias).norm();
        assert!(d < 1e-9 * weighted.phi.norm(), "{d}");
        let stiff = fit(config(1.0, 1e4));
        let loose = fit(config(1.0, 1e-4));
        let fz = |e: &RawEstimate| e.bias[2].abs();
        assert!(
            fz(&stiff) < 0.1 * fz(&weighted),
            "{} {}",
            fz(&stiff),
            fz(&weighted)
        );
        assert!(
            fz(&weighted) < fz(&loose),
            "{} {}",
            fz(&weighted),
            fz(&loose)
        );
    }
}
