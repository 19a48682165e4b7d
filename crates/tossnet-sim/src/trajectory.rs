//! Trajectory parameterization with the mock body frame b' (paper Sec. III-B).
//!
//! b' sits at the object's CoM and, at release, has the gripper's orientation (R^g_b' = I), so
//! the same toss of objects with equal dynamics gives the same trajectory whatever body frame
//! the object was modelled in, and grasping a symmetric object from either side is consistent.

use crate::flight::Flight;
use crate::math::rotvec_continuous;
use nalgebra::{UnitQuaternion, Vector3};

/// Sub-samples per waypoint interval used when unwrapping rotation vectors.
const UNWRAP_SUBSTEPS: usize = 32;

/// A flight parameterized in the mock frame, waypoints j = 1..n.
#[derive(Clone, Debug)]
pub struct MockTrajectory {
    /// Waypoint times after release [s].
    pub t_s: Vec<f64>,
    /// p_j: position of b' (= CoM) in the robot frame.
    pub position: Vec<Vector3<f64>>,
    /// o_j: rotation vector of R^r_b'(t_j) (orientation of b' in the robot frame), unwrapped to be
    /// continuous in time starting from the principal log of the gripper orientation at release.
    pub rotvec: Vec<Vector3<f64>>,
    /// Rotation vector of R^r_b'(t_j)·R^r_b'(0)ᵀ: the rotation displacement since release, from 0.
    ///
    /// Both vectors are unwrapped to the 2π-equivalent nearest the previous waypoint, so their
    /// angle never jumps by 2π. On the shell |r| = 2πk the angle-axis map is singular (every axis
    /// gives the identity): a precessing tumble crossing it may swing the vector's axis.
    pub delta_rotvec: Vec<Vector3<f64>>,
}

/// Parameterize `flight` with the mock frame defined by the gripper orientation at release.
pub fn mock_frame_trajectory(
    flight: &Flight,
    object_orientation_at_release: &UnitQuaternion<f64>,
    gripper_orientation_at_release: &UnitQuaternion<f64>,
) -> MockTrajectory {
    // Constant b' orientation in the object frame: R^o_b' = (R^r_o(0))ᵀ R^r_g(0).
    let mock_in_object = object_orientation_at_release.inverse() * gripper_orientation_at_release;
    let r0 = *gripper_orientation_at_release;
    let mut prev = r0.scaled_axis();
    let mut prev_delta = Vector3::zeros();
    let mut out = MockTrajectory {
        t_s: flight.t_s.clone(),
        position: flight.com_world.clone(),
        rotvec: Vec::with_capacity(flight.t_s.len()),
        delta_rotvec: Vec::with_capacity(flight.t_s.len()),
    };
    // Unwrap along a slerp-refined path between waypoints: a coarse 10 ms step (up to ~0.3 rad)
    // can pick the wrong 2π-equivalent where the path passes near a multiple of 2π.
    let mut prev_q = *object_orientation_at_release;
    for q_obj in &flight.orientation_world {
        for s in 1..=UNWRAP_SUBSTEPS {
            let f = s as f64 / UNWRAP_SUBSTEPS as f64;
            let q = if s == UNWRAP_SUBSTEPS {
                *q_obj
            } else {
                prev_q.try_slerp(q_obj, f, 1e-12).unwrap_or(*q_obj)
            };
            let r_mock = q * mock_in_object;
            prev = rotvec_continuous(&r_mock, &prev);
            prev_delta = rotvec_continuous(&(r_mock * r0.inverse()), &prev_delta);
        }
        prev_q = *q_obj;
        out.rotvec.push(prev);
        out.delta_rotvec.push(prev_delta);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::FlightConfig;
    use crate::flight::{FlightInit, FlightIntegrator};
    use crate::object::MassProperties;
    use nalgebra::Matrix3;

    fn flight_of(w_body: Vector3<f64>, moments: Vector3<f64>, q0: UnitQuaternion<f64>) -> Flight {
        let m = MassProperties {
            mass_kg: 0.2,
            com_in_object_m: Vector3::zeros(),
            inertia_com_object_kg_m2: Matrix3::from_diagonal(&moments),
            principal_moments_kg_m2: moments,
            principal_axes_in_object: Matrix3::identity(),
        };
        let cfg = FlightConfig {
            landing_plane_z_m: -1e6,
            ..Default::default()
        };
        let init = FlightInit {
            com_world: Vector3::zeros(),
            com_velocity_world: Vector3::new(1.0, 0.0, 1.0),
            orientation_world: q0,
            angular_velocity_world: q0 * w_body,
        };
        FlightIntegrator::new(&m, &cfg).run(&init, |_| 0.0, 0.1)
    }

    #[test]
    fn continuous_for_an_object_spinning_through_four_pi() {
        // Spin about a principal axis: the rotation since release is about one fixed axis, so
        // its rotation vector must grow linearly to 24 rad/s · 0.6 s = 14.4 rad (> 4π).
        let q0 = UnitQuaternion::from_euler_angles(0.5, 0.2, -0.4);
        let w = 24.0;
        let flight = flight_of(
            Vector3::new(0.0, 0.0, w),
            Vector3::new(2e-4, 3e-4, 4e-4),
            q0,
        );
        let grip = UnitQuaternion::from_euler_angles(2.9, -0.3, 1.2);
        let traj = mock_frame_trajectory(&flight, &q0, &grip);
        let axis = q0 * Vector3::z();
        for j in 0..traj.t_s.len() {
            let expect = axis * (w * traj.t_s[j]);
            assert!(
                (traj.delta_rotvec[j] - expect).norm() < 1e-9,
                "waypoint {j}"
            );
            let r_mock = flight.orientation_world[j] * q0.inverse() * grip;
            assert!(UnitQuaternion::from_scaled_axis(traj.rotvec[j]).angle_to(&r_mock) < 1e-9);
            let prev = if j == 0 {
                grip.scaled_axis()
            } else {
                traj.rotvec[j - 1]
            };
            assert!((traj.rotvec[j] - prev).norm() < 1.0, "branch jump at {j}");
        }
        assert!(traj.delta_rotvec.last().unwrap().norm() > 4.0 * std::f64::consts::PI);
    }

    #[test]
    fn continuous_for_an_object_tumbling_past_two_pi() {
        // Precessing tumble through > 2π: no 2π branch jumps in the angle, which grows smoothly,
        // and each vector is a true rotation vector of the mock frame. On the shell |r| = 2πk
        // the angle-axis map collapses a whole sphere onto the identity, so when a precessing
        // path crosses it the vector's axis is not determined by the rotations and may swing;
        // only its angle is continuous there (the quaternions in the dataset are continuous).
        let q0 = UnitQuaternion::from_euler_angles(0.5, 0.2, -0.4);
        let w = Vector3::new(1.0, 2.0, 24.0);
        let flight = flight_of(w, Vector3::new(2e-4, 3e-4, 4e-4), q0);
        let grip = UnitQuaternion::from_euler_angles(2.9, -0.3, 1.2);
        let traj = mock_frame_trajectory(&flight, &q0, &grip);
        let travelled: f64 = flight
            .orientation_world
            .windows(2)
            .map(|w| w[0].angle_to(&w[1]))
            .sum();
        assert!(
            travelled > std::f64::consts::TAU,
            "tumbled only {travelled} rad"
        );
        let step = w.norm() * 0.01 * 1.01;
        let mut prev: Vector3<f64> = Vector3::zeros();
        for j in 0..traj.t_s.len() {
            let d: Vector3<f64> = traj.delta_rotvec[j];
            assert!(
                (d.norm() - prev.norm()).abs() <= step,
                "angle jump at {j}: {prev:?} -> {d:?}"
            );
            let r_delta = flight.orientation_world[j] * q0.inverse();
            assert!(UnitQuaternion::from_scaled_axis(d).angle_to(&r_delta) < 1e-9);
            prev = d;
        }
    }

    #[test]
    fn mock_frame_is_independent_of_the_object_body_frame() {
        // Same physical motion described in two body frames (differing by a constant rotation)
        // gives the same mock-frame trajectory.
        let moments = Vector3::new(2e-4, 3e-4, 4e-4);
        let mk = |axes: Matrix3<f64>| MassProperties {
            mass_kg: 0.2,
            com_in_object_m: Vector3::zeros(),
            inertia_com_object_kg_m2: axes * Matrix3::from_diagonal(&moments) * axes.transpose(),
            principal_moments_kg_m2: moments,
            principal_axes_in_object: axes,
        };
        let c = UnitQuaternion::from_euler_angles(0.7, 1.1, -2.0);
        let m1 = mk(Matrix3::identity());
        let m2 = mk(c.inverse().to_rotation_matrix().into_inner());
        let cfg = FlightConfig {
            landing_plane_z_m: -1e6,
            ..Default::default()
        };
        let q1 = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
        let w = Vector3::new(3.0, -8.0, 5.0);
        let i1 = FlightInit {
            com_world: Vector3::zeros(),
            com_velocity_world: Vector3::new(1.0, 0.0, 2.0),
            orientation_world: q1,
            angular_velocity_world: w,
        };
        let i2 = FlightInit {
            orientation_world: q1 * c,
            ..i1
        };
        let f1 = FlightIntegrator::new(&m1, &cfg).run(&i1, |_| 0.0, 0.1);
        let f2 = FlightIntegrator::new(&m2, &cfg).run(&i2, |_| 0.0, 0.1);
        let g = UnitQuaternion::from_euler_angles(-0.4, 0.0, 0.9);
        let t1 = mock_frame_trajectory(&f1, &q1, &g);
        let t2 = mock_frame_trajectory(&f2, &(q1 * c), &g);
        for j in 0..t1.t_s.len() {
            assert!((t1.rotvec[j] - t2.rotvec[j]).norm() < 1e-9);
            assert!((t1.position[j] - t2.position[j]).norm() < 1e-12);
        }
    }
}
