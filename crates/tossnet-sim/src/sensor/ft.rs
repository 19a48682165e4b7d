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

#[cfg(test)]
mod tests {
    use super::*;

    fn quiet() -> SensorConfig {
        SensorConfig {
            ft_noise_force_n: 0.0,
            ft_noise_torque_nm: 0.0,
            ft_bias_force_n: 0.0,
            ft_bias_torque_nm: 0.0,
            ft_resolution_force_n: 0.0,
            ft_resolution_torque_nm: 0.0,
            ft_lowpass_hz: 0.0,
            ..SensorConfig::default()
        }
    }

    fn ticks(n: usize, f: impl Fn(usize) -> Vector6<f64>) -> Vec<Vector6<f64>> {
        (0..n).map(f).collect()
    }

    #[test]
    fn point_mass_at_rest_reads_weight_and_lever_torque() {
        // 1 kg at 0.1 m along sensor x, sensor rotated 90° about z: torque = r × m g.
        let sensor = Isometry3::from_parts(
            nalgebra::Translation3::new(0.2, 0.0, 0.5),
            nalgebra::UnitQuaternion::from_axis_angle(
                &Vector3::z_axis(),
                std::f64::consts::FRAC_PI_2,
            ),
        );
        let body = BodyMotion {
            com: (sensor * nalgebra::Point3::new(0.1, 0.0, 0.0)).coords,
            acceleration: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
            angular_acceleration: Vector3::zeros(),
            inertia_world: Matrix3::identity() * 1e-3,
            mass_kg: 1.0,
        };
        let r = true_reading(&sensor, &body, None);
        let g = 9.80665;
        // Weight (0, 0, −g) in the world is (0, 0, −g) in the sensor frame (rotation about z).
        assert!((r[2] + g).abs() < 1e-12 && r[0].abs() < 1e-12 && r[1].abs() < 1e-12);
        // r × F = (0.1, 0, 0) × (0, 0, −g) = (0, 0.1 g, 0) in the sensor frame.
        assert!((r[4] - 0.1 * g).abs() < 1e-12 && r[3].abs() < 1e-12 && r[5].abs() < 1e-12);
        // Accelerating upward at g doubles the reading.
        let up = BodyMotion {
            acceleration: Vector3::new(0.0, 0.0, g),
            ..body
        };
        assert!((true_reading(&sensor, &up, None)[2] + 2.0 * g).abs() < 1e-12);
    }

    #[test]
    fn quantization_bias_saturation_and_tare() {
        let mut rng = Rng::new(1);
        let mut cfg = quiet();
        cfg.ft_resolution_force_n = 1.0 / 16.0;
        cfg.ft_resolution_torque_nm = 1.0 / 752.0;
        let truth = ticks(100, |_| {
            Vector6::new(1.03, -200.0, 400.0, 0.0101, -9.0, 0.0)
        });
        let times: Vec<f64> = (0..10).map(|i| -0.05 + 0.001 * i as f64).collect();
        let s = FtSensor::new(&cfg, &mut rng);
        let out = s.measure(&truth, -0.099, 0.001, &times, 1..50, &mut rng);
        for o in &out {
            assert_eq!(o[0], (1.03_f64 * 16.0).round() / 16.0);
            assert_eq!(o[1], -145.0, "Fy saturates at the Mini45 range");
            assert_eq!(o[2], 290.0, "Fz saturates");
            assert_eq!(o[3], (0.0101_f64 * 752.0).round() / 752.0);
            assert_eq!(o[4], -5.0);
        }
        // Residual bias is added when tared unloaded, and removed by taring at the initial pose.
        let mut cfg = quiet();
        cfg.ft_bias_force_n = 0.5;
        let s = FtSensor::new(&cfg, &mut rng);
        let flat = ticks(100, |_| Vector6::new(2.0, 0.0, 0.0, 0.0, 0.0, 0.0));
        let out = s.measure(&flat, -0.099, 0.001, &times, 1..50, &mut rng);
        assert!((out[0][0] - (2.0 + s.bias()[0])).abs() < 1e-12 && s.bias()[0] != 0.0);
        cfg.tare = Tare::InitialPose;
        let s = FtSensor::new(&cfg, &mut rng);
        let out = s.measure(&flat, -0.099, 0.001, &times, 1..50, &mut rng);
        assert!(out.iter().all(|o| o[0].abs() < 1e-12));
    }

    #[test]
    fn lowpass_step_response_and_noise_level() {
        let mut rng = Rng::new(2);
        let mut cfg = quiet();
        cfg.ft_lowpass_hz = 100.0;
        let dt = 1e-4;
        let truth = ticks(2001, |k| {
            if k >= 1000 {
                Vector6::repeat(1.0)
            } else {
                Vector6::zeros()
            }
        });
        let t0 = -0.2;
        let tau = 1.0 / (std::f64::consts::TAU * 100.0);
        let s = FtSensor::new(&cfg, &mut rng);
        // One time constant after the step: 1 − e^{−1} (first-order filter, discretised exactly).
        let out = s.measure(&truth, t0, dt, &[t0 + 0.1 - dt + tau], 0..1, &mut rng);
        assert!(
            (out[0][0] - (1.0 - (-1.0_f64).exp())).abs() < 2e-3,
            "{}",
            out[0][0]
        );
        // White noise has the configured standard deviation.
        let mut cfg = quiet();
        cfg.ft_noise_force_n = 0.06;
        let s = FtSensor::new(&cfg, &mut rng);
        let times: Vec<f64> = (0..20000).map(|i| t0 + 1e-5 * i as f64).collect();
        let zero = ticks(2001, |_| Vector6::zeros());
        let out = s.measure(&zero, t0, dt, &times, 0..1, &mut rng);
        let var = out.iter().map(|o| o[0] * o[0]).sum::<f64>() / out.len() as f64;
        assert!((var.sqrt() - 0.06).abs() < 0.002, "σ = {}", var.sqrt());
    }
}
