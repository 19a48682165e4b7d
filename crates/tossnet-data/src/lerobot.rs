//! Export to a LeRobot-style layout (LeRobot dataset format v2.1), so that the tosses open in
//! the tools robot-learning users already have:
//!
//! ```text
//! OUT/meta/info.json            format, fps, features (dtype, shape, names), counts, data path
//! OUT/meta/episodes.jsonl       one line per toss: length, object, grasp, and the true flight
//! OUT/meta/tasks.jsonl          the one task
//! OUT/meta/tossnet_splits.json  the dataset's 70/20/10 split as episode indices
//! OUT/data/chunk-000/episode_000000.parquet   one file per toss (1000 per chunk)
//! ```
//!
//! One episode is one toss, its frames the synchronized stream (`sync`, `sensor.sync_rate_hz`,
//! ending at the release command): `observation.state` = TCP pose (x, y, z [m], qw, qx, qy, qz)
//! and twist (v [m/s], ω [rad/s]), `observation.wrench` = the wrist F/T reading (N, N m, sensor
//! frame), `timestamp` from the first frame [s], and LeRobot's index columns. What the
//! predictor learns — the flight after release — is per episode, in `episodes.jsonl`
//! (`flight_t_s`, `flight_com_world_m`, `flight_rotvec_world_rad`: the mock-frame trajectory of
//! docs/dataset.md). Parquet is written with the `parquet` crate's low-level writer,
//! uncompressed, so the same dataset gives the same bytes.

use crate::dataset::DataError;
use crate::loader::{Subset, TossData};
use parquet::basic::{LogicalType, Repetition, Type as PhysicalType};
use parquet::data_type::{FloatType, Int64Type};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Episodes per `data/chunk-NNN` directory (LeRobot's default).
pub const CHUNK_SIZE: usize = 1000;

/// The LeRobot format version written.
pub const CODEBASE_VERSION: &str = "v2.1";

/// What an export wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct Exported {
    /// Episodes (tosses).
    pub episodes: usize,
    /// Frames in all.
    pub frames: usize,
    /// Frames per second.
    pub fps: f64,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> DataError + '_ {
    move |source| DataError::Io {
        path: path.to_path_buf(),
        cause: source,
    }
}

fn pq(path: &Path) -> impl FnOnce(parquet::errors::ParquetError) -> DataError + '_ {
    move |e| DataError::Invalid(format!("{}: parquet: {e}", path.display()))
}

/// A required list<float> column.
fn float_list(name: &str) -> Arc<Type> {
    let element = Type::primitive_type_builder("element", PhysicalType::FLOAT)
        .with_repetition(Repetition::REQUIRED)
        .build()
        .expect("a valid primitive type");
    let list = Type::group_type_builder("list")
        .with_repetition(Repetition::REPEATED)
        .with_fields(vec![Arc::new(element)])
        .build()
        .expect("a valid group");
    Arc::new(
        Type::group_type_builder(name)
            .with_repetition(Repetition::REQUIRED)
            .with_logical_type(Some(LogicalType::List))
            .with_fields(vec![Arc::new(list)])
            .build()
            .expect("a valid list type"),
    )
}

fn scalar(name: &str, t: PhysicalType) -> Arc<Type> {
    Arc::new(
        Type::primitive_type_builder(name, t)
            .with_repetition(Repetition::REQUIRED)
            .build()
            .expect("a valid primitive type"),
    )
}

/// The columns of an episode file, in order.
fn schema() -> Arc<Type> {
    Arc::new(
        Type::group_type_builder("schema")
            .with_fields(vec![
                float_list("observation.state"),
                float_list("observation.wrench"),
                scalar("timestamp", PhysicalType::FLOAT),
                scalar("frame_index", PhysicalType::INT64),
                scalar("episode_index", PhysicalType::INT64),
                scalar("index", PhysicalType::INT64),
                scalar("task_index", PhysicalType::INT64),
            ])
            .build()
            .expect("a valid schema"),
    )
}

/// One episode's columns.
struct Episode {
    state: Vec<f32>,
    wrench: Vec<f32>,
    timestamp: Vec<f32>,
    frame_index: Vec<i64>,
    episode_index: Vec<i64>,
    index: Vec<i64>,
}

fn write_episode(path: &Path, e: &Episode) -> Result<(), DataError> {
    let mut bytes = Vec::new();
    {
        let props = Arc::new(WriterProperties::builder().build());
        let mut w = SerializedFileWriter::new(&mut bytes, schema(), props).map_err(pq(path))?;
        let mut rg = w.next_row_group().map_err(pq(path))?;
        let frames = e.timestamp.len();
        // A list of k values per frame: repetition level 0 starts a frame's list, 1 continues
        // it; every value is defined (level 1, the repeated group's).
        let list_levels = |k: usize| {
            let rep: Vec<i16> = (0..frames * k).map(|i| i16::from(i % k != 0)).collect();
            (vec![1i16; frames * k], rep)
        };
        let mut column = 0;
        while let Some(mut col) = rg.next_column().map_err(pq(path))? {
            match column {
                0 | 1 => {
                    let (v, k) = if column == 0 {
                        (&e.state, 13)
                    } else {
                        (&e.wrench, 6)
                    };
                    let (def, rep) = list_levels(k);
                    col.typed::<FloatType>()
                        .write_batch(v, Some(&def), Some(&rep))
                        .map_err(pq(path))?;
                }
                2 => {
                    col.typed::<FloatType>()
                        .write_batch(&e.timestamp, None, None)
                        .map_err(pq(path))?;
                }
                _ => {
                    let v = match column {
                        3 => &e.frame_index,
                        4 => &e.episode_index,
                        5 => &e.index,
                        _ => &vec![0i64; frames],
                    };
                    col.typed::<Int64Type>()
                        .write_batch(v, None, None)
                        .map_err(pq(path))?;
                }
            }
            col.close().map_err(pq(path))?;
            column += 1;
        }
        rg.close().map_err(pq(path))?;
        w.close().map_err(pq(path))?;
    }
    crate::npz::write_atomic(path, &bytes)?;
    Ok(())
}

/// Export every toss of the dataset in `data` to a LeRobot-style dataset in `out` (which must
/// not exist yet: an export is never mixed into another).
pub fn export(data: &Path, out: &Path) -> Result<Exported, DataError> {
    if out.exists() {
        return Err(DataError::Invalid(format!(
            "{}: already exists; choose a new output directory",
            out.display()
        )));
    }
    let d = TossData::load(data, Subset::All)?;
    let m = &d.manifest;
    let fps = m.sim_config.sensor.sync_rate_hz;
    let frames = d.sync_t_s.len();
    let n = d.len();
    // Write into a temporary directory beside `out` and rename it into place at the end, so an
    // interrupted export leaves no partial dataset.
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(io(&parent))?;
    let tmp = tempfile::Builder::new()
        .prefix(".tossnet-export-")
        .tempdir_in(&parent)
        .map_err(io(&parent))?;
    let root = tmp.path();
    let meta = root.join("meta");
    std::fs::create_dir_all(&meta).map_err(io(&meta))?;
    let names = m.object_names();
    let t0 = d.sync_t_s.first().copied().unwrap_or(0.0);
    let mut episodes = String::new();
    for i in 0..n {
        let chunk = root.join(format!("data/chunk-{:03}", i / CHUNK_SIZE));
        if i % CHUNK_SIZE == 0 {
            std::fs::create_dir_all(&chunk).map_err(io(&chunk))?;
        }
        let sync = d.sync().row(i);
        let (mut state, mut wrench) = (Vec::with_capacity(13 * frames), Vec::new());
        for row in sync.chunks_exact(19) {
            state.extend_from_slice(&row[..13]);
            wrench.extend_from_slice(&row[13..19]);
        }
        let e = Episode {
            state,
            wrench,
            timestamp: d.sync_t_s.iter().map(|t| t - t0).collect(),
            frame_index: (0..frames as i64).collect(),
            episode_index: vec![i as i64; frames],
            index: (0..frames).map(|f| (i * frames + f) as i64).collect(),
        };
        write_episode(&chunk.join(format!("episode_{i:06}.parquet")), &e)?;
        let row3 = |v: &[f32]| {
            v.chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect::<Vec<_>>()
        };
        let object = d.object_id().row(i)[0] as usize;
        let line = serde_json::json!({
            "episode_index": i,
            "tasks": ["toss the held object"],
            "length": frames,
            "toss_index": d.indices[i],
            "object": names.get(object),
            "flight_t_s": d.traj_t_s,
            "flight_com_world_m": row3(d.traj_pos().row(i)),
            "flight_rotvec_world_rad": row3(d.traj_rotvec().row(i)),
        });
        episodes += &line.to_string();
        episodes.push('\n');
    }
    let write = |name: &str, text: &str| -> Result<(), DataError> {
        let p = meta.join(name);
        std::fs::write(&p, text).map_err(io(&p))
    };
    write("episodes.jsonl", &episodes)?;
    write(
        "tasks.jsonl",
        "{\"task_index\": 0, \"task\": \"toss the held object\"}\n",
    )?;
    let split = crate::splits::default_split(m.n_tosses, m.seed);
    let splits = serde_json::json!({ "train": split.train, "val": split.val, "test": split.test });
    write("tossnet_splits.json", &splits.to_string())?;
    let vec_feature = |names: &[&str]| serde_json::json!({ "dtype": "float32", "shape": [names.len()], "names": names });
    let info = serde_json::json!({
        "codebase_version": CODEBASE_VERSION,
        "robot_type": "ur5_robotiq_2f85_mini45",
        "total_episodes": n,
        "total_frames": n * frames,
        "total_tasks": 1,
        "total_videos": 0,
        "total_chunks": n.div_ceil(CHUNK_SIZE),
        "chunks_size": CHUNK_SIZE,
        "fps": fps,
        "splits": { "train": format!("0:{n}") },
        "data_path": "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet",
        "video_path": null,
        "features": {
            "observation.state": vec_feature(&["x", "y", "z", "qw", "qx", "qy", "qz", "vx", "vy", "vz", "wx", "wy", "wz"]),
            "observation.wrench": vec_feature(&["fx", "fy", "fz", "tx", "ty", "tz"]),
            "timestamp": { "dtype": "float32", "shape": [1], "names": null },
            "frame_index": { "dtype": "int64", "shape": [1], "names": null },
            "episode_index": { "dtype": "int64", "shape": [1], "names": null },
            "index": { "dtype": "int64", "shape": [1], "names": null },
            "task_index": { "dtype": "int64", "shape": [1], "names": null },
        },
        "tossnet": { "source": data, "preset": m.preset.name(), "seed": m.seed, "generator": m.generator },
    });
    write(
        "info.json",
        &serde_json::to_string_pretty(&info).map_err(|e| DataError::Invalid(e.to_string()))?,
    )?;
    let kept = tmp.keep();
    std::fs::rename(&kept, out).map_err(io(out))?;
    Ok(Exported {
        episodes: n,
        frames: n * frames,
        fps,
    })
}
