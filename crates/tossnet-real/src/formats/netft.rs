//! ATI Net F/T logs in the layout of ATI's demo program: six header rows, then the column
//! header `Status (hex), RDT Sequence, F/T Sequence, Fx, Fy, Fz, Tx, Ty, Tz, Time` and one RDT
//! record per line.
//!
//! Forces and torques are in counts; the counts per unit come from the box's configuration
//! (its web page, `netftapi2.xml`: `cfgcpf`, `cfgcpt`), written in the header rows as
//! `Counts per Force` / `Counts per Torque` with `Force Units` / `Torque Units`, or given in
//! the import configuration; they are never assumed. `Time` is the logging computer's receive
//! time [s]. The RDT sequence counts every record the box sent, so a gap in it is a dropped
//! UDP packet. A non-zero status word is a sensor error (saturation, a broken gauge).

use super::table::{check_increasing, column, num, Delimiter, TextLog};
use crate::error::{io, RealError};
use std::path::Path;

/// Header rows before the column header.
pub const HEADER_ROWS: usize = 6;

/// The column header.
pub const COLUMNS: [&str; 10] = [
    "Status (hex)",
    "RDT Sequence",
    "F/T Sequence",
    "Fx",
    "Fy",
    "Fz",
    "Tx",
    "Ty",
    "Tz",
    "Time",
];

/// One RDT record.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RdtRecord {
    /// 1-based line in the file (for messages).
    pub line: usize,
    /// Status word (0: healthy).
    pub status: u32,
    /// RDT sequence number.
    pub rdt_sequence: u64,
    /// The sensor's internal sample counter.
    pub ft_sequence: u64,
    /// Fx … Tz in counts.
    pub counts: [i64; 6],
    /// Receive time on the logging computer [s].
    pub t_s: f64,
}

/// The box's conversion, from the header rows (or the import configuration).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Calibration {
    /// Counts per newton.
    pub counts_per_force: f64,
    /// Counts per newton-metre.
    pub counts_per_torque: f64,
}

impl Calibration {
    /// A record's counts in N (Fx Fy Fz) and N·m (Tx Ty Tz).
    pub fn to_si(&self, counts: &[i64; 6]) -> [f64; 6] {
        std::array::from_fn(|a| {
            let per_unit = if a < 3 {
                self.counts_per_force
            } else {
                self.counts_per_torque
            };
            counts[a] as f64 / per_unit
        })
    }
}

/// A Net F/T log.
#[derive(Clone, Debug)]
pub struct FtLog {
    /// Records in file order.
    pub records: Vec<RdtRecord>,
    /// The conversion found in the header rows, if any.
    pub calibration: Option<Calibration>,
}

fn unit_scale(log: &TextLog, line: usize, key: &str, unit: &str) -> Result<f64, RealError> {
    match (key, unit) {
        ("Force Units", "N") => Ok(1.0),
        ("Torque Units", "Nm" | "N-m" | "N·m") => Ok(1.0),
        ("Torque Units", "Nmm" | "N-mm") => Ok(1e-3),
        _ => Err(log.line_error(
            line,
            format!("{key} '{unit}' not supported (N and Nm or Nmm: set the box to metric units)"),
        )),
    }
}

/// Read a Net F/T log.
pub fn read(path: &Path) -> Result<FtLog, RealError> {
    let log = TextLog::read(path)?;
    if log.lines.len() <= HEADER_ROWS {
        return Err(RealError::file(
            path,
            format!(
                "{} lines: a Net F/T log has {HEADER_ROWS} header rows, the column header, then records",
                log.lines.len()
            ),
        ));
    }
    // Header rows: "key,value" pairs.
    let mut get = std::collections::BTreeMap::new();
    for i in 0..HEADER_ROWS {
        let c = log.cells(i, Delimiter::Comma);
        if c.len() >= 2 && !c[0].is_empty() {
            get.insert(c[0].to_string(), (i, c[1].to_string()));
        }
    }
    let number = |key: &str| -> Result<Option<f64>, RealError> {
        match get.get(key) {
            None => Ok(None),
            Some((i, v)) => match v.parse::<f64>() {
                Ok(x) if x.is_finite() && x > 0.0 => Ok(Some(x)),
                _ => Err(log.line_error(*i, format!("{key} '{v}' is not a positive number"))),
            },
        }
    };
    let calibration = match (number("Counts per Force")?, number("Counts per Torque")?) {
        (Some(f), Some(t)) => {
            let scale = |key: &str| -> Result<f64, RealError> {
                match get.get(key) {
                    Some((i, u)) => unit_scale(&log, *i, key, u),
                    None => Err(RealError::file(
                        path,
                        format!("header rows give counts per unit but no '{key}'"),
                    )),
                }
            };
            // counts per N = counts per (unit) / (N per unit).
            Some(Calibration {
                counts_per_force: f / scale("Force Units")?,
                counts_per_torque: t / scale("Torque Units")?,
            })
        }
        (None, None) => None,
        _ => {
            return Err(RealError::file(
                path,
                "header rows give only one of 'Counts per Force' and 'Counts per Torque'",
            ))
        }
    };
    let names: Vec<String> = log
        .cells(HEADER_ROWS, Delimiter::Comma)
        .iter()
        .map(|s| s.to_string())
        .collect();
    let cols: Vec<usize> = COLUMNS
        .iter()
        .map(|n| column(&log, HEADER_ROWS, &names, n))
        .collect::<Result<_, _>>()?;
    let mut records: Vec<RdtRecord> = Vec::with_capacity(log.lines.len());
    for row in log.rows(HEADER_ROWS + 1, Delimiter::Comma, &names) {
        if row.cells.len() != names.len() {
            return Err(log.line_error(
                row.line,
                format!("{} cells, the header has {}", row.cells.len(), names.len()),
            ));
        }
        let status = row.int(cols[0], true)?;
        let rdt = row.int(cols[1], false)?;
        let ft = row.int(cols[2], false)?;
        for (c, v) in [(cols[0], status), (cols[1], rdt), (cols[2], ft)] {
            if v < 0 || v > u32::MAX as i64 {
                return Err(row.error(c, format!("{v} is not a 32-bit unsigned value")));
            }
        }
        let mut counts = [0i64; 6];
        for k in 0..6 {
            counts[k] = row.int(cols[3 + k], false)?;
        }
        let t = row.f64(cols[9])?;
        let prev = records.last().map(|r| r.t_s);
        check_increasing(&row, cols[9], prev, t)?;
        if let Some(p) = records.last() {
            if rdt as u64 <= p.rdt_sequence {
                return Err(row.error(
                    cols[1],
                    format!(
                        "RDT sequence {rdt} after {}: not increasing",
                        p.rdt_sequence
                    ),
                ));
            }
        }
        records.push(RdtRecord {
            line: row.line + 1,
            status: status as u32,
            rdt_sequence: rdt as u64,
            ft_sequence: ft as u64,
            counts,
            t_s: t,
        });
    }
    if records.is_empty() {
        return Err(RealError::file(
            path,
            "no RDT records after the column header",
        ));
    }
    Ok(FtLog {
        records,
        calibration,
    })
}

/// Write records with the header rows of `cal` (N and Nm).
pub fn write(
    path: &Path,
    cal: &Calibration,
    rate_hz: f64,
    records: &[RdtRecord],
) -> Result<(), RealError> {
    let mut out = String::new();
    out += "ATI Net F/T log,tossnet export-recording\n";
    out += &format!("Counts per Force,{}\n", num(cal.counts_per_force));
    out += &format!("Counts per Torque,{}\n", num(cal.counts_per_torque));
    out += "Force Units,N\n";
    out += "Torque Units,Nm\n";
    out += &format!("RDT Output Rate,{}\n", num(rate_hz));
    out += &COLUMNS.join(",");
    out.push('\n');
    for r in records {
        let mut cells = vec![
            format!("0x{:08X}", r.status),
            r.rdt_sequence.to_string(),
            r.ft_sequence.to_string(),
        ];
        cells.extend(r.counts.iter().map(|c| c.to_string()));
        cells.push(num(r.t_s));
        out += &cells.join(",");
        out.push('\n');
    }
    std::fs::write(path, out).map_err(io(path))
}
