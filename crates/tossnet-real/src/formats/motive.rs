//! OptiTrack Motive CSV exports (format version 1.2x, rigid bodies, quaternion rotations).
//!
//! Line 1: `key,value` pairs (`Format Version`, `Export Frame Rate`, `Rotation Type`,
//! `Length Units`, …); line 2: blank; lines 3–7: per data column its asset type
//! (`Rigid Body`, `Marker`, …), asset name, ID, field (`Rotation`, `Position`, …) and axis
//! (`X`, `Y`, `Z`, `W`); line 7 starts with `Frame`, `Time (Seconds)`. Then one frame per
//! line; an occluded rigid body has blank cells. Motive's world is Y-up; positions are in the
//! `Length Units` of line 1, which are read, never assumed.

use super::table::{num, Delimiter, TextLog};
use crate::error::{io, RealError};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::path::Path;

/// A rigid body's pose in one frame, Motive's world, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyPose {
    /// Position [m].
    pub position_m: Vector3<f64>,
    /// Orientation.
    pub orientation: UnitQuaternion<f64>,
}

/// One rigid body's track.
#[derive(Clone, Debug)]
pub struct MocapTrack {
    /// The rigid body's name.
    pub body: String,
    /// Export frame rate [Hz].
    pub frame_rate_hz: f64,
    /// Frame times on Motive's clock [s].
    pub t_s: Vec<f64>,
    /// The pose per frame; `None` where the body was occluded.
    pub pose: Vec<Option<BodyPose>>,
}

const TIME: &str = "Time (Seconds)";

fn length_scale(log: &TextLog, units: &str) -> Result<f64, RealError> {
    match units {
        "Meters" => Ok(1.0),
        "Centimeters" => Ok(1e-2),
        "Millimeters" => Ok(1e-3),
        other => Err(log.line_error(
            0,
            format!("Length Units '{other}' not known (Meters, Centimeters, Millimeters)"),
        )),
    }
}

/// Read rigid body `body` (or the only rigid body when `None`) of a Motive CSV export.
pub fn read(path: &Path, body: Option<&str>) -> Result<MocapTrack, RealError> {
    let log = TextLog::read(path)?;
    if log.lines.len() < 7 {
        return Err(RealError::file(
            path,
            format!("{} lines: a Motive CSV has 7 header lines", log.lines.len()),
        ));
    }
    let first = log.cells(0, Delimiter::Comma);
    if first.first() != Some(&"Format Version") {
        return Err(log.line_error(
            0,
            "not a Motive CSV export: line 1 does not start with 'Format Version'",
        ));
    }
    let info: std::collections::BTreeMap<&str, &str> = first
        .chunks(2)
        .filter(|c| c.len() == 2)
        .map(|c| (c[0], c[1]))
        .collect();
    let need = |k: &str| -> Result<&str, RealError> {
        info.get(k)
            .copied()
            .filter(|v| !v.is_empty())
            .ok_or_else(|| log.line_error(0, format!("'{k}' missing from the header line")))
    };
    let version = need("Format Version")?;
    if !version.starts_with("1.2") {
        return Err(log.line_error(0, format!("Format Version {version} not supported (1.2x)")));
    }
    let rotation = need("Rotation Type")?;
    if rotation != "Quaternion" {
        return Err(log.line_error(
            0,
            format!("Rotation Type '{rotation}' not supported: export quaternions"),
        ));
    }
    let scale = length_scale(&log, need("Length Units")?)?;
    let rate_text = need("Export Frame Rate")?;
    let frame_rate_hz: f64 = rate_text
        .parse()
        .ok()
        .filter(|r: &f64| r.is_finite() && *r > 0.0)
        .ok_or_else(|| {
            log.line_error(
                0,
                format!("Export Frame Rate '{rate_text}' is not a positive number"),
            )
        })?;
    if !log.lines[1].trim().trim_matches(',').is_empty() {
        return Err(log.line_error(1, "line 2 of a Motive CSV is blank"));
    }
    let types = log.cells(2, Delimiter::Comma);
    let names = log.cells(3, Delimiter::Comma);
    let fields = log.cells(5, Delimiter::Comma);
    let axes = log.cells(6, Delimiter::Comma);
    if axes.first() != Some(&"Frame") || axes.get(1) != Some(&TIME) {
        return Err(log.line_error(6, format!("the axis line starts with 'Frame,{TIME}'")));
    }
    let bodies: Vec<&str> = {
        let mut b: Vec<&str> = (2..types.len())
            .filter(|&c| types[c] == "Rigid Body")
            .filter_map(|c| names.get(c).copied())
            .collect();
        b.dedup();
        b
    };
    let name = match body {
        Some(b) => {
            if !bodies.contains(&b) {
                return Err(log.line_error(
                    3,
                    format!("no rigid body '{b}' (the file has: {})", bodies.join(", ")),
                ));
            }
            b.to_string()
        }
        None => match bodies.as_slice() {
            [one] => one.to_string(),
            [] => return Err(log.line_error(2, "no rigid body in the file")),
            many => {
                return Err(log.line_error(
                    3,
                    format!(
                        "{} rigid bodies ({}): say which one",
                        many.len(),
                        many.join(", ")
                    ),
                ))
            }
        },
    };
    let find = |field: &str, axis: &str| -> Result<usize, RealError> {
        (2..types.len())
            .find(|&c| {
                types[c] == "Rigid Body"
                    && names.get(c) == Some(&name.as_str())
                    && fields.get(c) == Some(&field)
                    && axes.get(c) == Some(&axis)
            })
            .ok_or_else(|| {
                log.line_error(
                    5,
                    format!("rigid body '{name}' has no {field} {axis} column"),
                )
            })
    };
    let rot: Vec<usize> = ["X", "Y", "Z", "W"]
        .iter()
        .map(|a| find("Rotation", a))
        .collect::<Result<_, _>>()?;
    let pos: Vec<usize> = ["X", "Y", "Z"]
        .iter()
        .map(|a| find("Position", a))
        .collect::<Result<_, _>>()?;
    let header: Vec<String> = (0..axes.len())
        .map(|c| match (fields.get(c), axes.get(c)) {
            (Some(f), Some(a)) if !f.is_empty() => format!("{name} {f} {a}"),
            (_, Some(a)) => a.to_string(),
            _ => String::new(),
        })
        .collect();
    let mut track = MocapTrack {
        body: name,
        frame_rate_hz,
        t_s: Vec::new(),
        pose: Vec::new(),
    };
    for row in log.rows(7, Delimiter::Comma, &header) {
        let t = row.f64(1)?;
        if let Some(&p) = track.t_s.last() {
            if t <= p {
                return Err(row.error(
                    1,
                    format!("time {t} after {p}: frames are not in time order"),
                ));
            }
        }
        let cells: Vec<Option<f64>> = rot
            .iter()
            .chain(pos.iter())
            .map(|&c| row.f64_or_blank(c))
            .collect::<Result<_, _>>()?;
        let pose = match cells.iter().all(Option::is_some) {
            true => {
                let v: Vec<f64> = cells.into_iter().flatten().collect();
                let q = Quaternion::new(v[3], v[0], v[1], v[2]);
                let n = q.norm();
                if (n - 1.0).abs() > 1e-3 {
                    return Err(row.error(rot[3], format!("quaternion norm {n:.6}, not 1")));
                }
                Some(BodyPose {
                    position_m: Vector3::new(v[4], v[5], v[6]) * scale,
                    orientation: UnitQuaternion::from_quaternion(q),
                })
            }
            // A partly blank frame is as occluded as a blank one.
            false => None,
        };
        track.t_s.push(t);
        track.pose.push(pose);
    }
    if track.t_s.is_empty() {
        return Err(RealError::file(path, "no frames after the header"));
    }
    Ok(track)
}

/// Write one rigid body's frames (frame index, time, pose or blanks) in `units`
/// ("Meters" or "Millimeters").
pub fn write(
    path: &Path,
    body: &str,
    frame_rate_hz: f64,
    units: &str,
    frames: &[(u64, f64, Option<BodyPose>)],
) -> Result<(), RealError> {
    let scale = match units {
        "Meters" => 1.0,
        "Millimeters" => 1e3,
        other => {
            return Err(RealError::Invalid(format!(
                "motive units '{other}': Meters or Millimeters"
            )))
        }
    };
    let mut out = format!(
        "Format Version,1.23,Take Name,tossnet-export,Capture Frame Rate,{r},Export Frame Rate,{r},Total Exported Frames,{n},Rotation Type,Quaternion,Length Units,{units},Coordinate Space,Global\n\n",
        r = num(frame_rate_hz),
        n = frames.len()
    );
    let rep = |s: &str| std::iter::repeat_n(s, 7).collect::<Vec<_>>().join(",");
    out += &format!(",Type,{}\n", rep("Rigid Body"));
    out += &format!(",Name,{}\n", rep(body));
    out += &format!(",ID,{}\n", rep("1"));
    out += ",,Rotation,Rotation,Rotation,Rotation,Position,Position,Position\n";
    out += &format!("Frame,{TIME},X,Y,Z,W,X,Y,Z\n");
    for (k, t, p) in frames {
        out += &format!("{k},{}", num(*t));
        match p {
            Some(p) => {
                let q = p.orientation.quaternion();
                for x in [q.i, q.j, q.k, q.w] {
                    out += &format!(",{}", num(x));
                }
                for x in p.position_m.iter() {
                    out += &format!(",{}", num(x * scale));
                }
            }
            None => out += ",,,,,,,",
        }
        out.push('\n');
    }
    std::fs::write(path, out).map_err(io(path))
}
