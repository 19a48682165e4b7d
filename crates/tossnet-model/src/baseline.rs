//! Physics guesses from proprioception alone, the floor every learned model must clear.
//!
//! `Ballistic`: the object is assumed to leave with the end-effector's state — the last robot
//! sample extrapolated to release at constant velocity — and to fly ballistically while turning
//! at the end-effector's angular velocity. It ignores the grasp offset, the CoM and slip.

use crate::features::{release_reference, to_trajectory, OUT_DIM};
use crate::metrics::{toss_errors, TossErrors};
use nalgebra::Vector3;
use tossnet_data::loader::TossData;

/// A predicted trajectory: (position, mock-frame rotation vector) per waypoint.
pub type Trajectory = Vec<(Vector3<f64>, Vector3<f64>)>;

/// The constant-velocity ballistic guess from the end-effector release state: TossNet's
/// output with a zero residual (see `features`).
pub fn ballistic(
    robot_t_s: &[f32],
    robot_pose: &[f32],
    robot_twist: &[f32],
    traj_t_s: &[f32],
) -> Trajectory {
    let r = release_reference(robot_t_s, robot_pose, robot_twist);
    to_trajectory(&vec![0.0; traj_t_s.len() * OUT_DIM], traj_t_s, &r)
}

/// True trajectory and valid mask of toss row `i` of `data`.
pub fn truth(data: &TossData, i: usize) -> (Trajectory, Vec<bool>) {
    let p = data.column("traj_pos").row(i);
    let o = data.column("traj_rotvec").row(i);
    let valid = data
        .column("traj_valid")
        .row(i)
        .iter()
        .map(|&v| v > 0.5)
        .collect();
    let v3 = |x: &[f32], j: usize| {
        Vector3::new(x[3 * j] as f64, x[3 * j + 1] as f64, x[3 * j + 2] as f64)
    };
    (
        (0..data.traj_t_s.len())
            .map(|j| (v3(p, j), v3(o, j)))
            .collect(),
        valid,
    )
}

/// Errors of the ballistic baseline on every toss of `data`.
pub fn evaluate_ballistic(data: &TossData) -> Vec<TossErrors> {
    (0..data.len())
        .map(|i| {
            let pred = ballistic(
                data.column("robot_t_s").row(i),
                data.column("robot_pose").row(i),
                data.column("robot_twist").row(i),
                &data.traj_t_s,
            );
            let (t, valid) = truth(data, i);
            toss_errors(&t, &pred, &valid)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ballistic_extrapolates_the_last_sample_to_release_then_falls() {
        // Last robot sample 2 ms before release at p with velocity v and spin w about z.
        let (p, v, w) = (
            Vector3::new(0.4, 0.1, 0.5),
            Vector3::new(1.0, 0.0, 2.0),
            3.0,
        );
        let t = [-0.004_f32, -0.002];
        let pose = [
            0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, p.x as f32, p.y as f32, p.z as f32, 1.0, 0.0, 0.0,
            0.0,
        ];
        let tw = [0.0; 6]
            .iter()
            .chain(&[v.x as f32, v.y as f32, v.z as f32, 0.0, 0.0, w as f32])
            .copied()
            .collect::<Vec<f32>>();
        let traj_t: Vec<f32> = (1..=60).map(|j| 0.01 * j as f32).collect();
        let pred = ballistic(&t, &pose, &tw, &traj_t);
        for (j, (pos, rv)) in pred.iter().enumerate() {
            let s = traj_t[j] as f64;
            let expect = p + v * (s + 0.002) + Vector3::new(0.0, 0.0, -9.80665 * 0.5 * s * s);
            assert!((pos - expect).norm() < 1e-6, "waypoint {j}");
            // Rotation about z only, continuous: angle = w (s + 0.002), even past π.
            assert!(
                (rv - Vector3::new(0.0, 0.0, w * (s + 0.002))).norm() < 1e-5,
                "waypoint {j}: {rv:?}"
            );
        }
    }
}
