//! NumPy `.npy` / `.npz` files, on maintained crates: [`npyz`] writes and parses the `.npy`
//! format, [`zip`] frames the archive (its CRC-32 checked with [`crc32fast`]), [`tempfile`]
//! makes the write atomic.
//!
//! Dataset shards must open with plain `numpy.load`, and identical inputs must give
//! byte-identical files so shards can be hashed and diffed. Hence entries are STORED (no
//! compression; the `zip` crate is built without its compression features), every entry's
//! timestamp is 1980-01-01 00:00:00 (zip's epoch) with permissions 0644, and entries keep
//! insertion order. The reader treats its input as untrusted: sizes declared by the archive or
//! an array header are checked against the bytes present before anything is allocated, and
//! every problem is one line naming the file and the entry.

use npyz::WriterBuilder;
use std::collections::{BTreeMap, HashSet};
use std::io::{Cursor, Read, Write};
use std::path::{Path, PathBuf};
use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, DateTime, ZipArchive, ZipWriter};

/// Sizes at or above this need ZIP64, which we neither write nor read.
const ZIP32_LIMIT: u64 = 0xFFFF_FFFF;
/// Entries at or above this need ZIP64.
const ZIP32_MAX_ENTRIES: usize = 0xFFFF;
/// numpy 2 refuses arrays with more dimensions than this.
const MAX_NDIM: usize = 64;

/// Error from writing or reading `.npy` / `.npz` data; displays as one line.
#[derive(Debug, thiserror::Error)]
pub enum NpzError {
    /// Filesystem failure on `path`.
    #[error("{}: {action}: {cause}", path.display())]
    Io {
        /// File or directory involved.
        path: PathBuf,
        /// What was being attempted, e.g. "cannot read".
        action: &'static str,
        /// Underlying OS error.
        /// (Not the error's `source()`: it is in the message already, and a chain would
        /// print it twice.)
        cause: std::io::Error,
    },
    /// Malformed or unsupported archive or array content.
    #[error("{file}: {}{msg}", entry_prefix(entry))]
    Format {
        /// Label of the file being read (usually its path).
        file: String,
        /// Entry (array name) concerned, if the problem is inside one.
        entry: Option<String>,
        /// What is wrong.
        msg: String,
    },
    /// The entry's bytes do not match its stored CRC-32: the file is corrupt.
    #[error("{file}: entry '{entry}': CRC-32 mismatch; the file is corrupt")]
    Crc {
        /// Label of the file being read.
        file: String,
        /// Entry (array name) whose bytes are corrupt.
        entry: String,
    },
    /// Writer input rejected before anything was written.
    #[error("npz writer: {}{msg}", entry_prefix(entry))]
    Invalid {
        /// Entry (array name) concerned, if any.
        entry: Option<String>,
        /// What is wrong.
        msg: String,
    },
}

fn entry_prefix(entry: &Option<String>) -> String {
    entry
        .as_ref()
        .map(|e| format!("entry '{e}': "))
        .unwrap_or_default()
}

/// Element data of one array, tagged by dtype.
#[derive(Debug, Clone, PartialEq)]
pub enum NpyData {
    /// `<f4`
    F32(Vec<f32>),
    /// `<f8`
    F64(Vec<f64>),
    /// `<i4`
    I32(Vec<i32>),
    /// `<i8`
    I64(Vec<i64>),
    /// `|u1`
    U8(Vec<u8>),
    /// `|b1`
    Bool(Vec<bool>),
}

/// One array of a `.npy` file or `.npz` entry (C order).
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    /// Dimensions; empty for a 0-D scalar array.
    pub shape: Vec<usize>,
    /// Elements in C (row-major) order.
    pub data: NpyData,
}

macro_rules! accessor {
    ($($(#[$doc:meta])* $name:ident -> $variant:ident($ty:ty);)*) => {$(
        $(#[$doc])*
        pub fn $name(&self) -> Option<&[$ty]> {
            match &self.data {
                NpyData::$variant(v) => Some(v),
                _ => None,
            }
        }
    )*};
}

impl NpyArray {
    accessor! {
        /// The elements if the dtype is float32.
        as_f32 -> F32(f32);
        /// The elements if the dtype is float64.
        as_f64 -> F64(f64);
        /// The elements if the dtype is int32.
        as_i32 -> I32(i32);
        /// The elements if the dtype is int64.
        as_i64 -> I64(i64);
        /// The elements if the dtype is uint8.
        as_u8 -> U8(u8);
        /// The elements if the dtype is bool.
        as_bool -> Bool(bool);
    }

    /// numpy's name for the dtype: "float32", "float64", "int32", "int64", "uint8" or "bool".
    pub fn dtype_name(&self) -> &'static str {
        match self.data {
            NpyData::F32(_) => "float32",
            NpyData::F64(_) => "float64",
            NpyData::I32(_) => "int32",
            NpyData::I64(_) => "int64",
            NpyData::U8(_) => "uint8",
            NpyData::Bool(_) => "bool",
        }
    }

    /// The elements as f32 (booleans 0/1, integers converted).
    pub fn to_f32(&self) -> Vec<f32> {
        match &self.data {
            NpyData::F32(v) => v.clone(),
            NpyData::F64(v) => v.iter().map(|&x| x as f32).collect(),
            NpyData::I32(v) => v.iter().map(|&x| x as f32).collect(),
            NpyData::I64(v) => v.iter().map(|&x| x as f32).collect(),
            NpyData::U8(v) => v.iter().map(|&x| f32::from(x)).collect(),
            NpyData::Bool(v) => v.iter().map(|&x| f32::from(u8::from(x))).collect(),
        }
    }
}

/// Element count, or None on overflow. A zero dimension makes the array empty whatever the
/// others are, so it wins over overflow.
fn element_count(shape: &[usize]) -> Option<usize> {
    if shape.contains(&0) {
        return Some(0);
    }
    shape.iter().try_fold(1usize, |acc, &d| acc.checked_mul(d))
}

// ---------------------------------------------------------------------------
// Writer.

/// In-memory `.npz` builder; entries keep insertion order so output is reproducible.
#[derive(Debug, Clone, Default)]
pub struct NpzWriter {
    /// (`<name>.npy`, the .npy bytes), in insertion order.
    entries: Vec<(String, Vec<u8>)>,
    /// Entry file names, for O(1) duplicate checks.
    names: HashSet<String>,
    /// Bytes of all entries so far, to refuse ZIP64 up front.
    npy_bytes: u64,
}

fn validate_name(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("name is empty".to_string());
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_'))
    {
        return Err(format!(
            "name contains {c:?}; only ASCII letters, digits and '_' are allowed"
        ));
    }
    if name.len() > 1024 {
        return Err("name is too long".to_string());
    }
    Ok(())
}

impl NpzWriter {
    /// Empty archive.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of arrays added so far.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True when no array has been added.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Add a float32 array (`<f4`), C order.
    pub fn add_f32(&mut self, name: &str, shape: &[usize], data: &[f32]) -> Result<(), NpzError> {
        self.add(name, shape, data)
    }

    /// Add a float64 array (`<f8`), C order.
    pub fn add_f64(&mut self, name: &str, shape: &[usize], data: &[f64]) -> Result<(), NpzError> {
        self.add(name, shape, data)
    }

    /// Add an int32 array (`<i4`), C order.
    pub fn add_i32(&mut self, name: &str, shape: &[usize], data: &[i32]) -> Result<(), NpzError> {
        self.add(name, shape, data)
    }

    /// Add an int64 array (`<i8`), C order.
    pub fn add_i64(&mut self, name: &str, shape: &[usize], data: &[i64]) -> Result<(), NpzError> {
        self.add(name, shape, data)
    }

    /// Add a uint8 array (`|u1`), C order.
    pub fn add_u8(&mut self, name: &str, shape: &[usize], data: &[u8]) -> Result<(), NpzError> {
        self.add(name, shape, data)
    }

    /// Add a bool array (`|b1`, one byte 0/1 per element), C order.
    pub fn add_bool(&mut self, name: &str, shape: &[usize], data: &[bool]) -> Result<(), NpzError> {
        self.add(name, shape, data)
    }

    /// Validate everything first so that a rejected add leaves the writer untouched.
    fn add<T: npyz::AutoSerialize + Copy>(
        &mut self,
        name: &str,
        shape: &[usize],
        data: &[T],
    ) -> Result<(), NpzError> {
        let invalid = |msg: String| NpzError::Invalid {
            entry: Some(name.to_string()),
            msg,
        };
        validate_name(name).map_err(invalid)?;
        let file_name = format!("{name}.npy");
        if self.names.contains(&file_name) {
            return Err(invalid("duplicate name".to_string()));
        }
        if self.entries.len() + 1 >= ZIP32_MAX_ENTRIES {
            return Err(invalid(format!(
                "too many entries (at most {} without ZIP64)",
                ZIP32_MAX_ENTRIES - 1
            )));
        }
        if shape.len() > MAX_NDIM {
            return Err(invalid(format!(
                "{} dimensions; numpy supports at most {MAX_NDIM}",
                shape.len()
            )));
        }
        match element_count(shape) {
            Some(n) if n == data.len() => {}
            Some(n) => {
                return Err(invalid(format!(
                    "shape {shape:?} has {n} elements but data has {}",
                    data.len()
                )))
            }
            None => return Err(invalid(format!("shape {shape:?}: element count overflows"))),
        }
        let mut npy = Vec::new();
        let dims: Vec<u64> = shape.iter().map(|&d| d as u64).collect();
        let written = (|| {
            let mut w = npyz::WriteOptions::new()
                .default_dtype()
                .shape(&dims)
                .writer(&mut npy)
                .begin_nd()?;
            w.extend(data.iter().copied())?;
            w.finish()
        })();
        written.map_err(|e| invalid(format!("cannot encode: {e}")))?;
        // Local + central records with the name twice, plus the data: refuse ZIP64 up front.
        let total = self.npy_bytes + npy.len() as u64 + 2 * file_name.len() as u64 + 128;
        if npy.len() as u64 >= ZIP32_LIMIT || total >= ZIP32_LIMIT {
            return Err(invalid(
                "archive would reach 4 GiB, which needs ZIP64 (unsupported); split into more \
                 shards"
                    .to_string(),
            ));
        }
        self.npy_bytes = total;
        self.names.insert(file_name.clone());
        self.entries.push((file_name, npy));
        Ok(())
    }

    /// The STORED zip archive; identical inputs give identical bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, NpzError> {
        let options = SimpleFileOptions::default()
            .compression_method(CompressionMethod::Stored)
            .last_modified_time(DateTime::default())
            .unix_permissions(0o644)
            .large_file(false);
        let mut zip = ZipWriter::new(Cursor::new(Vec::with_capacity(
            self.npy_bytes as usize + 22,
        )));
        let failed = |e: &dyn std::fmt::Display| NpzError::Invalid {
            entry: None,
            msg: format!("cannot build the archive: {e}"),
        };
        for (file_name, npy) in &self.entries {
            zip.start_file(file_name.as_str(), options)
                .map_err(|e| failed(&e))?;
            zip.write_all(npy).map_err(|e| failed(&e))?;
        }
        Ok(zip.finish().map_err(|e| failed(&e))?.into_inner())
    }

    /// Write to a temporary file beside `path`, fsync, then rename over `path`, so that readers
    /// never see a partial file.
    pub fn write_atomic(&self, path: &Path) -> Result<(), NpzError> {
        write_atomic(path, &self.to_bytes()?)
    }
}

/// Write `bytes` to `path` atomically: a uniquely named temporary file in the same directory
/// (so job-array tasks writing the same file never share one), synced, renamed into place.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), NpzError> {
    let io = |action: &'static str| {
        move |source| NpzError::Io {
            path: path.to_path_buf(),
            action,
            cause: source,
        }
    };
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(".tossnet-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(io("cannot create a temporary file beside it"))?;
    tmp.write_all(bytes).map_err(io("cannot write"))?;
    tmp.as_file().sync_all().map_err(io("cannot fsync"))?;
    tmp.persist(path)
        .map_err(|e| io("cannot rename the temporary file into place")(e.error))?;
    // Persist the rename itself; best effort, as some filesystems refuse a directory fsync.
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// Reader.

/// A dependency's message on one line (pest's parse errors span several, with a caret
/// drawing).
fn one_line(e: &dyn std::fmt::Display) -> String {
    e.to_string()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

/// Parse one `.npy` file held in memory.
pub fn read_npy_bytes(bytes: &[u8], label: &str) -> Result<NpyArray, NpzError> {
    parse_npy(bytes).map_err(|msg| NpzError::Format {
        file: label.to_string(),
        entry: None,
        msg,
    })
}

/// The dimensions in a header's `'shape': (…)`, checked to fit before npyz multiplies them
/// (its product is unchecked: a hostile header would panic or allocate without bound).
fn checked_shape(header_text: &str) -> Result<Vec<usize>, String> {
    let bad = || "npy header has no readable 'shape'".to_string();
    let start = header_text.find("shape").ok_or_else(bad)?;
    let rest = &header_text[start..];
    let open = rest.find('(').ok_or_else(bad)?;
    let close = rest.find(')').ok_or_else(bad)?;
    let inner = rest.get(open + 1..close).ok_or_else(bad)?;
    let dims: Vec<usize> = inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<usize>()
                .map_err(|_| format!("shape dimension '{s}'"))
        })
        .collect::<Result<_, _>>()?;
    if dims.len() > MAX_NDIM {
        return Err(format!("{} dimensions (at most {MAX_NDIM})", dims.len()));
    }
    // npyz multiplies suffixes of the shape (strides) unchecked, zeros included or not.
    let mut nonzero = dims.iter().filter(|&&d| d != 0);
    if nonzero
        .try_fold(1u64, |acc, &d| acc.checked_mul(d as u64))
        .is_none()
    {
        return Err(format!("shape {dims:?} is too large"));
    }
    Ok(dims)
}

fn parse_npy(b: &[u8]) -> Result<NpyArray, String> {
    if b.get(..6) != Some(&b"\x93NUMPY"[..]) {
        return Err("not a .npy file (bad magic)".to_string());
    }
    // The header's length field: u16 in format 1.0, u32 in 2.0 and 3.0.
    let (len, at) = match b.get(6) {
        Some(1) => (
            b.get(8..10)
                .map(|s| usize::from(u16::from_le_bytes([s[0], s[1]]))),
            10,
        ),
        Some(2 | 3) => (
            b.get(8..12)
                .map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]) as usize),
            12,
        ),
        _ => return Err("unsupported .npy format version".to_string()),
    };
    let end = len
        .and_then(|l| l.checked_add(at))
        .filter(|&e| e <= b.len())
        .ok_or_else(|| "truncated .npy header".to_string())?;
    let text = std::str::from_utf8(&b[at..end]).map_err(|_| "npy header is not text")?;
    let shape = checked_shape(text)?;
    let header = npyz::NpyHeader::from_reader(&b[..end])
        .map_err(|e| format!("npy header: {}", one_line(&e)))?;
    if header.order() == npyz::Order::Fortran {
        return Err(
            "fortran_order=True is not supported (save np.ascontiguousarray(arr))".to_string(),
        );
    }
    let descr = match header.dtype() {
        npyz::DType::Plain(t) => t.to_string(),
        other => return Err(format!("unsupported dtype {}", other.descr())),
    };
    let itemsize = match descr.get(1..) {
        Some("f4" | "i4") => 4,
        Some("f8" | "i8") => 8,
        Some("u1" | "b1") => 1,
        _ => 0,
    };
    if itemsize == 0 || descr.starts_with('>') && itemsize > 1 {
        return Err(format!(
            "unsupported dtype '{descr}' (supported: <f4 <f8 <i4 <i8 |u1 |b1)"
        ));
    }
    let data = &b[end..];
    let need = element_count(&shape)
        .and_then(|n| n.checked_mul(itemsize))
        .ok_or_else(|| format!("shape {shape:?} is too large"))?;
    if need != data.len() {
        return Err(format!(
            "shape {shape:?} needs {need} bytes, found {}",
            data.len()
        ));
    }
    // Sizes match the bytes present, so the allocations below are bounded by the input.
    let file = npyz::NpyFile::with_header(header, data);
    let decoded = match descr.get(1..) {
        Some("f4") => file.into_vec().map(NpyData::F32),
        Some("f8") => file.into_vec().map(NpyData::F64),
        Some("i4") => file.into_vec().map(NpyData::I32),
        Some("i8") => file.into_vec().map(NpyData::I64),
        Some("u1") => file.into_vec().map(NpyData::U8),
        _ => file.into_vec().map(NpyData::Bool),
    };
    Ok(NpyArray {
        shape,
        data: decoded.map_err(|e| format!("npy data: {}", one_line(&e)))?,
    })
}

/// Read every array of an in-memory `.npz`; keys are entry names without `.npy`.
pub fn read_npz_bytes(
    bytes: &[u8],
    file_label: &str,
) -> Result<BTreeMap<String, NpyArray>, NpzError> {
    let err = |entry: Option<&str>, msg: String| NpzError::Format {
        file: file_label.to_string(),
        entry: entry.map(str::to_string),
        msg,
    };
    let mut zip = ZipArchive::new(Cursor::new(bytes)).map_err(|e| {
        err(
            None,
            format!("not a readable zip archive: {}", one_line(&e)),
        )
    })?;
    let mut arrays = BTreeMap::new();
    for index in 0..zip.len() {
        // Raw: a compressed entry gets our message, not the zip crate's "unsupported".
        let mut entry = zip
            .by_index_raw(index)
            .map_err(|e| err(None, format!("zip entry {index}: {}", one_line(&e))))?;
        let name = entry.name().to_string();
        let key = name
            .strip_suffix(".npy")
            .ok_or_else(|| err(Some(&name), "entry is not a .npy file".to_string()))?
            .to_string();
        let ferr = |msg: String| err(Some(&key), msg);
        if entry.compression() != CompressionMethod::Stored {
            return Err(ferr(format!(
                "entry is compressed ({}); compressed npz (np.savez_compressed) is not \
                 supported, use np.savez",
                entry.compression()
            )));
        }
        if entry.compressed_size() > bytes.len() as u64 || entry.size() != entry.compressed_size() {
            return Err(ferr(format!(
                "declares {} bytes ({} stored), more than the file holds or inconsistent",
                entry.size(),
                entry.compressed_size()
            )));
        }
        let mut npy = Vec::with_capacity(entry.size() as usize);
        entry
            .read_to_end(&mut npy)
            .map_err(|e| ferr(format!("cannot read: {}", one_line(&e))))?;
        if npy.len() as u64 != entry.size() {
            return Err(ferr(format!(
                "holds {} bytes, the archive declares {}",
                npy.len(),
                entry.size()
            )));
        }
        if crc32fast::hash(&npy) != entry.crc32() {
            return Err(NpzError::Crc {
                file: file_label.to_string(),
                entry: key,
            });
        }
        let array = parse_npy(&npy).map_err(ferr)?;
        if arrays.insert(key.clone(), array).is_some() {
            return Err(err(Some(&key), "duplicate entry".to_string()));
        }
    }
    Ok(arrays)
}

/// Read every array of a `.npz` file; keys are entry names without `.npy`.
pub fn read_npz(path: &Path) -> Result<BTreeMap<String, NpyArray>, NpzError> {
    let bytes = std::fs::read(path).map_err(|source| NpzError::Io {
        path: path.to_path_buf(),
        action: "cannot read",
        cause: source,
    })?;
    read_npz_bytes(&bytes, &path.display().to_string())
}

#[cfg(test)]
mod tests;
