//! Universal Robots RTDE recordings.
//!
//! Two dialects with the same column names (RTDE's output variable names, vectors as
//! `name_0` … `name_5`):
//! - the official RTDE client's `record.py`: space-delimited, one header line;
//! - ur_rtde's `RTDEReceiveInterface::startFileRecording`: comma-separated; it can write the
//!   same controller state twice, so rows repeating the previous `timestamp` are dropped.
//!
//! Used: `timestamp` (controller time [s]), `actual_TCP_pose_*` (x, y, z [m] and a rotation
//! vector [rad], base frame), `actual_TCP_speed_*` (v [m/s], ω [rad/s], base frame), and,
//! when present, `actual_digital_output_bits` (a gripper trigger on a digital output).

use super::table::{check_increasing, column, num, split, Delimiter, TextLog};
use crate::error::{io, RealError};
use nalgebra::{UnitQuaternion, Vector3};
use std::path::Path;

/// Which writer made the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RtdeDialect {
    /// The RTDE client's `record.py` (spaces).
    RecordPy,
    /// ur_rtde's file recording (commas).
    UrRtde,
}

/// One robot state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotState {
    /// Controller time [s].
    pub t_s: f64,
    /// TCP position [m], base frame.
    pub position_m: Vector3<f64>,
    /// TCP orientation, base frame.
    pub orientation: UnitQuaternion<f64>,
    /// TCP twist (v, ω), base frame.
    pub twist: [f64; 6],
    /// `actual_digital_output_bits`, if logged.
    pub digital_outputs: Option<u64>,
}

/// A robot log.
#[derive(Clone, Debug)]
pub struct RobotLog {
    /// The states in time order.
    pub states: Vec<RobotState>,
    /// Rows dropped because they repeat the previous row's `timestamp`.
    pub duplicates_removed: usize,
    /// The dialect.
    pub dialect: RtdeDialect,
}

const POSE: &str = "actual_TCP_pose_";
const SPEED: &str = "actual_TCP_speed_";
const DOUT: &str = "actual_digital_output_bits";

/// Read an RTDE recording (either dialect).
pub fn read(path: &Path) -> Result<RobotLog, RealError> {
    let log = TextLog::read(path)?;
    let Some(header) = log.lines.first() else {
        return Err(RealError::file(path, "empty file: no header line"));
    };
    let (d, dialect) = if header.contains(',') {
        (Delimiter::Comma, RtdeDialect::UrRtde)
    } else {
        (Delimiter::Whitespace, RtdeDialect::RecordPy)
    };
    let names: Vec<String> = split(header, d).iter().map(|s| s.to_string()).collect();
    let col = |n: &str| column(&log, 0, &names, n);
    let t_col = col("timestamp")?;
    let pose: Vec<usize> = (0..6)
        .map(|k| col(&format!("{POSE}{k}")))
        .collect::<Result<_, _>>()?;
    let speed: Vec<usize> = (0..6)
        .map(|k| col(&format!("{SPEED}{k}")))
        .collect::<Result<_, _>>()?;
    let dout = names.iter().position(|n| n == DOUT);
    let mut states: Vec<RobotState> = Vec::with_capacity(log.lines.len());
    let mut duplicates = 0;
    for row in log.rows(1, d, &names) {
        if row.cells.len() != names.len() {
            return Err(log.line_error(
                row.line,
                format!("{} cells, the header has {}", row.cells.len(), names.len()),
            ));
        }
        let t = row.f64(t_col)?;
        let prev = states.last().map(|s| s.t_s);
        check_increasing(&row, t_col, prev, t)?;
        if prev == Some(t) {
            duplicates += 1;
            continue;
        }
        let p: Vec<f64> = pose.iter().map(|&c| row.f64(c)).collect::<Result<_, _>>()?;
        let v: Vec<f64> = speed
            .iter()
            .map(|&c| row.f64(c))
            .collect::<Result<_, _>>()?;
        let digital_outputs = match dout {
            Some(c) => {
                let x = row.f64(c)?;
                if x < 0.0 || x.fract() != 0.0 {
                    return Err(row.error(c, format!("'{x}' is not a bit mask")));
                }
                Some(x as u64)
            }
            None => None,
        };
        states.push(RobotState {
            t_s: t,
            position_m: Vector3::new(p[0], p[1], p[2]),
            orientation: UnitQuaternion::from_scaled_axis(Vector3::new(p[3], p[4], p[5])),
            twist: [v[0], v[1], v[2], v[3], v[4], v[5]],
            digital_outputs,
        });
    }
    if states.is_empty() {
        return Err(RealError::file(path, "no robot states after the header"));
    }
    Ok(RobotLog {
        states,
        duplicates_removed: duplicates,
        dialect,
    })
}

/// Write states as `dialect` writes them; `repeat(i)` says whether row `i` is written twice
/// (ur_rtde's repeated states; ignored for `record.py`).
pub fn write(
    path: &Path,
    dialect: RtdeDialect,
    states: &[RobotState],
    repeat: impl Fn(usize) -> bool,
) -> Result<(), RealError> {
    let sep = match dialect {
        RtdeDialect::RecordPy => " ",
        RtdeDialect::UrRtde => ",",
    };
    let mut names = vec!["timestamp".to_string()];
    names.extend((0..6).map(|k| format!("{POSE}{k}")));
    names.extend((0..6).map(|k| format!("{SPEED}{k}")));
    let with_dout = states.iter().any(|s| s.digital_outputs.is_some());
    if with_dout {
        names.push(DOUT.into());
    }
    let mut out = names.join(sep);
    out.push('\n');
    for (i, s) in states.iter().enumerate() {
        let r = s.orientation.scaled_axis();
        let mut cells = vec![num(s.t_s)];
        cells.extend(s.position_m.iter().map(|&x| num(x)));
        cells.extend(r.iter().map(|&x| num(x)));
        cells.extend(s.twist.iter().map(|&x| num(x)));
        if with_dout {
            cells.push(s.digital_outputs.unwrap_or(0).to_string());
        }
        let line = cells.join(sep);
        out += &line;
        out.push('\n');
        if dialect == RtdeDialect::UrRtde && repeat(i) {
            out += &line;
            out.push('\n');
        }
    }
    std::fs::write(path, out).map_err(io(path))
}
