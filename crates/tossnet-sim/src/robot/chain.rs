//! Six-revolute serial chains read from a URDF: the description stored in the configuration,
//! forward kinematics, the geometric Jacobian and damped-least-squares inverse kinematics.
//!
//! URDF (ROS `urdf` XML) gives each joint a fixed origin `T_o = Trans(xyz) · Rz(yaw) Ry(pitch)
//! Rx(roll)` from the parent link to the joint frame and an axis `a` in that frame; the child
//! link is `T_o · Rot(a, q)`. The flange pose is the product along the path base → flange,
//!
//! `T_flange(q) = Π_i [T_o,i · Rot(a_i, q_i)] · T_flange_in_last`,
//!
//! with the fixed joints of the URDF folded into the next joint's origin (or into
//! `T_flange_in_last`), so that the runtime chain is exactly six revolute joints. The Jacobian
//! column of joint i is `[a_i × (p_tcp − p_i); a_i]` with `a_i`, `p_i` the joint axis and origin
//! in the base frame.
//!
//! Parsing uses the maintained `urdf-rs` crate; the kinematics are ours (fixed-size nalgebra,
//! no allocation in `tcp_pose`/`jacobian`, called every millisecond of a simulated toss).

use super::ur5::KinematicsError;
use nalgebra::{Isometry3, Matrix6, Translation3, Unit, UnitQuaternion, Vector3, Vector6};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

/// Pose residual (m and rad) that [`SerialChain::ik_near`] guarantees.
pub const IK_TOL: f64 = 1e-10;

/// Position limit given to a URDF `continuous` joint (the simulator needs a finite one).
pub const CONTINUOUS_LIMIT_RAD: f64 = std::f64::consts::TAU;

/// A fixed transform as URDF writes it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Origin {
    /// Translation [m].
    pub xyz_m: [f64; 3],
    /// Fixed-axis roll, pitch, yaw [rad]: `R = Rz(yaw) · Ry(pitch) · Rx(roll)`.
    pub rpy_rad: [f64; 3],
}

impl Origin {
    /// The transform.
    pub fn isometry(&self) -> Isometry3<f64> {
        let [x, y, z] = self.xyz_m;
        let [r, p, w] = self.rpy_rad;
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_euler_angles(r, p, w),
        )
    }

    /// The origin of a transform (rpy from nalgebra's roll-pitch-yaw, the URDF convention).
    pub fn from_isometry(t: &Isometry3<f64>) -> Self {
        let (r, p, w) = t.rotation.euler_angles();
        let v = t.translation.vector;
        Self {
            xyz_m: [v.x, v.y, v.z],
            rpy_rad: [r, p, w],
        }
    }
}

/// One revolute joint of an arm description.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointDescription {
    /// The URDF joint's name.
    pub name: String,
    /// Fixed transform from the previous joint's child frame (the base for joint 1).
    pub origin: Origin,
    /// Rotation axis in the joint frame (unit).
    pub axis: [f64; 3],
    /// Lower position limit [rad].
    pub lower_rad: f64,
    /// Upper position limit [rad].
    pub upper_rad: f64,
    /// Speed limit |q̇| [rad/s].
    pub velocity_rad_s: f64,
}

/// An arm as read from its URDF: six revolute joints from the base link to the flange link.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmDescription {
    /// The URDF robot's name.
    pub name: String,
    /// The link whose frame is the robot base frame.
    pub base_link: String,
    /// The link whose frame is the flange (the F/T sensor mounts on it, z outward).
    pub flange_link: String,
    /// The six revolute joints, base to flange.
    pub joints: Vec<JointDescription>,
    /// Fixed transform from the last joint's child frame to the flange.
    pub flange_in_last: Origin,
    /// Configuration that picks the IK branch at the start of a toss [rad].
    pub home_q_rad: [f64; 6],
}

/// Why a URDF could not be turned into an arm; displays as one line naming the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UrdfError {
    /// The file could not be read or is not URDF XML.
    #[error("{file}: {reason}")]
    Parse {
        /// The file.
        file: String,
        /// What the parser said.
        reason: String,
    },
    /// The file parsed but does not describe a usable six-revolute arm.
    #[error("{file}: {field}: {reason}")]
    Invalid {
        /// The file.
        file: String,
        /// The joint or link (or attribute) at fault.
        field: String,
        /// Why.
        reason: String,
    },
}

impl ArmDescription {
    /// Read a URDF file; `base_link` defaults to the root link, `flange_link` to `tool0` if the
    /// file has one, else to the end of the chain when the tree has a single leaf.
    pub fn from_urdf_file(
        path: &Path,
        base_link: Option<&str>,
        flange_link: Option<&str>,
        home_q_rad: [f64; 6],
    ) -> Result<Self, UrdfError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| UrdfError::Parse {
            file: file.clone(),
            reason: e.to_string(),
        })?;
        Self::from_urdf_str(&text, &file, base_link, flange_link, home_q_rad)
    }

    /// [`Self::from_urdf_file`] on the file's text; `file` names it in errors.
    pub fn from_urdf_str(
        text: &str,
        file: &str,
        base_link: Option<&str>,
        flange_link: Option<&str>,
        home_q_rad: [f64; 6],
    ) -> Result<Self, UrdfError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError::Parse {
            file: file.to_string(),
            reason: e.to_string().replace('\n', " "),
        })?;
        let invalid = |field: &str, reason: String| UrdfError::Invalid {
            file: file.to_string(),
            field: field.to_string(),
            reason,
        };
        for (k, q) in home_q_rad.iter().enumerate() {
            if !q.is_finite() {
                return Err(invalid(
                    "home_q_rad",
                    format!("joint {} is not finite", k + 1),
                ));
            }
        }
        // The tree: each link's parent joint.
        let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
        for j in &robot.joints {
            if parent_joint.insert(j.child.link.as_str(), j).is_some() {
                return Err(invalid(
                    &format!("link {}", j.child.link),
                    "is the child of two joints".into(),
                ));
            }
        }
        let link_exists = |name: &str| robot.links.iter().any(|l| l.name == name);
        for j in &robot.joints {
            for l in [&j.parent.link, &j.child.link] {
                if !link_exists(l) {
                    return Err(invalid(
                        &format!("joint {}", j.name),
                        format!("names link {l:?}, which the file does not define"),
                    ));
                }
            }
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|l| !parent_joint.contains_key(l))
            .collect();
        let [root] = roots[..] else {
            return Err(invalid(
                "links",
                format!("expected one root link, found {roots:?}"),
            ));
        };
        // Joints from the root to `link`, root first; a cycle shows as a path longer than the
        // number of joints.
        let path_to = |link: &str| -> Result<Vec<&urdf_rs::Joint>, UrdfError> {
            let mut path = Vec::new();
            let mut at = link;
            while let Some(j) = parent_joint.get(at) {
                path.push(*j);
                at = j.parent.link.as_str();
                if path.len() > robot.joints.len() {
                    return Err(invalid(&format!("link {link}"), "lies on a cycle".into()));
                }
            }
            path.reverse();
            Ok(path)
        };
        let base = base_link.unwrap_or(root);
        if !link_exists(base) {
            return Err(invalid("base_link", format!("no link named {base:?}")));
        }
        let flange = match flange_link {
            Some(f) => {
                if !link_exists(f) {
                    return Err(invalid("flange_link", format!("no link named {f:?}")));
                }
                f
            }
            None if link_exists("tool0") => "tool0",
            None => {
                let leaves: Vec<&str> = robot
                    .links
                    .iter()
                    .map(|l| l.name.as_str())
                    .filter(|l| !robot.joints.iter().any(|j| j.parent.link == *l))
                    .collect();
                match leaves[..] {
                    [one] => one,
                    _ => {
                        return Err(invalid(
                            "flange_link",
                            format!("not given and the tree has leaves {leaves:?}: name one"),
                        ))
                    }
                }
            }
        };
        // The base must not move: its pose from the root is a product of fixed joints.
        let mut root_to_base = Isometry3::identity();
        for j in path_to(base)? {
            if j.joint_type != urdf_rs::JointType::Fixed {
                return Err(invalid(
                    "base_link",
                    format!("{base:?} moves with joint {}", j.name),
                ));
            }
            root_to_base *= origin_of(&j.origin).isometry();
        }
        let mut fixed = root_to_base.inverse();
        let mut joints = Vec::new();
        for j in path_to(flange)? {
            let field = format!("joint {}", j.name);
            let o = origin_of(&j.origin);
            if !(o.xyz_m.iter().chain(&o.rpy_rad).all(|v| v.is_finite())) {
                return Err(invalid(&field, "origin is not finite".into()));
            }
            match &j.joint_type {
                urdf_rs::JointType::Fixed => fixed *= o.isometry(),
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    let a = Vector3::from(j.axis.xyz.0);
                    let n = a.norm();
                    if !(n.is_finite() && n > 1e-9) {
                        return Err(invalid(&field, format!("axis {:?} has no direction", a)));
                    }
                    let (lower, upper) = if j.joint_type == urdf_rs::JointType::Continuous {
                        (-CONTINUOUS_LIMIT_RAD, CONTINUOUS_LIMIT_RAD)
                    } else {
                        (j.limit.lower, j.limit.upper)
                    };
                    if !(lower.is_finite() && upper.is_finite() && lower < upper) {
                        return Err(invalid(
                            &field,
                            format!("limit lower {lower} upper {upper} is not a range"),
                        ));
                    }
                    let v = j.limit.velocity;
                    if !(v.is_finite() && v > 0.0) {
                        return Err(invalid(
                            &field,
                            format!("limit velocity {v} (the simulator needs a speed limit)"),
                        ));
                    }
                    joints.push(JointDescription {
                        name: j.name.clone(),
                        origin: Origin::from_isometry(&(fixed * o.isometry())),
                        axis: (a / n).into(),
                        lower_rad: lower,
                        upper_rad: upper,
                        velocity_rad_s: v,
                    });
                    fixed = Isometry3::identity();
                }
                other => {
                    return Err(invalid(
                        &field,
                        format!("type {other:?} is not supported (revolute, continuous, fixed)"),
                    ))
                }
            }
        }
        // Fixed joints between the root and the base are on the flange's path too when the base
        // lies on it (then `root_to_base`⁻¹ cancels them), or the base hangs off the path by
        // fixed joints: either way `fixed` started from the base frame.
        if joints.len() != 6 {
            return Err(invalid(
                "joints",
                format!(
                    "{} revolute joints from {base:?} to {flange:?} (the simulator needs 6)",
                    joints.len()
                ),
            ));
        }
        Ok(Self {
            name: robot.name,
            base_link: base.to_string(),
            flange_link: flange.to_string(),
            joints,
            flange_in_last: Origin::from_isometry(&fixed),
            home_q_rad,
        })
    }

    /// Check a description loaded from a configuration file (not from URDF).
    pub fn validate(&self) -> Result<(), String> {
        if self.joints.len() != 6 {
            return Err(format!(
                "robot.arm.joints: {} joints (the simulator needs 6 revolute)",
                self.joints.len()
            ));
        }
        for (k, j) in self.joints.iter().enumerate() {
            let f = format!("robot.arm.joints[{k}] ({})", j.name);
            let nums = j
                .origin
                .xyz_m
                .iter()
                .chain(&j.origin.rpy_rad)
                .chain(&j.axis);
            if !nums.clone().all(|v| v.is_finite()) {
                return Err(format!("{f}: origin or axis not finite"));
            }
            if (Vector3::from(j.axis).norm() - 1.0).abs() > 1e-9 {
                return Err(format!("{f}: axis is not a unit vector"));
            }
            if !(j.lower_rad.is_finite() && j.upper_rad.is_finite() && j.lower_rad < j.upper_rad) {
                return Err(format!("{f}: limits are not a range"));
            }
            if !(j.velocity_rad_s.is_finite() && j.velocity_rad_s > 0.0) {
                return Err(format!("{f}: velocity_rad_s must be positive"));
            }
        }
        let o = &self.flange_in_last;
        if !o.xyz_m.iter().chain(&o.rpy_rad).all(|v| v.is_finite()) {
            return Err("robot.arm.flange_in_last: not finite".into());
        }
        if !self.home_q_rad.iter().all(|v| v.is_finite()) {
            return Err("robot.arm.home_q_rad: not finite".into());
        }
        Ok(())
    }
}

fn origin_of(p: &urdf_rs::Pose) -> Origin {
    Origin {
        xyz_m: p.xyz.0,
        rpy_rad: p.rpy.0,
    }
}

/// The runtime chain: six joint origins and axes, the flange offset.
#[derive(Clone, Debug)]
pub struct SerialChain {
    origins: [Isometry3<f64>; 6],
    axes: [Unit<Vector3<f64>>; 6],
    flange_in_last: Isometry3<f64>,
}

impl SerialChain {
    /// The chain of a (validated) description.
    pub fn new(d: &ArmDescription) -> Self {
        let origins = std::array::from_fn(|i| d.joints[i].origin.isometry());
        let axes = std::array::from_fn(|i| Unit::new_normalize(Vector3::from(d.joints[i].axis)));
        Self {
            origins,
            axes,
            flange_in_last: d.flange_in_last.isometry(),
        }
    }

    /// Joint frames (origin, before the joint's rotation) 0..5 and the flange as 6, base frame.
    pub fn joint_frames(&self, q: &[f64; 6]) -> [Isometry3<f64>; 7] {
        let mut out = [Isometry3::identity(); 7];
        let mut t = Isometry3::identity();
        for i in 0..6 {
            t *= self.origins[i];
            out[i] = t;
            t *= UnitQuaternion::from_axis_angle(&self.axes[i], q[i]);
        }
        out[6] = t * self.flange_in_last;
        out
    }

    /// Flange pose in the base frame.
    pub fn flange_pose(&self, q: &[f64; 6]) -> Isometry3<f64> {
        let mut t = Isometry3::identity();
        for ((o, a), &qi) in self.origins.iter().zip(&self.axes).zip(q) {
            t = t * o * UnitQuaternion::from_axis_angle(a, qi);
        }
        t * self.flange_in_last
    }

    /// Geometric Jacobian of the point `tcp_in_flange`: [v; ω] = J q̇, base frame.
    pub fn jacobian(&self, q: &[f64; 6], tcp_in_flange: &Isometry3<f64>) -> Matrix6<f64> {
        let frames = self.joint_frames(q);
        let p_tcp = (frames[6] * tcp_in_flange).translation.vector;
        let mut j = Matrix6::zeros();
        for (i, (frame, axis)) in frames.iter().zip(&self.axes).enumerate() {
            let z = frame.rotation * axis.into_inner();
            let v = z.cross(&(p_tcp - frame.translation.vector));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
        j
    }

    /// Damped-least-squares Newton iteration from `seed` to a TCP pose; the solution, or
    /// Unreachable with the residual reached. Steps are capped at 0.3 rad so that the
    /// iteration stays on the seed's branch.
    pub fn ik_near(
        &self,
        tcp_in_flange: &Isometry3<f64>,
        target: &Isometry3<f64>,
        seed: &[f64; 6],
    ) -> Result<[f64; 6], KinematicsError> {
        const MAX_ITER: usize = 60;
        const MAX_STEP_RAD: f64 = 0.3;
        let mut q = *seed;
        let mut res = f64::INFINITY;
        for _ in 0..MAX_ITER {
            let err = pose_error(target, &(self.flange_pose(&q) * tcp_in_flange));
            res = err.amax();
            if !res.is_finite() {
                break;
            }
            // Newton converges quadratically: iterate to rounding level, accept IK_TOL.
            if res < 1e-13 {
                return Ok(q);
            }
            let j = self.jacobian(&q, tcp_in_flange);
            // Damping that fades as the residual shrinks: robust far away, Newton near.
            let lambda2 = (1e-4 * res).clamp(1e-14, 1e-3);
            let a = j * j.transpose() + Matrix6::identity() * lambda2;
            let Some(y) = a.cholesky().map(|c| c.solve(&err)) else {
                break;
            };
            let mut dq = j.transpose() * y;
            let m = dq.amax();
            if m > MAX_STEP_RAD {
                dq *= MAX_STEP_RAD / m;
            }
            for k in 0..6 {
                q[k] += dq[k];
            }
        }
        let res_final = pose_error(target, &(self.flange_pose(&q) * tcp_in_flange)).amax();
        if res_final < IK_TOL {
            return Ok(q);
        }
        let res = res.min(res_final);
        Err(KinematicsError::Unreachable {
            reason: format!("IK from the seed did not converge (residual {res:.3e})"),
        })
    }
}

/// Pose error [Δp; Δθ] (base frame) that takes `current` to `target`.
fn pose_error(target: &Isometry3<f64>, current: &Isometry3<f64>) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}
