//! Shard schema: how a batch of tosses becomes named numpy arrays.
//!
//! `N` is the number of tosses in the shard, `m1`/`m3`/`mc` the robot/F/T/synchronized sample
//! counts, `n` the number of trajectory waypoints. Every array is documented in
//! `docs/dataset.md`; [`SCHEMA`] is the machine-readable copy written into the manifest.

use crate::npz::{NpzError, NpzWriter};
use tossnet_sim::flight::FlightInit;
use tossnet_sim::math::pose7;
use tossnet_sim::toss::TossRecord;

/// Array name, shape (symbolic), dtype, unit and frame.
pub const SCHEMA: &[(&str, &str, &str, &str)] = &[
    (
        "toss_index",
        "[N]",
        "int64",
        "global toss index in the dataset",
    ),
    ("object_id", "[N]", "int32", "index into manifest.objects"),
    (
        "grasp_id",
        "[N]",
        "int32",
        "index into manifest.grasp_sets[object].grasps",
    ),
    ("mass_kg", "[N]", "float64", "object mass [kg]"),
    (
        "com_in_object_m",
        "[N,3]",
        "float64",
        "CoM in the object frame [m]",
    ),
    (
        "inertia_com_object_kg_m2",
        "[N,3,3]",
        "float64",
        "inertia about the CoM, object axes [kg m^2]",
    ),
    ("grip_force_n", "[N]", "float64", "grip force [N]"),
    (
        "gripper_width_m",
        "[N]",
        "float32",
        "finger opening the gripper reports at the open command (pads' distance, in steps of sensor.gripper_position_resolution_m) [m]",
    ),
    (
        "attempts",
        "[N]",
        "int32",
        "toss actions sampled until a feasible one (1 = first)",
    ),
    (
        "grasp_object_in_gripper",
        "[N,7]",
        "float64",
        "nominal grasp: object frame in gripper (TCP) frame, (x,y,z,qw,qx,qy,qz) [m]",
    ),
    (
        "object_in_gripper_start",
        "[N,7]",
        "float64",
        "object in gripper when the toss motion starts",
    ),
    (
        "object_in_gripper_release",
        "[N,7]",
        "float64",
        "object in gripper at release",
    ),
    (
        "slip_translation_m",
        "[N]",
        "float64",
        "in-hand slip from motion start to release, translation [m]",
    ),
    (
        "slip_rotation_rad",
        "[N]",
        "float64",
        "in-hand slip from motion start to release, rotation [rad]",
    ),
    (
        "release_tcp_pose",
        "[N,7]",
        "float64",
        "realised TCP pose at release, robot frame",
    ),
    (
        "release_tcp_twist",
        "[N,6]",
        "float64",
        "realised TCP twist (v [m/s], w [rad/s]) at release, robot frame",
    ),
    (
        "release_com_world",
        "[N,3]",
        "float64",
        "object CoM at release, robot frame [m]",
    ),
    (
        "release_object_quat_world",
        "[N,4]",
        "float64",
        "object frame orientation at release (qw,qx,qy,qz)",
    ),
    (
        "release_com_velocity_world",
        "[N,3]",
        "float64",
        "CoM velocity at release [m/s]",
    ),
    (
        "release_angular_velocity_world",
        "[N,3]",
        "float64",
        "object angular velocity at release [rad/s]",
    ),
    (
        "separation_t_s",
        "[N]",
        "float64",
        "time the last pad contact ended after the open command at t = 0 (0: instant release) [s]",
    ),
    (
        "separation_com_world",
        "[N,3]",
        "float64",
        "CoM when the object left the hand (start of the flight) [m]",
    ),
    (
        "separation_object_quat_world",
        "[N,4]",
        "float64",
        "object frame orientation when it left the hand (qw,qx,qy,qz)",
    ),
    (
        "separation_com_velocity_world",
        "[N,3]",
        "float64",
        "CoM velocity when the object left the hand [m/s]",
    ),
    (
        "separation_angular_velocity_world",
        "[N,3]",
        "float64",
        "angular velocity when the object left the hand [rad/s]",
    ),
    (
        "recontact",
        "[N]",
        "bool",
        "an opening pad touched the object again after it had first let go",
    ),
    (
        "plan_release_pose",
        "[N,7]",
        "float64",
        "planned TCP release pose",
    ),
    (
        "plan_release_twist",
        "[N,6]",
        "float64",
        "planned TCP release twist",
    ),
    (
        "plan_duration_s",
        "[N]",
        "float64",
        "toss motion duration from rest [s]",
    ),
    (
        "robot_t_s",
        "[N,m1]",
        "float32",
        "robot state time stamps relative to release [s] (<= 0)",
    ),
    (
        "robot_pose",
        "[N,m1,7]",
        "float32",
        "measured TCP pose (x,y,z [m], qw,qx,qy,qz), robot frame; quaternion sign continuous",
    ),
    (
        "robot_twist",
        "[N,m1,6]",
        "float32",
        "measured TCP twist (v [m/s], w [rad/s]), robot frame",
    ),
    (
        "ft_t_s",
        "[N,m3]",
        "float32",
        "F/T time stamps relative to release [s] (<= 0)",
    ),
    (
        "ft_wrench",
        "[N,m3,6]",
        "float32",
        "F/T reading (Fx,Fy,Fz [N], Tx,Ty,Tz [N m]), sensor frame",
    ),
    (
        "ft_bias",
        "[N,6]",
        "float64",
        "residual F/T bias of the toss (already included in ft_wrench)",
    ),
    (
        "sync_t_s",
        "[mc]",
        "float32",
        "synchronized clock, ends at 0 (release) [s]",
    ),
    (
        "sync",
        "[N,mc,19]",
        "float32",
        "robot_pose(7) + robot_twist(6) + ft_wrench(6) resampled on sync_t_s",
    ),
    (
        "traj_t_s",
        "[n]",
        "float64",
        "waypoint times after release, j*T for j = 1..n [s]",
    ),
    (
        "traj_pos",
        "[N,n,3]",
        "float64",
        "p_j: CoM (= mock frame origin) in the robot frame [m]",
    ),
    (
        "traj_rotvec",
        "[N,n,3]",
        "float64",
        "o_j: rotation vector of the mock frame b' in the robot frame, continuous in time [rad]",
    ),
    (
        "traj_delta_rotvec",
        "[N,n,3]",
        "float64",
        "rotation vector of R_b'(t) R_b'(0)^T: rotation since release, continuous [rad]",
    ),
    (
        "traj_object_quat",
        "[N,n,4]",
        "float64",
        "object frame orientation (qw,qx,qy,qz), robot frame",
    ),
    (
        "traj_com_velocity",
        "[N,n,3]",
        "float64",
        "CoM velocity [m/s]",
    ),
    (
        "traj_angular_velocity",
        "[N,n,3]",
        "float64",
        "angular velocity, robot frame [rad/s]",
    ),
    (
        "traj_valid",
        "[N,n]",
        "bool",
        "false after landing (such waypoints repeat the touchdown state)",
    ),
    (
        "landed",
        "[N]",
        "bool",
        "touched the landing plane within the horizon",
    ),
    (
        "landing_t_s",
        "[N]",
        "float64",
        "touchdown time after release [s]; -1 if not landed",
    ),
    (
        "landing_com_world",
        "[N,3]",
        "float64",
        "CoM at touchdown [m]; 0 if not landed",
    ),
];

/// Per-toss bookkeeping that is not in the [`TossRecord`] itself.
#[derive(Clone, Copy, Debug)]
pub struct TossMeta {
    /// Global toss index.
    pub toss_index: u64,
    /// Object index in the manifest.
    pub object_id: usize,
    /// Grasp index in the object's grasp set.
    pub grasp_id: usize,
}

fn flat<const D: usize>(rows: impl Iterator<Item = [f64; D]>) -> Vec<f64> {
    rows.flat_map(|r| r.into_iter()).collect()
}

fn f32s(v: Vec<f64>) -> Vec<f32> {
    v.into_iter().map(|x| x as f32).collect()
}

/// A body state's four arrays, `{prefix}_com_world`, `_object_quat_world` (qw,qx,qy,qz),
/// `_com_velocity_world` and `_angular_velocity_world`, for tosses 0..n.
fn add_state<'a>(
    w: &mut NpzWriter,
    prefix: &str,
    n: usize,
    state: impl Fn(usize) -> &'a FlightInit,
) -> Result<(), NpzError> {
    let rows = |f: &dyn Fn(&FlightInit) -> [f64; 3]| flat((0..n).map(|i| f(state(i))));
    w.add_f64(
        &format!("{prefix}_com_world"),
        &[n, 3],
        &rows(&|s| s.com_world.into()),
    )?;
    w.add_f64(
        &format!("{prefix}_object_quat_world"),
        &[n, 4],
        &flat((0..n).map(|i| {
            let q = state(i).orientation_world;
            [q.w, q.i, q.j, q.k]
        })),
    )?;
    w.add_f64(
        &format!("{prefix}_com_velocity_world"),
        &[n, 3],
        &rows(&|s| s.com_velocity_world.into()),
    )?;
    w.add_f64(
        &format!("{prefix}_angular_velocity_world"),
        &[n, 3],
        &rows(&|s| s.angular_velocity_world.into()),
    )
}

/// Build the npz arrays of one shard. All records must come from one configuration.
pub fn shard_arrays(
    records: &[(TossMeta, TossRecord, tossnet_sim::object::MassProperties)],
) -> Result<NpzWriter, NpzError> {
    let n = records.len();
    let first = &records[0].1;
    let m1 = first.robot.t_s.len();
    let m3 = first.ft_t_s.len();
    let mc = first.sync_t_s.len();
    let nw = first.flight.t_s.len();
    let mut w = NpzWriter::new();
    let it = || records.iter();
    w.add_i64(
        "toss_index",
        &[n],
        &it().map(|r| r.0.toss_index as i64).collect::<Vec<_>>(),
    )?;
    w.add_i32(
        "object_id",
        &[n],
        &it().map(|r| r.0.object_id as i32).collect::<Vec<_>>(),
    )?;
    w.add_i32(
        "grasp_id",
        &[n],
        &it().map(|r| r.0.grasp_id as i32).collect::<Vec<_>>(),
    )?;
    w.add_f64(
        "mass_kg",
        &[n],
        &it().map(|r| r.2.mass_kg).collect::<Vec<_>>(),
    )?;
    w.add_f64(
        "com_in_object_m",
        &[n, 3],
        &flat(it().map(|r| r.2.com_in_object_m.into())),
    )?;
    // nalgebra is column-major; write row-major 3x3.
    w.add_f64(
        "inertia_com_object_kg_m2",
        &[n, 3, 3],
        &it()
            .flat_map(|r| {
                let i = r.2.inertia_com_object_kg_m2;
                (0..3).flat_map(move |a| (0..3).map(move |b| i[(a, b)]))
            })
            .collect::<Vec<_>>(),
    )?;
    w.add_f64(
        "grip_force_n",
        &[n],
        &it().map(|r| r.1.grip_force_n).collect::<Vec<_>>(),
    )?;
    w.add_f32(
        "gripper_width_m",
        &[n],
        &it().map(|r| r.1.gripper_width_m as f32).collect::<Vec<_>>(),
    )?;
    w.add_i32(
        "attempts",
        &[n],
        &it().map(|r| r.1.attempts as i32).collect::<Vec<_>>(),
    )?;
    w.add_f64(
        "grasp_object_in_gripper",
        &[n, 7],
        &flat(it().map(|r| pose7(&r.1.grasp.object_in_gripper))),
    )?;
    w.add_f64(
        "object_in_gripper_start",
        &[n, 7],
        &flat(it().map(|r| pose7(&r.1.object_in_gripper_start))),
    )?;
    w.add_f64(
        "object_in_gripper_release",
        &[n, 7],
        &flat(it().map(|r| pose7(&r.1.object_in_gripper_release))),
    )?;
    w.add_f64(
        "slip_translation_m",
        &[n],
        &it().map(|r| r.1.slip_translation_m).collect::<Vec<_>>(),
    )?;
    w.add_f64(
        "slip_rotation_rad",
        &[n],
        &it().map(|r| r.1.slip_rotation_rad).collect::<Vec<_>>(),
    )?;
    w.add_f64(
        "release_tcp_pose",
        &[n, 7],
        &flat(it().map(|r| pose7(&r.1.tcp_pose_release))),
    )?;
    w.add_f64(
        "release_tcp_twist",
        &[n, 6],
        &flat(it().map(|r| r.1.tcp_twist_release.into())),
    )?;
    add_state(&mut w, "release", n, |i| &records[i].1.release)?;
    w.add_f64(
        "separation_t_s",
        &[n],
        &it().map(|r| r.1.separation_t_s).collect::<Vec<_>>(),
    )?;
    add_state(&mut w, "separation", n, |i| &records[i].1.separation)?;
    w.add_bool(
        "recontact",
        &[n],
        &it().map(|r| r.1.recontact).collect::<Vec<_>>(),
    )?;
    w.add_f64(
        "plan_release_pose",
        &[n, 7],
        &flat(it().map(|r| pose7(&r.1.plan.release_pose_world))),
    )?;
    w.add_f64(
        "plan_release_twist",
        &[n, 6],
        &flat(it().map(|r| {
            let (v, o) = (
                r.1.plan.release_velocity_world,
                r.1.plan.release_angular_velocity_world,
            );
            [v.x, v.y, v.z, o.x, o.y, o.z]
        })),
    )?;
    w.add_f64(
        "plan_duration_s",
        &[n],
        &it().map(|r| r.1.plan.duration_s).collect::<Vec<_>>(),
    )?;
    w.add_f32(
        "robot_t_s",
        &[n, m1],
        &f32s(it().flat_map(|r| r.1.robot.t_s.iter().copied()).collect()),
    )?;
    w.add_f32(
        "robot_pose",
        &[n, m1, 7],
        &f32s(flat(it().flat_map(|r| r.1.robot.pose.iter().copied()))),
    )?;
    w.add_f32(
        "robot_twist",
        &[n, m1, 6],
        &f32s(flat(it().flat_map(|r| r.1.robot.twist.iter().copied()))),
    )?;
    w.add_f32(
        "ft_t_s",
        &[n, m3],
        &f32s(it().flat_map(|r| r.1.ft_t_s.iter().copied()).collect()),
    )?;
    w.add_f32(
        "ft_wrench",
        &[n, m3, 6],
        &f32s(flat(it().flat_map(|r| r.1.ft.iter().copied()))),
    )?;
    w.add_f64("ft_bias", &[n, 6], &flat(it().map(|r| r.1.ft_bias.into())))?;
    w.add_f32("sync_t_s", &[mc], &f32s(first.sync_t_s.clone()))?;
    w.add_f32(
        "sync",
        &[n, mc, 19],
        &f32s(flat(it().flat_map(|r| r.1.sync.iter().copied()))),
    )?;
    w.add_f64("traj_t_s", &[nw], &first.flight.t_s)?;
    w.add_f64(
        "traj_pos",
        &[n, nw, 3],
        &flat(it().flat_map(|r| r.1.mock.position.iter().map(|v| (*v).into()))),
    )?;
    w.add_f64(
        "traj_rotvec",
        &[n, nw, 3],
        &flat(it().flat_map(|r| r.1.mock.rotvec.iter().map(|v| (*v).into()))),
    )?;
    w.add_f64(
        "traj_delta_rotvec",
        &[n, nw, 3],
        &flat(it().flat_map(|r| r.1.mock.delta_rotvec.iter().map(|v| (*v).into()))),
    )?;
    w.add_f64(
        "traj_object_quat",
        &[n, nw, 4],
        &flat(it().flat_map(|r| {
            let mut prev = r.1.release.orientation_world;
            r.1.flight.orientation_world.iter().map(move |q| {
                let q = tossnet_sim::math::quat_continuous(q, &prev);
                prev = q;
                [q.w, q.i, q.j, q.k]
            })
        })),
    )?;
    w.add_f64(
        "traj_com_velocity",
        &[n, nw, 3],
        &flat(it().flat_map(|r| r.1.flight.com_velocity_world.iter().map(|v| (*v).into()))),
    )?;
    w.add_f64(
        "traj_angular_velocity",
        &[n, nw, 3],
        &flat(it().flat_map(|r| {
            r.1.flight
                .angular_velocity_world
                .iter()
                .map(|v| (*v).into())
        })),
    )?;
    w.add_bool(
        "traj_valid",
        &[n, nw],
        &it()
            .flat_map(|r| r.1.flight.valid.iter().copied())
            .collect::<Vec<_>>(),
    )?;
    w.add_bool(
        "landed",
        &[n],
        &it()
            .map(|r| r.1.flight.landing.is_some())
            .collect::<Vec<_>>(),
    )?;
    w.add_f64(
        "landing_t_s",
        &[n],
        &it()
            .map(|r| r.1.flight.landing.map_or(-1.0, |l| l.t_s))
            .collect::<Vec<_>>(),
    )?;
    w.add_f64(
        "landing_com_world",
        &[n, 3],
        &flat(it().map(|r| r.1.flight.landing.map_or([0.0; 3], |l| l.com_world.into()))),
    )?;
    Ok(w)
}
