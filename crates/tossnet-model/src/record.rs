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

use crate::realtime::{PredictError, RealtimePredictor};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The robot stream: pose and twist share its clock.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RobotStream {
    /// Time stamps [s].
    pub t_s: Vec<f32>,
    /// x y z [m], quaternion w x y z.
    pub pose: Vec<[f32; 7]>,
    /// Linear [m/s] and angular [rad/s] velocity.
    pub twist: Vec<[f32; 6]>,
}

/// The F/T stream.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FtStream {
    /// Time stamps [s].
    pub t_s: Vec<f32>,
    /// Force [N] and torque [N·m].
    pub wrench: Vec<[f32; 6]>,
}

/// The synchronized stream.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SyncStream {
    /// Time stamps [s].
    pub t_s: Vec<f32>,
    /// Pose 7, twist 6, wrench 6.
    pub rows: Vec<Vec<f32>>,
}

/// A recorded toss.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TossRecord {
    /// Robot stream.
    pub robot: RobotStream,
    /// F/T stream.
    pub ft: FtStream,
    /// Synchronized stream (optional).
    #[serde(default)]
    pub sync: Option<SyncStream>,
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

impl TossRecord {
    /// Entry `entry` (row within the shard) of a dataset shard file.
    pub fn from_shard(path: &Path, entry: usize) -> Result<Self, String> {
        let a = tossnet_data::npz::read_npz(path).map_err(|e| e.to_string())?;
        let get = |name: &str, row_len: usize| -> Result<Vec<f32>, String> {
            let arr = a
                .get(name)
                .ok_or_else(|| format!("{}: missing array '{name}'", path.display()))?;
            let data: Vec<f32> = match (arr.as_f32(), arr.as_f64()) {
                (Some(v), _) => v.to_vec(),
                (_, Some(v)) => v.iter().map(|&x| x as f32).collect(),
                _ => return Err(format!("{}: '{name}' is not a float array", path.display())),
            };
            let rows = arr.shape.first().copied().unwrap_or(0);
            if row_len == 0 {
                return Ok(data);
            }
            if entry >= rows || data.len() != rows * row_len {
                return Err(format!(
                    "{}: '{name}': entry {entry} is not among its {rows} rows of {row_len} values",
                    path.display()
                ));
            }
            Ok(data[entry * row_len..(entry + 1) * row_len].to_vec())
        };
        let width = |name: &str| -> Result<usize, String> {
            let arr = a
                .get(name)
                .ok_or_else(|| format!("{}: missing array '{name}'", path.display()))?;
            Ok(arr.shape.iter().skip(1).product())
        };
        let t = get("robot_t_s", width("robot_t_s")?)?;
        let ft_t = get("ft_t_s", width("ft_t_s")?)?;
        let sync_t = get("sync_t_s", 0)?;
        let m = t.len();
        let rows = get("sync", width("sync")?)?;
        Ok(Self {
            robot: RobotStream {
                pose: chunks(&get("robot_pose", 7 * m)?),
                twist: chunks(&get("robot_twist", 6 * m)?),
                t_s: t,
            },
            ft: FtStream {
                wrench: chunks(&get("ft_wrench", 6 * ft_t.len())?),
                t_s: ft_t,
            },
            sync: Some(SyncStream {
                rows: rows.chunks_exact(19).map(<[f32]>::to_vec).collect(),
                t_s: sync_t,
            }),
            truth_pos: Some(chunks(&get("traj_pos", width("traj_pos")?)?)),
            // Schema 3 shards have it.
            grasp_width_m: match a.contains_key("gripper_width_m") {
                true => get("gripper_width_m", 1)?.first().copied(),
                false => None,
            },
        })
    }

    /// A JSON record (format in the module docs).
    pub fn from_json(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let r: Self =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        let bad = |field: &str| {
            Err(format!(
                "{}: {field}: length differs from t_s",
                path.display()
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
                return Err(format!(
                    "{}: sync.rows[{k}]: expected 19 values",
                    path.display()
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
