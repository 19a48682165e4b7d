//! Robotiq 2F-85 status logs: one row per status change, stamped on the robot's clock.
//!
//! Columns: `timestamp` [s, robot controller clock], `gPR` (echo of the requested position,
//! 0 = open … 255 = closed), `gPO` (the fingers' actual position, same scale), `gOBJ` (object
//! detection: 0 moving, 1 stopped opening on an object, 2 stopped closing on an object
//! (holding), 3 at the requested position, no object), and optionally `object` (the name of
//! the object in the hand, for a session of several objects). A release is the open command:
//! the first row whose `gPR` is 0 while the row before it was holding (`gOBJ` = 2).

use super::table::{column, num, Delimiter, TextLog};
use crate::error::{io, RealError};
use std::path::Path;

/// One status row.
#[derive(Clone, Debug, PartialEq)]
pub struct GripperStatus {
    /// Robot clock [s].
    pub t_s: f64,
    /// Requested position (0 open … 255 closed).
    pub requested: u8,
    /// Actual position (0 open … 255 closed).
    pub position: u8,
    /// Object detection status (0–3).
    pub object_status: u8,
    /// The object's name, if the log has the column.
    pub object: Option<String>,
}

/// An open command found in the log.
#[derive(Clone, Debug, PartialEq)]
pub struct Release {
    /// Robot clock [s] of the open command.
    pub t_s: f64,
    /// The fingers' position register while holding.
    pub position: u8,
    /// The object's name, if logged.
    pub object: Option<String>,
    /// 1-based line of the command.
    pub line: usize,
}

/// Read a gripper status log and find its releases.
pub fn read(path: &Path) -> Result<(Vec<GripperStatus>, Vec<Release>), RealError> {
    let log = TextLog::read(path)?;
    if log.lines.is_empty() {
        return Err(RealError::file(path, "empty file: no header line"));
    }
    let names: Vec<String> = log
        .cells(0, Delimiter::Comma)
        .iter()
        .map(|s| s.to_string())
        .collect();
    let col = |n: &str| column(&log, 0, &names, n);
    let (t, pr, po, obj) = (col("timestamp")?, col("gPR")?, col("gPO")?, col("gOBJ")?);
    let name = names.iter().position(|n| n == "object");
    let mut rows: Vec<GripperStatus> = Vec::new();
    let mut releases = Vec::new();
    for row in log.rows(1, Delimiter::Comma, &names) {
        let reg = |c: usize, max: i64| -> Result<u8, RealError> {
            let v = row.int(c, false)?;
            if !(0..=max).contains(&v) {
                return Err(row.error(c, format!("{v} outside 0..={max}")));
            }
            Ok(v as u8)
        };
        let s = GripperStatus {
            t_s: row.f64(t)?,
            requested: reg(pr, 255)?,
            position: reg(po, 255)?,
            object_status: reg(obj, 3)?,
            object: name
                .map(|c| row.text(c).to_string())
                .filter(|s| !s.is_empty()),
        };
        if let Some(p) = rows.last() {
            if s.t_s < p.t_s {
                return Err(row.error(
                    t,
                    format!("time {} after {}: not in time order", s.t_s, p.t_s),
                ));
            }
            if s.requested == 0 && p.requested != 0 && p.object_status == 2 {
                releases.push(Release {
                    t_s: s.t_s,
                    position: p.position,
                    object: p.object.clone().or(s.object.clone()),
                    line: row.line + 1,
                });
            }
        }
        rows.push(s);
    }
    Ok((rows, releases))
}

/// Write status rows.
pub fn write(path: &Path, rows: &[GripperStatus]) -> Result<(), RealError> {
    let mut out = String::from("timestamp,gPR,gPO,gOBJ,object\n");
    for r in rows {
        out += &format!(
            "{},{},{},{},{}\n",
            num(r.t_s),
            r.requested,
            r.position,
            r.object_status,
            r.object.as_deref().unwrap_or("")
        );
    }
    std::fs::write(path, out).map_err(io(path))
}
