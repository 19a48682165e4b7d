//! Wrist force/torque: the true wrench between flange and gripper and the Mini45 sensor model.
//!
//! Convention: the reading is the wrench the tool side (gripper + held object) exerts on the
//! sensor, in the sensor frame, torque about the sensor origin. A tool at rest therefore reads
//! its weight: force (m_tool + m_object)·g pointing down in the world.

use crate::config::{SensorConfig, Tare};
use crate::math::gravity_world;
use crate::rng::Rng;
use nalgebra::{Isometry3, Matrix3, Vector3, Vector6};

/// Motion of one rigid body at an instant (world frame).
#[derive(Clone, Copy, Debug)]
pub struct BodyMotion {
    /// CoM position.
    pub com: Vector3<f64>,
    /// CoM acceleration.
    pub acceleration: Vector3<f64>,
    /// Angular velocity.
    pub angular_velocity: Vector3<f64>,
    /// Angular acceleration.
    pub angular_acceleration: Vector3<f64>,
    /// Inertia about the CoM in world axes.
    pub inertia_world: Matrix3<f64>,
    /// Mass.
    pub mass_kg: f64,
}

impl BodyMotion {
    /// Newton–Euler wrench that must act on the body (besides gravity) to produce this motion:
    /// force m(a − g) and torque about the CoM I α + ω × I ω.
    pub fn required_wrench(&self) -> (Vector3<f64>, Vector3<f64>) {
        let f = self.mass_kg * (self.acceleration - gravity_world());
        let iw = self.inertia_world * self.angular_velocity;
        let tau = self.inertia_world * self.angular_acceleration + self.angular_velocity.cross(&iw);
        (f, tau)
    }
}

/// True sensor reading [Fx, Fy, Fz, Tx, Ty, Tz] in the sensor frame.
///
/// `object_wrench` is the wrench the gripper applies to the object (force, torque about the
/// object's CoM at `object_com`), e.g. from the object's simulated Newton–Euler motion.
pub fn true_reading(
    sensor_pose_world: &Isometry3<f64>,
    gripper: &BodyMotion,
    object_wrench: Option<(Vector3<f64>, Vector3<f64>, Vector3<f64>)>,
) -> Vector6<f64> {
    let s = sensor_pose_world.translation.vector;
    let (fg, tg) = gripper.required_wrench();
    // Wrench the sensor applies to the tool, about the sensor origin.
    let mut force = fg;
    let mut torque = tg + (gripper.com - s).cross(&fg);
    if let Some((fo, to, co)) = object_wrench {
        force += fo;
        torque += to + (co - s).cross(&fo);
    }
    // The reading is the reaction, expressed in the sensor frame.
    let r_inv = sensor_pose_world.rotation.inverse();
    let f = r_inv * (-force);
    let t = r_inv * (-torque);
    Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z)
}

/// Mini45 measurement model for one toss: filter, bias, noise, resolution and range.
#[derive(Clone, Debug)]
pub struct FtSensor {
    cfg: SensorConfig,
    bias: Vector6<f64>,
}

impl FtSensor {
    /// Draw this toss's residual bias.
    pub fn new(cfg: &SensorConfig, rng: &mut Rng) -> Self {
        let (bf, bt) = (cfg.ft_bias_force_n, cfg.ft_bias_torque_nm);
        let bias = Vector6::new(
            rng.gauss(bf),
            rng.gauss(bf),
            rng.gauss(bf),
            rng.gauss(bt),
            rng.gauss(bt),
            rng.gauss(bt),
        );
        Self {
            cfg: cfg.clone(),
            bias,
        }
    }

    /// Residual bias of this toss.
    pub fn bias(&self) -> Vector6<f64> {
        self.bias
    }

    /// Measure a true signal given at the physics ticks t_k = t0 + k·dt at `times` (s).
    ///
    /// `tare_ticks` are the ticks averaged for `Tare::InitialPose` (the static hold).
    pub fn measure(
        &self,
        truth: &[Vector6<f64>],
        t0_s: f64,
        dt_s: f64,
        times: &[f64],
        tare_ticks: std::ops::Range<usize>,
        rng: &mut Rng,
    ) -> Vec<[f64; 6]> {
        let c = &self.cfg;
        // The sensor's internal first-order low-pass runs at the physics rate.
        let filtered: Vec<Vector6<f64>> = if c.ft_lowpass_hz > 0.0 {
            let a = 1.0 - (-std::f64::consts::TAU * c.ft_lowpass_hz * dt_s).exp();
            let mut y = truth[0];
            truth
                .iter()
                .map(|x| {
                    y += a * (x - y);
                    y
                })
                .collect()
        } else {
            truth.to_vec()
        };
        let offset = match c.tare {
            Tare::Unloaded => self.bias,
            Tare::InitialPose => {
                let n = tare_ticks.len().max(1) as f64;
                let mean: Vector6<f64> = filtered[tare_ticks].iter().sum::<Vector6<f64>>() / n;
                -mean
            }
        };
        let last = (filtered.len() - 1) as f64;
        times
            .iter()
            .map(|&t| {
                let x = ((t - t0_s) / dt_s).clamp(0.0, last);
                let k = (x.floor() as usize).min(filtered.len() - 2);
                let s = x - k as f64;
                let v = filtered[k] * (1.0 - s) + filtered[k + 1] * s + offset;
                let mut out = [0.0; 6];
                for i in 0..6 {
                    let (sigma, res, range) = if i < 3 {
                        let r = if i == 2 {
                            c.ft_range_fz_n
                        } else {
                            c.ft_range_fxy_n
                        };
                        (c.ft_noise_force_n, c.ft_resolution_force_n, r)
                    } else {
                        (
                            c.ft_noise_torque_nm,
                            c.ft_resolution_torque_nm,
                            c.ft_range_torque_nm,
                        )
                    };
                    let noisy = v[i] + rng.gauss(sigma);
                    let q = if res > 0.0 {
                        (noisy / res).round() * res
                    } else {
                        noisy
                    };
                    out[i] = q.clamp(-range, range);
                }
                out
            })
            .collect()
    }
}
