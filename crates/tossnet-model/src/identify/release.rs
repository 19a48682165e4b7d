//! What the release did to the object, from the F/T stream after the open command: the
//! momentum the opening hand gave it.
//!
//! Every predictor at release assumes a clean release: the object rides the hand's
//! follow-through for the gripper's latency and then flies (`baseline::carried`). An opening
//! pad that drags or knocks the object breaks that (the juggling failures of
//! docs/applications.md: centimetres at 0.3 s). The wrist sensor feels it: while a pad
//! touches the object the reading holds the object's wrench on the hand, then only the
//! gripper's. Newton on the object from t₀ (below) to the end of that stream T:
//!
//!   m·v(T) = m·v(t₀) + ∫ F_h dt + m·g·(T − t₀),
//!   p(T) = p(t₀) + v(t₀)·(T − t₀) + ½·g·(T − t₀)² + (1/m)·∫∫ F_h dτ ds,
//!
//! with F_h the force of the hand on the object: minus the reading less the gripper's own
//! (the hand keeps its release twist through the follow-through, so its wrench is the
//! centripetal one, [`ToolModel::reading`]) less the bias, rotated into the world by the
//! hand's turning sensor frame. No separation time is needed: after it F_h is zero. The
//! fingers start to move only after the gripper's latency, so Newton starts at the first
//! sample past half of it from the rigidly carried state, where the reading's transient from
//! the throw's end has died away. The sensor's first-order low-pass (time constant τ =
//! 1/(2π·f_c), 0.8 ms at 200 Hz) is undone in the integral, ∫x = ∫y + τ·Δy (by parts in the
//! turning frame), so that it holds the wrench that acted. v and p at the start are the rigid
//! grasp's from the sensed release state and the identified CoM; m is the identified mass.
//!
//! What limits it (O_s, default sensors): the noise integrated over the 50 ms, about 1 cm/s on
//! a 60–150 g object, where a clean release is known to a fraction of that. So the correction
//! is for a release that went wrong: [`ReleaseImpulse::disturbed`] when the measured velocity
//! differs from the clean release's by more than a threshold. It cannot see what happens after
//! the stream ends (a pad still touching then, [`ReleaseImpulse::end_force_n`]).

use super::kinematics::SensorMotion;
use super::PayloadEstimate;
use crate::data::compensation::ToolModel;
use crate::data::features::Reference;
use nalgebra::{Isometry3, Vector3, Vector6};
use tossnet_data::loader::TossData;
use tossnet_sim::flight::FlightInit;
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

/// The hand's force on the object at the end of the stream below which the object counts as
/// gone [N]: the reading's noise averaged over the last 5 ms is a few hundredths of a newton;
/// a pad still pressing on a 60 g object is tenths.
pub const LEFT_FORCE_N: f64 = 0.15;

impl ReleaseImpulse {
    /// The object had left the hand by the end of the stream ([`LEFT_FORCE_N`]): the measured
    /// state is its free flight's.
    pub fn left(&self) -> bool {
        self.end_force_n < LEFT_FORCE_N
    }

    /// The object had left, and the measured velocity differs from the clean release's by
    /// more than `threshold_m_s`: the release went wrong, and the measured flight says how.
    pub fn disturbed(&self, threshold_m_s: f64) -> bool {
        self.left() && (self.com_velocity_world - self.clean_velocity_world).norm() > threshold_m_s
    }
}

/// The release impulse of toss row `i` of `data` from the identified object `est`, the sensed
/// release state `r`, the robot's tool model, the reading's low-pass time constant `lag_s`
/// ([`lowpass_time_constant_s`]) and the gripper's latency `latency_s`; None when the dataset
/// has no F/T stream after the command (schema < 5) or it is too short.
pub fn release_impulse(
    data: &TossData,
    i: usize,
    est: &PayloadEstimate,
    r: &Reference,
    tool: &ToolModel,
    lag_s: f64,
    latency_s: f64,
) -> Option<ReleaseImpulse> {
    let t_after = data.ft_after_t_s()?.row(i);
    let w_after = data.ft_after_wrench()?.row(i);
    if t_after.len() < 4 {
        return None;
    }
    let m = est.mass_kg;
    let g = gravity_world();
    let bias = Vector3::new(est.bias[0], est.bias[1], est.bias[2]);
    let w = r.angular_velocity;
    // The rigid grasp's CoM state at t = 0, carried by the follow-through.
    let arm0 = r.orientation * Vector3::from(est.com_in_tcp_m);
    let rigid = FlightInit {
        com_world: r.position + arm0,
        com_velocity_world: r.velocity + w.cross(&arm0),
        orientation_world: r.orientation,
        angular_velocity_world: w,
    };
    let carried = |t_s: f64| crate::baseline::carried(&rigid, &r.position, &r.velocity, &w, t_s);
    // The fingers only start to move after the gripper's latency: until then the object rides
    // the hand's follow-through rigidly. Newton starts at the first sample past half of it,
    // from that carried state, where the reading's transient from the throw's end (the hand
    // stops accelerating at t = 0) has died away (5 ms against a 0.8 ms filter).
    let start = t_after
        .iter()
        .position(|&tk| tk as f64 >= 0.5 * latency_s)?;
    let t: Vec<f64> = t_after[start..].iter().map(|&tk| tk as f64).collect();
    if t.len() < 3 {
        return None;
    }
    let y: Vec<Vector3<f64>> = (start..t_after.len())
        .map(|k| v3(&w_after[6 * k..6 * k + 3]))
        .collect();
    let t0 = t[0];
    let start_state = carried(t0);
    let (p0, v0) = (start_state.com_world, start_state.com_velocity_world);
    // The reading in the world (the sensor frame turns with the hand), and what the gripper
    // and the bias put in it, at each sample.
    let at = |tk: f64| follow_through(r, tk).rotation;
    let gripper_and_bias = |tk: f64| {
        let gr = gripper_reading(tool, r, tk);
        at(tk) * (Vector3::new(gr[0], gr[1], gr[2]) + bias)
    };
    let samples: Vec<(f64, Vector3<f64>, Vector3<f64>)> = t
        .iter()
        .zip(&y)
        .map(|(&tk, yk)| (tk, at(tk) * yk, gripper_and_bias(tk)))
        .collect();
    // The low-pass τ·ẏ + y = x undone in the integral, by parts in the turning frame:
    // ∫R·x = ∫R·y + τ·(R·y)|ₜ₀ᵗ − τ·ω × ∫R·y. J(t): the object's impulse on the sensor since t0.
    let y_start = samples[0].1;
    let (mut int_y, mut int_g) = (Vector3::zeros(), Vector3::zeros());
    let mut impulse_on_sensor = vec![(t0, Vector3::zeros())];
    for pair in samples.windows(2) {
        let ((ta, ya, ga), (tb, yb, gb)) = (pair[0], pair[1]);
        let dt = tb - ta;
        int_y += (ya + yb) * (0.5 * dt);
        int_g += (ga + gb) * (0.5 * dt);
        let j = int_y + (yb - y_start) * lag_s - w.cross(&int_y) * lag_s - int_g;
        impulse_on_sensor.push((tb, j));
    }
    // The hand's force on the object is minus the object's on the sensor.
    let impulse = -impulse_on_sensor.last()?.1;
    let mut moment = Vector3::zeros();
    for pair in impulse_on_sensor.windows(2) {
        let ((ta, ja), (tb, jb)) = (pair[0], pair[1]);
        moment -= (ja + jb) * (0.5 * (tb - ta));
    }
    // The force the hand still puts on the object at the end (the low-pass undone).
    let f_h: Vec<(f64, Vector3<f64>)> = samples
        .windows(2)
        .map(|p| {
            let ((ta, ya, _), (tb, yb, gb)) = (p[0], p[1]);
            (tb, -(yb + (yb - ya) * (lag_s / (tb - ta)) - gb))
        })
        .collect();
    let t_end = impulse_on_sensor.last()?.0;
    let span = t_end - t0;
    let com_velocity_world = v0 + impulse / m + g * span;
    let com_world = p0 + v0 * span + g * (0.5 * span * span) + moment / m;
    let clean_velocity_world = carried(latency_s).com_velocity_world + g * (t_end - latency_s);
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

/// The F/T samples after the open command once the object has left the hand, with the
/// sensor's motion then (sensor frame; the hand keeps its release twist): the gripper and the
/// bias alone, what pins the bias the window cannot tell from the object's weight. The object
/// counts as gone five filter time constants (4 ms at 200 Hz) after the last 5 samples whose
/// mean force on the hand exceeds [`LEFT_FORCE_N`]. Empty when the stream is missing or the
/// object had not left by its end. `delay_s` is how much the reading lags the motion (the
/// sensor's filter, as for the window's rows: [`super::dataset::sim_ft_delay_s`]): each
/// sample is paired with the hand's motion that much earlier.
pub fn unloaded_samples(
    data: &TossData,
    i: usize,
    r: &Reference,
    tool: &ToolModel,
    lag_s: f64,
    delay_s: f64,
) -> Vec<(SensorMotion, Vector6<f64>)> {
    let (Some(t_after), Some(w_after)) = (data.ft_after_t_s(), data.ft_after_wrench()) else {
        return Vec::new();
    };
    let (t_after, w_after) = (t_after.row(i), w_after.row(i));
    let w = r.angular_velocity;
    let g = gravity_world();
    let sensor_in_tcp = Vector3::from(tool.sensor_in_tcp_m);
    let reading =
        |k: usize| Vector6::from_iterator(w_after[6 * k..6 * k + 6].iter().map(|&x| x as f64));
    // The hand turns gravity through the sensor frame at ω: at a few rad/s the filter's
    // 0.4 ms is 10 mN of the gripper's weight, as much as the bias sought.
    let at = |tk: f64| follow_through(r, tk - delay_s).rotation;
    let gripper = |tk: f64| gripper_reading(tool, r, tk - delay_s);
    let n = t_after.len();
    // The object's force on the hand, averaged over 5 samples (one sample's noise, 0.06 N per
    // axis, would trip the threshold by itself).
    const SPAN: usize = 5;
    let last_loaded = (SPAN..=n).rev().find_map(|end| {
        let mean: Vector3<f64> = (end - SPAN..end)
            .map(|k| {
                (reading(k) - gripper(t_after[k] as f64))
                    .fixed_rows::<3>(0)
                    .into_owned()
            })
            .sum::<Vector3<f64>>()
            / SPAN as f64;
        (mean.norm() > LEFT_FORCE_N).then_some(end - 1)
    });
    let Some(last_loaded) = last_loaded else {
        return Vec::new();
    };
    let gone_s = t_after[last_loaded] as f64 + 5.0 * lag_s;
    (last_loaded + 1..n)
        .filter(|&k| t_after[k] as f64 >= gone_s)
        .map(|k| {
            let tk = t_after[k] as f64;
            let rot = at(tk);
            // The sensor origin circles the TCP's straight line: centripetal only.
            let arm = rot * sensor_in_tcp;
            let a = w.cross(&w.cross(&arm));
            let inv = rot.inverse();
            let motion = SensorMotion::instant(inv * (a - g), inv * w, Vector3::zeros());
            (motion, reading(k))
        })
        .collect()
}

/// The time constant of a first-order low-pass at `cutoff_hz` [s], 1/(2π·f_c) (0 without a
/// filter): what the integral of its output lags the integral of its input by per unit of
/// change. On the simulator's tosses (a discrete filter at the 1 ms step, on midpoint
/// wrenches) it left the clean releases of `unseen-ideal` with the smallest velocity errors of
/// 0.4, 0.8 and 0.9 ms.
pub fn lowpass_time_constant_s(cutoff_hz: f64) -> f64 {
    if cutoff_hz > 0.0 {
        1.0 / (std::f64::consts::TAU * cutoff_hz)
    } else {
        0.0
    }
}

/// The gripper's own reading (sensor frame) `t_s` after the command, the hand following
/// through at the release twist of `r`: the TCP on its straight line, the hand turning at ω.
fn gripper_reading(tool: &ToolModel, r: &Reference, t_s: f64) -> Vector6<f64> {
    let (v, w) = (r.velocity, r.angular_velocity);
    let hand = follow_through(r, t_s);
    let (pos, q) = (hand.translation.vector, hand.rotation.quaternion());
    let pose = [pos.x, pos.y, pos.z, q.w, q.i, q.j, q.k].map(|c| c as f32);
    let twist = [v.x, v.y, v.z, w.x, w.y, w.z].map(|c| c as f32);
    Vector6::from(tool.reading(&pose, &twist, &[0.0; 6]))
}

/// The hand `t_s` after the command, following through at the release twist of `r`.
fn follow_through(r: &Reference, t_s: f64) -> Isometry3<f64> {
    let twist = Vector6::new(
        r.velocity.x,
        r.velocity.y,
        r.velocity.z,
        r.angular_velocity.x,
        r.angular_velocity.y,
        r.angular_velocity.z,
    );
    let release = Isometry3::from_parts(r.position.into(), r.orientation);
    tossnet_sim::toss::follow_through(&release, &twist, t_s)
}

fn v3(s: &[f32]) -> Vector3<f64> {
    Vector3::new(s[0] as f64, s[1] as f64, s[2] as f64)
}
