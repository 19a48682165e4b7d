//! Deterministic NumPy `.npy` / `.npz` writer and reader (std only).
//!
//! Dataset shards must open with plain `numpy.load`, and identical inputs must
//! give byte-identical files so shards can be hashed and diffed. Hence entries
//! are STORED (no compression), timestamps are pinned to 1980-01-01 00:00:00,
//! and entries keep insertion order. The reader treats its input as untrusted:
//! every offset and size is bounds-checked and nothing is allocated before the
//! declared sizes have been matched against the bytes actually present.

use std::collections::{BTreeMap, HashSet};
use std::fmt;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

const NPY_MAGIC: &[u8; 6] = b"\x93NUMPY";
/// numpy pads magic + length + header to this so the data can be memory-mapped.
const NPY_ALIGN: usize = 64;
/// numpy leaves room for the leading axis to grow in place; copying it keeps
/// our headers byte-identical to `np.save`.
const GROWTH_AXIS_MAX_DIGITS: usize = 21;
/// numpy 2 refuses arrays with more dimensions than this.
const MAX_NDIM: usize = 64;

const LOCAL_SIG: u32 = 0x0403_4b50;
const CENTRAL_SIG: u32 = 0x0201_4b50;
const EOCD_SIG: u32 = 0x0605_4b50;
const LOCAL_LEN: usize = 30;
const CENTRAL_LEN: usize = 46;
const EOCD_LEN: usize = 22;
/// ZIP spec 2.0 is enough for STORED entries without ZIP64.
const ZIP_VERSION: u16 = 20;
/// "Made by Unix" so `unzip` restores sane permissions (rw-r--r--).
const MADE_BY_UNIX: u16 = (3 << 8) | ZIP_VERSION;
const EXTERNAL_ATTR_0644: u32 = 0o100_644 << 16;
/// DOS date for 1980-01-01 (year offset 0, month 1, day 1); DOS time 0 is midnight.
const DOS_DATE_1980_01_01: u16 = (1 << 5) | 1;
/// Sizes/offsets at or above this need ZIP64, which we neither write nor read.
const ZIP32_LIMIT: u64 = 0xFFFF_FFFF;
/// Entry counts at or above this need ZIP64.
const ZIP32_MAX_ENTRIES: usize = 0xFFFF;
const METHOD_STORED: u16 = 0;
const METHOD_DEFLATE: u16 = 8;

/// Error from writing or reading `.npy` / `.npz` data; displays as one line.
#[derive(Debug)]
pub enum NpzError {
    /// Filesystem failure on `path`.
    Io {
        /// File or directory involved.
        path: PathBuf,
        /// What was being attempted, e.g. "cannot read".
        action: &'static str,
        /// Underlying OS error.
        source: std::io::Error,
    },
    /// Malformed or unsupported archive or array content.
    Format {
        /// Label of the file being read (usually its path).
        file: String,
        /// Entry (array name) concerned, if the problem is inside one.
        entry: Option<String>,
        /// What is wrong.
        msg: String,
    },
    /// Stored CRC-32 does not match the entry's bytes: the file is corrupt.
    Crc {
        /// Label of the file being read.
        file: String,
        /// Entry (array name) whose bytes are corrupt.
        entry: String,
        /// CRC-32 recorded in the central directory.
        stored: u32,
        /// CRC-32 of the bytes actually present.
        computed: u32,
    },
    /// Writer input rejected before anything was written.
    Invalid {
        /// Entry (array name) concerned, if any.
        entry: Option<String>,
        /// What is wrong.
        msg: String,
    },
}

impl fmt::Display for NpzError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NpzError::Io {
                path,
                action,
                source,
            } => write!(f, "{}: {action}: {source}", path.display()),
            NpzError::Format {
                file,
                entry: Some(e),
                msg,
            } => write!(f, "{file}: entry '{e}': {msg}"),
            NpzError::Format {
                file,
                entry: None,
                msg,
            } => write!(f, "{file}: {msg}"),
            NpzError::Crc {
                file,
                entry,
                stored,
                computed,
            } => write!(
                f,
                "{file}: entry '{entry}': CRC-32 mismatch (stored {stored:#010x}, \
                 computed {computed:#010x}); the file is corrupt"
            ),
            NpzError::Invalid {
                entry: Some(e),
                msg,
            } => {
                write!(f, "npz writer: entry '{e}': {msg}")
            }
            NpzError::Invalid { entry: None, msg } => write!(f, "npz writer: {msg}"),
        }
    }
}

impl std::error::Error for NpzError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            NpzError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

// ---------------------------------------------------------------------------
// CRC-32 (IEEE 802.3, reflected, poly 0xEDB88320) — the one ZIP uses.

const CRC_TABLE: [u32; 256] = make_crc_table();

const fn make_crc_table() -> [u32; 256] {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
}

/// Standard IEEE CRC-32 as used by ZIP (`crc32(b"123456789") == 0xCBF43926`).
pub fn crc32(data: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in data {
        c = CRC_TABLE[((c ^ u32::from(b)) & 0xFF) as usize] ^ (c >> 8);
    }
    !c
}

// ---------------------------------------------------------------------------
// Dtypes and shapes.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Dtype {
    F32,
    F64,
    I32,
    I64,
    U8,
    Bool,
}

impl Dtype {
    fn descr(self) -> &'static str {
        match self {
            Dtype::F32 => "<f4",
            Dtype::F64 => "<f8",
            Dtype::I32 => "<i4",
            Dtype::I64 => "<i8",
            Dtype::U8 => "|u1",
            Dtype::Bool => "|b1",
        }
    }

    fn itemsize(self) -> usize {
        match self {
            Dtype::F32 | Dtype::I32 => 4,
            Dtype::F64 | Dtype::I64 => 8,
            Dtype::U8 | Dtype::Bool => 1,
        }
    }

    fn from_descr(descr: &str) -> Result<Dtype, String> {
        let unsupported =
            || format!("unsupported dtype '{descr}' (supported: <f4 <f8 <i4 <i8 |u1 |b1)");
        let (order, kind) = match descr.char_indices().nth(1) {
            Some((i, _)) => descr.split_at(i),
            None => return Err(unsupported()),
        };
        match order {
            "<" | "|" => {}
            ">" => {
                return Err(format!(
                    "big-endian dtype '{descr}' is not supported (re-save with \
                     arr.astype(arr.dtype.newbyteorder('<')))"
                ))
            }
            _ => return Err(unsupported()),
        }
        match kind {
            "f4" => Ok(Dtype::F32),
            "f8" => Ok(Dtype::F64),
            "i4" => Ok(Dtype::I32),
            "i8" => Ok(Dtype::I64),
            "u1" => Ok(Dtype::U8),
            "b1" => Ok(Dtype::Bool),
            _ => Err(unsupported()),
        }
    }
}

/// Python tuple repr, as numpy writes it and users read it: `()`, `(5,)`, `(3, 4)`.
fn shape_repr(shape: &[usize]) -> String {
    match shape {
        [] => "()".to_string(),
        [n] => format!("({n},)"),
        _ => {
            let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
            format!("({})", dims.join(", "))
        }
    }
}

/// Element count, or None on overflow. A zero dimension makes the array empty
/// regardless of the others, so it wins over overflow.
fn element_count(shape: &[usize]) -> Option<usize> {
    if shape.contains(&0) {
        return Some(0);
    }
    shape.iter().try_fold(1usize, |acc, &d| acc.checked_mul(d))
}

// ---------------------------------------------------------------------------
// Writer.

#[derive(Debug, Clone)]
struct Entry {
    /// `<name>.npy`
    file_name: String,
    npy: Vec<u8>,
    crc: u32,
}

/// In-memory `.npz` builder; entries keep insertion order so output is reproducible.
#[derive(Debug, Clone, Default)]
pub struct NpzWriter {
    entries: Vec<Entry>,
    /// Entry file names, so duplicate checks stay O(1) for many entries.
    names: HashSet<String>,
    /// Bytes of all local + central records so far, to refuse ZIP64 up front
    /// and keep `to_bytes` infallible.
    records_len: u64,
}

/// Build a v1.0 `.npy` header (magic through the trailing `\n`) exactly as numpy does.
fn npy_header(dtype: Dtype, shape: &[usize]) -> Option<Vec<u8>> {
    let mut dict = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {}, }}",
        dtype.descr(),
        shape_repr(shape)
    );
    if let Some(first) = shape.first() {
        let digits = first.to_string().len();
        let spare = GROWTH_AXIS_MAX_DIGITS.saturating_sub(digits);
        dict.push_str(&" ".repeat(spare));
    }
    // +1 for the newline; numpy always pads with 1..=64 spaces.
    let hlen = dict.len() + 1;
    let pad = NPY_ALIGN - (NPY_MAGIC.len() + 2 + 2 + hlen) % NPY_ALIGN;
    let total_hlen = u16::try_from(hlen + pad).ok()?;
    let mut out = Vec::with_capacity(10 + hlen + pad);
    out.extend_from_slice(NPY_MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&total_hlen.to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.extend_from_slice(&vec![b' '; pad]);
    out.push(b'\n');
    Some(out)
}

fn validate_name(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("name is empty".to_string());
    }
    if name.contains('/') {
        return Err("name contains '/' (nested paths are not allowed)".to_string());
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_'))
    {
        return Err(format!(
            "name contains {c:?}; only ASCII letters, digits and '_' are allowed"
        ));
    }
    if name.len() + 4 > usize::from(u16::MAX) {
        return Err("name is too long for a zip entry".to_string());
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
        self.add_with(name, shape, Dtype::F32, data.len(), |out| {
            data.iter()
                .for_each(|v| out.extend_from_slice(&v.to_le_bytes()))
        })
    }

    /// Add a float64 array (`<f8`), C order.
    pub fn add_f64(&mut self, name: &str, shape: &[usize], data: &[f64]) -> Result<(), NpzError> {
        self.add_with(name, shape, Dtype::F64, data.len(), |out| {
            data.iter()
                .for_each(|v| out.extend_from_slice(&v.to_le_bytes()))
        })
    }

    /// Add an int32 array (`<i4`), C order.
    pub fn add_i32(&mut self, name: &str, shape: &[usize], data: &[i32]) -> Result<(), NpzError> {
        self.add_with(name, shape, Dtype::I32, data.len(), |out| {
            data.iter()
                .for_each(|v| out.extend_from_slice(&v.to_le_bytes()))
        })
    }

    /// Add an int64 array (`<i8`), C order.
    pub fn add_i64(&mut self, name: &str, shape: &[usize], data: &[i64]) -> Result<(), NpzError> {
        self.add_with(name, shape, Dtype::I64, data.len(), |out| {
            data.iter()
                .for_each(|v| out.extend_from_slice(&v.to_le_bytes()))
        })
    }

    /// Add a uint8 array (`|u1`), C order.
    pub fn add_u8(&mut self, name: &str, shape: &[usize], data: &[u8]) -> Result<(), NpzError> {
        self.add_with(name, shape, Dtype::U8, data.len(), |out| {
            out.extend_from_slice(data)
        })
    }

    /// Add a bool array (`|b1`, one byte 0/1 per element), C order.
    pub fn add_bool(&mut self, name: &str, shape: &[usize], data: &[bool]) -> Result<(), NpzError> {
        self.add_with(name, shape, Dtype::Bool, data.len(), |out| {
            out.extend(data.iter().map(|&b| u8::from(b)))
        })
    }

    /// Validate everything first so a rejected add leaves the writer untouched.
    fn add_with(
        &mut self,
        name: &str,
        shape: &[usize],
        dtype: Dtype,
        len: usize,
        encode: impl FnOnce(&mut Vec<u8>),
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
            Some(n) if n == len => {}
            Some(n) => {
                return Err(invalid(format!(
                    "shape {} has {n} elements but data has {len}",
                    shape_repr(shape)
                )))
            }
            None => {
                return Err(invalid(format!(
                    "shape {} element count overflows",
                    shape_repr(shape)
                )))
            }
        }
        let header = npy_header(dtype, shape)
            .ok_or_else(|| invalid("npy header too long for format 1.0".to_string()))?;
        // `len` elements already exist in memory, so this cannot overflow in practice.
        let npy_len = (len as u64) * (dtype.itemsize() as u64) + header.len() as u64;
        let name_len = file_name.len() as u64;
        let added = LOCAL_LEN as u64 + CENTRAL_LEN as u64 + 2 * name_len + npy_len;
        let archive_len = self.records_len + added + EOCD_LEN as u64;
        if npy_len >= ZIP32_LIMIT || archive_len >= ZIP32_LIMIT {
            return Err(invalid(
                "archive would reach 4 GiB, which needs ZIP64 (unsupported); \
                 split into more shards"
                    .to_string(),
            ));
        }
        let mut npy = Vec::with_capacity(npy_len as usize);
        npy.extend_from_slice(&header);
        encode(&mut npy);
        debug_assert_eq!(npy.len() as u64, npy_len);
        let crc = crc32(&npy);
        self.names.insert(file_name.clone());
        self.entries.push(Entry {
            file_name,
            npy,
            crc,
        });
        self.records_len += added;
        Ok(())
    }

    /// Serialize to a STORED zip archive; identical inputs give identical bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        // Every size and offset below was checked against ZIP32_LIMIT in
        // `add_with`, so the `as u16`/`as u32` casts cannot truncate.
        let mut out = Vec::with_capacity(self.records_len as usize + EOCD_LEN);
        let mut offsets = Vec::with_capacity(self.entries.len());
        for e in &self.entries {
            offsets.push(out.len() as u32);
            put_u32(&mut out, LOCAL_SIG);
            put_u16(&mut out, ZIP_VERSION); // version needed
            put_u16(&mut out, 0); // flags: no data descriptor, ASCII name
            put_u16(&mut out, METHOD_STORED);
            put_u16(&mut out, 0); // DOS time 00:00:00
            put_u16(&mut out, DOS_DATE_1980_01_01);
            put_u32(&mut out, e.crc);
            put_u32(&mut out, e.npy.len() as u32); // compressed size
            put_u32(&mut out, e.npy.len() as u32); // uncompressed size
            put_u16(&mut out, e.file_name.len() as u16);
            put_u16(&mut out, 0); // extra length
            out.extend_from_slice(e.file_name.as_bytes());
            out.extend_from_slice(&e.npy);
        }
        let cd_start = out.len();
        for (e, &offset) in self.entries.iter().zip(&offsets) {
            put_u32(&mut out, CENTRAL_SIG);
            put_u16(&mut out, MADE_BY_UNIX);
            put_u16(&mut out, ZIP_VERSION);
            put_u16(&mut out, 0); // flags
            put_u16(&mut out, METHOD_STORED);
            put_u16(&mut out, 0); // DOS time
            put_u16(&mut out, DOS_DATE_1980_01_01);
            put_u32(&mut out, e.crc);
            put_u32(&mut out, e.npy.len() as u32);
            put_u32(&mut out, e.npy.len() as u32);
            put_u16(&mut out, e.file_name.len() as u16);
            put_u16(&mut out, 0); // extra length
            put_u16(&mut out, 0); // comment length
            put_u16(&mut out, 0); // disk number start
            put_u16(&mut out, 0); // internal attributes
            put_u32(&mut out, EXTERNAL_ATTR_0644);
            put_u32(&mut out, offset);
            out.extend_from_slice(e.file_name.as_bytes());
        }
        let cd_len = out.len() - cd_start;
        let n = self.entries.len() as u16;
        put_u32(&mut out, EOCD_SIG);
        put_u16(&mut out, 0); // this disk
        put_u16(&mut out, 0); // disk with central directory
        put_u16(&mut out, n); // entries on this disk
        put_u16(&mut out, n); // entries total
        put_u32(&mut out, cd_len as u32);
        put_u32(&mut out, cd_start as u32);
        put_u16(&mut out, 0); // comment length
        out
    }

    /// Write to `<path>.tmp`, fsync, then rename over `path`, so readers never see a partial file.
    pub fn write_atomic(&self, path: &Path) -> Result<(), NpzError> {
        let file_name = path.file_name().ok_or_else(|| NpzError::Invalid {
            entry: None,
            msg: format!("output path {} has no file name", path.display()),
        })?;
        let mut tmp_name = file_name.to_os_string();
        tmp_name.push(".tmp");
        let tmp = path.with_file_name(tmp_name);
        let bytes = self.to_bytes();
        let io = |p: &Path, action: &'static str| {
            let p = p.to_path_buf();
            move |source| NpzError::Io {
                path: p,
                action,
                source,
            }
        };
        let result = (|| {
            let mut f = fs::File::create(&tmp).map_err(io(&tmp, "cannot create"))?;
            f.write_all(&bytes).map_err(io(&tmp, "cannot write"))?;
            f.sync_all().map_err(io(&tmp, "cannot fsync"))?;
            drop(f);
            fs::rename(&tmp, path).map_err(io(path, "cannot rename temporary file into place"))
        })();
        if result.is_err() {
            // Best effort: leave no stray temporary behind.
            let _ = fs::remove_file(&tmp);
        }
        result?;
        sync_parent_dir(path);
        Ok(())
    }
}

/// Persist the rename itself. Best effort: some filesystems refuse directory
/// fsync, and the file contents were already synced.
fn sync_parent_dir(path: &Path) {
    #[cfg(unix)]
    {
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        if let Ok(d) = fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    #[cfg(not(unix))]
    let _ = path;
}

fn put_u16(out: &mut Vec<u8>, v: u16) {
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_u32(out: &mut Vec<u8>, v: u32) {
    out.extend_from_slice(&v.to_le_bytes());
}

// ---------------------------------------------------------------------------
// Reader.

/// Decoded element data of one array, tagged by dtype.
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

/// One array read from a `.npy` file or `.npz` entry (C order).
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    /// Dimensions; empty for a 0-D scalar array.
    pub shape: Vec<usize>,
    /// Elements in C (row-major) order.
    pub data: NpyData,
}

impl NpyArray {
    /// The elements if the dtype is float32.
    pub fn as_f32(&self) -> Option<&[f32]> {
        match &self.data {
            NpyData::F32(v) => Some(v),
            _ => None,
        }
    }

    /// The elements if the dtype is float64.
    pub fn as_f64(&self) -> Option<&[f64]> {
        match &self.data {
            NpyData::F64(v) => Some(v),
            _ => None,
        }
    }

    /// The elements if the dtype is int32.
    pub fn as_i32(&self) -> Option<&[i32]> {
        match &self.data {
            NpyData::I32(v) => Some(v),
            _ => None,
        }
    }

    /// The elements if the dtype is int64.
    pub fn as_i64(&self) -> Option<&[i64]> {
        match &self.data {
            NpyData::I64(v) => Some(v),
            _ => None,
        }
    }

    /// The elements if the dtype is uint8.
    pub fn as_u8(&self) -> Option<&[u8]> {
        match &self.data {
            NpyData::U8(v) => Some(v),
            _ => None,
        }
    }

    /// The elements if the dtype is bool.
    pub fn as_bool(&self) -> Option<&[bool]> {
        match &self.data {
            NpyData::Bool(v) => Some(v),
            _ => None,
        }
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
}

fn rd_u16(b: &[u8], at: usize) -> Option<u16> {
    let s = b.get(at..at.checked_add(2)?)?;
    Some(u16::from_le_bytes([s[0], s[1]]))
}

fn rd_u32(b: &[u8], at: usize) -> Option<u32> {
    let s = b.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
}

/// Parse one `.npy` file (format 1.0, 2.0 or 3.0) held in memory.
pub fn read_npy_bytes(bytes: &[u8], label: &str) -> Result<NpyArray, NpzError> {
    parse_npy(bytes).map_err(|msg| NpzError::Format {
        file: label.to_string(),
        entry: None,
        msg,
    })
}

fn parse_npy(b: &[u8]) -> Result<NpyArray, String> {
    if b.get(..6) != Some(&NPY_MAGIC[..]) {
        return Err("not a .npy file (bad magic)".to_string());
    }
    let (major, minor) = match b.get(6..8) {
        Some(v) => (v[0], v[1]),
        None => return Err("truncated .npy header".to_string()),
    };
    // 2.0 only widens the length field; 3.0 additionally allows UTF-8 headers.
    let (hlen, hstart): (Option<usize>, usize) = match major {
        1 => (rd_u16(b, 8).map(usize::from), 10),
        2 | 3 => (rd_u32(b, 8).and_then(|v| usize::try_from(v).ok()), 12),
        _ => return Err(format!("unsupported .npy format version {major}.{minor}")),
    };
    let hlen = hlen.ok_or_else(|| "truncated .npy header".to_string())?;
    let hend = hstart
        .checked_add(hlen)
        .filter(|&e| e <= b.len())
        .ok_or_else(|| {
            format!(
                "header length {hlen} exceeds the {} bytes available",
                b.len().saturating_sub(hstart)
            )
        })?;
    let header = std::str::from_utf8(&b[hstart..hend])
        .map_err(|_| "npy header is not valid text".to_string())?;
    let h = parse_header(header)?;
    let dtype = Dtype::from_descr(&h.descr)?;
    if h.fortran_order {
        return Err(
            "fortran_order=True is not supported (save np.ascontiguousarray(arr))".to_string(),
        );
    }
    let data = &b[hend..];
    let need = element_count(&h.shape)
        .and_then(|n| n.checked_mul(dtype.itemsize()))
        .ok_or_else(|| format!("shape {} is too large", shape_repr(&h.shape)))?;
    if need != data.len() {
        return Err(format!(
            "shape {} needs {need} bytes, found {}",
            shape_repr(&h.shape),
            data.len()
        ));
    }
    // Sizes match the bytes present, so these allocations are bounded by the input.
    let data = match dtype {
        Dtype::F32 => NpyData::F32(decode(data, f32::from_le_bytes)),
        Dtype::F64 => NpyData::F64(decode(data, f64::from_le_bytes)),
        Dtype::I32 => NpyData::I32(decode(data, i32::from_le_bytes)),
        Dtype::I64 => NpyData::I64(decode(data, i64::from_le_bytes)),
        Dtype::U8 => NpyData::U8(data.to_vec()),
        // numpy treats any nonzero byte as True.
        Dtype::Bool => NpyData::Bool(data.iter().map(|&v| v != 0).collect()),
    };
    Ok(NpyArray {
        shape: h.shape,
        data,
    })
}

fn decode<T, const N: usize>(data: &[u8], from: fn([u8; N]) -> T) -> Vec<T> {
    data.chunks_exact(N)
        .map(|c| {
            let mut a = [0u8; N];
            a.copy_from_slice(c);
            from(a)
        })
        .collect()
}

struct Header {
    descr: String,
    fortran_order: bool,
    shape: Vec<usize>,
}

enum Value {
    Str(String),
    Bool(bool),
    Tuple(Vec<usize>),
}

/// Minimal parser for the Python dict literal numpy writes; numpy itself uses
/// `ast.literal_eval`, so we accept the same spellings it could produce
/// (either quote style, any key order, optional trailing commas, `3L` ints).
fn parse_header(s: &str) -> Result<Header, String> {
    let mut p = Parser {
        s: s.as_bytes(),
        i: 0,
    };
    let mut descr = None;
    let mut fortran = None;
    let mut shape = None;
    p.ws();
    p.expect(b'{')?;
    loop {
        p.ws();
        if p.eat(b'}') {
            break;
        }
        let key = p.string()?;
        // Checked before the value so an odd value can't mask the real problem.
        if !matches!(key.as_str(), "descr" | "fortran_order" | "shape") {
            return Err(format!("unexpected header key '{key}'"));
        }
        p.ws();
        p.expect(b':')?;
        p.ws();
        let value = p.value()?;
        let slot_taken = match (key.as_str(), value) {
            ("descr", Value::Str(v)) => descr.replace(v).is_some(),
            ("descr", _) => {
                return Err(
                    "header 'descr' is not a simple dtype string (structured dtypes are \
                     not supported)"
                        .to_string(),
                )
            }
            ("fortran_order", Value::Bool(v)) => fortran.replace(v).is_some(),
            ("fortran_order", _) => return Err("header 'fortran_order' is not a bool".into()),
            ("shape", Value::Tuple(v)) => shape.replace(v).is_some(),
            ("shape", _) => return Err("header 'shape' is not a tuple of ints".into()),
            (other, _) => return Err(format!("unexpected header key '{other}'")),
        };
        if slot_taken {
            return Err(format!("duplicate header key '{key}'"));
        }
        p.ws();
        if p.eat(b',') {
            continue;
        }
        p.ws();
        p.expect(b'}')?;
        break;
    }
    p.ws();
    if p.i != p.s.len() {
        return Err(format!("unexpected text after header dict at byte {}", p.i));
    }
    let missing = |k: &str| format!("header is missing '{k}'");
    let shape = shape.ok_or_else(|| missing("shape"))?;
    if shape.len() > MAX_NDIM {
        return Err(format!(
            "shape has {} dimensions; at most {MAX_NDIM} are supported",
            shape.len()
        ));
    }
    Ok(Header {
        descr: descr.ok_or_else(|| missing("descr"))?,
        fortran_order: fortran.ok_or_else(|| missing("fortran_order"))?,
        shape,
    })
}

struct Parser<'a> {
    s: &'a [u8],
    i: usize,
}

impl Parser<'_> {
    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }

    fn ws(&mut self) {
        while matches!(self.peek(), Some(b' ' | b'\t' | b'\n' | b'\r')) {
            self.i += 1;
        }
    }

    fn eat(&mut self, c: u8) -> bool {
        if self.peek() == Some(c) {
            self.i += 1;
            true
        } else {
            false
        }
    }

    fn expect(&mut self, c: u8) -> Result<(), String> {
        if self.eat(c) {
            Ok(())
        } else {
            Err(self.err(&format!("expected '{}'", c as char)))
        }
    }

    fn err(&self, what: &str) -> String {
        format!("cannot parse npy header: {what} at byte {}", self.i)
    }

    fn string(&mut self) -> Result<String, String> {
        let quote = match self.peek() {
            Some(q @ (b'\'' | b'"')) => q,
            _ => return Err(self.err("expected a quoted string")),
        };
        self.i += 1;
        let start = self.i;
        while let Some(c) = self.peek() {
            if c == quote {
                let text = String::from_utf8_lossy(&self.s[start..self.i]).into_owned();
                self.i += 1;
                return Ok(text);
            }
            if c == b'\\' {
                return Err(self.err("escape sequences are not supported"));
            }
            self.i += 1;
        }
        Err(self.err("unterminated string"))
    }

    fn value(&mut self) -> Result<Value, String> {
        match self.peek() {
            Some(b'\'' | b'"') => self.string().map(Value::Str),
            Some(b'(') => self.tuple().map(Value::Tuple),
            Some(b'[') => Err(self.err("structured dtypes (list descr) are not supported")),
            _ => {
                let rest = &self.s[self.i..];
                if rest.starts_with(b"True") {
                    self.i += 4;
                    Ok(Value::Bool(true))
                } else if rest.starts_with(b"False") {
                    self.i += 5;
                    Ok(Value::Bool(false))
                } else {
                    Err(self.err("unsupported value"))
                }
            }
        }
    }

    fn tuple(&mut self) -> Result<Vec<usize>, String> {
        self.expect(b'(')?;
        let mut dims = Vec::new();
        let mut trailing_comma = false;
        loop {
            self.ws();
            if self.eat(b')') {
                break;
            }
            dims.push(self.uint()?);
            self.ws();
            trailing_comma = self.eat(b',');
            if !trailing_comma {
                self.ws();
                self.expect(b')')?;
                break;
            }
        }
        // In Python `(5)` is the int 5, not a tuple; numpy rejects it too.
        if dims.len() == 1 && !trailing_comma {
            return Err(self.err("shape '(n)' is not a tuple (expected '(n,)')"));
        }
        Ok(dims)
    }

    fn uint(&mut self) -> Result<usize, String> {
        if self.peek() == Some(b'-') {
            return Err(self.err("negative dimension"));
        }
        let start = self.i;
        let mut v: usize = 0;
        while let Some(c @ b'0'..=b'9') = self.peek() {
            v = v
                .checked_mul(10)
                .and_then(|v| v.checked_add(usize::from(c - b'0')))
                .ok_or_else(|| self.err("dimension overflows"))?;
            self.i += 1;
        }
        if self.i == start {
            return Err(self.err("expected a dimension"));
        }
        // Python 2 era numpy wrote longs as `3L`.
        self.eat(b'L');
        Ok(v)
    }
}

fn find_eocd(b: &[u8]) -> Option<usize> {
    let last = b.len().checked_sub(EOCD_LEN)?;
    // The record may be followed by a comment of up to 65535 bytes; the
    // comment length must account exactly for the bytes after the record.
    let first = last.saturating_sub(usize::from(u16::MAX));
    (first..=last).rev().find(|&i| {
        rd_u32(b, i) == Some(EOCD_SIG)
            && rd_u16(b, i + 20).map(|c| i + EOCD_LEN + usize::from(c)) == Some(b.len())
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
    let eocd = find_eocd(bytes).ok_or_else(|| {
        err(
            None,
            "not a zip archive (no end-of-central-directory record)".to_string(),
        )
    })?;
    // find_eocd guarantees EOCD_LEN bytes at `eocd`.
    let eocd_u16 = |off: usize| rd_u16(bytes, eocd + off).unwrap_or(0);
    let eocd_u32 = |off: usize| rd_u32(bytes, eocd + off).unwrap_or(0);
    let (disk, cd_disk, n_disk, n_total) = (eocd_u16(4), eocd_u16(6), eocd_u16(8), eocd_u16(10));
    let (cd_size, cd_off) = (eocd_u32(12), eocd_u32(16));
    if n_total == u16::MAX || u64::from(cd_size) == ZIP32_LIMIT || u64::from(cd_off) == ZIP32_LIMIT
    {
        return Err(err(
            None,
            "ZIP64 archive (over 4 GiB or 65535 entries) is not supported".to_string(),
        ));
    }
    if disk != 0 || cd_disk != 0 || n_disk != n_total {
        return Err(err(
            None,
            "multi-disk zip archives are not supported".to_string(),
        ));
    }
    let cd_start = cd_off as usize;
    let cd = cd_start
        .checked_add(cd_size as usize)
        .filter(|&end| end <= eocd)
        .map(|end| &bytes[cd_start..end])
        .ok_or_else(|| {
            err(
                None,
                format!(
                    "central directory (offset {cd_off}, size {cd_size}) lies outside the archive"
                ),
            )
        })?;

    let mut arrays = BTreeMap::new();
    let mut pos = 0usize;
    for index in 0..n_total {
        let truncated = || {
            err(
                None,
                format!("central directory entry {index} is truncated"),
            )
        };
        if rd_u32(cd, pos) != Some(CENTRAL_SIG) {
            return Err(err(
                None,
                format!("central directory entry {index} has a bad signature"),
            ));
        }
        let h16 = |off: usize| rd_u16(cd, pos + off).ok_or_else(truncated);
        let h32 = |off: usize| rd_u32(cd, pos + off).ok_or_else(truncated);
        let flags = h16(8)?;
        let method = h16(10)?;
        let crc = h32(16)?;
        let comp_size = h32(20)?;
        let uncomp_size = h32(24)?;
        let nlen = usize::from(h16(28)?);
        let xlen = usize::from(h16(30)?);
        let clen = usize::from(h16(32)?);
        let local_off = h32(42)?;
        let name_start = pos + CENTRAL_LEN;
        let name_bytes = cd
            .get(name_start..name_start + nlen)
            .ok_or_else(truncated)?;
        pos = name_start + nlen + xlen + clen;
        if pos > cd.len() {
            return Err(truncated());
        }
        let name = std::str::from_utf8(name_bytes).map_err(|_| {
            err(
                None,
                format!("central directory entry {index} has a non-UTF-8 name"),
            )
        })?;
        let key = name.strip_suffix(".npy");
        let label = key.unwrap_or(name);
        let ferr = |msg: String| err(Some(label), msg);
        if flags & 1 != 0 {
            return Err(ferr("encrypted entries are not supported".to_string()));
        }
        match method {
            METHOD_STORED => {}
            METHOD_DEFLATE => {
                return Err(ferr(
                    "entry is DEFLATE-compressed; compressed npz (np.savez_compressed) \
                     is not supported, use np.savez"
                        .to_string(),
                ))
            }
            m => return Err(ferr(format!("unsupported compression method {m}"))),
        }
        if [comp_size, uncomp_size, local_off]
            .iter()
            .any(|&v| u64::from(v) == ZIP32_LIMIT)
        {
            return Err(ferr("ZIP64 entries are not supported".to_string()));
        }
        if comp_size != uncomp_size {
            return Err(ferr(format!(
                "stored entry has compressed size {comp_size} but uncompressed size {uncomp_size}"
            )));
        }
        let key = key.ok_or_else(|| ferr("entry is not a .npy file".to_string()))?;

        // Local header: only its name/extra lengths matter (numpy's writer puts
        // a ZIP64 extra field and possibly zeroed sizes there); sizes and CRC
        // come from the central directory.
        let lo = local_off as usize;
        let bad_local = || {
            ferr(format!(
                "local header at offset {lo} is missing or truncated"
            ))
        };
        if rd_u32(bytes, lo) != Some(LOCAL_SIG) {
            return Err(bad_local());
        }
        let lnlen = usize::from(rd_u16(bytes, lo.saturating_add(26)).ok_or_else(bad_local)?);
        let lxlen = usize::from(rd_u16(bytes, lo.saturating_add(28)).ok_or_else(bad_local)?);
        let lname_start = lo.saturating_add(LOCAL_LEN);
        if bytes.get(lname_start..lname_start.saturating_add(lnlen)) != Some(name_bytes) {
            return Err(ferr(
                "local header name does not match the central directory".to_string(),
            ));
        }
        let data_start = lname_start.saturating_add(lnlen + lxlen);
        let data = data_start
            .checked_add(comp_size as usize)
            .filter(|&end| end <= cd_start)
            .map(|end| &bytes[data_start..end])
            .ok_or_else(|| {
                ferr(format!(
                    "entry data ({comp_size} bytes at offset {data_start}) runs past the \
                     start of the central directory"
                ))
            })?;
        let computed = crc32(data);
        if computed != crc {
            return Err(NpzError::Crc {
                file: file_label.to_string(),
                entry: key.to_string(),
                stored: crc,
                computed,
            });
        }
        let array = parse_npy(data).map_err(ferr)?;
        if arrays.insert(key.to_string(), array).is_some() {
            return Err(ferr("duplicate entry".to_string()));
        }
    }
    Ok(arrays)
}

/// Read every array of a `.npz` file; keys are entry names without `.npy`.
pub fn read_npz(path: &Path) -> Result<BTreeMap<String, NpyArray>, NpzError> {
    let bytes = fs::read(path).map_err(|source| NpzError::Io {
        path: path.to_path_buf(),
        action: "cannot read",
        source,
    })?;
    read_npz_bytes(&bytes, &path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_writer() -> NpzWriter {
        let mut w = NpzWriter::new();
        let f32s: Vec<f32> = (0..24).map(|i| i as f32 * 0.5 - 3.0).collect();
        w.add_f32("pos", &[2, 3, 4], &f32s).unwrap();
        w.add_f64("t", &[5], &[0.0, 0.25, -1.5, 1e300, f64::MIN_POSITIVE])
            .unwrap();
        w.add_i32("scalar_i32", &[], &[-7]).unwrap();
        w.add_i64("ids", &[3], &[i64::MIN, 0, i64::MAX]).unwrap();
        w.add_u8("img", &[2, 2], &[0, 1, 254, 255]).unwrap();
        w.add_bool("mask", &[4], &[true, false, false, true])
            .unwrap();
        w
    }

    /// Archive with one raw entry whose CRC is correct, to reach npy-level checks.
    fn raw_archive(name: &str, npy: Vec<u8>) -> Vec<u8> {
        let added = (LOCAL_LEN + CENTRAL_LEN + 2 * name.len() + npy.len()) as u64;
        let w = NpzWriter {
            entries: vec![Entry {
                file_name: name.to_string(),
                crc: crc32(&npy),
                npy,
            }],
            names: HashSet::from([name.to_string()]),
            records_len: added,
        };
        w.to_bytes()
    }

    fn npy_with_header(dict: &str, data: &[u8]) -> Vec<u8> {
        let mut h = dict.to_string();
        // Pad so magic + version + length + header is a multiple of 64.
        h.push_str(&" ".repeat(63 - (10 + h.len()) % 64));
        h.push('\n');
        let mut out = NPY_MAGIC.to_vec();
        out.extend_from_slice(&[1, 0]);
        out.extend_from_slice(&(h.len() as u16).to_le_bytes());
        out.extend_from_slice(h.as_bytes());
        out.extend_from_slice(data);
        out
    }

    #[test]
    fn crc32_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn roundtrip_all_dtypes() {
        let mut w = sample_writer();
        let specials = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -0.0, 1e-45];
        w.add_f32("specials", &[5], &specials).unwrap();
        w.add_f64("empty", &[0, 3], &[]).unwrap();
        w.add_bool("b0", &[], &[true]).unwrap();
        w.add_u8("u3d", &[1, 2, 3], &[1, 2, 3, 4, 5, 6]).unwrap();
        let m = read_npz_bytes(&w.to_bytes(), "rt.npz").unwrap();
        assert_eq!(m.len(), 10);

        let pos = &m["pos"];
        assert_eq!(pos.shape, vec![2, 3, 4]);
        assert_eq!(pos.dtype_name(), "float32");
        let want: Vec<f32> = (0..24).map(|i| i as f32 * 0.5 - 3.0).collect();
        assert_eq!(pos.as_f32().unwrap(), &want[..]);
        assert!(pos.as_f64().is_none());

        assert_eq!(m["t"].shape, vec![5]);
        assert_eq!(
            m["t"].as_f64().unwrap(),
            &[0.0, 0.25, -1.5, 1e300, f64::MIN_POSITIVE]
        );
        assert_eq!(m["scalar_i32"].shape, Vec::<usize>::new());
        assert_eq!(m["scalar_i32"].as_i32().unwrap(), &[-7]);
        assert_eq!(m["scalar_i32"].dtype_name(), "int32");
        assert_eq!(m["ids"].as_i64().unwrap(), &[i64::MIN, 0, i64::MAX]);
        assert_eq!(m["ids"].dtype_name(), "int64");
        assert_eq!(m["img"].as_u8().unwrap(), &[0, 1, 254, 255]);
        assert_eq!(m["img"].dtype_name(), "uint8");
        assert_eq!(m["mask"].as_bool().unwrap(), &[true, false, false, true]);
        assert_eq!(m["mask"].dtype_name(), "bool");
        assert_eq!(m["b0"].shape, Vec::<usize>::new());
        assert_eq!(m["b0"].as_bool().unwrap(), &[true]);
        assert_eq!(m["u3d"].shape, vec![1, 2, 3]);
        assert_eq!(m["empty"].shape, vec![0, 3]);
        assert_eq!(m["empty"].as_f64().unwrap().len(), 0);
        let got: Vec<u32> = m["specials"]
            .as_f32()
            .unwrap()
            .iter()
            .map(|v| v.to_bits())
            .collect();
        let want: Vec<u32> = specials.iter().map(|v| v.to_bits()).collect();
        assert_eq!(got, want);
    }

    #[test]
    fn to_bytes_is_deterministic() {
        let a = sample_writer().to_bytes();
        let b = sample_writer().to_bytes();
        assert_eq!(a, b);
        assert_eq!(a, sample_writer().to_bytes());
        // Local header of the first entry: DOS time 0, date 1980-01-01.
        assert_eq!(&a[10..14], &[0, 0, 0x21, 0]);
        assert_eq!(&a[30..37], b"pos.npy");
        // Empty archive is just the end-of-central-directory record.
        let empty = NpzWriter::new().to_bytes();
        assert_eq!(empty.len(), EOCD_LEN);
        assert!(read_npz_bytes(&empty, "e.npz").unwrap().is_empty());
    }

    #[test]
    fn npy_header_matches_numpy_layout() {
        let h = npy_header(Dtype::F32, &[3, 4]).unwrap();
        let text = std::str::from_utf8(&h[10..]).unwrap();
        let dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (3, 4), }";
        assert!(text.starts_with(dict));
        assert!(text.ends_with('\n'));
        assert_eq!(h.len(), 128); // 118 chars incl. 20 growth spaces, padded to 128
        assert_eq!(usize::from(u16::from_le_bytes([h[8], h[9]])), h.len() - 10);
        let shapes: [&[usize]; 6] = [&[], &[5], &[3, 4], &[2, 3, 4], &[123456789], &[1; 20]];
        for dtype in [
            Dtype::F32,
            Dtype::F64,
            Dtype::I32,
            Dtype::I64,
            Dtype::U8,
            Dtype::Bool,
        ] {
            for shape in shapes {
                let h = npy_header(dtype, shape).unwrap();
                assert_eq!(h.len() % 64, 0, "{dtype:?} {shape:?}");
                let text = std::str::from_utf8(&h[10..]).unwrap();
                assert!(text.contains(&format!("'shape': {}, }}", shape_repr(shape))));
                assert!(text.contains(dtype.descr()));
            }
        }
        assert_eq!(shape_repr(&[]), "()");
        assert_eq!(shape_repr(&[5]), "(5,)");
        assert_eq!(shape_repr(&[3, 4]), "(3, 4)");
    }

    #[test]
    fn truncated_archive_is_error_at_every_cut() {
        let bytes = sample_writer().to_bytes();
        for cut in 0..bytes.len() {
            assert!(
                read_npz_bytes(&bytes[..cut], "cut.npz").is_err(),
                "cut at {cut} parsed"
            );
        }
        let e = read_npz_bytes(&bytes[..bytes.len() - 1], "x.npz").unwrap_err();
        assert_eq!(
            e.to_string(),
            "x.npz: not a zip archive (no end-of-central-directory record)"
        );
    }

    #[test]
    fn flipped_data_byte_gives_crc_error() {
        let mut bytes = sample_writer().to_bytes();
        // Last data byte of the first entry (pos.npy): 30 + 7 + npy length - 1.
        let npy_len = npy_header(Dtype::F32, &[2, 3, 4]).unwrap().len() + 24 * 4;
        bytes[30 + 7 + npy_len - 1] ^= 0x40;
        let e = read_npz_bytes(&bytes, "c.npz").unwrap_err();
        assert!(
            matches!(e, NpzError::Crc { ref entry, .. } if entry == "pos"),
            "{e}"
        );
        assert!(e
            .to_string()
            .starts_with("c.npz: entry 'pos': CRC-32 mismatch"));
    }

    #[test]
    fn every_single_byte_corruption_is_handled_without_panic() {
        let bytes = sample_writer().to_bytes();
        for i in 0..bytes.len() {
            for mask in [0x01u8, 0x80, 0xFF] {
                let mut b = bytes.clone();
                b[i] ^= mask;
                let _ = read_npz_bytes(&b, "f.npz");
            }
        }
    }

    #[test]
    fn random_garbage_never_panics() {
        let mut state = 0x1234_5678_9abc_def0u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let base = sample_writer().to_bytes();
        for round in 0..2000 {
            let len = (next() % 400) as usize;
            let mut b: Vec<u8> = (0..len).map(|_| next() as u8).collect();
            if round % 2 == 0 {
                // Keep structure mostly intact so deeper code paths are reached.
                b = base.clone();
                for _ in 0..(1 + next() % 4) {
                    let i = (next() as usize) % b.len();
                    b[i] = next() as u8;
                }
            }
            let _ = read_npz_bytes(&b, "g.npz");
            let _ = read_npy_bytes(&b, "g.npy");
            let mut npy = NPY_MAGIC.to_vec();
            npy.extend_from_slice(&b);
            let _ = read_npy_bytes(&npy, "g.npy");
        }
    }

    #[test]
    fn lying_shape_is_rejected() {
        let dict = "{'descr': '<f8', 'fortran_order': False, 'shape': (10, 6), }";
        let archive = raw_archive("ft_wrench.npy", npy_with_header(dict, &[0u8; 200]));
        let e = read_npz_bytes(&archive, "shard_0003.npz").unwrap_err();
        assert_eq!(
            e.to_string(),
            "shard_0003.npz: entry 'ft_wrench': shape (10, 6) needs 480 bytes, found 200"
        );
        for shape in [
            "(1000000000000000,)",
            "(4294967296, 4294967296, 4294967296)",
            "(99999999999999999999999,)",
            "(-1,)",
            "(5)",
        ] {
            let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
            let npy = npy_with_header(&dict, &[0u8; 16]);
            assert!(read_npy_bytes(&npy, "l.npy").is_err(), "{shape}");
        }
        // A zero dimension makes the array empty even if other dims are huge.
        let dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (0, 18446744073709551615), }";
        let a = read_npy_bytes(&npy_with_header(dict, &[]), "z.npy").unwrap();
        assert_eq!(a.as_f32().unwrap().len(), 0);
    }

    #[test]
    fn header_variants_and_rejections() {
        let ok = [
            "{'descr': '<i4', 'fortran_order': False, 'shape': (2,), }",
            "{\"shape\": (2L,), \"fortran_order\": False, \"descr\": \"<i4\"}",
            "{'descr':'<i4','fortran_order':False,'shape':(2,)}",
        ];
        for dict in ok {
            let a = read_npy_bytes(&npy_with_header(dict, &[1, 0, 0, 0, 2, 0, 0, 0]), "h")
                .unwrap_or_else(|e| panic!("{dict}: {e}"));
            assert_eq!(a.as_i32().unwrap(), &[1, 2]);
        }
        let bad = [
            (
                "{'descr': '>i4', 'fortran_order': False, 'shape': (2,), }",
                "big-endian",
            ),
            (
                "{'descr': '<i4', 'fortran_order': True, 'shape': (2,), }",
                "fortran_order",
            ),
            (
                "{'descr': '<u4', 'fortran_order': False, 'shape': (2,), }",
                "unsupported dtype",
            ),
            (
                "{'descr': [('a', '<i4')], 'fortran_order': False, 'shape': (2,), }",
                "structured",
            ),
            (
                "{'descr': '<i4', 'shape': (2,), }",
                "missing 'fortran_order'",
            ),
            (
                "{'descr': '<i4', 'fortran_order': False, 'shape': (2,), 'x': 1}",
                "unexpected",
            ),
            (
                "{'descr': '<i4', 'fortran_order': False, 'shape': (2,), 'shape': (2,)}",
                "duplicate",
            ),
            (
                "{'descr': '<i4', 'fortran_order': False, 'shape': (2,) junk",
                "expected",
            ),
        ];
        for (dict, needle) in bad {
            let e = read_npy_bytes(&npy_with_header(dict, &[0; 8]), "h.npy").unwrap_err();
            assert!(e.to_string().contains(needle), "{dict}: {e}");
            assert!(e.to_string().starts_with("h.npy: "), "{e}");
        }
        assert!(read_npy_bytes(b"\x93NUMPY\x04\x00\x00\x00", "v.npy")
            .unwrap_err()
            .to_string()
            .contains("version 4.0"));
        assert!(read_npy_bytes(b"PK\x03\x04", "m.npy")
            .unwrap_err()
            .to_string()
            .contains("bad magic"));
    }

    #[test]
    fn npy_version_2_header_is_read() {
        let mut h = "{'descr': '|u1', 'fortran_order': False, 'shape': (3,), }".to_string();
        // Pad so magic + version + length + header is a multiple of 64.
        h.push_str(&" ".repeat(63 - (12 + h.len()) % 64));
        h.push('\n');
        let mut npy = NPY_MAGIC.to_vec();
        npy.extend_from_slice(&[2, 0]);
        npy.extend_from_slice(&(h.len() as u32).to_le_bytes());
        npy.extend_from_slice(h.as_bytes());
        npy.extend_from_slice(&[7, 8, 9]);
        let a = read_npy_bytes(&npy, "v2.npy").unwrap();
        assert_eq!(a.shape, vec![3]);
        assert_eq!(a.as_u8().unwrap(), &[7, 8, 9]);
    }

    #[test]
    fn writer_rejects_bad_input() {
        let mut w = NpzWriter::new();
        w.add_f32("a", &[2], &[1.0, 2.0]).unwrap();
        let dup = w.add_i32("a", &[1], &[1]).unwrap_err();
        assert_eq!(dup.to_string(), "npz writer: entry 'a': duplicate name");
        for name in ["", "a/b", "a.b", "é", "a b", "x-y"] {
            assert!(w.add_u8(name, &[1], &[1]).is_err(), "{name:?}");
        }
        let e = w.add_f32("m", &[3, 4], &[0.0; 11]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "npz writer: entry 'm': shape (3, 4) has 12 elements but data has 11"
        );
        assert!(w
            .add_u8("o", &[usize::MAX, 2], &[])
            .unwrap_err()
            .to_string()
            .contains("overflows"));
        assert!(w.add_u8("d", &[1; 65], &[1]).is_err());
        assert_eq!(w.len(), 1);
        w.add_bool("Ok_name_9", &[0], &[]).unwrap();
        assert_eq!(w.len(), 2);
    }

    #[test]
    fn entry_count_limit() {
        let mut w = NpzWriter::new();
        for i in 0..ZIP32_MAX_ENTRIES - 1 {
            w.add_u8(&format!("e{i}"), &[], &[0]).unwrap();
        }
        assert!(w.add_u8("one_more", &[], &[0]).is_err());
        let m = read_npz_bytes(&w.to_bytes(), "many.npz").unwrap();
        assert_eq!(m.len(), ZIP32_MAX_ENTRIES - 1);
    }

    #[test]
    fn unsupported_archive_features_have_clear_errors() {
        let mut w = NpzWriter::new();
        w.add_u8("a", &[1], &[1]).unwrap();
        let bytes = w.to_bytes();
        let cd = bytes.len() - EOCD_LEN - CENTRAL_LEN - "a.npy".len();
        let mut deflated = bytes.clone();
        deflated[cd + 10] = 8;
        let e = read_npz_bytes(&deflated, "z.npz").unwrap_err().to_string();
        assert!(e.starts_with("z.npz: entry 'a': "), "{e}");
        assert!(
            e.contains("np.savez_compressed") && e.contains("use np.savez"),
            "{e}"
        );

        let not_npy = raw_archive("readme.txt", b"hi".to_vec());
        let e = read_npz_bytes(&not_npy, "n.npz").unwrap_err().to_string();
        assert!(e.contains("'readme.txt': entry is not a .npy file"), "{e}");

        let e = read_npz_bytes(b"", "x.npz").unwrap_err().to_string();
        assert_eq!(
            e,
            "x.npz: not a zip archive (no end-of-central-directory record)"
        );
    }

    #[test]
    fn write_atomic_and_read_npz() {
        let dir = std::env::temp_dir().join(format!("npz_atomic_{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join("shard.npz");
        fs::write(&path, b"old contents").unwrap();
        let w = sample_writer();
        w.write_atomic(&path).unwrap();
        assert_eq!(fs::read(&path).unwrap(), w.to_bytes());
        assert!(!dir.join("shard.npz.tmp").exists());
        let m = read_npz(&path).unwrap();
        assert_eq!(m["mask"].as_bool().unwrap(), &[true, false, false, true]);

        let missing = dir.join("missing.npz");
        let e = read_npz(&missing).unwrap_err();
        assert!(e
            .to_string()
            .starts_with(&format!("{}: cannot read: ", missing.display())));
        assert!(std::error::Error::source(&e).is_some());

        let e = w
            .write_atomic(&dir.join("no_such_dir").join("x.npz"))
            .unwrap_err();
        assert!(e.to_string().contains("cannot create"), "{e}");
        fs::remove_dir_all(&dir).unwrap();
    }

    /// Cross-check against real numpy. Skips (with a message) when python3 or
    /// numpy is missing, unless NPZ_REQUIRE_NUMPY is set (for CI).
    #[test]
    fn numpy_cross_check() {
        use std::process::Command;
        let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".to_string());
        let have_numpy = Command::new(&python)
            .args(["-c", "import numpy"])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false);
        if !have_numpy {
            assert!(
                std::env::var_os("NPZ_REQUIRE_NUMPY").is_none(),
                "NPZ_REQUIRE_NUMPY is set but `{python} -c 'import numpy'` failed"
            );
            println!("skipping numpy cross-check: `{python}` with numpy is not available");
            return;
        }
        let dir = std::env::temp_dir().join(format!("npz_numpy_{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let ours = dir.join("ours.npz");
        sample_writer().write_atomic(&ours).unwrap();

        let script = r#"
import sys, zipfile, numpy as np
ours, out = sys.argv[1], sys.argv[2]
assert zipfile.ZipFile(ours).testzip() is None
expected = {
    'pos': np.arange(24, dtype=np.float32).reshape(2, 3, 4) * np.float32(0.5) - np.float32(3.0),
    't': np.array([0.0, 0.25, -1.5, 1e300, np.finfo(np.float64).tiny]),
    'scalar_i32': np.array(-7, dtype=np.int32),
    'ids': np.array([np.iinfo(np.int64).min, 0, np.iinfo(np.int64).max], dtype=np.int64),
    'img': np.array([[0, 1], [254, 255]], dtype=np.uint8),
    'mask': np.array([True, False, False, True]),
}
with np.load(ours) as z:
    assert list(z.files) == list(expected), z.files
    for k, v in expected.items():
        a = z[k]
        assert a.dtype == v.dtype, (k, a.dtype, v.dtype)
        assert a.shape == v.shape, (k, a.shape, v.shape)
        assert np.array_equal(a, v), (k, a, v)
np.savez(out + '/theirs.npz', **expected)
np.savez_compressed(out + '/compressed.npz', **expected)
for k, v in expected.items():
    np.save(out + '/' + k + '.npy', v)
print('numpy', np.__version__, 'OK')
"#;
        let out = Command::new(&python)
            .args(["-c", script])
            .arg(&ours)
            .arg(&dir)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "numpy check failed:\n{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        println!("{}", String::from_utf8_lossy(&out.stdout).trim());

        // numpy's np.savez output (ZIP64 extras in local headers) reads back equal.
        let ours_m = read_npz(&ours).unwrap();
        let theirs = read_npz(&dir.join("theirs.npz")).unwrap();
        assert_eq!(theirs, ours_m);

        // Our per-array .npy bytes are byte-identical to np.save.
        let w = sample_writer();
        for e in &w.entries {
            let np_bytes = fs::read(dir.join(&e.file_name)).unwrap();
            assert_eq!(np_bytes, e.npy, "{} differs from np.save", e.file_name);
        }

        let e = read_npz(&dir.join("compressed.npz"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("np.savez_compressed"), "{e}");
        fs::remove_dir_all(&dir).unwrap();
    }
}
