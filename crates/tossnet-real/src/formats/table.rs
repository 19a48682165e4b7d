//! Delimited text logs: lines split into cells, each cell read with an error that names the
//! file, the line and the column (number and header name).

use crate::error::{io, RealError};
use std::path::{Path, PathBuf};

/// How cells are separated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Delimiter {
    /// `,` (empty cells are kept: Motive writes occluded frames as blanks).
    Comma,
    /// Runs of spaces or tabs (RTDE's `record.py`).
    Whitespace,
}

/// A text log read whole: its lines, numbered from 1.
pub struct TextLog {
    /// The file.
    pub path: PathBuf,
    /// Its lines without line ends.
    pub lines: Vec<String>,
}

impl TextLog {
    /// Read `path` (UTF-8 text).
    pub fn read(path: &Path) -> Result<Self, RealError> {
        let bytes = std::fs::read(path).map_err(io(path))?;
        let text = String::from_utf8(bytes)
            .map_err(|e| RealError::file(path, format!("not UTF-8 text ({e})")))?;
        Ok(Self {
            path: path.to_path_buf(),
            lines: text
                .lines()
                .map(|l| l.trim_end_matches('\r').to_string())
                .collect(),
        })
    }

    /// The cells of line `i` (0-based index into `lines`).
    pub fn cells(&self, i: usize, d: Delimiter) -> Vec<&str> {
        split(&self.lines[i], d)
    }

    /// The non-blank lines from index `from` on, as rows of cells named by `names`.
    pub fn rows<'a>(
        &'a self,
        from: usize,
        d: Delimiter,
        names: &'a [String],
    ) -> impl Iterator<Item = Row<'a>> + 'a {
        (from..self.lines.len())
            .filter(|&i| !self.lines[i].trim().is_empty())
            .map(move |i| Row {
                log: self,
                line: i,
                cells: self.cells(i, d),
                names,
            })
    }

    /// An error about line `i` (0-based).
    pub fn line_error(&self, i: usize, msg: impl Into<String>) -> RealError {
        RealError::Line {
            file: self.path.clone(),
            line: i + 1,
            msg: msg.into(),
        }
    }
}

/// Split a line into cells.
pub fn split(line: &str, d: Delimiter) -> Vec<&str> {
    match d {
        Delimiter::Comma => line
            .split(',')
            .map(|c| c.trim().trim_matches('"'))
            .collect(),
        Delimiter::Whitespace => line.split_whitespace().collect(),
    }
}

/// A data row of a log whose columns have names: cells read by column index.
pub struct Row<'a> {
    /// The log.
    pub log: &'a TextLog,
    /// 0-based line index.
    pub line: usize,
    /// The cells.
    pub cells: Vec<&'a str>,
    /// Column names (for messages).
    pub names: &'a [String],
}

impl Row<'_> {
    /// An error about column `c` (0-based) of this row.
    pub fn error(&self, c: usize, msg: impl Into<String>) -> RealError {
        RealError::Cell {
            file: self.log.path.clone(),
            line: self.line + 1,
            column: match self.names.get(c) {
                Some(n) if !n.is_empty() => format!("{} ({n})", c + 1),
                _ => format!("{}", c + 1),
            },
            msg: msg.into(),
        }
    }

    /// The raw text of column `c` ("" when the row is short).
    pub fn text(&self, c: usize) -> &str {
        self.cells.get(c).copied().unwrap_or("")
    }

    /// Column `c` as a finite number.
    pub fn f64(&self, c: usize) -> Result<f64, RealError> {
        let s = self.text(c);
        if c >= self.cells.len() {
            return Err(self.error(
                c,
                format!("missing: the row has {} cells", self.cells.len()),
            ));
        }
        if s.is_empty() {
            return Err(self.error(c, "empty cell"));
        }
        let v: f64 = s
            .parse()
            .map_err(|_| self.error(c, format!("'{s}' is not a number")))?;
        if !v.is_finite() {
            return Err(self.error(c, format!("'{s}' is not finite")));
        }
        Ok(v)
    }

    /// Column `c` as a number, or `None` when the cell is blank (an occluded frame).
    pub fn f64_or_blank(&self, c: usize) -> Result<Option<f64>, RealError> {
        if self.text(c).is_empty() {
            return Ok(None);
        }
        self.f64(c).map(Some)
    }

    /// Column `c` as an integer (decimal, or hexadecimal with `hex`).
    pub fn int(&self, c: usize, hex: bool) -> Result<i64, RealError> {
        let s = self.text(c);
        if s.is_empty() {
            return Err(self.error(c, "empty cell"));
        }
        let r = if hex {
            let h = s.trim_start_matches("0x").trim_start_matches("0X");
            i64::from_str_radix(h, 16)
        } else {
            s.parse::<i64>()
        };
        r.map_err(|_| {
            self.error(
                c,
                format!(
                    "'{s}' is not {}",
                    if hex {
                        "a hexadecimal integer"
                    } else {
                        "an integer"
                    }
                ),
            )
        })
    }
}

/// The index of the column called `name` in `header`, or an error naming the file and the
/// header line.
pub fn column(
    log: &TextLog,
    header_line: usize,
    names: &[String],
    name: &str,
) -> Result<usize, RealError> {
    names
        .iter()
        .position(|n| n == name)
        .ok_or_else(|| log.line_error(header_line, format!("missing column '{name}'")))
}

/// Check that a time column increases: `t` is the new stamp, `prev` the last kept one.
pub fn check_increasing(
    row: &Row<'_>,
    c: usize,
    prev: Option<f64>,
    t: f64,
) -> Result<(), RealError> {
    match prev {
        Some(p) if t < p => Err(row.error(
            c,
            format!("time goes backwards ({t} after {p}): the log is not in time order"),
        )),
        _ => Ok(()),
    }
}

/// Format a float so that reading it back gives the same f64 (Rust's shortest round-trip form).
pub fn num(x: f64) -> String {
    format!("{x}")
}
