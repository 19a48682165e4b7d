//! Toss actions: from an initial pose at rest to the release pose with the release twist.
//!
//! The motion is a two-segment C¹ cubic spline. Segment 1 (wind-up) moves the gripper from the
//! initial toss pose at rest to a wind-up pose at rest (cubic time scaling of a straight line and
//! of a fixed-axis rotation). Segment 2 (throw) is a cubic Hermite from the wind-up pose at rest to
//! the release pose with the release velocity; its rotation turns about one fixed world axis by a
//! cubic angle profile whose end rate equals the release angular speed. Velocities and
//! accelerations are therefore exact in closed form. A single cubic over the whole ≥ 1 s window
//! would need ~0.5 m of travel at 2 m/s, more than the UR5 workspace in front of the robot allows.

use super::arm::Arm;
use crate::config::TossConfig;
use crate::rng::Rng;
use nalgebra::{Isometry3, Unit, UnitQuaternion, Vector3};
use serde::Serialize;

/// A sampled toss action, times relative to release (t ∈ [−duration, 0]).
#[derive(Clone, Debug, Serialize)]
pub struct TossPlan {
    /// TCP pose at release, robot base frame.
    pub release_pose_world: Isometry3<f64>,
    /// TCP linear velocity at release, world frame [m/s].
    pub release_velocity_world: Vector3<f64>,
    /// TCP angular velocity at release, world frame [rad/s].
    pub release_angular_velocity_world: Vector3<f64>,
    /// Duration from rest to release [s].
    pub duration_s: f64,
    /// Duration of the throw segment (from the wind-up pose at rest to release) [s].
    pub throw_duration_s: f64,
    /// TCP pose at the start (at rest).
    pub start_pose_world: Isometry3<f64>,
    /// TCP pose at the end of the wind-up (at rest).
    pub windup_pose_world: Isometry3<f64>,
    /// Rotation angle about the fixed axis during the throw [rad].
    pub rotation_angle_rad: f64,
}

/// TCP pose, twist and acceleration of the plan at one instant (world frame).
#[derive(Clone, Copy, Debug)]
pub struct PlanState {
    /// TCP pose.
    pub pose: Isometry3<f64>,
    /// Linear velocity of the TCP.
    pub velocity: Vector3<f64>,
    /// Angular velocity.
    pub angular_velocity: Vector3<f64>,
    /// Linear acceleration of the TCP.
    pub acceleration: Vector3<f64>,
    /// Angular acceleration.
    pub angular_acceleration: Vector3<f64>,
}

impl TossPlan {
    /// Sample a toss action (feasibility of the whole motion is checked by the tracker).
    ///
    /// The release state is drawn in joint space — a configuration around the nominal tossing
    /// posture and a joint velocity below the speed limit — and mapped through FK and the
    /// Jacobian; it is kept if the TCP speed, elevation and outward direction fall in the
    /// configured ranges. Cartesian release boxes would mostly ask for joint speeds the UR5
    /// cannot reach (a gripper translating at 2 m/s without turning needs a fast elbow).
    pub fn sample(cfg: &TossConfig, arm: &Arm, rng: &mut Rng) -> Self {
        let limit = arm.speed_limit_rad_s;
        let (q, p, r, v, w) = loop {
            let mut q = [0.0; 6];
            let mut qd = [0.0; 6];
            let frac = cfg.release_joint_speed_fraction.sample(rng);
            let mut dir = [0.0; 6];
            for j in 0..6 {
                q[j] = cfg.release_joint_center_rad[j]
                    + rng.range(-1.0, 1.0) * cfg.release_joint_halfwidth_rad[j];
                dir[j] = rng.normal() * cfg.release_joint_speed_weight[j];
            }
            let m = dir.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
            if m == 0.0 {
                continue;
            }
            for j in 0..6 {
                qd[j] = dir[j] / m * frac * limit[j];
            }
            let pose = arm.tcp_pose(&q);
            let tw = arm.tcp_twist(&q, &qd);
            let v = Vector3::new(tw[0], tw[1], tw[2]);
            let w = Vector3::new(tw[3], tw[4], tw[5]);
            let p = pose.translation.vector;
            let speed = v.norm();
            let elevation = (v.z / speed.max(1e-12)).asin();
            let outward = v.xy().dot(&p.xy()) > 0.0;
            if cfg.release_speed_m_s.contains(speed)
                && cfg.release_elevation_rad.contains(elevation)
                && cfg.release_z_m.contains(p.z)
                && outward
            {
                break (q, p, pose.rotation, v, w);
            }
        };
        let _ = q;
        let w_speed = w.norm();
        let duration = cfg.duration_s.sample(rng);
        let throw = cfg.throw_duration_s.sample(rng).min(duration);
        let windup_fraction = cfg.windup_fraction.sample(rng);
        let rotation_angle = cfg.rotation_fraction.sample(rng) * w_speed * throw;
        let windup_pos = p - v * (windup_fraction * throw);
        let windup_rot = if w_speed > 1e-12 {
            let axis = Unit::new_normalize(w);
            UnitQuaternion::from_axis_angle(&axis, -rotation_angle) * r
        } else {
            r
        };
        let offset = Vector3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        ) * cfg.start_offset_m;
        let start_rot = UnitQuaternion::from_scaled_axis(
            rng.unit_vector() * cfg.start_rotation_rad.sample(rng),
        ) * windup_rot;
        Self {
            release_pose_world: crate::math::iso(p, r),
            release_velocity_world: v,
            release_angular_velocity_world: w,
            duration_s: duration,
            throw_duration_s: throw,
            start_pose_world: crate::math::iso(windup_pos + offset, start_rot),
            windup_pose_world: crate::math::iso(windup_pos, windup_rot),
            rotation_angle_rad: rotation_angle,
        }
    }

    /// The same toss turned by `yaw_rad` about the robot base's z axis and with its release
    /// twist scaled by `speed_scale` (the applications' aiming parameters).
    ///
    /// Turning about the base z axis is the UR5's first joint: every configuration along the
    /// turned motion is the original one with q₁ + yaw, so joint speeds and the tracker's
    /// workspace checks (heights, distance from the base axis) are unchanged. Scaling the
    /// release twist scales the throw's joint speeds alike; the wind-up displacement and
    /// rotation keep their fractions of speed × throw duration, so the throw's accelerations
    /// scale with it (the tracker still decides feasibility).
    pub fn aimed(&self, yaw_rad: f64, speed_scale: f64) -> Self {
        let turn = Isometry3::from_parts(
            nalgebra::Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_rad),
        );
        let p = self.release_pose_world.translation.vector;
        let windup_shift = self.windup_pose_world.translation.vector - p;
        let start_offset =
            self.start_pose_world.translation.vector - self.windup_pose_world.translation.vector;
        // Orientations relative to the release orientation, in the world frame.
        let r = self.release_pose_world.rotation;
        let windup_rel = self.windup_pose_world.rotation * r.inverse();
        let start_rel = self.start_pose_world.rotation * self.windup_pose_world.rotation.inverse();
        let w = self.release_angular_velocity_world;
        let ws = w.norm();
        // The wind-up turn about the release spin axis, its angle scaled with the spin.
        let windup_rel = if ws > 1e-12 {
            UnitQuaternion::from_axis_angle(
                &Unit::new_normalize(w),
                -self.rotation_angle_rad * speed_scale,
            )
        } else {
            windup_rel
        };
        let windup = crate::math::iso(p + windup_shift * speed_scale, windup_rel * r);
        let start = crate::math::iso(
            windup.translation.vector + start_offset,
            start_rel * windup.rotation,
        );
        let release = self.release_pose_world;
        Self {
            release_pose_world: turn * release,
            release_velocity_world: turn.rotation * (self.release_velocity_world * speed_scale),
            release_angular_velocity_world: turn.rotation * (w * speed_scale),
            duration_s: self.duration_s,
            throw_duration_s: self.throw_duration_s,
            start_pose_world: turn * start,
            windup_pose_world: turn * windup,
            rotation_angle_rad: self.rotation_angle_rad * speed_scale,
        }
    }

    /// The same toss with every TCP orientation R turned in the hand's own frame to R·`turn`;
    /// positions, velocities and the angular velocity stay. A turn about the approach axis
    /// (the TCP's z) is, on the UR5, the last joint offset by a constant (the TCP lies on its
    /// axis), so no joint speed changes; about any other axis the wrist moves and the tracker
    /// decides whether the arm can make it. The held object turns with the hand: how it comes
    /// down is what the pitching search's fit changes with it.
    pub fn turned_in_hand(&self, turn: &UnitQuaternion<f64>) -> Self {
        let rot =
            |pose: &Isometry3<f64>| Isometry3::from_parts(pose.translation, pose.rotation * turn);
        Self {
            release_pose_world: rot(&self.release_pose_world),
            start_pose_world: rot(&self.start_pose_world),
            windup_pose_world: rot(&self.windup_pose_world),
            ..self.clone()
        }
    }

    /// The same motion with the release moved to `t_s` (earlier when negative, later when
    /// positive; within the throw): up to the new release the arm moves exactly as before,
    /// since the throw's cubics are the only cubics from rest at the wind-up pose to the state
    /// they reach at `t_s`; after 0 the same polynomials continue. The closed-loop release
    /// picks among these.
    pub fn released_at(&self, t_s: f64) -> Self {
        let d = self.throw_duration_s + t_s;
        assert!(d > 0.0, "a release within the throw");
        let s = self.state(t_s);
        // The throw's angle about its fixed axis at the new release.
        let ws = self.release_angular_velocity_world.norm();
        let angle = if ws < 1e-12 {
            0.0
        } else {
            let (d0, big) = (self.throw_duration_s, self.rotation_angle_rad);
            let a2 = (3.0 * big - ws * d0) / (d0 * d0);
            let a3 = (ws * d0 - 2.0 * big) / (d0 * d0 * d0);
            let th = a2 * d * d + a3 * d * d * d;
            let thd = 2.0 * a2 * d + 3.0 * a3 * d * d;
            // The axis follows the rate's sign.
            th * thd.signum()
        };
        Self {
            release_pose_world: s.pose,
            release_velocity_world: s.velocity,
            release_angular_velocity_world: s.angular_velocity,
            duration_s: self.duration_s + t_s,
            throw_duration_s: d,
            start_pose_world: self.start_pose_world,
            windup_pose_world: self.windup_pose_world,
            rotation_angle_rad: angle,
        }
    }

    /// Plan state at time `t_s` relative to release (clamped to the start before −duration).
    pub fn state(&self, t_s: f64) -> PlanState {
        let d2 = self.throw_duration_s;
        if t_s < -d2 {
            return self.windup_state(t_s);
        }
        let tau = t_s + d2; // time since the throw started
        let d = d2;
        let p0 = self.windup_pose_world.translation.vector;
        let p1 = self.release_pose_world.translation.vector;
        let v1 = self.release_velocity_world;
        // Cubic p(τ) = p0 + c2 τ² + c3 τ³ with p(d) = p1, ṗ(d) = v1, ṗ(0) = 0.
        let dp = p1 - p0;
        let c2 = (3.0 * dp - v1 * d) / (d * d);
        let c3 = (v1 * d - 2.0 * dp) / (d * d * d);
        let pos = p0 + c2 * tau * tau + c3 * tau * tau * tau;
        let vel = 2.0 * c2 * tau + 3.0 * c3 * tau * tau;
        let acc = 2.0 * c2 + 6.0 * c3 * tau;
        // Angle θ(τ) = a2 τ² + a3 τ³, θ(d) = Θ, θ̇(d) = |ω|, θ̇(0) = 0.
        let w1 = self.release_angular_velocity_world;
        let ws = w1.norm();
        let (rot, w, alpha) = if ws < 1e-12 {
            (
                self.release_pose_world.rotation,
                Vector3::zeros(),
                Vector3::zeros(),
            )
        } else {
            let axis = Unit::new_unchecked(w1 / ws);
            let big = self.rotation_angle_rad;
            let a2 = (3.0 * big - ws * d) / (d * d);
            let a3 = (ws * d - 2.0 * big) / (d * d * d);
            let th = a2 * tau * tau + a3 * tau * tau * tau;
            let thd = 2.0 * a2 * tau + 3.0 * a3 * tau * tau;
            let thdd = 2.0 * a2 + 6.0 * a3 * tau;
            let rel = UnitQuaternion::from_axis_angle(&axis, th - big);
            (
                rel * self.release_pose_world.rotation,
                axis.into_inner() * thd,
                axis.into_inner() * thdd,
            )
        };
        PlanState {
            pose: crate::math::iso(pos, rot),
            velocity: vel,
            angular_velocity: w,
            acceleration: acc,
            angular_acceleration: alpha,
        }
    }

    /// Wind-up segment: rest-to-rest straight line and fixed-axis rotation with s(u) = 3u² − 2u³.
    fn windup_state(&self, t_s: f64) -> PlanState {
        let d1 = self.duration_s - self.throw_duration_s;
        let (u, ud, udd) = if d1 <= 0.0 || t_s <= -self.duration_s {
            (0.0, 0.0, 0.0)
        } else {
            let x = ((t_s + self.duration_s) / d1).clamp(0.0, 1.0);
            (
                3.0 * x * x - 2.0 * x * x * x,
                (6.0 * x - 6.0 * x * x) / d1,
                (6.0 - 12.0 * x) / (d1 * d1),
            )
        };
        let (a, b) = (&self.start_pose_world, &self.windup_pose_world);
        let dp = b.translation.vector - a.translation.vector;
        // World-frame rotation vector from start to wind-up orientation.
        let phi = (b.rotation * a.rotation.inverse()).scaled_axis();
        PlanState {
            pose: crate::math::iso(
                a.translation.vector + dp * u,
                UnitQuaternion::from_scaled_axis(phi * u) * a.rotation,
            ),
            velocity: dp * ud,
            angular_velocity: phi * ud,
            acceleration: dp * udd,
            angular_acceleration: phi * udd,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boundary_conditions_and_derivatives() {
        let cfg = TossConfig::default();
        let arm = Arm::ur5(nalgebra::Isometry3::identity());
        let mut rng = Rng::new(3);
        for _ in 0..20 {
            let plan = TossPlan::sample(&cfg, &arm, &mut rng);
            let d = plan.duration_s;
            let s0 = plan.state(-d);
            let sw = plan.state(-plan.throw_duration_s);
            assert!(sw.velocity.norm() < 1e-12 && sw.angular_velocity.norm() < 1e-12);
            let sw2 = plan.state(-plan.throw_duration_s - 1e-9);
            assert!((sw.pose.translation.vector - sw2.pose.translation.vector).norm() < 1e-8);
            assert!(sw.pose.rotation.angle_to(&sw2.pose.rotation) < 1e-8);
            let s1 = plan.state(0.0);
            assert!(s0.velocity.norm() < 1e-12 && s0.angular_velocity.norm() < 1e-12);
            assert!((s1.velocity - plan.release_velocity_world).norm() < 1e-12);
            assert!((s1.angular_velocity - plan.release_angular_velocity_world).norm() < 1e-12);
            assert!(
                (s1.pose.translation.vector - plan.release_pose_world.translation.vector).norm()
                    < 1e-12
            );
            assert!(s1.pose.rotation.angle_to(&plan.release_pose_world.rotation) < 1e-12);
            // Velocities and accelerations are the derivatives of poses (central differences).
            let h = 1e-6;
            let d2 = plan.throw_duration_s;
            for &t in &[-0.9 * d, -0.5 * d, -0.9 * d2, -0.5 * d2, -0.1 * d2] {
                let (a, b, c) = (plan.state(t - h), plan.state(t), plan.state(t + h));
                let v_fd = (c.pose.translation.vector - a.pose.translation.vector) / (2.0 * h);
                assert!((v_fd - b.velocity).norm() < 1e-6);
                let a_fd = (c.velocity - a.velocity) / (2.0 * h);
                assert!((a_fd - b.acceleration).norm() < 1e-5);
                let w_fd = (c.pose.rotation * a.pose.rotation.inverse()).scaled_axis() / (2.0 * h);
                assert!((w_fd - b.angular_velocity).norm() < 1e-6);
                let al_fd = (c.angular_velocity - a.angular_velocity) / (2.0 * h);
                assert!((al_fd - b.angular_acceleration).norm() < 1e-5);
            }
        }
    }

    #[test]
    fn aiming_turns_about_the_base_axis_and_scales_the_twist() {
        let cfg = TossConfig::default();
        let arm = Arm::ur5(nalgebra::Isometry3::identity());
        let mut rng = Rng::new(5);
        let plan = TossPlan::sample(&cfg, &arm, &mut rng);
        // The identity aim is the plan itself at every instant.
        let same = plan.aimed(0.0, 1.0);
        for t in [-plan.duration_s, -0.5, -0.2, -0.01, 0.0] {
            let (a, b) = (plan.state(t), same.state(t));
            assert!((a.pose.translation.vector - b.pose.translation.vector).norm() < 1e-12);
            assert!(a.pose.rotation.angle_to(&b.pose.rotation) < 1e-12);
        }
        // A turn about z moves every pose on its circle about the base axis (height and radius
        // kept), and the release twist is the turned and scaled one.
        let (yaw, s) = (0.4, 1.15);
        let aimed = plan.aimed(yaw, s);
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
        let r = aimed.state(0.0);
        assert!((r.velocity - turn * plan.release_velocity_world * s).norm() < 1e-12);
        assert!(
            (r.angular_velocity - turn * plan.release_angular_velocity_world * s).norm() < 1e-12
        );
        assert!(
            (r.pose.translation.vector - turn * plan.release_pose_world.translation.vector).norm()
                < 1e-12
        );
        for t in [-plan.duration_s, -0.6, -plan.throw_duration_s, -0.1, 0.0] {
            let (a, b) = (plan.state(t), plan.aimed(yaw, 1.0).state(t));
            let (pa, pb) = (a.pose.translation.vector, b.pose.translation.vector);
            assert!((pa.z - pb.z).abs() < 1e-12 && (pa.xy().norm() - pb.xy().norm()).abs() < 1e-12);
            assert!((turn * pa - pb).norm() < 1e-12);
        }
        // The scaled throw still starts and ends its segments at rest / at the release twist.
        let w = aimed.state(-aimed.throw_duration_s);
        assert!(w.velocity.norm() < 1e-12 && w.angular_velocity.norm() < 1e-12);
    }

    #[test]
    fn a_rolled_toss_turns_the_hand_about_its_approach_axis_and_keeps_the_joint_speeds() {
        let cfg = TossConfig::default();
        let arm = Arm::ur5(nalgebra::Isometry3::identity());
        let mut rng = Rng::new(6);
        let plan = TossPlan::sample(&cfg, &arm, &mut rng).aimed(0.2, 1.05);
        let roll = 0.9;
        let rz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll);
        let rolled = plan.turned_in_hand(&rz);
        let mut solved = 0;
        for t in [
            -plan.duration_s,
            -0.6,
            -plan.throw_duration_s,
            -0.2,
            -0.05,
            0.0,
        ] {
            let (a, b) = (plan.state(t), rolled.state(t));
            assert!((a.pose.translation.vector - b.pose.translation.vector).norm() < 1e-12);
            assert!((a.velocity - b.velocity).norm() < 1e-12);
            assert!((a.angular_velocity - b.angular_velocity).norm() < 1e-12);
            assert!((a.acceleration - b.acceleration).norm() < 1e-12);
            assert!(b.pose.rotation.angle_to(&(a.pose.rotation * rz)) < 1e-12);
            // The UR5 makes it with the last joint offset by the roll and the others as they
            // were: the same TCP positions, the same joint speeds.
            if let Ok(q) = arm.ik_near(&a.pose, &cfg.release_joint_center_rad) {
                let mut q_rolled = q;
                q_rolled[5] += roll;
                let p = arm.tcp_pose(&q_rolled);
                assert!((p.translation.vector - b.pose.translation.vector).norm() < 1e-9);
                assert!(p.rotation.angle_to(&b.pose.rotation) < 1e-9);
                solved += 1;
            }
        }
        assert!(solved >= 3, "IK solved {solved} of 6 poses");
        // Any turn in the hand's frame: the same positions and twists, R·turn throughout.
        let turn = UnitQuaternion::from_euler_angles(0.3, -0.2, 0.5);
        let turned = plan.turned_in_hand(&turn);
        for t in [-plan.duration_s, -plan.throw_duration_s, -0.1, 0.0] {
            let (a, b) = (plan.state(t), turned.state(t));
            assert!((a.pose.translation.vector - b.pose.translation.vector).norm() < 1e-12);
            assert!((a.angular_velocity - b.angular_velocity).norm() < 1e-12);
            assert!(b.pose.rotation.angle_to(&(a.pose.rotation * turn)) < 1e-12);
        }
    }

    #[test]
    fn an_earlier_or_later_release_keeps_the_motion_before_it() {
        let cfg = TossConfig::default();
        let arm = Arm::ur5(nalgebra::Isometry3::identity());
        let mut rng = Rng::new(9);
        for _ in 0..10 {
            let plan = TossPlan::sample(&cfg, &arm, &mut rng);
            for t_r in [-0.03, -0.01, 0.02] {
                let moved = plan.released_at(t_r);
                for t in [
                    -plan.duration_s,
                    -plan.throw_duration_s - 0.01,
                    -0.2,
                    -0.05,
                    t_r,
                ] {
                    let (a, b) = (plan.state(t), moved.state(t - t_r));
                    assert!(
                        (a.pose.translation.vector - b.pose.translation.vector).norm() < 1e-12,
                        "{t_r} {t}"
                    );
                    assert!(
                        a.pose.rotation.angle_to(&b.pose.rotation) < 1e-9,
                        "{t_r} {t}"
                    );
                    assert!((a.velocity - b.velocity).norm() < 1e-9);
                    assert!((a.angular_velocity - b.angular_velocity).norm() < 1e-9);
                }
            }
        }
    }
}
