//! Tosses measured on a real robot (`tossnet import`) as a dataset: the same shards, manifest
//! and splits as a simulated one, so `train`, `eval`, `predict` and `report` read them
//! unchanged.
//!
//! A recording measures the streams, the object's flight (motion capture) and, through it,
//! the object's pose in the hand; the object's mass properties are what the user measured
//! (the objects file). What only a simulator knows — the plan, the grip force, the residual
//! F/T bias, the moment the last pad let go, re-contacts, the touchdown — is not written:
//! those arrays are left out of the shards and listed in the manifest's `absent`
//! ([`ABSENT_IN_RECORDINGS`]), never filled with stand-in values.

use crate::dataset::{write_atomic, DataError, Manifest, ShardInfo};
use crate::npz::NpzError;
use crate::schema::{array, ArraySpec, Sizes, SCHEMA};
use crate::shard::ShardWriter;
use crate::splits::write_splits;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use std::path::Path;
use tossnet_sim::math::pose7;
use tossnet_sim::object::MassProperties;

/// The arrays a recording does not have.
pub const ABSENT_IN_RECORDINGS: &[&ArraySpec] = &[
    &array::grasp_id,
    &array::grip_force_n,
    &array::attempts,
    &array::separation_t_s,
    &array::separation_com_world,
    &array::separation_object_quat_world,
    &array::separation_com_velocity_world,
    &array::separation_angular_velocity_world,
    &array::recontact,
    &array::plan_release_pose,
    &array::plan_release_twist,
    &array::plan_duration_s,
    &array::ft_bias,
    &array::landed,
    &array::landing_t_s,
    &array::landing_com_world,
];

/// One imported toss. Times are relative to the release command (t = 0), frames and units as
/// in docs/dataset.md.
#[derive(Clone, Debug)]
pub struct RecordedToss {
    /// Index of the toss in the dataset.
    pub toss_index: u64,
    /// Index into the manifest's objects.
    pub object_id: usize,
    /// The object's mass properties, as the objects file gives them.
    pub mass: MassProperties,
    /// The finger opening the gripper reported at the open command [m].
    pub gripper_width_m: f64,
    /// Object frame in the gripper frame at the start of the window (motion capture and the
    /// robot's pose); also written as the "nominal" grasp, which a recording does not know.
    pub object_in_gripper_start: Isometry3<f64>,
    /// Object frame in the gripper frame at the open command.
    pub object_in_gripper_release: Isometry3<f64>,
    /// TCP pose at the open command (the robot stream at t = 0).
    pub release_tcp_pose: Isometry3<f64>,
    /// TCP twist (v, ω) at the open command.
    pub release_tcp_twist: [f64; 6],
    /// Object CoM at the open command (motion capture).
    pub release_com_world: Vector3<f64>,
    /// Object frame orientation at the open command.
    pub release_object_quat_world: UnitQuaternion<f64>,
    /// CoM velocity at the open command (differentiated motion capture).
    pub release_com_velocity_world: Vector3<f64>,
    /// Angular velocity at the open command (differentiated motion capture).
    pub release_angular_velocity_world: Vector3<f64>,
    /// Robot stamps [s] (≤ 0).
    pub robot_t_s: Vec<f32>,
    /// TCP poses (x, y, z, qw, qx, qy, qz), sign-continuous quaternions.
    pub robot_pose: Vec<[f32; 7]>,
    /// TCP twists (v, ω).
    pub robot_twist: Vec<[f32; 6]>,
    /// F/T stamps [s] on the robot's clock (≤ 0).
    pub ft_t_s: Vec<f32>,
    /// F/T readings in the sensor frame.
    pub ft_wrench: Vec<[f32; 6]>,
    /// F/T stamps after the open command [s] (> 0; `sensor.ft_after_s` of the stream).
    pub ft_after_t_s: Vec<f32>,
    /// F/T readings then (N, N·m), sensor frame.
    pub ft_after_wrench: Vec<[f32; 6]>,
    /// The synchronized stream on the dataset's common clock.
    pub sync: Vec<[f32; 19]>,
    /// CoM at the waypoints.
    pub traj_pos: Vec<[f64; 3]>,
    /// Mock-frame rotation vectors o_j.
    pub traj_rotvec: Vec<[f64; 3]>,
    /// Rotation since release.
    pub traj_delta_rotvec: Vec<[f64; 3]>,
    /// Object frame orientation (qw, qx, qy, qz).
    pub traj_object_quat: Vec<[f64; 4]>,
    /// CoM velocity (differentiated motion capture).
    pub traj_com_velocity: Vec<[f64; 3]>,
    /// Angular velocity (differentiated motion capture).
    pub traj_angular_velocity: Vec<[f64; 3]>,
    /// False where motion capture has no frames around the waypoint (occluded, left the
    /// volume, landed).
    pub traj_valid: Vec<bool>,
}

/// The synchronized and waypoint clocks every toss of the dataset shares.
#[derive(Clone, Debug)]
pub struct Clocks {
    /// The synchronized stream's clock [s].
    pub sync_t_s: Vec<f32>,
    /// Waypoint times [s].
    pub traj_t_s: Vec<f64>,
}

fn flat<const D: usize, T: Copy>(rows: impl Iterator<Item = [T; D]>) -> Vec<T> {
    rows.flat_map(|r| r.into_iter()).collect()
}

fn v3(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// The shard of `tosses` (all of one import: equal sample counts).
pub fn recorded_shard(
    tosses: &[RecordedToss],
    clocks: &Clocks,
) -> Result<crate::npz::NpzWriter, NpzError> {
    let first = &tosses[0];
    let mut w = ShardWriter::new(Sizes {
        tosses: tosses.len(),
        robot_samples: first.robot_t_s.len(),
        ft_samples: first.ft_t_s.len(),
        sync_samples: clocks.sync_t_s.len(),
        ft_after_samples: first.ft_after_t_s.len(),
        waypoints: clocks.traj_t_s.len(),
    });
    let it = || tosses.iter();
    for spec in SCHEMA {
        if ABSENT_IN_RECORDINGS.contains(&spec) {
            w.skip(spec)?;
            continue;
        }
        match spec.name {
            "toss_index" => w.put(spec, &it().map(|t| t.toss_index as i64).collect::<Vec<_>>()),
            "object_id" => w.put(spec, &it().map(|t| t.object_id as i32).collect::<Vec<_>>()),
            "mass_kg" => w.put(spec, &it().map(|t| t.mass.mass_kg).collect::<Vec<_>>()),
            "com_in_object_m" => w.put(spec, &flat(it().map(|t| v3(&t.mass.com_in_object_m)))),
            "inertia_com_object_kg_m2" => w.put(
                spec,
                &it()
                    .flat_map(|t| {
                        let i = t.mass.inertia_com_object_kg_m2;
                        (0..3).flat_map(move |a| (0..3).map(move |b| i[(a, b)]))
                    })
                    .collect::<Vec<_>>(),
            ),
            "gripper_width_m" => w.put(
                spec,
                &it().map(|t| t.gripper_width_m as f32).collect::<Vec<_>>(),
            ),
            "grasp_object_in_gripper" | "object_in_gripper_start" => {
                w.put(spec, &flat(it().map(|t| pose7(&t.object_in_gripper_start))))
            }
            "object_in_gripper_release" => w.put(
                spec,
                &flat(it().map(|t| pose7(&t.object_in_gripper_release))),
            ),
            "slip_translation_m" => w.put(
                spec,
                &it()
                    .map(|t| {
                        (t.object_in_gripper_release.translation.vector
                            - t.object_in_gripper_start.translation.vector)
                            .norm()
                    })
                    .collect::<Vec<_>>(),
            ),
            "slip_rotation_rad" => w.put(
                spec,
                &it()
                    .map(|t| {
                        t.object_in_gripper_start
                            .rotation
                            .angle_to(&t.object_in_gripper_release.rotation)
                    })
                    .collect::<Vec<_>>(),
            ),
            "release_tcp_pose" => w.put(spec, &flat(it().map(|t| pose7(&t.release_tcp_pose)))),
            "release_tcp_twist" => w.put(spec, &flat(it().map(|t| t.release_tcp_twist))),
            "release_com_world" => w.put(spec, &flat(it().map(|t| v3(&t.release_com_world)))),
            "release_object_quat_world" => w.put(
                spec,
                &flat(it().map(|t| {
                    let q = t.release_object_quat_world;
                    [q.w, q.i, q.j, q.k]
                })),
            ),
            "release_com_velocity_world" => {
                w.put(spec, &flat(it().map(|t| v3(&t.release_com_velocity_world))))
            }
            "release_angular_velocity_world" => w.put(
                spec,
                &flat(it().map(|t| v3(&t.release_angular_velocity_world))),
            ),
            "robot_t_s" => w.put(
                spec,
                &it().flat_map(|t| t.robot_t_s.clone()).collect::<Vec<_>>(),
            ),
            "robot_pose" => w.put(spec, &flat(it().flat_map(|t| t.robot_pose.clone()))),
            "robot_twist" => w.put(spec, &flat(it().flat_map(|t| t.robot_twist.clone()))),
            "ft_t_s" => w.put(
                spec,
                &it().flat_map(|t| t.ft_t_s.clone()).collect::<Vec<_>>(),
            ),
            "ft_wrench" => w.put(spec, &flat(it().flat_map(|t| t.ft_wrench.clone()))),
            "ft_after_t_s" => w.put(
                spec,
                &it()
                    .flat_map(|t| t.ft_after_t_s.clone())
                    .collect::<Vec<_>>(),
            ),
            "ft_after_wrench" => w.put(spec, &flat(it().flat_map(|t| t.ft_after_wrench.clone()))),
            "sync_t_s" => w.put(spec, &clocks.sync_t_s),
            "sync" => w.put(spec, &flat(it().flat_map(|t| t.sync.clone()))),
            "traj_t_s" => w.put(spec, &clocks.traj_t_s),
            "traj_pos" => w.put(spec, &flat(it().flat_map(|t| t.traj_pos.clone()))),
            "traj_rotvec" => w.put(spec, &flat(it().flat_map(|t| t.traj_rotvec.clone()))),
            "traj_delta_rotvec" => {
                w.put(spec, &flat(it().flat_map(|t| t.traj_delta_rotvec.clone())))
            }
            "traj_object_quat" => w.put(spec, &flat(it().flat_map(|t| t.traj_object_quat.clone()))),
            "traj_com_velocity" => {
                w.put(spec, &flat(it().flat_map(|t| t.traj_com_velocity.clone())))
            }
            "traj_angular_velocity" => w.put(
                spec,
                &flat(it().flat_map(|t| t.traj_angular_velocity.clone())),
            ),
            "traj_valid" => w.put(
                spec,
                &it().flat_map(|t| t.traj_valid.clone()).collect::<Vec<_>>(),
            ),
            other => Err(NpzError::Invalid {
                entry: Some(other.to_string()),
                msg: "a recording has no value for it and it is not listed as absent".into(),
            }),
        }?;
    }
    w.finish()
}

/// Write `tosses` as a complete dataset in `out` (which must not exist): shards of
/// `shard_size`, `splits.npz` (seed `manifest.seed`) and the manifest, built in a sibling
/// temporary directory and renamed into place, so a failure leaves nothing behind.
/// `manifest` describes the recording (objects, robot description); its counts, shard list,
/// status and `absent` are set here.
pub fn write_recorded_dataset(
    out: &Path,
    mut manifest: Manifest,
    tosses: &[RecordedToss],
    clocks: &Clocks,
    shard_size: usize,
) -> Result<Manifest, DataError> {
    if tosses.is_empty() {
        return Err(DataError::Invalid(format!(
            "{}: no toss to write (every toss was rejected; see the quality report)",
            out.display()
        )));
    }
    if shard_size == 0 {
        return Err(DataError::Invalid(
            "the shard size must be at least 1".into(),
        ));
    }
    if out.exists() {
        return Err(DataError::Invalid(format!(
            "{}: exists; choose a new output directory",
            out.display()
        )));
    }
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|source| DataError::Io {
        path: parent.clone(),
        cause: source,
    })?;
    let tmp = tempfile::Builder::new()
        .prefix(".tossnet-import-")
        .tempdir_in(&parent)
        .map_err(|source| DataError::Io {
            path: parent.clone(),
            cause: source,
        })?;
    manifest.preset = crate::Preset::Recording;
    manifest.n_tosses = tosses.len();
    manifest.shard_size = shard_size;
    manifest.absent = ABSENT_IN_RECORDINGS
        .iter()
        .map(|a| a.name.to_string())
        .collect();
    manifest.shards.clear();
    for (s, chunk) in tosses.chunks(shard_size).enumerate() {
        let info = ShardInfo {
            file: format!("shard_{s:05}.npz"),
            first_toss: s * shard_size,
            count: chunk.len(),
        };
        recorded_shard(chunk, clocks)?.write_atomic(&tmp.path().join(&info.file))?;
        manifest.shards.push(info);
    }
    write_splits(tmp.path(), manifest.n_tosses, manifest.seed)?;
    manifest.status = "complete".into();
    let json =
        serde_json::to_vec_pretty(&manifest).map_err(|e| DataError::Invalid(e.to_string()))?;
    write_atomic(&tmp.path().join("manifest.json"), &json)?;
    let kept = tmp.keep();
    std::fs::rename(&kept, out).map_err(|source| {
        let _ = std::fs::remove_dir_all(&kept);
        DataError::Io {
            path: out.to_path_buf(),
            cause: source,
        }
    })?;
    Ok(manifest)
}
