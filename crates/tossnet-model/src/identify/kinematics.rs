//! The regressor's inputs and the reading, smoothed by one and the same filter.
//!
//! The regressor needs the sensor origin's acceleration and the angular acceleration, which
//! the robot does not report: they come from the twist stream through a smoothing
//! differentiator — the derivative of a Hann-window average over ±`half_window_s` of the
//! samples joined linearly, integrated exactly on the irregular time stamps. Smoothing only the derivative biases the fit wherever
//! the motion changes faster than the window (a UR's velocity loop answers a planned
//! acceleration step within ~8 ms): the reading holds the fast change, the smoothed
//! acceleration does not. So *both sides* of y = A·φ are smoothed by the same kernel S: every
//! entry of A is linear in a handful of signals, and S is linear, so S[y] = S[A]·φ holds
//! exactly whatever the motion (S a smooth kernel, whose derivative filter is exactly the
//! derivative of its output; a local polynomial fit's slope is not):
//!
//! ```text
//! α_s        = d/dt ω_s                              → S′[ω_s]
//! (a − g)_s  = d/dt v_s + ω_s × v_s − Rᵀg            → S′[v_s] + S[ω_s × v_s] − S[Rᵀg]
//! ω_s ω_sᵀ   (every product in [ω]×[ω]× and [ω]×L(ω)) → S[ω_s ω_sᵀ]
//! ```
//!
//! with v_s = Rᵀ(v_tcp + ω × R·s) the sensor origin's velocity and ω_s = Rᵀω, both in the
//! sensor frame (Rᵀv̇ = d/dt(Rᵀv) + ω_s × Rᵀv), S′ the slope of the same local fit, and the
//! F/T reading smoothed by S over its own samples. The sensor's first-order low-pass
//! (corner f_c) acts on the reading only; at the frequencies S passes it is a delay of
//! 1/(2π f_c), applied to the robot side along with any other latency between the streams
//! (`delay_s`).
//!
//! Samples are kept in deques whose capacity is reserved at construction: pushing and
//! querying do not allocate.

use nalgebra::{Matrix3, SVector, UnitQuaternion, Vector3, Vector6};
use std::collections::VecDeque;

/// The robot-side signals per sample: v_s (3), ω_s (3), ω_s × v_s (3), Rᵀg (3), ω_s ω_sᵀ (6).
const N_ROBOT: usize = 18;
type RobotSignals = SVector<f64, N_ROBOT>;

/// The smoothed regressor inputs at one instant (sensor frame).
#[derive(Clone, Copy, Debug)]
pub struct SensorMotion {
    /// Sensor-origin acceleration minus gravity [m/s²].
    pub a_minus_g: Vector3<f64>,
    /// Angular acceleration [rad/s²].
    pub alpha: Vector3<f64>,
    /// ω ωᵀ (smoothed as a product) [rad²/s²].
    pub w_outer: Matrix3<f64>,
}

impl SensorMotion {
    /// The unsmoothed inputs of one instant.
    pub fn instant(a_minus_g: Vector3<f64>, w: Vector3<f64>, alpha: Vector3<f64>) -> Self {
        Self {
            a_minus_g,
            alpha,
            w_outer: w * w.transpose(),
        }
    }
}

/// The smoothing kernel S and its derivative at `t_eval` over `samples` (time order), the
/// samples joined linearly (first-order hold): S[x](t) = ∫ k(τ − t)·x(τ) dτ with the Hann
/// kernel k(s) = cos²(πs/2h)/h on [−h, h] (unit integral), and S[ẋ](t) = ∫ k(τ − t)·ẋ(τ) dτ,
/// both integrated exactly segment by segment. Since k vanishes at ±h, S[ẋ] is exactly the
/// derivative of S[x] (integration by parts), on any sampling — the property that keeps
/// S[y] = S[A]·φ exact. None unless the samples cover [t − h, t + h] with at least 5 inside.
fn hann<const D: usize>(
    samples: &VecDeque<(f64, SVector<f64, D>)>,
    t_eval: f64,
    h: f64,
) -> Option<(SVector<f64, D>, SVector<f64, D>)> {
    let n = samples.len();
    // Last sample at or before the window's start, first at or after its end.
    let a = samples
        .partition_point(|s| s.0 <= t_eval - h)
        .checked_sub(1)?;
    let b = samples.partition_point(|s| s.0 < t_eval + h);
    if b >= n || b < a + 6 {
        return None;
    }
    let pi = std::f64::consts::PI;
    let w = pi / h;
    // Antiderivatives of k(s) and of s·k(s).
    let k0 = |s: f64| (s + (w * s).sin() / w) / (2.0 * h);
    let k1 = |s: f64| (0.5 * s * s + s * (w * s).sin() / w + (w * s).cos() / (w * w)) / (2.0 * h);
    let (mut value, mut slope) = (SVector::<f64, D>::zeros(), SVector::<f64, D>::zeros());
    for i in a..b {
        let ((t0, x0), (t1, x1)) = (&samples[i], &samples[i + 1]);
        let dt = t1 - t0;
        if dt <= 0.0 {
            continue;
        }
        let (s0, s1) = ((t0 - t_eval).max(-h), (t1 - t_eval).min(h));
        if s1 <= s0 {
            continue;
        }
        let rate = (x1 - x0) / dt;
        let int_k = k0(s1) - k0(s0);
        // ∫ k(s)·(s − s_i) ds with s_i the segment's start.
        let int_ks = k1(s1) - k1(s0) - (t0 - t_eval) * int_k;
        value += x0 * int_k + rate * int_ks;
        slope += rate * int_k;
    }
    Some((value, slope))
}

/// Streaming two-sided smoother of the robot and F/T streams (see the module docs).
#[derive(Clone, Debug)]
pub struct Smoother {
    robot: VecDeque<(f64, RobotSignals)>,
    ft: VecDeque<(f64, Vector6<f64>)>,
    half_window_s: f64,
    delay_s: f64,
    acceleration_lag_s: f64,
    sensor_in_tcp_m: Vector3<f64>,
}

impl Smoother {
    /// A smoother for streams of about `robot_rate_hz` and `ft_rate_hz`, with the sensor
    /// origin at `sensor_in_tcp_m` in the TCP frame; the reading lags the robot stream by
    /// `delay_s`, and the accelerations it holds lag its velocities by `acceleration_lag_s`
    /// more (0 for a real sensor; half a step for a simulator that takes accelerations as
    /// backward differences over its step).
    pub fn new(
        half_window_s: f64,
        delay_s: f64,
        acceleration_lag_s: f64,
        robot_rate_hz: f64,
        ft_rate_hz: f64,
        sensor_in_tcp_m: Vector3<f64>,
    ) -> Self {
        let span = 2.0 * half_window_s + delay_s + acceleration_lag_s;
        Self {
            robot: VecDeque::with_capacity((2.0 * span * robot_rate_hz).ceil() as usize + 16),
            ft: VecDeque::with_capacity((2.0 * span * ft_rate_hz).ceil() as usize + 16),
            half_window_s,
            delay_s,
            acceleration_lag_s,
            sensor_in_tcp_m,
        }
    }

    /// Forget every sample (a new toss).
    pub fn reset(&mut self) {
        self.robot.clear();
        self.ft.clear();
    }

    /// Add a robot sample: TCP orientation (world) and twist (v, ω; world).
    pub fn push_robot(
        &mut self,
        t_s: f64,
        rotation: &UnitQuaternion<f64>,
        v_tcp: &Vector3<f64>,
        w: &Vector3<f64>,
    ) {
        let rt = rotation.inverse();
        let ws = rt * w;
        let vs = rt * v_tcp + ws.cross(&self.sensor_in_tcp_m);
        let cross = ws.cross(&vs);
        let g = rt * tossnet_sim::math::gravity_world();
        let o = ws * ws.transpose();
        let x = RobotSignals::from_column_slice(&[
            vs.x,
            vs.y,
            vs.z,
            ws.x,
            ws.y,
            ws.z,
            cross.x,
            cross.y,
            cross.z,
            g.x,
            g.y,
            g.z,
            o[(0, 0)],
            o[(0, 1)],
            o[(0, 2)],
            o[(1, 1)],
            o[(1, 2)],
            o[(2, 2)],
        ]);
        if self.robot.len() == self.robot.capacity() {
            self.robot.pop_front();
        }
        self.robot.push_back((t_s, x));
    }

    /// Add an F/T reading.
    pub fn push_ft(&mut self, t_s: f64, wrench: &Vector6<f64>) {
        if self.ft.len() == self.ft.capacity() {
            self.ft.pop_front();
        }
        self.ft.push_back((t_s, *wrench));
    }

    /// Drop samples no query at `t_s` or later needs.
    pub fn forget_before(&mut self, t_s: f64) {
        // Keep the sample before the earliest window (its first segment starts there).
        let lo = t_s - self.half_window_s - self.delay_s - self.acceleration_lag_s - 0.01;
        while self.robot.front().is_some_and(|s| s.0 < lo) {
            self.robot.pop_front();
        }
        while self.ft.front().is_some_and(|s| s.0 < lo) {
            self.ft.pop_front();
        }
    }

    /// Whether both windows around `t_s` are complete.
    pub fn ready_for(&self, t_s: f64) -> bool {
        let h = self.half_window_s;
        self.robot
            .back()
            .is_some_and(|s| s.0 >= t_s - self.delay_s + h)
            && self.ft.back().is_some_and(|s| s.0 >= t_s + h)
    }

    /// Room for `robot` and `ft` samples at once (a whole window held for repeated queries,
    /// as the clock alignment makes them; streaming use needs only the constructor's).
    pub fn reserve(&mut self, robot: usize, ft: usize) {
        self.robot
            .reserve(robot.saturating_sub(self.robot.len()) + 1);
        self.ft.reserve(ft.saturating_sub(self.ft.len()) + 1);
    }

    /// The smoothed regressor inputs and reading at `t_s`; None unless both streams cover the
    /// window (the last half window before the streams end is never a centre).
    pub fn at(&self, t_s: f64) -> Option<(SensorMotion, Vector6<f64>)> {
        self.at_pair(t_s - self.delay_s, t_s)
    }

    /// The regressor inputs of the robot stream at `t_robot_s` with the reading at `t_ft_s`
    /// (each on its stream's own time axis: [`Self::at`] is `t_ft_s − delay`): a candidate
    /// lag between the streams is tried without pushing the samples again.
    pub fn at_pair(&self, t_robot_s: f64, t_ft_s: f64) -> Option<(SensorMotion, Vector6<f64>)> {
        Some((self.motion_at(t_robot_s)?, self.reading_at(t_ft_s)?))
    }

    /// The smoothed regressor inputs of the robot stream at `t_robot_s` alone.
    pub fn motion_at(&self, t_robot_s: f64) -> Option<SensorMotion> {
        let h = self.half_window_s;
        let (x, _) = hann(&self.robot, t_robot_s, h)?;
        let (_, dx) = hann(&self.robot, t_robot_s - self.acceleration_lag_s, h)?;
        let v3 = |k: usize, s: &RobotSignals| Vector3::new(s[k], s[k + 1], s[k + 2]);
        let o = &x.fixed_rows::<6>(12);
        Some(SensorMotion {
            a_minus_g: v3(0, &dx) + v3(6, &x) - v3(9, &x),
            alpha: v3(3, &dx),
            w_outer: Matrix3::new(o[0], o[1], o[2], o[1], o[3], o[4], o[2], o[4], o[5]),
        })
    }

    /// The smoothed reading at `t_ft_s` alone.
    pub fn reading_at(&self, t_ft_s: f64) -> Option<Vector6<f64>> {
        hann(&self.ft, t_ft_s, self.half_window_s).map(|(y, _)| y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tossnet_sim::math::gravity_world;

    /// A quadratic-in-time velocity and a spin with constant angular acceleration about a fixed
    /// axis: the smoothed inputs match the instantaneous ones to the kernel's (small) smoothing
    /// of the curvature, and a constant reading is returned as it is.
    #[test]
    fn recovers_acceleration_and_angular_acceleration() {
        let axis = Vector3::new(1.0, 2.0, -0.5).normalize();
        let (w0, al) = (1.5, 8.0);
        let s_tcp = Vector3::new(0.0, 0.0, -0.15);
        let mut sm = Smoother::new(0.01, 0.0, 0.0, 500.0, 1000.0, s_tcp);
        let angle = |t: f64| w0 * t + 0.5 * al * t * t;
        let rot = |t: f64| UnitQuaternion::from_scaled_axis(axis * angle(t));
        let reading = Vector6::new(1.0, -2.0, 3.0, 0.1, 0.2, -0.3);
        for k in 0..200 {
            let t = -0.2 + k as f64 * 0.001;
            sm.push_ft(t, &reading);
            if k % 2 == 0 {
                let tr = t + 1e-4 * ((k * 7 % 5) as f64 - 2.0);
                let v = Vector3::new(3.0 * tr * tr, 4.0 * tr, -1.0);
                sm.push_robot(tr, &rot(tr), &v, &(axis * (w0 + al * tr)));
            }
        }
        // (The deques keep the last few windows only.)
        let t = -0.03;
        let (m, y) = sm.at(t).unwrap();
        let r = rot(t);
        // Sensor origin p_s = p + R s: a_s = p̈ + α × (R s) + ω × (ω × R s).
        let (w, alpha) = (axis * (w0 + al * t), axis * al);
        let rs = r * s_tcp;
        let a_s = Vector3::new(6.0 * t, 4.0, 0.0) + alpha.cross(&rs) + w.cross(&w.cross(&rs));
        let rt = r.inverse();
        let exact = SensorMotion::instant(rt * (a_s - gravity_world()), rt * w, rt * alpha);
        assert!(
            (m.a_minus_g - exact.a_minus_g).norm() < 1e-3,
            "{} vs {}",
            m.a_minus_g,
            exact.a_minus_g
        );
        assert!((m.alpha - exact.alpha).norm() < 1e-6);
        assert!((m.w_outer - exact.w_outer).norm() < 1e-3);
        assert!((y - reading).norm() < 1e-9, "{y}");
    }

    #[test]
    fn too_few_samples_is_none() {
        let mut sm = Smoother::new(0.02, 0.0, 0.0, 500.0, 1000.0, Vector3::zeros());
        sm.push_robot(
            0.0,
            &UnitQuaternion::identity(),
            &Vector3::zeros(),
            &Vector3::zeros(),
        );
        sm.push_ft(0.0, &Vector6::zeros());
        assert!(sm.at(0.0).is_none());
        assert!(!sm.ready_for(0.0));
    }
}
