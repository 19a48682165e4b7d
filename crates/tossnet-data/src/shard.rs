//! How a batch of tosses becomes the arrays of one shard, each written against its
//! [`ArraySpec`] in the dataset contract ([`crate::schema`]): the writer refuses an array out of
//! the contract's order, of another dtype or shape, and a shard missing one.

use crate::npz::{NpzError, NpzWriter};
use crate::schema::{array, ArraySpec, Dtype, Sizes, SCHEMA};
use tossnet_sim::flight::FlightInit;
use tossnet_sim::math::pose7;
use tossnet_sim::toss::TossRecord;

/// An element type of the contract.
pub trait Element: Copy {
    /// Its dtype.
    const DTYPE: Dtype;
    /// Add an array of it to `w`.
    fn add(w: &mut NpzWriter, name: &str, shape: &[usize], data: &[Self]) -> Result<(), NpzError>;
}

macro_rules! element {
    ($($t:ty => $d:ident, $add:ident;)*) => {$(
        impl Element for $t {
            const DTYPE: Dtype = Dtype::$d;
            fn add(w: &mut NpzWriter, name: &str, shape: &[usize], data: &[Self])
                -> Result<(), NpzError> {
                w.$add(name, shape, data)
            }
        }
    )*};
}

element! {
    f32 => F32, add_f32;
    f64 => F64, add_f64;
    i32 => I32, add_i32;
    i64 => I64, add_i64;
    bool => Bool, add_bool;
}

/// Writes one shard's arrays in the contract's order, checking each against its spec.
pub struct ShardWriter {
    w: NpzWriter,
    sizes: Sizes,
    next: usize,
}

impl ShardWriter {
    /// A writer for a shard of these sizes.
    pub fn new(sizes: Sizes) -> Self {
        Self {
            w: NpzWriter::new(),
            sizes,
            next: 0,
        }
    }

    /// Write the next array of the contract.
    pub fn put<T: Element>(&mut self, spec: &ArraySpec, data: &[T]) -> Result<(), NpzError> {
        let invalid = |msg: String| NpzError::Invalid {
            entry: Some(spec.name.to_string()),
            msg,
        };
        match SCHEMA.get(self.next) {
            Some(s) if s == spec => {}
            Some(s) => {
                return Err(invalid(format!(
                    "written where the contract has '{}'",
                    s.name
                )))
            }
            None => return Err(invalid("written after the contract's last array".into())),
        }
        if T::DTYPE != spec.dtype {
            return Err(invalid(format!(
                "{} data for a {} array",
                T::DTYPE.name(),
                spec.dtype.name()
            )));
        }
        T::add(&mut self.w, spec.name, &spec.shape(&self.sizes), data)?;
        self.next += 1;
        Ok(())
    }

    /// Leave out the next array of the contract (a quantity this kind of dataset does not
    /// have; the manifest lists it in `absent`).
    pub fn skip(&mut self, spec: &ArraySpec) -> Result<(), NpzError> {
        match SCHEMA.get(self.next) {
            Some(s) if s == spec => {
                self.next += 1;
                Ok(())
            }
            _ => Err(NpzError::Invalid {
                entry: Some(spec.name.to_string()),
                msg: "skipped out of the contract's order".into(),
            }),
        }
    }

    /// The finished archive; an error if an array of the contract is missing.
    pub fn finish(self) -> Result<NpzWriter, NpzError> {
        match SCHEMA.get(self.next) {
            None => Ok(self.w),
            Some(s) => Err(NpzError::Invalid {
                entry: Some(s.name.to_string()),
                msg: "missing from the shard".into(),
            }),
        }
    }
}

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

/// A body state's four arrays (CoM, orientation (qw,qx,qy,qz), CoM velocity, angular
/// velocity, all in the world frame), for tosses 0..n.
fn put_state<'a>(
    w: &mut ShardWriter,
    specs: [&ArraySpec; 4],
    n: usize,
    state: impl Fn(usize) -> &'a FlightInit,
) -> Result<(), NpzError> {
    let rows = |f: &dyn Fn(&FlightInit) -> [f64; 3]| flat((0..n).map(|i| f(state(i))));
    w.put(specs[0], &rows(&|s| s.com_world.into()))?;
    w.put(
        specs[1],
        &flat((0..n).map(|i| {
            let q = state(i).orientation_world;
            [q.w, q.i, q.j, q.k]
        })),
    )?;
    w.put(specs[2], &rows(&|s| s.com_velocity_world.into()))?;
    w.put(specs[3], &rows(&|s| s.angular_velocity_world.into()))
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
    let mut w = ShardWriter::new(Sizes {
        tosses: n,
        robot_samples: m1,
        ft_samples: m3,
        sync_samples: mc,
        ft_after_samples: first.ft_after_t_s.len(),
        waypoints: nw,
    });
    let it = || records.iter();
    w.put(
        &array::toss_index,
        &it().map(|r| r.0.toss_index as i64).collect::<Vec<_>>(),
    )?;
    w.put(
        &array::object_id,
        &it().map(|r| r.0.object_id as i32).collect::<Vec<_>>(),
    )?;
    w.put(
        &array::grasp_id,
        &it().map(|r| r.0.grasp_id as i32).collect::<Vec<_>>(),
    )?;
    w.put(
        &array::mass_kg,
        &it().map(|r| r.2.mass_kg).collect::<Vec<_>>(),
    )?;
    w.put(
        &array::com_in_object_m,
        &flat(it().map(|r| r.2.com_in_object_m.into())),
    )?;
    // nalgebra is column-major; write row-major 3x3.
    w.put(
        &array::inertia_com_object_kg_m2,
        &it()
            .flat_map(|r| {
                let i = r.2.inertia_com_object_kg_m2;
                (0..3).flat_map(move |a| (0..3).map(move |b| i[(a, b)]))
            })
            .collect::<Vec<_>>(),
    )?;
    w.put(
        &array::grip_force_n,
        &it().map(|r| r.1.grip_force_n).collect::<Vec<_>>(),
    )?;
    w.put(
        &array::gripper_width_m,
        &it().map(|r| r.1.gripper_width_m as f32).collect::<Vec<_>>(),
    )?;
    w.put(
        &array::attempts,
        &it().map(|r| r.1.attempts as i32).collect::<Vec<_>>(),
    )?;
    w.put(
        &array::grasp_object_in_gripper,
        &flat(it().map(|r| pose7(&r.1.grasp.object_in_gripper))),
    )?;
    w.put(
        &array::object_in_gripper_start,
        &flat(it().map(|r| pose7(&r.1.object_in_gripper_start))),
    )?;
    w.put(
        &array::object_in_gripper_release,
        &flat(it().map(|r| pose7(&r.1.object_in_gripper_release))),
    )?;
    w.put(
        &array::slip_translation_m,
        &it().map(|r| r.1.slip_translation_m).collect::<Vec<_>>(),
    )?;
    w.put(
        &array::slip_rotation_rad,
        &it().map(|r| r.1.slip_rotation_rad).collect::<Vec<_>>(),
    )?;
    w.put(
        &array::release_tcp_pose,
        &flat(it().map(|r| pose7(&r.1.tcp_pose_release))),
    )?;
    w.put(
        &array::release_tcp_twist,
        &flat(it().map(|r| r.1.tcp_twist_release.into())),
    )?;
    put_state(
        &mut w,
        [
            &array::release_com_world,
            &array::release_object_quat_world,
            &array::release_com_velocity_world,
            &array::release_angular_velocity_world,
        ],
        n,
        |i| &records[i].1.release,
    )?;
    w.put(
        &array::separation_t_s,
        &it().map(|r| r.1.separation_t_s).collect::<Vec<_>>(),
    )?;
    put_state(
        &mut w,
        [
            &array::separation_com_world,
            &array::separation_object_quat_world,
            &array::separation_com_velocity_world,
            &array::separation_angular_velocity_world,
        ],
        n,
        |i| &records[i].1.separation,
    )?;
    w.put(
        &array::recontact,
        &it().map(|r| r.1.recontact).collect::<Vec<_>>(),
    )?;
    w.put(
        &array::plan_release_pose,
        &flat(it().map(|r| pose7(&r.1.plan.release_pose_world))),
    )?;
    w.put(
        &array::plan_release_twist,
        &flat(it().map(|r| {
            let (v, o) = (
                r.1.plan.release_velocity_world,
                r.1.plan.release_angular_velocity_world,
            );
            [v.x, v.y, v.z, o.x, o.y, o.z]
        })),
    )?;
    w.put(
        &array::plan_duration_s,
        &it().map(|r| r.1.plan.duration_s).collect::<Vec<_>>(),
    )?;
    w.put(
        &array::robot_t_s,
        &f32s(it().flat_map(|r| r.1.robot.t_s.iter().copied()).collect()),
    )?;
    w.put(
        &array::robot_pose,
        &f32s(flat(it().flat_map(|r| r.1.robot.pose.iter().copied()))),
    )?;
    w.put(
        &array::robot_twist,
        &f32s(flat(it().flat_map(|r| r.1.robot.twist.iter().copied()))),
    )?;
    w.put(
        &array::ft_t_s,
        &f32s(it().flat_map(|r| r.1.ft_t_s.iter().copied()).collect()),
    )?;
    w.put(
        &array::ft_wrench,
        &f32s(flat(it().flat_map(|r| r.1.ft.iter().copied()))),
    )?;
    w.put(&array::ft_bias, &flat(it().map(|r| r.1.ft_bias.into())))?;
    w.put(
        &array::ft_after_t_s,
        &f32s(
            it().flat_map(|r| r.1.ft_after_t_s.iter().copied())
                .collect(),
        ),
    )?;
    w.put(
        &array::ft_after_wrench,
        &f32s(flat(it().flat_map(|r| r.1.ft_after.iter().copied()))),
    )?;
    w.put(&array::sync_t_s, &f32s(first.sync_t_s.clone()))?;
    w.put(
        &array::sync,
        &f32s(flat(it().flat_map(|r| r.1.sync.iter().copied()))),
    )?;
    w.put(&array::traj_t_s, &first.flight.t_s)?;
    w.put(
        &array::traj_pos,
        &flat(it().flat_map(|r| r.1.mock.position.iter().map(|v| (*v).into()))),
    )?;
    w.put(
        &array::traj_rotvec,
        &flat(it().flat_map(|r| r.1.mock.rotvec.iter().map(|v| (*v).into()))),
    )?;
    w.put(
        &array::traj_delta_rotvec,
        &flat(it().flat_map(|r| r.1.mock.delta_rotvec.iter().map(|v| (*v).into()))),
    )?;
    w.put(
        &array::traj_object_quat,
        &flat(it().flat_map(|r| {
            let mut prev = r.1.release.orientation_world;
            r.1.flight.orientation_world.iter().map(move |q| {
                let q = tossnet_sim::math::quat_continuous(q, &prev);
                prev = q;
                [q.w, q.i, q.j, q.k]
            })
        })),
    )?;
    w.put(
        &array::traj_com_velocity,
        &flat(it().flat_map(|r| r.1.flight.com_velocity_world.iter().map(|v| (*v).into()))),
    )?;
    w.put(
        &array::traj_angular_velocity,
        &flat(it().flat_map(|r| {
            r.1.flight
                .angular_velocity_world
                .iter()
                .map(|v| (*v).into())
        })),
    )?;
    w.put(
        &array::traj_valid,
        &it()
            .flat_map(|r| r.1.flight.valid.iter().copied())
            .collect::<Vec<_>>(),
    )?;
    w.put(
        &array::landed,
        &it()
            .map(|r| r.1.flight.landing.is_some())
            .collect::<Vec<_>>(),
    )?;
    w.put(
        &array::landing_t_s,
        &it()
            .map(|r| r.1.flight.landing.map_or(-1.0, |l| l.t_s))
            .collect::<Vec<_>>(),
    )?;
    w.put(
        &array::landing_com_world,
        &flat(it().map(|r| r.1.flight.landing.map_or([0.0; 3], |l| l.com_world.into()))),
    )?;
    w.finish()
}
