//! The dataset contract: one description of every array of a shard (name, dtype, shape, unit,
//! meaning), from which the shard writer ([`crate::shard`]), the typed loader
//! ([`crate::loader::Columns`]), the manifest's `arrays` table and the table in
//! docs/dataset.md ([`markdown_table`], checked by a test) all come.
//!
//! `N` is the number of tosses in the shard, `m1`/`m3`/`mc` the robot/F/T/synchronized sample
//! counts, `n` the number of trajectory waypoints.

#![allow(non_upper_case_globals)]

/// Element type of an array (numpy's name in [`Dtype::name`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dtype {
    /// `<f4`
    F32,
    /// `<f8`
    F64,
    /// `<i4`
    I32,
    /// `<i8`
    I64,
    /// `|b1`
    Bool,
}

impl Dtype {
    /// numpy's name: "float32", "float64", "int32", "int64" or "bool".
    pub const fn name(self) -> &'static str {
        match self {
            Dtype::F32 => "float32",
            Dtype::F64 => "float64",
            Dtype::I32 => "int32",
            Dtype::I64 => "int64",
            Dtype::Bool => "bool",
        }
    }
}

/// One axis of an array.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dim {
    /// `N`: tosses in the shard.
    Tosses,
    /// `m1`: robot state samples per toss.
    RobotSamples,
    /// `m3`: F/T samples per toss.
    FtSamples,
    /// `mc`: synchronized samples (shared clock).
    SyncSamples,
    /// `m4`: F/T samples per toss after the open command.
    FtAfterSamples,
    /// `n`: trajectory waypoints.
    Waypoints,
    /// A fixed size.
    Fixed(usize),
}

impl Dim {
    /// The symbol docs/dataset.md uses.
    pub fn symbol(self) -> String {
        match self {
            Dim::Tosses => "N".into(),
            Dim::RobotSamples => "m1".into(),
            Dim::FtSamples => "m3".into(),
            Dim::SyncSamples => "mc".into(),
            Dim::FtAfterSamples => "m4".into(),
            Dim::Waypoints => "n".into(),
            Dim::Fixed(k) => k.to_string(),
        }
    }
}

/// The sizes of a shard's symbolic axes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sizes {
    /// `N`
    pub tosses: usize,
    /// `m1`
    pub robot_samples: usize,
    /// `m3`
    pub ft_samples: usize,
    /// `mc`
    pub sync_samples: usize,
    /// `m4`
    pub ft_after_samples: usize,
    /// `n`
    pub waypoints: usize,
}

/// One array of the contract.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ArraySpec {
    /// Name in the `.npz` (without `.npy`).
    pub name: &'static str,
    /// Element type.
    pub dtype: Dtype,
    /// Axes, outermost first.
    pub dims: &'static [Dim],
    /// Unit of the elements ("" where dimensionless or an index; mixed units as
    /// "m, 1" in component order).
    pub unit: &'static str,
    /// What it holds, frame included.
    pub meaning: &'static str,
    /// The first schema version that has it.
    pub since_schema: u32,
}

impl ArraySpec {
    /// The shape in the docs' notation, e.g. `[N,m1,7]`.
    pub fn shape_symbol(&self) -> String {
        let d: Vec<String> = self.dims.iter().map(|d| d.symbol()).collect();
        format!("[{}]", d.join(","))
    }

    /// The concrete shape for a shard of these sizes.
    pub fn shape(&self, s: &Sizes) -> Vec<usize> {
        self.dims
            .iter()
            .map(|d| match *d {
                Dim::Tosses => s.tosses,
                Dim::RobotSamples => s.robot_samples,
                Dim::FtSamples => s.ft_samples,
                Dim::SyncSamples => s.sync_samples,
                Dim::FtAfterSamples => s.ft_after_samples,
                Dim::Waypoints => s.waypoints,
                Dim::Fixed(k) => k,
            })
            .collect()
    }
}

macro_rules! schema {
    ($($name:ident: $dtype:ident [$($dim:expr),*] $unit:literal, since $since:literal, $meaning:literal;)*) => {
        /// Every array's [`ArraySpec`], by name: `array::robot_pose`, …
        pub mod array {
            use super::{ArraySpec, Dim::*, Dtype::*};
            $(
                #[doc = $meaning]
                pub const $name: ArraySpec = ArraySpec {
                    name: stringify!($name),
                    dtype: $dtype,
                    dims: &[$($dim),*],
                    unit: $unit,
                    meaning: $meaning,
                    since_schema: $since,
                };
            )*
        }
        /// Every array of a shard, in the order the writer stores them.
        pub const SCHEMA: &[ArraySpec] = &[$(array::$name),*];
    };
}

schema! {
    toss_index: I64 [Tosses] "", since 1, "global toss index in the dataset";
    object_id: I32 [Tosses] "", since 1, "index into manifest.objects";
    grasp_id: I32 [Tosses] "", since 1, "index into manifest.grasp_sets[object].grasps";
    mass_kg: F64 [Tosses] "kg", since 1, "object mass";
    com_in_object_m: F64 [Tosses, Fixed(3)] "m", since 1, "CoM in the object frame";
    inertia_com_object_kg_m2: F64 [Tosses, Fixed(3), Fixed(3)] "kg m^2", since 1,
        "inertia about the CoM, object axes";
    grip_force_n: F64 [Tosses] "N", since 1, "grip force";
    gripper_width_m: F32 [Tosses] "m", since 3,
        "finger opening the gripper reports at the open command (pads' distance, in steps of sensor.gripper_position_resolution_m: the 2F-85's 8-bit position register, 85/255 mm); a proprioceptive signal";
    attempts: I32 [Tosses] "", since 1, "toss actions sampled until a feasible one (1 = first)";
    grasp_object_in_gripper: F64 [Tosses, Fixed(7)] "m, 1", since 1,
        "nominal grasp: object frame in gripper (TCP) frame, (x,y,z,qw,qx,qy,qz)";
    object_in_gripper_start: F64 [Tosses, Fixed(7)] "m, 1", since 1,
        "object in gripper when the toss motion starts (x,y,z,qw,qx,qy,qz)";
    object_in_gripper_release: F64 [Tosses, Fixed(7)] "m, 1", since 1,
        "object in gripper at release (x,y,z,qw,qx,qy,qz)";
    slip_translation_m: F64 [Tosses] "m", since 1,
        "in-hand slip from motion start to release, translation";
    slip_rotation_rad: F64 [Tosses] "rad", since 1,
        "in-hand slip from motion start to release, rotation";
    release_tcp_pose: F64 [Tosses, Fixed(7)] "m, 1", since 1,
        "realised TCP pose at release (x,y,z,qw,qx,qy,qz), robot frame";
    release_tcp_twist: F64 [Tosses, Fixed(6)] "m/s, rad/s", since 1,
        "realised TCP twist (v, w) at release, robot frame";
    release_com_world: F64 [Tosses, Fixed(3)] "m", since 1, "object CoM at release, robot frame";
    release_object_quat_world: F64 [Tosses, Fixed(4)] "", since 1,
        "object frame orientation at release (qw,qx,qy,qz)";
    release_com_velocity_world: F64 [Tosses, Fixed(3)] "m/s", since 1, "CoM velocity at release";
    release_angular_velocity_world: F64 [Tosses, Fixed(3)] "rad/s", since 1,
        "object angular velocity at release";
    separation_t_s: F64 [Tosses] "s", since 2,
        "time the last pad contact ended after the open command at t = 0 (0: instant release)";
    separation_com_world: F64 [Tosses, Fixed(3)] "m", since 2,
        "CoM when the object left the hand (start of the flight)";
    separation_object_quat_world: F64 [Tosses, Fixed(4)] "", since 2,
        "object frame orientation when it left the hand (qw,qx,qy,qz)";
    separation_com_velocity_world: F64 [Tosses, Fixed(3)] "m/s", since 2,
        "CoM velocity when the object left the hand";
    separation_angular_velocity_world: F64 [Tosses, Fixed(3)] "rad/s", since 2,
        "angular velocity when the object left the hand";
    recontact: Bool [Tosses] "", since 2,
        "an opening pad touched the object again after it had first let go";
    plan_release_pose: F64 [Tosses, Fixed(7)] "m, 1", since 1, "planned TCP release pose";
    plan_release_twist: F64 [Tosses, Fixed(6)] "m/s, rad/s", since 1, "planned TCP release twist";
    plan_duration_s: F64 [Tosses] "s", since 1, "toss motion duration from rest";
    robot_t_s: F32 [Tosses, RobotSamples] "s", since 1,
        "robot state time stamps relative to release (<= 0)";
    robot_pose: F32 [Tosses, RobotSamples, Fixed(7)] "m, 1", since 1,
        "measured TCP pose (x,y,z, qw,qx,qy,qz), robot frame; quaternion sign continuous";
    robot_twist: F32 [Tosses, RobotSamples, Fixed(6)] "m/s, rad/s", since 1,
        "measured TCP twist (v, w), robot frame";
    ft_t_s: F32 [Tosses, FtSamples] "s", since 1, "F/T time stamps relative to release (<= 0)";
    ft_wrench: F32 [Tosses, FtSamples, Fixed(6)] "N, N m", since 1,
        "F/T reading (Fx,Fy,Fz, Tx,Ty,Tz), sensor frame";
    ft_bias: F64 [Tosses, Fixed(6)] "N, N m", since 1,
        "residual F/T bias of the toss (already included in ft_wrench)";
    ft_after_t_s: F32 [Tosses, FtAfterSamples] "s", since 5,
        "F/T time stamps after the open command (> 0), the stream recorded on for sensor.ft_after_s";
    ft_after_wrench: F32 [Tosses, FtAfterSamples, Fixed(6)] "N, N m", since 5,
        "F/T reading after the open command, sensor frame: the load drop as the object leaves the opening hand (not a predictor input)";
    sync_t_s: F32 [SyncSamples] "s", since 1, "synchronized clock, ends at 0 (release)";
    sync: F32 [Tosses, SyncSamples, Fixed(19)] "as the streams", since 1,
        "robot_pose(7) + robot_twist(6) + ft_wrench(6) resampled on sync_t_s";
    traj_t_s: F64 [Waypoints] "s", since 1, "waypoint times after release, j*T for j = 1..n";
    traj_pos: F64 [Tosses, Waypoints, Fixed(3)] "m", since 1,
        "p_j: CoM (= mock frame origin) in the robot frame";
    traj_rotvec: F64 [Tosses, Waypoints, Fixed(3)] "rad", since 1,
        "o_j: rotation vector of the mock frame b' in the robot frame, continuous in time";
    traj_delta_rotvec: F64 [Tosses, Waypoints, Fixed(3)] "rad", since 1,
        "rotation vector of R_b'(t) R_b'(0)^T: rotation since release, continuous";
    traj_object_quat: F64 [Tosses, Waypoints, Fixed(4)] "", since 1,
        "object frame orientation (qw,qx,qy,qz), robot frame";
    traj_com_velocity: F64 [Tosses, Waypoints, Fixed(3)] "m/s", since 1, "CoM velocity";
    traj_angular_velocity: F64 [Tosses, Waypoints, Fixed(3)] "rad/s", since 1,
        "angular velocity, robot frame";
    traj_valid: Bool [Tosses, Waypoints] "", since 1,
        "false after landing (such waypoints repeat the touchdown state)";
    landed: Bool [Tosses] "", since 1, "touched the landing plane within the horizon";
    landing_t_s: F64 [Tosses] "s", since 1, "touchdown time after release; -1 if not landed";
    landing_com_world: F64 [Tosses, Fixed(3)] "m", since 1, "CoM at touchdown; 0 if not landed";
}

/// The arrays of a shard as the Markdown table in docs/dataset.md.
pub fn markdown_table() -> String {
    let mut s = String::from(
        "| array | shape | dtype | unit | meaning | since schema |\n|---|---|---|---|---|---|\n",
    );
    for a in SCHEMA {
        s += &format!(
            "| `{}` | `{}` | {} | {} | {} | {} |\n",
            a.name,
            a.shape_symbol(),
            a.dtype.name(),
            a.unit,
            a.meaning,
            a.since_schema
        );
    }
    s
}
