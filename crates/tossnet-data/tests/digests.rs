//! The arrays a seed produces, pinned: every array of a tiny M_s and O_s dataset (shards and
//! splits) is digested (name, dtype, shape and the little-endian element bytes, FNV-1a 64) and
//! compared with `fixtures/array-digests.txt`, committed before the npz layer and the dataset
//! contract were rewritten. The zip framing may change; the arrays may not.
//!
//! After an intended change of the data (a new physics revision, a schema change), re-bless with
//! `TOSSNET_BLESS=1 cargo nextest run -p tossnet-data --test digests` and say why in the commit.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tossnet_data::npz::{read_npz, NpyData};
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_sim::object::ObjectLibrary;
use tossnet_sim::SimConfig;

const FIXTURE: &str = "tests/fixtures/array-digests.txt";

struct Fnv(u64);
impl Fnv {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    fn eat(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

fn digest(data: &NpyData) -> u64 {
    let mut h = Fnv::new();
    match data {
        NpyData::F32(v) => v.iter().for_each(|x| h.eat(&x.to_le_bytes())),
        NpyData::F64(v) => v.iter().for_each(|x| h.eat(&x.to_le_bytes())),
        NpyData::I32(v) => v.iter().for_each(|x| h.eat(&x.to_le_bytes())),
        NpyData::I64(v) => v.iter().for_each(|x| h.eat(&x.to_le_bytes())),
        NpyData::U8(v) => h.eat(v),
        NpyData::Bool(v) => v.iter().for_each(|&x| h.eat(&[u8::from(x)])),
    }
    h.0
}

fn dataset(preset: Preset, n: usize, name: &str) -> PathBuf {
    let out = std::env::temp_dir().join(format!("tossnet-digests-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let mut sim = SimConfig::default();
    sim.grasp.grasps_per_object = 3;
    let o = GenerateOptions {
        preset,
        n,
        seed: 7,
        out: out.clone(),
        shard_size: 3,
        sim,
        library: ObjectLibrary::builtin(),
        shards: None,
    };
    generate(&o, &|| {}).unwrap();
    out
}

fn digests_of(label: &str, dir: &Path, out: &mut String) {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "npz"))
        .collect();
    files.sort();
    for f in files {
        for (name, a) in read_npz(&f).unwrap() {
            writeln!(
                out,
                "{label}/{} {name} {} {:?} {:016x}",
                f.file_name().unwrap().to_string_lossy(),
                a.dtype_name(),
                a.shape,
                digest(&a.data)
            )
            .unwrap();
        }
    }
}

#[test]
fn a_seed_gives_the_pinned_arrays() {
    let mut got = String::new();
    for (preset, n, label) in [(Preset::Ms, 5, "M_s"), (Preset::Os, 5, "O_s")] {
        let dir = dataset(preset, n, label);
        digests_of(label, &dir, &mut got);
        let _ = std::fs::remove_dir_all(&dir);
    }
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join(FIXTURE);
    if std::env::var_os("TOSSNET_BLESS").is_some() {
        std::fs::write(&fixture, &got).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&fixture).unwrap();
    let (g, w): (Vec<_>, Vec<_>) = (got.lines().collect(), want.lines().collect());
    let differ: Vec<_> = w
        .iter()
        .filter(|l| !g.contains(l))
        .chain(g.iter().filter(|l| !w.contains(l)))
        .collect();
    assert!(
        differ.is_empty(),
        "{} array digest lines differ from {FIXTURE} (want first, then got):\n{}",
        differ.len(),
        differ
            .iter()
            .map(|l| l.to_string())
            .collect::<Vec<_>>()
            .join("\n")
    );
}
