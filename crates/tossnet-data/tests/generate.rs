//! Dataset generation end to end on tiny datasets: determinism across thread counts, schema,
//! resumption, and refusal to mix parameters.

use std::path::{Path, PathBuf};
use tossnet_data::npz::read_npz;
use tossnet_data::schema::SCHEMA;
use tossnet_data::{generate, merge, GenerateOptions, Manifest, Preset};
use tossnet_sim::object::ObjectLibrary;
use tossnet_sim::SimConfig;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tossnet-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn opts(out: &Path, preset: Preset, n: usize) -> GenerateOptions {
    let mut sim = SimConfig::default();
    sim.grasp.grasps_per_object = 3;
    GenerateOptions {
        preset,
        n,
        seed: 42,
        out: out.to_path_buf(),
        shard_size: 4,
        sim,
        library: ObjectLibrary::builtin(),
        shards: None,
    }
}

fn run(o: &GenerateOptions, threads: usize) -> Manifest {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| generate(o, &|| {}))
        .unwrap()
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().to_string(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn shard_ranges_of_a_job_array_merge_into_the_full_runs_bytes() {
    // Three shards (4 + 4 + 1 tosses) made whole, and as two job-array tasks in two directories.
    let (full, p0, p1, merged) = (
        tmp("jobs-full"),
        tmp("jobs-p0"),
        tmp("jobs-p1"),
        tmp("jobs-m"),
    );
    let o = opts(&full, Preset::Os, 9);
    run(&o, 2);
    let part = |out: &Path, r: std::ops::Range<usize>| GenerateOptions {
        out: out.to_path_buf(),
        shards: Some(r),
        ..o.clone()
    };
    let m = run(&part(&p0, 0..1), 1);
    assert_eq!(m.status, "incomplete", "a part is not a dataset");
    assert_eq!(part(&p0, 0..1).tosses_to_make(), 4);
    assert!(!p0.join("splits.npz").exists() && !p0.join("shard_00001.npz").exists());
    // A part alone cannot be merged: shards 1 and 2 are missing.
    let err = merge(std::slice::from_ref(&p0), &merged)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("shard_00001.npz") && err.contains("none of the parts"),
        "{err}"
    );
    assert!(
        !merged.exists(),
        "a failed merge wrote {}",
        merged.display()
    );
    run(&part(&p1, 1..3), 2);
    let m = merge(&[p0.clone(), p1.clone()], &merged).unwrap();
    assert_eq!(m.status, "complete");
    assert_eq!(
        files(&full),
        files(&merged),
        "merged parts differ from the full run"
    );
    // Out of range, and a part of another dataset, are refused.
    let err = generate(&part(&tmp("jobs-bad"), 2..4), &|| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("shards 2..4") && err.contains("0..3"), "{err}");
    let other = tmp("jobs-other");
    run(
        &GenerateOptions {
            seed: 7,
            ..part(&other, 1..3)
        },
        1,
    );
    let err = merge(&[p0.clone(), other.clone()], &tmp("jobs-m2"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("another dataset"), "{err}");
    for d in [full, p0, p1, merged, other] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn same_seed_same_bytes_for_any_thread_count_and_resume() {
    let a = tmp("det-a");
    let b = tmp("det-b");
    let o = opts(&a, Preset::Os, 6);
    let m = run(&o, 1);
    run(
        &GenerateOptions {
            out: b.clone(),
            ..o.clone()
        },
        2,
    );
    let fa = files(&a);
    assert_eq!(fa, files(&b), "thread count changed the bytes");
    let names: Vec<_> = fa.iter().map(|f| f.0.as_str()).collect();
    assert_eq!(
        names,
        [
            "manifest.json",
            "shard_00000.npz",
            "shard_00001.npz",
            "splits.npz"
        ]
    );
    assert_eq!(m.status, "complete");
    assert_eq!(m.shards.iter().map(|s| s.count).collect::<Vec<_>>(), [4, 2]);

    // Interrupted run: one shard missing, one truncated; re-running restores identical bytes.
    std::fs::remove_file(b.join("shard_00000.npz")).unwrap();
    let p1 = b.join("shard_00001.npz");
    let bytes = std::fs::read(&p1).unwrap();
    std::fs::write(&p1, &bytes[..bytes.len() / 2]).unwrap();
    run(
        &GenerateOptions {
            out: b.clone(),
            ..o.clone()
        },
        2,
    );
    assert_eq!(fa, files(&b), "resumed run differs");

    // Other parameters into the same directory are refused.
    let mut other = o.clone();
    other.seed = 43;
    let err = generate(&other, &|| {}).unwrap_err().to_string();
    assert!(
        err.contains("manifest.json") && err.contains("other parameters"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn shards_hold_exactly_the_documented_arrays() {
    let d = tmp("schema");
    let o = opts(&d, Preset::Ms, 3);
    let m = run(&o, 2);
    let a = read_npz(&d.join("shard_00000.npz")).unwrap();
    let doc = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/dataset.md"
    ))
    .unwrap();
    assert_eq!(a.len(), SCHEMA.len());
    for spec in SCHEMA {
        let name = spec.name;
        let arr = a.get(name).unwrap_or_else(|| panic!("missing {name}"));
        assert_eq!(arr.dtype_name(), spec.dtype.name(), "{name}");
        assert_eq!(arr.shape.len(), spec.dims.len(), "{name}");
    }
    // docs/dataset.md's table is the contract's, word for word.
    let table = tossnet_data::schema::markdown_table();
    if std::env::var_os("TOSSNET_BLESS").is_some() {
        let (begin, end) = (
            doc.find("<!-- begin: tossnet_data::schema").unwrap(),
            doc.find("<!-- end: tossnet_data::schema").unwrap(),
        );
        let begin = begin + doc[begin..].find('\n').unwrap() + 1;
        let new = format!("{}{table}{}", &doc[..begin], &doc[end..]);
        std::fs::write(
            concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/dataset.md"),
            new,
        )
        .unwrap();
        return;
    }
    assert!(
        doc.contains(&table),
        "docs/dataset.md's array table differs from tossnet_data::schema::markdown_table(); \
         paste this in:\n{table}"
    );
    let n = m.sim_config.flight.horizon_s * m.sim_config.flight.waypoint_rate_hz;
    assert_eq!(a["traj_pos"].shape, [3, n.round() as usize, 3]);
    assert_eq!(a["robot_pose"].shape, [3, 501, 7]);
    assert_eq!(a["ft_wrench"].shape, [3, 1001, 6]);
    assert_eq!(a["sync"].shape, [3, 101, 19]);
    // M_s: one object, one grasp, one grip force.
    assert!(a["grasp_id"].as_i32().unwrap().iter().all(|g| *g == 0));
    let f = a["grip_force_n"].as_f64().unwrap();
    assert!(f.iter().all(|x| *x == f[0]));
    // The flight starts where the separation state says (after the opening gripper's
    // latency), and the first waypoint after it is ballistic from there (a cross-check of
    // shard assembly, not of the integrator).
    let p0 = a["separation_com_world"].as_f64().unwrap();
    let v0 = a["separation_com_velocity_world"].as_f64().unwrap();
    let t0 = a["separation_t_s"].as_f64().unwrap();
    let tp = a["traj_pos"].as_f64().unwrap();
    for i in 0..3 {
        assert!(
            t0[i] > m.sim_config.grasp.open_latency_s && t0[i] < 0.05,
            "{}",
            t0[i]
        );
        let j = (t0[i] / 0.01).floor() as usize; // waypoint (j + 1)·10 ms is the first after it
        let tau = (j + 1) as f64 * 0.01 - t0[i];
        for k in 0..3 {
            let g = if k == 2 { -9.80665 } else { 0.0 };
            let expect = p0[3 * i + k] + v0[3 * i + k] * tau + 0.5 * g * tau * tau;
            assert!((tp[i * 180 + 3 * j + k] - expect).abs() < 1e-12);
        }
    }
    // The loader returns the same rows, by global toss index, for any subset.
    use tossnet_data::loader::{Subset, TossData};
    let all = TossData::load(&d, Subset::All).unwrap();
    assert_eq!(all.indices, [0, 1, 2]);
    assert_eq!(all.traj_pos().row_shape, [60, 3]);
    let first: Vec<f32> = tp[..180].iter().map(|&x| x as f32).collect();
    assert_eq!(all.traj_pos().row(0), first.as_slice());
    assert_eq!(all.sync_t_s.len(), 101);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn loader_splits_partition_the_dataset() {
    use tossnet_data::loader::{Subset, TossData};
    let d = tmp("loader");
    run(&opts(&d, Preset::Ms, 10), 2);
    let (tr, va, te) = (
        TossData::load(&d, Subset::Train(None)).unwrap(),
        TossData::load(&d, Subset::Val(None)).unwrap(),
        TossData::load(&d, Subset::Test).unwrap(),
    );
    assert_eq!((tr.len(), va.len(), te.len()), (7, 2, 1));
    let mut all: Vec<usize> = tr
        .indices
        .iter()
        .chain(&va.indices)
        .chain(&te.indices)
        .copied()
        .collect();
    all.sort_unstable();
    assert_eq!(all, (0..10).collect::<Vec<_>>());
    let full = TossData::load(&d, Subset::All).unwrap();
    let i = te.indices[0];
    assert_eq!(te.ft_wrench().row(0), full.ft_wrench().row(i));
    // The grasp width (schema 3) is loaded: 2F-85 register steps of 85/255 mm, inside its stroke.
    let w = full.gripper_width_m().unwrap();
    assert_eq!(w.data.len(), 10);
    for &x in &w.data {
        let steps = x as f64 / (0.085 / 255.0);
        assert!(
            x > 0.0 && x < 0.085 && (steps - steps.round()).abs() < 1e-3,
            "{x}"
        );
    }
    // A shard written without it (schema 2): loads without it if every shard lacks it, and is an
    // error naming the array if only some do.
    let drop_width = |shard: &std::path::Path| {
        use tossnet_data::npz::{read_npz, NpyData, NpzWriter};
        let mut w = NpzWriter::new();
        for (name, a) in read_npz(shard).unwrap() {
            if name == "gripper_width_m" {
                continue;
            }
            match &a.data {
                NpyData::F32(v) => w.add_f32(&name, &a.shape, v),
                NpyData::F64(v) => w.add_f64(&name, &a.shape, v),
                NpyData::I32(v) => w.add_i32(&name, &a.shape, v),
                NpyData::I64(v) => w.add_i64(&name, &a.shape, v),
                NpyData::U8(v) => w.add_u8(&name, &a.shape, v),
                NpyData::Bool(v) => w.add_bool(&name, &a.shape, v),
            }
            .unwrap();
        }
        w.write_atomic(shard).unwrap();
    };
    let shards: Vec<_> = full
        .manifest
        .shards
        .iter()
        .map(|s| d.join(&s.file))
        .collect();
    assert!(shards.len() >= 2);
    drop_width(shards.last().unwrap());
    let e = TossData::load(&d, Subset::All).unwrap_err().to_string();
    assert!(e.contains("gripper_width_m"), "{e}");
    for s in &shards[..shards.len() - 1] {
        drop_width(s);
    }
    let old = TossData::load(&d, Subset::All).unwrap();
    assert!(old.gripper_width_m().is_none());
    assert_eq!(old.ft_wrench(), full.ft_wrench());
    // A truncated shard is reported with its file name.
    let shard = d.join("shard_00001.npz");
    let bytes = std::fs::read(&shard).unwrap();
    std::fs::write(&shard, &bytes[..100]).unwrap();
    let e = TossData::load(&d, Subset::All).unwrap_err().to_string();
    assert!(e.contains("shard_00001.npz"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_requests_give_clear_errors() {
    let d = tmp("bad");
    let mut o = opts(&d, Preset::Ms, 0);
    let e = generate(&o, &|| {}).unwrap_err().to_string();
    assert!(e.contains("toss count"), "{e}");
    o.n = 2;
    o.sim.sensor.window_s = 2.0;
    let e = generate(&o, &|| {}).unwrap_err().to_string();
    assert!(e.contains("toss.duration_s"), "{e}");
    let e = Preset::parse("X_s").unwrap_err().to_string();
    assert_eq!(
        e,
        "unknown preset 'X_s': expected one of M_s, G_s, O_s, unseen, recording"
    );
    assert_eq!(Preset::parse("O_s").unwrap(), Preset::Os);
    // One spelling per name, in files and on the command line alike.
    assert_eq!(
        serde_json::from_str::<Preset>("\"unseen\"").unwrap(),
        Preset::Unseen
    );
    assert!(serde_json::from_str::<Preset>("\"o_s\"").is_err());
    assert!(
        !d.join("manifest.json").exists(),
        "no partial output on bad input"
    );
}

/// A shard whose array breaks the contract (another dtype, another fixed axis) is refused
/// with the file and the array named, before any model sees it.
#[test]
fn a_shard_breaking_the_contract_is_refused() {
    use tossnet_data::loader::{Subset, TossData};
    use tossnet_data::npz::{NpyData, NpzWriter};
    let d = tmp("contract");
    run(&opts(&d, Preset::Ms, 3), 1);
    let shard = d.join("shard_00000.npz");
    let arrays = read_npz(&shard).unwrap();
    for (bad_name, bad) in [
        // robot_pose with 6 columns instead of 7
        ("robot_pose", NpyData::F32(vec![0.0; 3 * 501 * 6])),
        // mass_kg as float32 instead of float64
        ("mass_kg", NpyData::F32(vec![0.1; 3])),
    ] {
        let mut w = NpzWriter::new();
        for (name, a) in &arrays {
            let (shape, data) = if name == bad_name {
                let shape = if name == "robot_pose" {
                    vec![3, 501, 6]
                } else {
                    vec![3]
                };
                (shape, &bad)
            } else {
                (a.shape.clone(), &a.data)
            };
            match data {
                NpyData::F32(v) => w.add_f32(name, &shape, v),
                NpyData::F64(v) => w.add_f64(name, &shape, v),
                NpyData::I32(v) => w.add_i32(name, &shape, v),
                NpyData::I64(v) => w.add_i64(name, &shape, v),
                NpyData::U8(v) => w.add_u8(name, &shape, v),
                NpyData::Bool(v) => w.add_bool(name, &shape, v),
            }
            .unwrap();
        }
        w.write_atomic(&shard).unwrap();
        let e = TossData::load(&d, Subset::All).unwrap_err().to_string();
        assert!(
            e.contains("shard_00000.npz")
                && e.contains(&format!("array '{bad_name}'"))
                && e.contains("the dataset contract says")
                && !e.contains('\n'),
            "{e}"
        );
    }
}
