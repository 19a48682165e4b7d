//! The excitation motion of the tool identification, and its simulated recording.
//!
//! Each joint follows a sum of sines under a smooth ramp (Swevers et al. 1997 use finite
//! Fourier series for the same reason: periodic, band-limited, with closed-form derivatives),
//!
//! ```text
//! q_j(t) = q0_j + s(t) · Σ_k A_jk · sin(2π f_jk t + φ_jk),    s(t) = 10u³ − 15u⁴ + 6u⁵
//! ```
//!
//! with u the ramp's progress over the first and last `ramp_s` (so the motion starts and ends
//! at rest). The slow, large terms of the wrist joints turn the gripper through the orientations
//! that separate its weight and first moment from the sensor's zero offset; the fast, small
//! ones (2–3 Hz) give the angular accelerations that expose its inertia; the shoulder and elbow
//! terms add linear acceleration.
//!
//! The simulated session is what `tossnet calibrate-tool` reads from a real arm: the robot
//! stream from the encoders (noise as `SensorConfig`) through forward kinematics, and the F/T
//! stream from the gripper's exact Newton–Euler reading (`true_reading` on the TCP's motion:
//! the acceleration by central differences of the exact twist) through the sensor model
//! (low-pass, zero offset, noise, resolution, range), on its own clock with dropped records.

use crate::config::Clock;
use crate::formats::netft::{Calibration, RdtRecord};
use crate::formats::rtde::RobotState;
use nalgebra::{UnitQuaternion, Vector3, Vector6};
use std::f64::consts::TAU;
use tossnet_sim::config::SensorConfig;
use tossnet_sim::math::quat_continuous;
use tossnet_sim::rng::Rng;
use tossnet_sim::robot::arm::Arm;
use tossnet_sim::robot::ToolStack;
use tossnet_sim::sensor::ft::{true_reading, FtSensor};
use tossnet_sim::SimConfig;

/// One sine of one joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sine {
    /// Joint index (0 = base … 5 = wrist 3).
    pub joint: usize,
    /// Amplitude [rad].
    pub amplitude_rad: f64,
    /// Frequency [Hz].
    pub frequency_hz: f64,
    /// Phase [rad].
    pub phase_rad: f64,
}

/// A joint-space excitation trajectory (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Excitation {
    /// The joints the sines move about [rad].
    pub q0_rad: [f64; 6],
    /// Length of the motion [s].
    pub duration_s: f64,
    /// Length of the ramps in and out [s].
    pub ramp_s: f64,
    /// The sines.
    pub sines: Vec<Sine>,
}

impl Default for Excitation {
    /// 40 s about a pose with the tool pointing down 0.5 m in front of the base; joint speeds
    /// stay below 2.6 rad/s (UR5: π) and angular accelerations reach ≈ 20 rad/s².
    fn default() -> Self {
        let s = |joint, amplitude_rad, frequency_hz, phase_rad| Sine {
            joint,
            amplitude_rad,
            frequency_hz,
            phase_rad,
        };
        Self {
            q0_rad: [0.0, -1.9, 1.9, -1.57, -1.57, 0.0],
            duration_s: 40.0,
            ramp_s: 3.0,
            sines: vec![
                s(0, 0.35, 0.07, 0.0),
                s(1, 0.20, 0.09, 1.0),
                s(2, 0.30, 0.11, 2.0),
                s(2, 0.03, 1.3, 0.5),
                s(3, 1.10, 0.05, 0.3),
                s(3, 0.30, 0.23, 1.7),
                s(3, 0.06, 1.9, 0.0),
                s(4, 1.10, 0.04, 2.1),
                s(4, 0.30, 0.29, 0.4),
                s(4, 0.06, 2.3, 1.1),
                s(5, 1.40, 0.06, 0.9),
                s(5, 0.30, 0.31, 2.5),
                s(5, 0.06, 2.7, 0.2),
            ],
        }
    }
}

impl Excitation {
    /// The ramp s(t) and its derivative.
    fn ramp(&self, t_s: f64) -> (f64, f64) {
        let r = self.ramp_s.max(1e-9);
        let (u, sign) = if t_s < r {
            (t_s / r, 1.0)
        } else if t_s > self.duration_s - r {
            ((self.duration_s - t_s) / r, -1.0)
        } else {
            return (1.0, 0.0);
        };
        let u = u.clamp(0.0, 1.0);
        let s = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);
        let ds = 30.0 * u * u * (1.0 - u) * (1.0 - u) / r;
        (s, sign * ds)
    }

    /// Joint positions and velocities at `t_s` ∈ [0, duration_s] (q0 outside).
    pub fn joint_state(&self, t_s: f64) -> ([f64; 6], [f64; 6]) {
        let t = t_s.clamp(0.0, self.duration_s);
        let (s, ds) = self.ramp(t);
        let (mut q, mut qd) = (self.q0_rad, [0.0; 6]);
        for x in &self.sines {
            let w = TAU * x.frequency_hz;
            let arg = w * t + x.phase_rad;
            q[x.joint] += s * x.amplitude_rad * arg.sin();
            qd[x.joint] += ds * x.amplitude_rad * arg.sin() + s * x.amplitude_rad * w * arg.cos();
        }
        (q, qd)
    }

    /// The fastest joint speed over the motion (sampled every millisecond) [rad/s].
    pub fn peak_joint_speed_rad_s(&self) -> f64 {
        let n = (self.duration_s * 1000.0).ceil() as usize;
        (0..=n)
            .map(|k| {
                let (_, qd) = self.joint_state(k as f64 * 1e-3);
                qd.iter().fold(0.0f64, |m, v| m.max(v.abs()))
            })
            .fold(0.0, f64::max)
    }

    /// The trajectory as a CSV a controller script can follow (`t_s,q1,…,q6` at `rate_hz`).
    pub fn to_csv(&self, rate_hz: f64) -> String {
        let mut out = String::from("t_s,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad\n");
        let n = (self.duration_s * rate_hz).round() as usize;
        for k in 0..=n {
            let t = k as f64 / rate_hz;
            let (q, _) = self.joint_state(t);
            out += &format!("{t:.6}");
            for v in q {
                out += &format!(",{v:.9}");
            }
            out.push('\n');
        }
        out
    }
}

/// How a simulated excitation session is logged.
#[derive(Clone, Debug)]
pub struct SessionOptions {
    /// Seed of noise, jitter, drops and the zero offset.
    pub seed: u64,
    /// Robot-clock time of the motion's start [s].
    pub start_s: f64,
    /// The F/T logging computer's clock.
    pub ft_clock: Clock,
    /// Counts per unit of the F/T box.
    pub calibration: Calibration,
    /// Fraction of F/T records dropped.
    pub ft_drop_rate: f64,
    /// The sensor's zero offset (std per force axis) [N]: a factory zero drifts by newtons.
    pub bias_force_n: f64,
    /// Likewise per torque axis [N·m].
    pub bias_torque_nm: f64,
    /// Step of the exact reading the sensor model filters [s].
    pub physics_dt_s: f64,
}

impl Default for SessionOptions {
    fn default() -> Self {
        Self {
            seed: 0,
            start_s: 5.0,
            ft_clock: Clock {
                offset_s: 1234.0371,
                drift: 3e-5,
            },
            calibration: Calibration {
                counts_per_force: 1e6,
                counts_per_torque: 1e6,
            },
            ft_drop_rate: 0.002,
            bias_force_n: 1.5,
            bias_torque_nm: 0.03,
            physics_dt_s: 1e-4,
        }
    }
}

/// A simulated excitation session.
#[derive(Clone, Debug)]
pub struct Session {
    /// Robot states on the robot's clock.
    pub robot: Vec<RobotState>,
    /// F/T records on the logging computer's clock.
    pub ft: Vec<RdtRecord>,
    /// The zero offset drawn (N, N·m).
    pub bias: Vector6<f64>,
    /// F/T records dropped.
    pub ft_dropped: usize,
}

/// Simulate the excitation `exc` with the robot and sensor of `sim` (its gripper as
/// `ToolStack::from_config` builds it: the identified one if the description has it).
pub fn simulate_session(
    sim: &SimConfig,
    exc: &Excitation,
    o: &SessionOptions,
) -> Result<Session, String> {
    let stack = ToolStack::from_config(&sim.robot);
    let arm = Arm::from_config(&sim.robot);
    let sensor_in_tcp = stack.sensor_in_tcp();
    let sc: &SensorConfig = &sim.sensor;
    let peak = exc.peak_joint_speed_rad_s();
    if peak > arm.max_speed_limit_rad_s() {
        return Err(format!(
            "the excitation's peak joint speed {peak:.2} rad/s exceeds the limit {:.2}",
            arm.max_speed_limit_rad_s()
        ));
    }
    let mut rng = Rng::derive(o.seed, 0xE7C1);
    // The TCP's pose, twist and acceleration (central difference of the exact twist).
    let twist_at = |t: f64| {
        let (q, qd) = exc.joint_state(t);
        arm.tcp_twist(&q, &qd)
    };
    let h = 1e-5;
    // 1. The exact reading at the physics ticks.
    let dt = o.physics_dt_s;
    let ticks = (exc.duration_s / dt).round() as usize + 1;
    let mut truth = Vec::with_capacity(ticks);
    let mut lowest = f64::INFINITY;
    for k in 0..ticks {
        let t = k as f64 * dt;
        let (q, _) = exc.joint_state(t);
        let tcp = arm.tcp_pose(&q);
        lowest = lowest.min(tcp.translation.z);
        let tw = twist_at(t);
        let acc = (twist_at(t + h) - twist_at(t - h)) / (2.0 * h);
        let w = Vector3::new(tw[3], tw[4], tw[5]);
        let a = Vector3::new(acc[0], acc[1], acc[2]);
        let alpha = Vector3::new(acc[3], acc[4], acc[5]);
        let body = stack.gripper_motion(&tcp, &w, &a, &alpha);
        truth.push(true_reading(&(tcp * sensor_in_tcp), &body, None));
    }
    if lowest < sim.robot.min_tcp_height_m {
        return Err(format!(
            "the excitation takes the TCP to z = {lowest:.3} m, below min_tcp_height_m = {}",
            sim.robot.min_tcp_height_m
        ));
    }
    // 2. The robot stream.
    let period = 1.0 / sc.robot_rate_hz;
    let n_robot = (exc.duration_s * sc.robot_rate_hz).floor() as usize + 1;
    let mut robot = Vec::with_capacity(n_robot);
    let mut prev = UnitQuaternion::identity();
    for k in 0..n_robot {
        let t = (k as f64 * period + rng.range(-sc.robot_jitter_s, sc.robot_jitter_s))
            .clamp(0.0, exc.duration_s);
        let (mut q, mut qd) = exc.joint_state(t);
        for j in 0..6 {
            q[j] += rng.gauss(sc.joint_position_noise_rad);
            qd[j] += rng.gauss(sc.joint_velocity_noise_rad_s);
        }
        let pose = arm.tcp_pose(&q);
        let r = quat_continuous(&pose.rotation, &prev);
        prev = r;
        let tw = arm.tcp_twist(&q, &qd);
        robot.push(RobotState {
            t_s: o.start_s + t,
            position_m: pose.translation.vector,
            orientation: r,
            twist: std::array::from_fn(|i| tw[i]),
            digital_outputs: None,
        });
    }
    // 3. The F/T stream: the sensor model on the exact reading, counts, its own clock.
    let mut sensor_cfg = sc.clone();
    sensor_cfg.ft_bias_force_n = o.bias_force_n;
    sensor_cfg.ft_bias_torque_nm = o.bias_torque_nm;
    sensor_cfg.tare = tossnet_sim::config::Tare::Unloaded;
    let sensor = FtSensor::new(&sensor_cfg, &mut rng);
    let n_ft = (exc.duration_s * sc.ft_rate_hz).floor() as usize + 1;
    let ft_times: Vec<f64> = (0..n_ft)
        .map(|k| {
            (k as f64 / sc.ft_rate_hz + rng.range(-sc.ft_jitter_s, sc.ft_jitter_s))
                .clamp(0.0, exc.duration_s)
        })
        .collect();
    let readings = sensor.measure(&truth, 0.0, dt, &ft_times, 0..1, &mut rng);
    let mut ft = Vec::with_capacity(n_ft);
    let mut dropped = 0;
    for (k, (x, &t)) in readings.iter().zip(&ft_times).enumerate() {
        let keep = k < 3 || k + 3 >= n_ft || rng.uniform() >= o.ft_drop_rate;
        if !keep {
            dropped += 1;
            continue;
        }
        let counts = std::array::from_fn(|a| {
            let cpu = if a < 3 {
                o.calibration.counts_per_force
            } else {
                o.calibration.counts_per_torque
            };
            (x[a] * cpu).round() as i64
        });
        ft.push(RdtRecord {
            line: 0,
            status: 0,
            rdt_sequence: 1000 + k as u64,
            ft_sequence: 500_000 + k as u64,
            counts,
            t_s: o.ft_clock.from_robot(o.start_s + t),
        });
    }
    Ok(Session {
        robot,
        ft,
        bias: sensor.bias(),
        ft_dropped: dropped,
    })
}
