//! Features and targets built from a real (tiny) dataset invert back to the paper's trajectory.

mod common;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use tossnet_data::loader::{Subset, TossData};
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_model::baseline::truth;
use tossnet_model::data::features::{
    build, residual_to_frame, targets_to_frame, to_trajectory, to_trajectory_in, InputWindow,
    ResidualFrame, OUT_DIM,
};

#[test]
fn targets_invert_to_the_true_trajectory_and_windows_truncate() {
    let dir = common::tmp("feat");
    let mut sim = common::sim3();
    // The instant release, so that the CoM flies ballistically from the rigid carry at t = 0
    // (the opening gripper carries it on through its latency first).
    sim.grasp.release = tossnet_sim::config::Release::Instant;
    let o = GenerateOptions::new(Preset::Gs, 4, dir.clone())
        .with_seed(1)
        .with_shard_size(4)
        .with_sim(sim);
    generate(&o, &|| {}).unwrap();
    let data = TossData::load(&dir, Subset::All).unwrap();
    let f = build(&data, InputWindow::new(1.0)).unwrap();
    assert_eq!((f.n, f.tx, f.tf, f.tc, f.tw), (4, 101, 101, 101, 60));
    assert_eq!(f.pose.len(), 4 * 101 * 10);
    assert_eq!(f.ft.len(), 4 * 101 * 7);
    assert_eq!(f.sync.len(), 4 * 101 * 21);
    for i in 0..f.n {
        let row = &f.target[i * f.tw * OUT_DIM..(i + 1) * f.tw * OUT_DIM];
        let (t, _) = truth(&data, i);
        let back = to_trajectory(row, &data.traj_t_s, &f.reference[i]);
        for (a, b) in back.iter().zip(&t) {
            assert!((a.0 - b.0).norm() < 1e-5, "position");
            // The release orientation is estimated from the last (noisy) robot sample.
            assert!(
                (a.1 - b.1).norm() < 2e-3,
                "orientation {}",
                (a.1 - b.1).norm()
            );
        }
        // Last pose sample time is the last robot stamp, within 2 ms of release.
        let last_t = f.pose[(i * f.tx + f.tx - 1) * 10 + 9];
        assert!((-0.0025..=0.0).contains(&last_t));
    }
    // Gripper-frame residuals invert to the same trajectory, and at release they are the CoM
    // offset in the gripper: for a rigid release dp_g(t) = c + t·(ω_g × c), so the two first
    // waypoints extrapolate linearly to c at t = 0.
    let mut g = f.clone();
    targets_to_frame(&mut g, &data.traj_t_s, ResidualFrame::Gripper);
    let (t1, t2) = (data.traj_t_s[0] as f64, data.traj_t_s[1] as f64);
    for i in 0..f.n {
        let row = &g.target[i * f.tw * OUT_DIM..(i + 1) * f.tw * OUT_DIM];
        let world = &f.target[i * f.tw * OUT_DIM..(i + 1) * f.tw * OUT_DIM];
        let a = to_trajectory(world, &data.traj_t_s, &f.reference[i]);
        let b = to_trajectory_in(row, &data.traj_t_s, &f.reference[i], ResidualFrame::Gripper);
        for (x, y) in a.iter().zip(&b) {
            assert!((x.0 - y.0).norm() < 1e-6 && (x.1 - y.1).norm() < 1e-5);
        }
        let v = |j: usize| {
            Vector3::new(
                row[6 * j] as f64,
                row[6 * j + 1] as f64,
                row[6 * j + 2] as f64,
            )
        };
        let c0 = v(0) + (v(0) - v(1)) * (t1 / (t2 - t1));
        let og = data.object_in_gripper_release().row(i);
        let com = data.com_in_object_m().row(i);
        let q = UnitQuaternion::from_quaternion(Quaternion::new(
            og[3] as f64,
            og[4] as f64,
            og[5] as f64,
            og[6] as f64,
        ));
        let c = Vector3::new(og[0] as f64, og[1] as f64, og[2] as f64)
            + q * Vector3::new(com[0] as f64, com[1] as f64, com[2] as f64);
        assert!((c0 - c).norm() < 1e-3, "CoM in gripper {c0} vs {c}");
        // The rotation residual vanishes at release in the mock frame too.
        let r = |j: usize| {
            Vector3::new(
                row[6 * j + 3] as f64,
                row[6 * j + 4] as f64,
                row[6 * j + 5] as f64,
            )
        };
        assert!((r(0) + (r(0) - r(1)) * (t1 / (t2 - t1))).norm() < 5e-3);
        // Carried residuals undo the rigid carry t·ω × c: the CoM flies ballistically from a
        // rigid release, so the position residual is c itself at every waypoint (up to the
        // release's departure from a rigid grasp and the twist estimated from the last sample).
        let mut h = world.to_vec();
        residual_to_frame(
            &mut h,
            &data.traj_t_s,
            &f.reference[i],
            ResidualFrame::Carried,
        );
        let b = to_trajectory_in(&h, &data.traj_t_s, &f.reference[i], ResidualFrame::Carried);
        for (x, y) in a.iter().zip(&b) {
            assert!((x.0 - y.0).norm() < 1e-6 && (x.1 - y.1).norm() < 1e-5);
        }
        let valid = data.traj_valid().row(i);
        let (mut carried_err, mut gripper_err) = (0.0f64, 0.0f64);
        for j in (0..f.tw).filter(|&j| valid[j] > 0.5) {
            let hj = Vector3::new(h[6 * j] as f64, h[6 * j + 1] as f64, h[6 * j + 2] as f64);
            carried_err = carried_err.max((hj - c).norm());
            gripper_err = gripper_err.max((v(j) - c).norm());
        }
        // (Measured on these 4 tosses: carried 0.4–4.4 mm, gripper 29–64 mm.)
        assert!(
            carried_err < 8e-3,
            "carried residual departs from c by {carried_err}"
        );
        assert!(
            gripper_err > 3.0 * carried_err,
            "gripper {gripper_err} vs carried {carried_err}"
        );
    }
    let short = build(&data, InputWindow::new(0.1)).unwrap();
    assert_eq!((short.tx, short.tf, short.tc), (11, 11, 11));
    // The short window is the tail of the long one.
    assert_eq!(&short.pose[..11 * 10], &f.pose[90 * 10..101 * 10]);
    let e = build(&data, InputWindow::new(2.0)).unwrap_err().to_string();
    assert!(e.contains("input window"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
