//! One recorded toss (the three proprioceptive streams), from a dataset shard entry or a JSON
//! file, replayed into the real-time predictor.
//!
//! JSON format (times in seconds relative to release, world frame, F/T in the sensor frame):
//! ```json
//! { "robot": { "t_s": [-0.999, …], "pose": [[x, y, z, qw, qx, qy, qz], …],
//!              "twist": [[vx, vy, vz, wx, wy, wz], …] },
//!   "ft":    { "t_s": [-1.0, …], "wrench": [[fx, fy, fz, tx, ty, tz], …] },
//!   "sync":  { "t_s": [-1.0, …], "rows": [[pose 7, twist 6, wrench 6], …] } }
//! ```
//! `sync` is optional (only syn-TossNet reads it).

use crate::predict::realtime::{PredictError, RealtimePredictor};
use crate::ModelError;
use serde::{Deserialize, Serialize};
use std::path::Path;
use tossnet_data::loader::TossData;
use tossnet_data::schema::{array, ArraySpec};

/// The robot stream: pose and twist share its clock.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RobotSamples {
    /// Time stamps [s].
    pub t_s: Vec<f32>,
    /// x y z [m], quaternion w x y z.
    pub pose: Vec<[f32; 7]>,
    /// Linear [m/s] and angular [rad/s] velocity.
    pub twist: Vec<[f32; 6]>,
}

/// The F/T stream.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FtSamples {
    /// Time stamps [s].
    pub t_s: Vec<f32>,
    /// Force [N] and torque [N·m].
    pub wrench: Vec<[f32; 6]>,
}

/// The synchronized stream.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SyncSamples {
    /// Time stamps [s].
    pub t_s: Vec<f32>,
    /// Pose 7, twist 6, wrench 6.
    pub rows: Vec<Vec<f32>>,
}

/// A recorded toss.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StreamRecord {
    /// Robot stream.
    pub robot: RobotSamples,
    /// F/T stream.
    pub ft: FtSamples,
    /// Synchronized stream (optional).
    #[serde(default)]
    pub sync: Option<SyncSamples>,
    /// Ground truth when the record comes from a dataset: CoM positions [m] per waypoint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth_pos: Option<Vec<[f32; 3]>>,
    /// The finger opening the gripper reported [m] (phys-TossNet's input), if known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp_width_m: Option<f32>,
}

fn chunks<const N: usize>(v: &[f32]) -> Vec<[f32; N]> {
    v.chunks_exact(N)
        .map(|c| c.try_into().expect("chunk of N"))
        .collect()
}

impl StreamRecord {
    /// Entry `entry` (row within the shard) of a dataset shard file.
    pub fn from_shard(path: &Path, entry: usize) -> Result<Self, ModelError> {
        let a = tossnet_data::npz::read_npz(path).map_err(tossnet_data::DataError::from)?;
        let err = |msg: String| ModelError::file(path, msg);
        let get = |spec: &ArraySpec, row_len: Option<usize>| -> Result<Vec<f32>, ModelError> {
            let name = spec.name;
            let arr = a
                .get(name)
                .ok_or_else(|| err(format!("missing array '{name}'")))?;
            let data = arr.to_f32();
            let Some(row_len) = row_len else {
                return Ok(data);
            };
            let rows = arr.shape.first().copied().unwrap_or(0);
            if entry >= rows || data.len() != rows * row_len {
                return Err(err(format!(
                    "'{name}': entry {entry} is not among its {rows} rows of {row_len} values"
                )));
            }
            Ok(data[entry * row_len..(entry + 1) * row_len].to_vec())
        };
        let width = |spec: &ArraySpec| -> Result<Option<usize>, ModelError> {
            let arr = a
                .get(spec.name)
                .ok_or_else(|| err(format!("missing array '{}'", spec.name)))?;
            Ok(Some(arr.shape.iter().skip(1).product()))
        };
        let t = get(&array::robot_t_s, width(&array::robot_t_s)?)?;
        let ft_t = get(&array::ft_t_s, width(&array::ft_t_s)?)?;
        let sync_t = get(&array::sync_t_s, None)?;
        let m = t.len();
        let rows = get(&array::sync, width(&array::sync)?)?;
        Ok(Self {
            robot: RobotSamples {
                pose: chunks(&get(&array::robot_pose, Some(7 * m))?),
                twist: chunks(&get(&array::robot_twist, Some(6 * m))?),
                t_s: t,
            },
            ft: FtSamples {
                wrench: chunks(&get(&array::ft_wrench, Some(6 * ft_t.len()))?),
                t_s: ft_t,
            },
            sync: Some(SyncSamples {
                rows: rows.chunks_exact(19).map(<[f32]>::to_vec).collect(),
                t_s: sync_t,
            }),
            truth_pos: Some(chunks(&get(&array::traj_pos, width(&array::traj_pos)?)?)),
            // Schema 3 shards have it.
            grasp_width_m: match a.contains_key(array::gripper_width_m.name) {
                true => get(&array::gripper_width_m, Some(1))?.first().copied(),
                false => None,
            },
        })
    }

    /// The robot and F/T streams (and the grasp width) of row `i` of loaded tosses.
    pub fn of_row(d: &TossData, i: usize) -> Self {
        StreamRecord {
            robot: RobotSamples {
                t_s: d.robot_t_s().row(i).to_vec(),
                pose: chunks(d.robot_pose().row(i)),
                twist: chunks(d.robot_twist().row(i)),
            },
            ft: FtSamples {
                t_s: d.ft_t_s().row(i).to_vec(),
                wrench: chunks(d.ft_wrench().row(i)),
            },
            sync: None,
            truth_pos: None,
            grasp_width_m: d.gripper_width_m().map(|w| w.row(i)[0]),
        }
    }

    /// A JSON record (format in the module docs).
    pub fn from_json(path: &Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path).map_err(ModelError::io(path))?;
        let r: Self = serde_json::from_str(&text).map_err(|e| ModelError::file(path, e))?;
        let bad = |field: &str| {
            Err(ModelError::file(
                path,
                format!("{field}: length differs from t_s"),
            ))
        };
        if r.robot.pose.len() != r.robot.t_s.len() {
            return bad("robot.pose");
        }
        if r.robot.twist.len() != r.robot.t_s.len() {
            return bad("robot.twist");
        }
        if r.ft.wrench.len() != r.ft.t_s.len() {
            return bad("ft.wrench");
        }
        if let Some(s) = &r.sync {
            if s.rows.len() != s.t_s.len() {
                return bad("sync.rows");
            }
            if let Some(k) = s.rows.iter().position(|row| row.len() != 19) {
                return Err(ModelError::file(
                    path,
                    format!("sync.rows[{k}]: expected 19 values"),
                ));
            }
        }
        Ok(r)
    }

    /// Push every sample into `p` (after `p.reset()`), the robot and F/T streams interleaved in
    /// time as a robot delivers them (the payload identification of phys-TossNet pairs them),
    /// then the synchronized stream; rejected samples are skipped (the predictor's rule) and
    /// returned.
    pub fn replay(&self, p: &mut RealtimePredictor) -> Vec<PredictError> {
        let mut rejected = Vec::new();
        let mut keep = |r: Result<(), PredictError>| {
            if let Err(e) = r {
                rejected.push(e);
            }
        };
        if let Some(w) = self.grasp_width_m {
            keep(p.set_grasp_width(w));
        }
        let (rt, ft) = (&self.robot.t_s, &self.ft.t_s);
        let (n_r, n_f) = (
            rt.len()
                .min(self.robot.pose.len())
                .min(self.robot.twist.len()),
            ft.len().min(self.ft.wrench.len()),
        );
        let (mut r, mut f) = (0, 0);
        while r < n_r || f < n_f {
            // A NaN time stamp compares as neither: the sample is pushed (and rejected), and
            // both streams still advance.
            if f == n_f
                || (r < n_r && rt[r].partial_cmp(&ft[f]) != Some(std::cmp::Ordering::Greater))
            {
                keep(p.push_pose(rt[r], &self.robot.pose[r]));
                keep(p.push_twist(rt[r], &self.robot.twist[r]));
                r += 1;
            } else {
                keep(p.push_ft(ft[f], &self.ft.wrench[f]));
                f += 1;
            }
        }
        if let Some(s) = &self.sync {
            for (&t, row) in s.t_s.iter().zip(&s.rows) {
                // Row lengths are checked on load.
                if let Ok(row) = <&[f32; 19]>::try_from(row.as_slice()) {
                    keep(p.push_sync(t, row));
                }
            }
        }
        rejected
    }
}

/// A predicted trajectory with its waypoint times: the file formats `tossnet predict --out`
/// writes, and its error against a recorded flight.
pub struct PredictedFlight<'a> {
    /// Waypoint times after release [s].
    pub t_s: &'a [f32],
    /// (CoM position [m], mock-frame rotation vector [rad]) per waypoint, robot frame.
    pub waypoints: &'a [crate::predict::realtime::Waypoint],
}

impl PredictedFlight<'_> {
    /// CSV: `t_s,x_m,y_m,z_m,rx_rad,ry_rad,rz_rad`, one row per waypoint.
    pub fn csv(&self) -> String {
        let mut s = String::from("t_s,x_m,y_m,z_m,rx_rad,ry_rad,rz_rad\n");
        for (t, (p, o)) in self.t_s.iter().zip(self.waypoints) {
            s += &format!("{t},{},{},{},{},{},{}\n", p.x, p.y, p.z, o.x, o.y, o.z);
        }
        s
    }
    /// JSON: the run, `t_s`, `com_position_world_m` and `mock_frame_rotvec_world_rad`.
    pub fn json(&self, run: &Path) -> serde_json::Value {
        serde_json::json!({
            "run": run,
            "t_s": self.t_s,
            "com_position_world_m": self.waypoints.iter().map(|w| [w.0.x, w.0.y, w.0.z]).collect::<Vec<_>>(),
            "mock_frame_rotvec_world_rad": self.waypoints.iter().map(|w| [w.1.x, w.1.y, w.1.z]).collect::<Vec<_>>(),
        })
    }
    /// Mean and final CoM position error [m] against a recorded flight (`truth_pos`).
    pub fn position_error_m(&self, truth: &[[f32; 3]]) -> (f64, f64) {
        let err: Vec<f64> = truth
            .iter()
            .zip(self.waypoints)
            .map(|(t, (p, _))| (p - nalgebra::Vector3::new(t[0], t[1], t[2]).cast::<f64>()).norm())
            .collect();
        (
            err.iter().sum::<f64>() / err.len().max(1) as f64,
            err.last().copied().unwrap_or(f64::NAN),
        )
    }
}
