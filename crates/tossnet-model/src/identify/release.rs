//! What the release did to the object, from the F/T stream after the open command: the
//! momentum the opening hand gave it.
//!
//! Every predictor at release assumes a clean release: the object rides the hand's
//! follow-through for the gripper's latency and then flies (`baseline::carried`). An opening
//! pad that drags or knocks the object breaks that (the juggling failures of
//! docs/applications.md: centimetres at 0.3 s). The wrist sensor feels it: while a pad
//! touches the object the reading holds the object's wrench on the hand, then only the
//! gripper's. Newton on the object from the open command (t = 0) to the end of that stream T:
//!
//!   m·v(T) = m·v(0) + ∫₀ᵀ F_h dt + m·g·T,
//!   p(T) = p(0) + v(0)·T + ½·g·T² + (1/m)·∫₀ᵀ∫₀ˢ F_h dτ ds,
//!
//! with F_h the force of the hand on the object: minus the reading less the gripper's own
//! (the hand keeps its release twist through the follow-through, so its wrench is the
//! centripetal one, [`ToolModel::reading`]) less the bias, rotated into the world by the
//! hand's turning sensor frame. No separation time is needed: after it F_h is zero. The
//! sensor's first-order low-pass (the identification's delay τ, 0.40 ms in simulation) is
//! undone sample by sample, x = y + τ·ẏ, so that the integral holds the wrench that acted, not
//! its smeared tail from before t = 0 (the throw's acceleration, several newtons). v(0) and
//! p(0) are the rigid grasp's from the sensed release state and the identified CoM; m is the
//! identified mass.
//!
//! What limits it (O_s, default sensors): the noise integrated over the 50 ms, about 1 cm/s on
//! a 60–150 g object, where a clean release is known to a fraction of that. So the correction
//! is for a release that went wrong: [`ReleaseImpulse::disturbed`] when the measured velocity
//! differs from the clean release's by more than a threshold. It cannot see what happens after
//! the stream ends (a pad still touching then, [`ReleaseImpulse::end_force_n`]).

use super::PayloadEstimate;
use crate::data::compensation::ToolModel;
use crate::data::features::Reference;
use nalgebra::{UnitQuaternion, Vector3};
use tossnet_data::loader::TossData;
use tossnet_sim::math::gravity_world;

/// The object's state at the end of the F/T stream after the open command, measured.
#[derive(Clone, Copy, Debug)]
pub struct ReleaseImpulse {
    /// End of the stream after the open command [s].
    pub t_s: f64,
    /// CoM then [m].
    pub com_world: Vector3<f64>,
    /// CoM velocity then [m/s].
    pub com_velocity_world: Vector3<f64>,
    /// The clean release's CoM velocity then (carried for `latency_s`, then free) [m/s].
    pub clean_velocity_world: Vector3<f64>,
    /// The hand's force on the object over the last 5 ms of the stream [N]: near zero when the
    /// object has left; larger when a pad still touches it, and the state is incomplete.
    pub end_force_n: f64,
}

impl ReleaseImpulse {
    /// The measured velocity differs from the clean release's by more than `threshold_m_s`.
    pub fn disturbed(&self, threshold_m_s: f64) -> bool {
        (self.com_velocity_world - self.clean_velocity_world).norm() > threshold_m_s
    }
}

/// The release impulse of toss row `i` of `data` from the identified object `est`, the sensed
/// release state `r`, the robot's tool model, the F/T delay `delay_s` and the gripper's
/// latency `latency_s`; None when the dataset has no F/T stream after the command (schema < 5)
/// or it is too short.
pub fn release_impulse(
    data: &TossData,
    i: usize,
    est: &PayloadEstimate,
    r: &Reference,
    tool: &ToolModel,
    delay_s: f64,
    latency_s: f64,
) -> Option<ReleaseImpulse> {
    let t_after = data.ft_after_t_s()?.row(i);
    let w_after = data.ft_after_wrench()?.row(i);
    if t_after.len() < 4 {
        return None;
    }
    // The last in-window sample, then the stream after the command.
    let (t_win, w_win) = (data.ft_t_s().row(i), data.ft_wrench().row(i));
    let k_last = t_win.len().checked_sub(1)?;
    let mut t: Vec<f64> = vec![t_win[k_last] as f64];
    let mut y: Vec<Vector3<f64>> = vec![v3(&w_win[6 * k_last..6 * k_last + 3])];
    for (k, &tk) in t_after.iter().enumerate() {
        t.push(tk as f64);
        y.push(v3(&w_after[6 * k..6 * k + 3]));
    }
    let m = est.mass_kg;
    let g = gravity_world();
    let bias = Vector3::new(est.bias[0], est.bias[1], est.bias[2]);
    let c_tcp = Vector3::from(est.com_in_tcp_m);
    let (v, w) = (r.velocity, r.angular_velocity);
    let arm0 = r.orientation * c_tcp;
    let (p0, v0) = (r.position + arm0, v + w.cross(&arm0));
    // The hand's force on the object at each sample after the command, the low-pass undone.
    let mut f_h: Vec<(f64, Vector3<f64>)> = Vec::with_capacity(t.len());
    for k in 1..t.len() {
        let kn = (k + 1).min(t.len() - 1);
        let dy = (y[kn] - y[k - 1]) / (t[kn] - t[k - 1]);
        let x = y[k] + dy * delay_s;
        let turn = UnitQuaternion::from_scaled_axis(w * t[k]);
        let rot = turn * r.orientation;
        let pos = r.position + v * t[k];
        let q = rot.quaternion();
        let pose = [
            pos.x as f32,
            pos.y as f32,
            pos.z as f32,
            q.w as f32,
            q.i as f32,
            q.j as f32,
            q.k as f32,
        ];
        let twist = [v.x, v.y, v.z, w.x, w.y, w.z].map(|c| c as f32);
        let gripper = tool.reading(&pose, &twist, &[0.0; 6]);
        let object_on_sensor = x - bias - Vector3::new(gripper[0], gripper[1], gripper[2]);
        f_h.push((t[k], -(rot * object_on_sensor)));
    }
    // From t = 0 to the first sample the first sample's force (the command's own instant).
    let mut points = vec![(0.0, f_h[0].1)];
    points.extend(f_h.iter().copied());
    let (mut impulse, mut moment) = (Vector3::zeros(), Vector3::zeros());
    for pair in points.windows(2) {
        let ((ta, fa), (tb, fb)) = (pair[0], pair[1]);
        let dt = tb - ta;
        // ∫₀ˢ F over the step, and the double integral's step: ∫(J(ta) + ∫F) ds.
        let step = (fa + fb) * (0.5 * dt);
        moment += impulse * dt + (fa * (2.0 / 3.0) + fb * (1.0 / 3.0)) * (0.5 * dt * dt);
        impulse += step;
    }
    let t_end = points.last()?.0;
    let com_velocity_world = v0 + impulse / m + g * t_end;
    let com_world = p0 + v0 * t_end + g * (0.5 * t_end * t_end) + moment / m;
    let arm_l = UnitQuaternion::from_scaled_axis(w * latency_s) * arm0;
    let clean_velocity_world = v + w.cross(&arm_l) + g * (t_end - latency_s);
    let tail: Vec<&Vector3<f64>> = f_h
        .iter()
        .filter(|(tk, _)| *tk >= t_end - 0.005)
        .map(|(_, f)| f)
        .collect();
    let end_force_n = tail.iter().copied().sum::<Vector3<f64>>().norm() / tail.len().max(1) as f64;
    Some(ReleaseImpulse {
        t_s: t_end,
        com_world,
        com_velocity_world,
        clean_velocity_world,
        end_force_n,
    })
}

fn v3(s: &[f32]) -> Vector3<f64> {
    Vector3::new(s[0] as f64, s[1] as f64, s[2] as f64)
}
