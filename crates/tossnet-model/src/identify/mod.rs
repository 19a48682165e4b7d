//! Streaming identification of the held object's mass, CoM and inertia from the robot's own
//! streams: the raw 1 kHz wrist F/T and the 500 Hz TCP pose and twist.
//!
//! The F/T reading of a rigid tool is linear in its inertial parameters (Atkeson, An &
//! Hollerbach 1986; [`regressor`]): reading = −A(a − g, ω, α)·(φ_gripper + φ_object) + bias.
//! The gripper's φ is the robot's tool data ([`ToolModel`]); the object's φ and, optionally,
//! the bias are fitted by streaming weighted least squares ([`estimator`]) on both sides of the
//! equation smoothed by one filter, whose slope gives the accelerations from the twist stream
//! ([`kinematics`]). The estimate is made physical ([`physical`]) and comes
//! with its covariance, from which it is decided whether the toss excited the inertia at all.
//!
//! [`PayloadIdentifier`] is the streaming front-end: robot and F/T samples are pushed as they
//! arrive (each stream in time order); one regression row is made per robot sample, once both
//! streams have passed it by the smoother's half window, and [`PayloadIdentifier::finish`]
//! makes the rest with the windows ending at the last samples. Buffers are reserved at construction; pushing
//! does not allocate. [`dataset`] runs it over a dataset's tosses and scores it against the
//! truth (`tossnet identify`), beside the Cramér–Rao bound of the same samples ([`bound`]).

pub mod bound;
pub mod dataset;
pub mod estimator;
pub mod kinematics;
pub mod physical;
pub mod regressor;
pub mod release;

use crate::data::compensation::ToolModel;
use estimator::{Estimator, EstimatorConfig, RawEstimate};
use kinematics::Smoother;
use nalgebra::{Quaternion, UnitQuaternion, Vector3, Vector6};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use tossnet_sim::config::SensorConfig;

/// Why no estimate could be made.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum IdentifyError {
    /// A sample holds NaN or Inf.
    #[error("{stream} sample at t = {t_s} s is not finite")]
    NonFinite {
        /// "robot" or "ft".
        stream: &'static str,
        /// Its time stamp.
        t_s: f64,
    },
    /// A stream went back in time.
    #[error("{stream} time stamps are not increasing at t = {t_s} s")]
    NotIncreasing {
        /// "robot" or "ft".
        stream: &'static str,
        /// The offending stamp.
        t_s: f64,
    },
    /// Too little usable data, or the fit does not determine what was asked.
    #[error("unobserved: {0}")]
    Unobserved(String),
}

/// Settings of the identification (hyperparameters; the sensor noise comes from the dataset).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IdentifyConfig {
    /// Half-width of the smoothing window [s].
    pub half_window_s: f64,
    /// How much the F/T reading lags the robot stream [s] (its filter, transport, a clock
    /// offset). None: what the caller derives from the sensor (for a continuous first-order
    /// low-pass 1/(2π f_c), [`lowpass_delay_s`]; for simulated data see
    /// [`dataset::identifier`]).
    pub delay_s: Option<f64>,
    /// How much older than the velocities the accelerations in the reading are [s] (None:
    /// what the caller derives; 0 for a real sensor).
    pub acceleration_lag_s: Option<f64>,
    /// Fit the residual F/T bias too (6 more unknowns), with the sensor's residual-bias
    /// spread (`sensor.ft_bias_*`) as its prior.
    pub estimate_bias: bool,
    /// Weight of that prior against the regression rows: 1 takes the spread at face value,
    /// less lets the fitted bias take up more of what stays constant over a toss. Default
    /// 0.35, chosen on O_s's validation split (docs/identification.md): slow errors of the
    /// quantized, filtered reading look like bias too.
    pub bias_prior_weight: f64,
    /// Forgetting factor per F/T sample (1: none; 0.998 at 1 kHz ≈ a 0.5 s memory).
    pub forgetting: f64,
    /// Huber threshold in residual standard deviations (0: plain weighted least squares).
    pub huber_k: f64,
    /// Fewest regression rows (robot samples) for an estimate.
    pub min_samples: usize,
    /// The inertia counts as observed when its parameters' largest standard deviation is below
    /// this fraction of the mean principal moment.
    pub inertia_observed_ratio: f64,
    /// Samples of either stream timed before this [s, relative to release] are ignored: the
    /// start of a predictor's input window shorter than the recorded streams, so that it
    /// identifies from what it sees (None: every sample).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from_s: Option<f64>,
    /// Also use the F/T stream after the open command, once the object has left the hand
    /// (the gripper and the bias alone: [`release::unloaded_samples`]), so that the bias is
    /// pinned by a reading without the object. The estimate is then ready only at the end of
    /// that stream (50 ms after the command), not at release: off by default, and for the
    /// predictors at release.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub after_release: bool,
}

impl Default for IdentifyConfig {
    fn default() -> Self {
        Self {
            half_window_s: 0.02,
            delay_s: None,
            acceleration_lag_s: None,
            estimate_bias: true,
            bias_prior_weight: 0.35,
            forgetting: 1.0,
            huber_k: 1.5,
            min_samples: 50,
            inertia_observed_ratio: 0.3,
            from_s: None,
            after_release: false,
        }
    }
}

impl IdentifyConfig {
    /// The estimator's settings for a sensor: rows weighted by its white noise and
    /// quantization (floors keep an ideal sensor's force/torque ratio at 40 m, the default's).
    pub fn estimator(&self, sensor: &SensorConfig) -> EstimatorConfig {
        let sigma =
            |noise: f64, res: f64, floor: f64| (noise * noise + res * res / 12.0).sqrt().max(floor);
        EstimatorConfig {
            force_sigma_n: sigma(sensor.ft_noise_force_n, sensor.ft_resolution_force_n, 1e-3),
            torque_sigma_nm: sigma(
                sensor.ft_noise_torque_nm,
                sensor.ft_resolution_torque_nm,
                2.5e-5,
            ),
            rows_per_sample: self.half_window_s * sensor.robot_rate_hz,
            estimate_bias: self.estimate_bias,
            bias_prior: [sensor.ft_bias_force_n, sensor.ft_bias_torque_nm],
            bias_prior_weight: self.bias_prior_weight,
            forgetting: self.forgetting,
            huber_k: self.huber_k,
            unloaded_weight: if sensor.ft_rate_hz > 0.0 {
                sensor.robot_rate_hz / sensor.ft_rate_hz
            } else {
                1.0
            },
        }
    }
}

/// The low-frequency delay of a first-order low-pass of corner `f_c_hz`: 1/(2π f_c) for a
/// continuous filter, or, run at a step `dt_s`, (1 − a)/a·dt with a = 1 − e^(−2π f_c dt)
/// (the discrete filter y += a·(x − y)). 0 when there is no filter.
pub fn lowpass_delay_s(f_c_hz: f64, dt_s: Option<f64>) -> f64 {
    if f_c_hz <= 0.0 {
        return 0.0;
    }
    match dt_s {
        None => 1.0 / (std::f64::consts::TAU * f_c_hz),
        Some(dt) => {
            let a = 1.0 - (-std::f64::consts::TAU * f_c_hz * dt).exp();
            (1.0 - a) / a * dt
        }
    }
}

/// The sensor's range [Fx/Fy, Fz, torque], as [`saturated`] takes it.
pub(crate) fn ft_range(sensor: &SensorConfig) -> [f64; 3] {
    [
        sensor.ft_range_fxy_n,
        sensor.ft_range_fz_n,
        sensor.ft_range_torque_nm,
    ]
}

/// Whether a channel of `wrench` sits at the sensor's `range` ([`ft_range`]): the reading is
/// clipped there and must not be used.
pub(crate) fn saturated(range: &[f64; 3], wrench: &[f64; 6]) -> bool {
    let lim = |i: usize| match i {
        0 | 1 => range[0],
        2 => range[1],
        _ => range[2],
    };
    (0..6).any(|i| wrench[i].abs() >= lim(i) * (1.0 - 1e-6))
}

/// A physically consistent estimate of the held object, with its uncertainty.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PayloadEstimate {
    /// Mass [kg].
    pub mass_kg: f64,
    /// Its standard deviation [kg].
    pub mass_std_kg: f64,
    /// CoM in the TCP (gripper) frame [m].
    pub com_in_tcp_m: [f64; 3],
    /// Its standard deviation per axis [m].
    pub com_std_m: [f64; 3],
    /// Inertia about the CoM, TCP axes, projected to be physical [kg·m²].
    pub inertia_com_tcp_kg_m2: [[f64; 3]; 3],
    /// Its principal moments, ascending [kg·m²].
    pub principal_moments_kg_m2: [f64; 3],
    /// Largest standard deviation of the six inertia parameters [kg·m²].
    pub inertia_std_kg_m2: f64,
    /// Standard deviation of each of the ten parameters φ = [m, m·c (3), I (6)] about the
    /// sensor origin in sensor axes [kg, kg·m, kg·m²]: which ones this toss excited.
    pub param_std: [f64; 10],
    /// Whether the toss excited the inertia enough to estimate it (see
    /// [`IdentifyConfig::inertia_observed_ratio`]); if not, use a prior instead.
    pub inertia_observed: bool,
    /// Whether the raw inertia had to be projected to be physical.
    pub inertia_projected: bool,
    /// Estimated residual F/T bias [N, N·m] (zeros if not estimated).
    pub bias: [f64; 6],
    /// Residual standard deviation in units of the sensor noise.
    pub residual_sigma: f64,
    /// Regression rows used (one per robot sample).
    pub samples: usize,
    /// F/T samples left out because a channel sat at the sensor's range.
    pub saturated: usize,
}

/// The streaming identifier (see the module docs).
#[derive(Clone, Debug)]
pub struct PayloadIdentifier {
    cfg: IdentifyConfig,
    smoother: Smoother,
    est: Estimator,
    /// Times of the rows still to make (one per robot sample, shifted by the delay).
    pending: VecDeque<f64>,
    delay_s: f64,
    sensor_in_tcp_m: Vector3<f64>,
    range: [f64; 3],
    saturated: usize,
    last_robot_t: f64,
    last_ft_t: f64,
}

impl PayloadIdentifier {
    /// An identifier for the gripper `tool` on a sensor described by `sensor`, whose reading
    /// lags the robot stream by `default_delay_s` unless the config sets the delay, and holds
    /// accelerations `acceleration_lag_s` older still (see [`Smoother::new`]).
    pub fn new(
        cfg: IdentifyConfig,
        tool: &ToolModel,
        sensor: &SensorConfig,
        default_delay_s: f64,
        acceleration_lag_s: f64,
    ) -> Self {
        let v3 = |a: [f64; 3]| Vector3::new(a[0], a[1], a[2]);
        let s = v3(tool.sensor_in_tcp_m);
        // The gripper's φ about the sensor origin, in the sensor (= TCP) axes.
        let tool_phi = regressor::params(
            tool.mass_kg,
            &(v3(tool.com_in_tcp_m) - s),
            &tool.inertia_com(),
        );
        let delay_s = cfg.delay_s.unwrap_or(default_delay_s);
        let acceleration_lag_s = cfg.acceleration_lag_s.unwrap_or(acceleration_lag_s);
        let pending_cap =
            (2.0 * (2.0 * cfg.half_window_s + delay_s + acceleration_lag_s) * sensor.robot_rate_hz)
                .ceil() as usize
                + 16;
        Self {
            cfg,
            smoother: Smoother::new(
                cfg.half_window_s,
                delay_s,
                acceleration_lag_s,
                sensor.robot_rate_hz,
                sensor.ft_rate_hz,
                s,
            ),
            est: Estimator::new(cfg.estimator(sensor), tool_phi),
            pending: VecDeque::with_capacity(pending_cap),
            delay_s,
            sensor_in_tcp_m: s,
            range: ft_range(sensor),
            saturated: 0,
            last_robot_t: f64::NEG_INFINITY,
            last_ft_t: f64::NEG_INFINITY,
        }
    }

    /// Forget the toss so far.
    pub fn reset(&mut self) {
        self.smoother.reset();
        self.est.reset();
        self.pending.clear();
        self.saturated = 0;
        self.last_robot_t = f64::NEG_INFINITY;
        self.last_ft_t = f64::NEG_INFINITY;
    }

    /// Whether a sample at `t_s` lies before the window's start (`IdentifyConfig::from_s`):
    /// checked for order like any sample, then ignored.
    fn before_window(&self, t_s: f64) -> bool {
        self.cfg.from_s.is_some_and(|from| t_s < from)
    }

    /// Add a robot sample: TCP pose (x y z qw qx qy qz, world) and twist (v, ω; world).
    pub fn push_robot(
        &mut self,
        t_s: f64,
        pose: &[f64; 7],
        twist: &[f64; 6],
    ) -> Result<(), IdentifyError> {
        if !t_s.is_finite() || pose.iter().chain(twist).any(|x| !x.is_finite()) {
            return Err(IdentifyError::NonFinite {
                stream: "robot",
                t_s,
            });
        }
        if t_s <= self.last_robot_t {
            return Err(IdentifyError::NotIncreasing {
                stream: "robot",
                t_s,
            });
        }
        self.last_robot_t = t_s;
        if self.before_window(t_s) {
            return Ok(());
        }
        let q =
            UnitQuaternion::from_quaternion(Quaternion::new(pose[3], pose[4], pose[5], pose[6]));
        self.smoother.push_robot(
            t_s,
            &q,
            &Vector3::new(twist[0], twist[1], twist[2]),
            &Vector3::new(twist[3], twist[4], twist[5]),
        );
        if self.pending.len() == self.pending.capacity() {
            // The F/T stream stalled: make the oldest row with what there is.
            self.process_front();
        }
        self.pending.push_back(t_s + self.delay_s);
        self.drain(false);
        Ok(())
    }

    /// Add an F/T reading (sensor frame; torque about the sensor origin).
    pub fn push_ft(&mut self, t_s: f64, wrench: &[f64; 6]) -> Result<(), IdentifyError> {
        if !t_s.is_finite() || wrench.iter().any(|x| !x.is_finite()) {
            return Err(IdentifyError::NonFinite { stream: "ft", t_s });
        }
        if t_s <= self.last_ft_t {
            return Err(IdentifyError::NotIncreasing { stream: "ft", t_s });
        }
        self.last_ft_t = t_s;
        if self.before_window(t_s) {
            return Ok(());
        }
        // A channel at the range limit is clipped: flag the sample, do not use it.
        if saturated(&self.range, wrench) {
            self.saturated += 1;
            return Ok(());
        }
        self.smoother
            .push_ft(t_s, &Vector6::from_column_slice(wrench));
        self.drain(false);
        Ok(())
    }

    fn process_front(&mut self) {
        if let Some(t) = self.pending.pop_front() {
            if let Some((m, y)) = self.smoother.at(t) {
                self.est.push(&m, &y);
            }
            self.smoother.forget_before(t);
        }
    }

    fn drain(&mut self, all: bool) {
        while let Some(&t) = self.pending.front() {
            if !(all || self.smoother.ready_for(t)) {
                break;
            }
            self.process_front();
        }
    }

    /// The raw (unprojected) least-squares estimate of the samples used so far.
    pub fn raw(&self) -> Option<RawEstimate> {
        self.est.estimate()
    }

    /// Its settings.
    pub fn config(&self) -> &IdentifyConfig {
        &self.cfg
    }

    /// Add an F/T reading taken after the object left the hand, the sensor moving as
    /// `motion` (sensor frame): it informs the bias only ([`release::unloaded_samples`]).
    pub fn push_unloaded(&mut self, motion: &kinematics::SensorMotion, reading: &Vector6<f64>) {
        self.est.push_unloaded(motion, reading);
    }

    /// Use the F/T samples still waiting (the window ends at the last robot sample) and
    /// return the estimate. The identifier can keep streaming afterwards only after `reset`.
    pub fn finish(&mut self) -> Result<PayloadEstimate, IdentifyError> {
        self.drain(true);
        let n = self.est.samples();
        if n < self.cfg.min_samples {
            return Err(IdentifyError::Unobserved(format!(
                "{n} usable samples ({} F/T saturated), at least {} needed",
                self.saturated, self.cfg.min_samples
            )));
        }
        let raw = self
            .est
            .estimate()
            .ok_or_else(|| IdentifyError::Unobserved("the fit is singular".into()))?;
        let m = raw.mass_kg();
        if m.is_nan() || m <= 0.0 || !m.is_finite() || raw.mass_std_kg() > 0.5 * m {
            return Err(IdentifyError::Unobserved(format!(
                "mass {m:.4} ± {:.4} kg is not a positive estimate",
                raw.mass_std_kg()
            )));
        }
        let com_s = raw.com_m();
        let ic = raw.inertia_com();
        let floor = 1e-9;
        let (inertia, moments, projected) = physical::project_inertia(&ic, floor);
        let mean_moment = moments.sum() / 3.0;
        let istd = raw.inertia_std_kg_m2();
        let c = com_s + self.sensor_in_tcp_m;
        let cs = raw.com_std_m();
        Ok(PayloadEstimate {
            mass_kg: m,
            mass_std_kg: raw.mass_std_kg(),
            com_in_tcp_m: [c.x, c.y, c.z],
            com_std_m: [cs.x, cs.y, cs.z],
            inertia_com_tcp_kg_m2: std::array::from_fn(|r| {
                std::array::from_fn(|k| inertia[(r, k)])
            }),
            principal_moments_kg_m2: [moments.x, moments.y, moments.z],
            inertia_std_kg_m2: istd,
            param_std: std::array::from_fn(|j| raw.covariance[(j, j)].max(0.0).sqrt()),
            inertia_observed: istd.is_finite()
                && istd < self.cfg.inertia_observed_ratio * mean_moment,
            inertia_projected: projected,
            bias: std::array::from_fn(|i| raw.bias[i]),
            residual_sigma: raw.residual_sigma,
            samples: n,
            saturated: self.saturated,
        })
    }
}

/// One toss's robot and F/T streams held whole, to find the lag between them: the reading at
/// F/T time t + lag answers the motion at robot time t. The residual of the identification's
/// weighted least-squares fit (object and bias free, plain squares: no Huber weights, so the
/// objective is smooth in the lag) is least where the streams are aligned — the F/T clock's
/// offset to the robot's, plus the reading's own latency (`tossnet import` aligns a recorded
/// session's clocks with it).
#[derive(Clone, Debug)]
pub struct LagFit {
    smoother: Smoother,
    est: EstimatorConfig,
    tool_phi: regressor::Params,
}

impl LagFit {
    /// `robot`: (t, TCP pose x y z qw qx qy qz, twist v ω), world frame; `ft`: (t, reading in
    /// the sensor frame); each in time order.
    pub fn new(
        cfg: &IdentifyConfig,
        tool: &ToolModel,
        sensor: &SensorConfig,
        robot: &[(f64, [f64; 7], [f64; 6])],
        ft: &[(f64, [f64; 6])],
    ) -> Self {
        let v3 = |a: [f64; 3]| Vector3::new(a[0], a[1], a[2]);
        let s = v3(tool.sensor_in_tcp_m);
        let mut smoother = Smoother::new(
            cfg.half_window_s,
            0.0,
            0.0,
            sensor.robot_rate_hz,
            sensor.ft_rate_hz,
            s,
        );
        smoother.reserve(robot.len(), ft.len());
        for (t, p, w) in robot {
            let q = UnitQuaternion::from_quaternion(Quaternion::new(p[3], p[4], p[5], p[6]));
            smoother.push_robot(
                *t,
                &q,
                &Vector3::new(w[0], w[1], w[2]),
                &Vector3::new(w[3], w[4], w[5]),
            );
        }
        for (t, y) in ft {
            smoother.push_ft(*t, &Vector6::from_column_slice(y));
        }
        let mut est = cfg.estimator(sensor);
        est.huber_k = 0.0;
        Self {
            smoother,
            est,
            tool_phi: regressor::params(
                tool.mass_kg,
                &(v3(tool.com_in_tcp_m) - s),
                &tool.inertia_com(),
            ),
        }
    }

    /// The robot side of the rows at robot times `rows` (it does not depend on the lag);
    /// None if a row's window is not covered by the robot stream.
    pub fn rows(&self, rows: &[f64]) -> Option<Vec<(f64, kinematics::SensorMotion)>> {
        rows.iter()
            .map(|&t| self.smoother.motion_at(t).map(|m| (t, m)))
            .collect()
    }

    /// The fit's residual standard deviation (in units of the sensor noise) over `rows`
    /// ([`Self::rows`]) with the reading taken `lag_s` later; None if a row's window is not
    /// covered by the F/T stream or the fit is singular.
    pub fn residual(&self, rows: &[(f64, kinematics::SensorMotion)], lag_s: f64) -> Option<f64> {
        let mut est = Estimator::new(self.est, self.tool_phi);
        for (t, m) in rows {
            est.push(m, &self.smoother.reading_at(t + lag_s)?);
        }
        est.estimate().map(|e| e.residual_sigma)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;
    use tossnet_sim::math::gravity_world;

    fn tool() -> ToolModel {
        ToolModel {
            mass_kg: 0.9,
            com_in_tcp_m: [0.0, 0.001, -0.06],
            inertia_diag_kg_m2: [1.5e-3, 1.5e-3, 8e-4],
            inertia_offdiag_kg_m2: [0.0; 3],
            sensor_in_tcp_m: [0.0, 0.0, -0.15],
        }
    }

    /// Streams of a translating, non-rotating hand holding an object of mass `m` with its CoM
    /// at `c` (TCP frame), for `duration_s` before t = 0: exact readings from the regressor.
    fn translating_toss(id: &mut PayloadIdentifier, m: f64, c: Vector3<f64>, duration_s: f64) {
        let t = tool();
        let s = Vector3::from(t.sensor_in_tcp_m);
        let rot = UnitQuaternion::from_euler_angles(0.3, -0.2, 0.5);
        let phi = regressor::params(
            t.mass_kg,
            &(Vector3::from(t.com_in_tcp_m) - s),
            &Matrix3::from_diagonal(&Vector3::from(t.inertia_diag_kg_m2)),
        ) + regressor::params(
            m,
            &(c - s),
            &Matrix3::from_diagonal(&Vector3::new(2e-4, 3e-4, 4e-4)),
        );
        // Velocity v(t) and acceleration a(t) of a smooth, direction-changing translation.
        let vel = |t: f64| {
            Vector3::new(
                0.6 * (5.0 * t).sin(),
                0.5 * (4.0 * t).cos(),
                0.3 * (3.0 * t).sin(),
            )
        };
        let acc = |t: f64| {
            Vector3::new(
                3.0 * (5.0 * t).cos(),
                -2.0 * (4.0 * t).sin(),
                0.9 * (3.0 * t).cos(),
            )
        };
        let reading = |t: f64| {
            let a = regressor::regressor(
                &(rot.inverse() * (acc(t) - gravity_world())),
                &Vector3::zeros(),
                &Vector3::zeros(),
            );
            -(a * phi)
        };
        let (n_r, n_f) = (
            (duration_s * 500.0) as usize,
            (duration_s * 1000.0) as usize,
        );
        let (mut kr, mut kf) = (0, 0);
        let q = rot.into_inner();
        while kr <= n_r || kf <= n_f {
            let (tr, tf) = (
                -duration_s + kr as f64 / 500.0 - 3e-4,
                -duration_s + kf as f64 / 1000.0 - 1e-4,
            );
            if kf > n_f || (kr <= n_r && tr <= tf) {
                let v = vel(tr);
                id.push_robot(
                    tr,
                    &[0.0, 0.0, 0.0, q.w, q.i, q.j, q.k],
                    &[v.x, v.y, v.z, 0.0, 0.0, 0.0],
                )
                .unwrap();
                kr += 1;
            } else {
                let r = reading(tf);
                id.push_ft(tf, &std::array::from_fn(|i| r[i])).unwrap();
                kf += 1;
            }
        }
    }

    fn exact_sensor() -> SensorConfig {
        SensorConfig {
            ft_lowpass_hz: 0.0,
            ft_bias_force_n: 0.0,
            ft_bias_torque_nm: 0.0,
            ..SensorConfig::default()
        }
    }

    /// The default identifier on an exact sensor, no latency.
    fn exact_identifier() -> PayloadIdentifier {
        PayloadIdentifier::new(
            IdentifyConfig::default(),
            &tool(),
            &exact_sensor(),
            0.0,
            0.0,
        )
    }

    /// Exact readings of a translating hand: mass and CoM come back to the smoother's
    /// quadrature error, and with no rotation the inertia is reported unobserved.
    #[test]
    fn recovers_mass_and_com_and_reports_an_unexcited_inertia_as_unobserved() {
        let mut id = exact_identifier();
        let c = Vector3::new(0.012, -0.004, 0.031);
        translating_toss(&mut id, 0.21, c, 1.0);
        let e = id.finish().unwrap();
        assert!((e.mass_kg - 0.21).abs() < 1e-4 * 0.21, "{}", e.mass_kg);
        assert!(
            (Vector3::from(e.com_in_tcp_m) - c).norm() < 1e-5,
            "{:?}",
            e.com_in_tcp_m
        );
        assert!(!e.inertia_observed, "{e:?}");
        assert!(e.mass_std_kg.is_finite() && e.com_std_m.iter().all(|s| s.is_finite()));
    }

    #[test]
    fn too_short_a_stream_is_unobserved_not_nan() {
        let mut id = exact_identifier();
        translating_toss(&mut id, 0.21, Vector3::zeros(), 0.05);
        match id.finish() {
            Err(IdentifyError::Unobserved(msg)) => assert!(msg.contains("usable samples"), "{msg}"),
            other => panic!("{other:?}"),
        }
        // Nothing at all.
        id.reset();
        assert!(matches!(id.finish(), Err(IdentifyError::Unobserved(_))));
    }

    #[test]
    fn non_finite_and_backward_samples_are_errors() {
        let mut id = exact_identifier();
        let e = id
            .push_ft(-0.5, &[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0])
            .unwrap_err();
        assert_eq!(
            e,
            IdentifyError::NonFinite {
                stream: "ft",
                t_s: -0.5
            }
        );
        id.push_robot(-0.5, &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], &[0.0; 6])
            .unwrap();
        let e = id
            .push_robot(-0.6, &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], &[0.0; 6])
            .unwrap_err();
        assert!(matches!(
            e,
            IdentifyError::NotIncreasing {
                stream: "robot",
                ..
            }
        ));
        // A reading at the range limit is flagged and left out.
        let range = SensorConfig::default().ft_range_fz_n;
        id.push_ft(-0.4, &[0.0, 0.0, range, 0.0, 0.0, 0.0]).unwrap();
        assert_eq!(id.saturated, 1);
    }
}
