//! Trajectory parameterization with the mock body frame b' (paper Sec. III-B).
//!
//! b' sits at the object's CoM and, at release, has the gripper's orientation (R^g_b' = I), so
//! the same toss of objects with equal dynamics gives the same trajectory whatever body frame
//! the object was modelled in, and grasping a symmetric object from either side is consistent.

use crate::flight::Flight;
use crate::math::rotvec_continuous;
use nalgebra::{UnitQuaternion, Vector3};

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
    for q_obj in &flight.orientation_world {
        let r_mock = q_obj * mock_in_object;
        prev = rotvec_continuous(&r_mock, &prev);
        prev_delta = rotvec_continuous(&(r_mock * r0.inverse()), &prev_delta);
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

    #[test]
    fn continuous_for_an_object_tumbling_past_two_pi() {
        let moments = Vector3::new(2e-4, 3e-4, 4e-4);
        let m = MassProperties {
            mass_kg: 0.2,
            com_in_object_m: Vector3::zeros(),
            inertia_com_object_kg_m2: Matrix3::from_diagonal(&moments),
            principal_moments_kg_m2: moments,
            principal_axes_in_object: Matrix3::identity(),
        };
        let mut cfg = FlightConfig::default();
        cfg.landing_plane_z_m = -1e6;
        let q0 = UnitQuaternion::from_euler_angles(0.5, 0.2, -0.4);
        let w = Vector3::new(1.0, 2.0, 24.0); // ≈ 14 rad in 0.6 s, > 2π
        let init = FlightInit {
            com_world: Vector3::zeros(),
            com_velocity_world: Vector3::new(1.0, 0.0, 1.0),
            orientation_world: q0,
            angular_velocity_world: q0 * w,
        };
        let flight = FlightIntegrator::new(&m, &cfg).run(&init, |_| 0.0, 0.1);
        let grip = UnitQuaternion::from_euler_angles(2.9, -0.3, 1.2);
        let traj = mock_frame_trajectory(&flight, &q0, &grip);
        let total = traj.delta_rotvec.last().unwrap().norm();
        assert!(total > std::f64::consts::TAU, "tumbled {total} rad");
        // A rotation vector moves faster than the rotation itself near angles of odd multiples of
        // π (|ω|T = 0.24 rad here); a branch jump would be ≈ 2π. 1 rad separates the two.
        let max_step = 1.0;
        let mut prev = grip.scaled_axis();
        let mut prev_d = Vector3::zeros();
        for j in 0..traj.t_s.len() {
            assert!((traj.rotvec[j] - prev).norm() <= max_step, "jump at {j}: {:?} -> {:?}", prev, traj.rotvec[j]);
            assert!((traj.delta_rotvec[j] - prev_d).norm() <= max_step, "jump at {j}");
            // Each vector is a true rotation vector of the mock frame.
            let r_mock = flight.orientation_world[j] * q0.inverse() * grip;
            assert!(UnitQuaternion::from_scaled_axis(traj.rotvec[j]).angle_to(&r_mock) < 1e-9);
            prev = traj.rotvec[j];
            prev_d = traj.delta_rotvec[j];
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
        let mut cfg = FlightConfig::default();
        cfg.landing_plane_z_m = -1e6;
        let q1 = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
        let w = Vector3::new(3.0, -8.0, 5.0);
        let i1 = FlightInit {
            com_world: Vector3::zeros(),
            com_velocity_world: Vector3::new(1.0, 0.0, 2.0),
            orientation_world: q1,
            angular_velocity_world: w,
        };
        let i2 = FlightInit { orientation_world: q1 * c, ..i1 };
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
