use super::*;
use std::fs;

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

fn bytes(w: &NpzWriter) -> Vec<u8> {
    w.to_bytes().unwrap()
}

/// An archive of one STORED entry with a correct CRC, to reach the npy-level checks.
fn raw_archive(name: &str, npy: &[u8]) -> Vec<u8> {
    let mut zip = ZipWriter::new(Cursor::new(Vec::new()));
    let o = SimpleFileOptions::default().compression_method(CompressionMethod::Stored);
    zip.start_file(name, o).unwrap();
    zip.write_all(npy).unwrap();
    zip.finish().unwrap().into_inner()
}

fn npy_with_header(dict: &str, data: &[u8]) -> Vec<u8> {
    let mut h = dict.to_string();
    // Pad so that magic + version + length + header is a multiple of 64.
    h.push_str(&" ".repeat(63 - (10 + h.len()) % 64));
    h.push('\n');
    let mut out = b"\x93NUMPY".to_vec();
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&(h.len() as u16).to_le_bytes());
    out.extend_from_slice(h.as_bytes());
    out.extend_from_slice(data);
    out
}

#[test]
fn roundtrip_all_dtypes() {
    let mut w = sample_writer();
    let specials = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -0.0, 1e-45];
    w.add_f32("specials", &[5], &specials).unwrap();
    w.add_f64("empty", &[0, 3], &[]).unwrap();
    w.add_bool("b0", &[], &[true]).unwrap();
    w.add_u8("u3d", &[1, 2, 3], &[1, 2, 3, 4, 5, 6]).unwrap();
    let m = read_npz_bytes(&bytes(&w), "rt.npz").unwrap();
    assert_eq!(m.len(), 10);

    let pos = &m["pos"];
    assert_eq!(pos.shape, vec![2, 3, 4]);
    assert_eq!(pos.dtype_name(), "float32");
    let want: Vec<f32> = (0..24).map(|i| i as f32 * 0.5 - 3.0).collect();
    assert_eq!(pos.as_f32().unwrap(), &want[..]);
    assert!(pos.as_f64().is_none());
    assert_eq!(
        m["t"].as_f64().unwrap(),
        &[0.0, 0.25, -1.5, 1e300, f64::MIN_POSITIVE]
    );
    assert_eq!(m["scalar_i32"].shape, Vec::<usize>::new());
    assert_eq!(m["scalar_i32"].as_i32().unwrap(), &[-7]);
    assert_eq!(m["ids"].as_i64().unwrap(), &[i64::MIN, 0, i64::MAX]);
    assert_eq!(m["img"].as_u8().unwrap(), &[0, 1, 254, 255]);
    assert_eq!(m["mask"].as_bool().unwrap(), &[true, false, false, true]);
    assert_eq!(m["mask"].to_f32(), vec![1.0, 0.0, 0.0, 1.0]);
    assert_eq!(m["b0"].as_bool().unwrap(), &[true]);
    assert_eq!(m["u3d"].shape, vec![1, 2, 3]);
    assert_eq!(m["empty"].shape, vec![0, 3]);
    assert!(m["empty"].as_f64().unwrap().is_empty());
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(m["specials"].as_f32().unwrap()), bits(&specials));
}

#[test]
fn to_bytes_is_deterministic_and_pinned_to_1980() {
    let a = bytes(&sample_writer());
    assert_eq!(a, bytes(&sample_writer()));
    // First local header: STORED (method 0), DOS time 0, date 1980-01-01, then "pos.npy".
    assert_eq!(&a[..4], b"PK\x03\x04");
    assert_eq!(&a[8..14], &[0, 0, 0, 0, 0x21, 0]);
    assert_eq!(&a[30..37], b"pos.npy");
    let empty = bytes(&NpzWriter::new());
    assert!(read_npz_bytes(&empty, "e.npz").unwrap().is_empty());
}

#[test]
fn truncated_archive_is_an_error_at_every_cut() {
    let b = bytes(&sample_writer());
    for cut in 0..b.len() {
        assert!(
            read_npz_bytes(&b[..cut], "cut.npz").is_err(),
            "cut at {cut} parsed"
        );
    }
}

#[test]
fn flipped_data_byte_gives_a_crc_error() {
    let mut b = bytes(&sample_writer());
    // The last data byte of the first entry (pos.npy) lies just before the second local header.
    let second = b
        .windows(4)
        .skip(4)
        .position(|w| w == b"PK\x03\x04")
        .unwrap()
        + 4;
    b[second - 1] ^= 0x40;
    let e = read_npz_bytes(&b, "c.npz").unwrap_err();
    assert!(
        matches!(e, NpzError::Crc { ref entry, .. } if entry == "pos"),
        "{e}"
    );
    assert_eq!(
        e.to_string(),
        "c.npz: entry 'pos': CRC-32 mismatch; the file is corrupt"
    );
}

#[test]
fn every_single_byte_corruption_is_handled_without_panic() {
    let b = bytes(&sample_writer());
    for i in 0..b.len() {
        for mask in [0x01u8, 0x80, 0xFF] {
            let mut c = b.clone();
            c[i] ^= mask;
            if let Err(e) = read_npz_bytes(&c, "f.npz") {
                let text = e.to_string();
                assert!(
                    text.starts_with("f.npz: ") && !text.contains('\n'),
                    "{text}"
                );
            }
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
    let base = bytes(&sample_writer());
    for round in 0..2000 {
        let len = (next() % 400) as usize;
        let mut b: Vec<u8> = (0..len).map(|_| next() as u8).collect();
        if round % 2 == 0 {
            // Keep the structure mostly intact so that deeper code paths are reached.
            b = base.clone();
            for _ in 0..(1 + next() % 4) {
                let i = (next() as usize) % b.len();
                b[i] = next() as u8;
            }
        }
        let _ = read_npz_bytes(&b, "g.npz");
        let _ = read_npy_bytes(&b, "g.npy");
        let mut npy = b"\x93NUMPY".to_vec();
        npy.extend_from_slice(&b);
        let _ = read_npy_bytes(&npy, "g.npy");
    }
}

#[test]
fn lying_shapes_are_rejected() {
    let dict = "{'descr': '<f8', 'fortran_order': False, 'shape': (10, 6), }";
    let archive = raw_archive("ft_wrench.npy", &npy_with_header(dict, &[0u8; 200]));
    let e = read_npz_bytes(&archive, "shard_0003.npz").unwrap_err();
    assert_eq!(
        e.to_string(),
        "shard_0003.npz: entry 'ft_wrench': shape [10, 6] needs 480 bytes, found 200"
    );
    for shape in [
        "(1000000000000000,)",
        "(4294967296, 4294967296, 4294967296)",
        "(99999999999999999999999,)",
        "(-1,)",
    ] {
        let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
        let npy = npy_with_header(&dict, &[0u8; 16]);
        assert!(read_npy_bytes(&npy, "l.npy").is_err(), "{shape}");
    }
    // An empty array whose other axes multiply past u64 is refused, not multiplied.
    let dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (0, 4294967296, 4294967296), }";
    assert!(read_npy_bytes(&npy_with_header(dict, &[]), "z.npy").is_err());
    let dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (0, 7), }";
    let a = read_npy_bytes(&npy_with_header(dict, &[]), "z.npy").unwrap();
    assert_eq!(a.shape, vec![0, 7]);
}

#[test]
fn header_variants_and_rejections() {
    for dict in [
        "{'descr': '<i4', 'fortran_order': False, 'shape': (2,), }",
        "{\"shape\": (2,), \"fortran_order\": False, \"descr\": \"<i4\"}",
        "{'descr':'<i4','fortran_order':False,'shape':(2,)}",
    ] {
        let a = read_npy_bytes(&npy_with_header(dict, &[1, 0, 0, 0, 2, 0, 0, 0]), "h")
            .unwrap_or_else(|e| panic!("{dict}: {e}"));
        assert_eq!(a.as_i32().unwrap(), &[1, 2]);
    }
    for (dict, needle) in [
        (
            "{'descr': '>i4', 'fortran_order': False, 'shape': (2,), }",
            "unsupported dtype '>i4'",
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
            "unsupported dtype",
        ),
        ("{'descr': '<i4', 'shape': (2,), }", "npy header"),
        (
            "{'descr': '<i4', 'fortran_order': False, 'shape': (2,) junk",
            "npy header",
        ),
    ] {
        let e = read_npy_bytes(&npy_with_header(dict, &[0; 8]), "h.npy").unwrap_err();
        let text = e.to_string();
        assert!(text.contains(needle), "{dict}: {text}");
        assert!(
            text.starts_with("h.npy: ") && !text.contains('\n'),
            "{text}"
        );
    }
    let e = read_npy_bytes(b"\x93NUMPY\x04\x00\x00\x00", "v.npy").unwrap_err();
    assert!(e.to_string().contains("format version"), "{e}");
    let e = read_npy_bytes(b"PK\x03\x04", "m.npy").unwrap_err();
    assert!(e.to_string().contains("bad magic"), "{e}");
}

#[test]
fn npy_version_2_header_is_read() {
    let mut h = "{'descr': '|u1', 'fortran_order': False, 'shape': (3,), }".to_string();
    h.push_str(&" ".repeat(63 - (12 + h.len()) % 64));
    h.push('\n');
    let mut npy = b"\x93NUMPY".to_vec();
    npy.extend_from_slice(&[2, 0]);
    npy.extend_from_slice(&(h.len() as u32).to_le_bytes());
    npy.extend_from_slice(h.as_bytes());
    npy.extend_from_slice(&[7, 8, 9]);
    let a = read_npy_bytes(&npy, "v2.npy").unwrap();
    assert_eq!(a.shape, vec![3]);
    assert_eq!(a.as_u8().unwrap(), &[7, 8, 9]);
}

#[test]
fn writer_rejects_bad_input_and_stays_untouched() {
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
        "npz writer: entry 'm': shape [3, 4] has 12 elements but data has 11"
    );
    let e = w.add_u8("o", &[usize::MAX, 2], &[]).unwrap_err();
    assert!(e.to_string().contains("overflows"), "{e}");
    assert!(w.add_u8("d", &[1; 65], &[1]).is_err());
    assert_eq!(w.len(), 1);
    w.add_bool("Ok_name_9", &[0], &[]).unwrap();
    assert_eq!(w.len(), 2);
}

#[test]
fn compressed_and_foreign_entries_have_clear_errors() {
    let mut zip = ZipWriter::new(Cursor::new(Vec::new()));
    // A DEFLATE method id on a STORED payload: the reader must refuse by the method alone.
    let stored = bytes(&sample_writer());
    let mut deflated = stored.clone();
    let cd = stored.windows(4).position(|w| w == b"PK\x01\x02").unwrap();
    deflated[cd + 10] = 8;
    let e = read_npz_bytes(&deflated, "z.npz").unwrap_err().to_string();
    assert!(e.starts_with("z.npz: entry 'pos': "), "{e}");
    assert!(
        e.contains("np.savez_compressed") && e.contains("use np.savez"),
        "{e}"
    );

    zip.start_file("readme.txt", SimpleFileOptions::default())
        .unwrap();
    zip.write_all(b"hi").unwrap();
    let not_npy = zip.finish().unwrap().into_inner();
    let e = read_npz_bytes(&not_npy, "n.npz").unwrap_err().to_string();
    assert!(e.contains("'readme.txt': entry is not a .npy file"), "{e}");

    let e = read_npz_bytes(b"", "x.npz").unwrap_err().to_string();
    assert!(e.starts_with("x.npz: not a readable zip archive"), "{e}");
}

#[test]
fn write_atomic_and_read_npz() {
    let dir = std::env::temp_dir().join(format!("npz_atomic_{}", std::process::id()));
    fs::create_dir_all(&dir).unwrap();
    let path = dir.join("shard.npz");
    fs::write(&path, b"old contents").unwrap();
    let w = sample_writer();
    w.write_atomic(&path).unwrap();
    assert_eq!(fs::read(&path).unwrap(), bytes(&w));
    let left: Vec<_> = fs::read_dir(&dir).unwrap().collect();
    assert_eq!(left.len(), 1, "a temporary file was left behind");
    let m = read_npz(&path).unwrap();
    assert_eq!(m["mask"].as_bool().unwrap(), &[true, false, false, true]);

    let missing = dir.join("missing.npz");
    let e = read_npz(&missing).unwrap_err();
    assert!(e
        .to_string()
        .starts_with(&format!("{}: cannot read: ", missing.display())));
    // The OS error is in the message once, and not again as a source a chain would print.
    assert_eq!(e.to_string().matches("os error").count(), 1, "{e}");
    assert!(std::error::Error::source(&e).is_none());

    let e = w
        .write_atomic(&dir.join("no_such_dir").join("x.npz"))
        .unwrap_err();
    assert!(e.to_string().contains("cannot create"), "{e}");
    fs::remove_dir_all(&dir).unwrap();
}

/// Cross-check against real numpy. Skips (with a message) when python3 or numpy is missing,
/// unless NPZ_REQUIRE_NUMPY is set (as CI does).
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
with np.load(ours, mmap_mode=None) as z:
    assert list(z.files) == list(expected), z.files
    for k, v in expected.items():
        a = z[k]
        assert a.dtype == v.dtype, (k, a.dtype, v.dtype)
        assert a.shape == v.shape, (k, a.shape, v.shape)
        assert np.array_equal(a, v), (k, a, v)
np.savez(out + '/theirs.npz', **expected)
np.savez_compressed(out + '/compressed.npz', **expected)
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

    // numpy's np.savez output (ZIP64 extras in its local headers) reads back equal.
    assert_eq!(
        read_npz(&dir.join("theirs.npz")).unwrap(),
        read_npz(&ours).unwrap()
    );
    let e = read_npz(&dir.join("compressed.npz"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("np.savez_compressed"), "{e}");
    fs::remove_dir_all(&dir).unwrap();
}
