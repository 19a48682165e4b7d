//! Dataset presets of the paper (Sec. IV-A) and their deterministic, resumable generation.

use crate::npz::{read_npz, NpzError};
use crate::schema::SCHEMA;
use crate::shard::{shard_arrays, TossMeta};
use crate::splits::write_splits;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tossnet_sim::grasp::{sample_grasps, GraspSet};
use tossnet_sim::object::{ObjectLibrary, ObjectSet, ObjectSpec};
use tossnet_sim::rng::Rng;
use tossnet_sim::toss::{simulate_toss, TossError};
use tossnet_sim::SimConfig;

/// Version of the file layout; bump on any change of arrays or manifest fields.
/// - 1: until 2026-12-15.
/// - 5: `ft_after_t_s`, `ft_after_wrench` (the F/T stream after the open command, with the
///   load drop); the other arrays of a simulated dataset are unchanged.
/// - 4: the manifest's `absent` list and the `recording` preset (tosses imported from a real
///   robot's recordings, [`crate::recording`]); simulated datasets are unchanged.
/// - 3: `gripper_width_m` (the finger opening the gripper reports); version 2 files lack it.
/// - 2: the `separation_*` arrays and `recontact` (the opening gripper); version 1 files
///   still load (they have none of these; their release was instant).
pub const SCHEMA_VERSION: u32 = 5;

/// The oldest layout this build reads.
pub const OLDEST_SCHEMA_VERSION: u32 = 1;

tossnet_sim::named! {
    /// The paper's simulated datasets.
    pub enum Preset as "preset" {
        /// M_s: one cuboid, one fixed grasp, random release position/velocity (10 K).
        Ms = "M_s",
        /// G_s: one cuboid, random grasps and motions (20 K).
        Gs = "G_s",
        /// O_s: the 20 seen objects, random grasps and motions (20 K).
        Os = "O_s",
        /// The 11 unseen objects (400), for evaluation only.
        Unseen = "unseen",
        /// Tosses imported from a real robot's recordings (`tossnet import`), not simulated.
        Recording = "recording",
    }
}

impl Preset {
    /// Number of tosses in the paper.
    pub fn default_count(&self) -> usize {
        match self {
            Self::Ms => 10_000,
            Self::Gs | Self::Os => 20_000,
            Self::Unseen => 400,
            Self::Recording => 0,
        }
    }
    /// The objects this preset tosses.
    pub fn objects<'a>(&self, lib: &'a ObjectLibrary) -> Result<Vec<&'a ObjectSpec>, DataError> {
        let objs = match self {
            Self::Ms | Self::Gs => vec![lib.get("cuboid").map_err(tossnet_sim::SimError::from)?],
            Self::Os => lib.by_set(ObjectSet::Seen),
            Self::Unseen => lib.by_set(ObjectSet::Unseen),
            Self::Recording => return Err(DataError::Invalid(
                "preset recording: recorded tosses are imported (`tossnet import`), not simulated"
                    .into(),
            )),
        };
        if objs.is_empty() {
            return Err(DataError::Invalid(format!(
                "preset {}: the object library has no objects for it",
                self.name()
            )));
        }
        Ok(objs)
    }
    /// M_s holds one fixed grasp with one grip force; the others randomise both.
    pub fn fixed_grasp(&self) -> bool {
        matches!(self, Self::Ms)
    }
}

/// Options of one generation run.
#[derive(Clone, Debug)]
pub struct GenerateOptions {
    /// Which dataset.
    pub preset: Preset,
    /// Number of tosses.
    pub n: usize,
    /// Seed: same seed and parameters give byte-identical files.
    pub seed: u64,
    /// Output directory.
    pub out: PathBuf,
    /// Tosses per shard file.
    pub shard_size: usize,
    /// Simulator parameters.
    pub sim: SimConfig,
    /// Object library.
    pub library: ObjectLibrary,
    /// Only these shards (indices into the manifest's shard list), for one task of a job
    /// array; None: all. The files are the same bytes as in a full run; [`merge`] joins parts.
    pub shards: Option<std::ops::Range<usize>>,
}

impl GenerateOptions {
    /// `n` tosses of `preset` into `out`: seed 0, 500 tosses per shard, the default simulator
    /// and the built-in objects, every shard.
    pub fn new(preset: Preset, n: usize, out: impl Into<PathBuf>) -> Self {
        Self {
            preset,
            n,
            seed: 0,
            out: out.into(),
            shard_size: 500,
            sim: SimConfig::default(),
            library: ObjectLibrary::builtin(),
            shards: None,
        }
    }
    /// With another seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }
    /// With another shard size.
    pub fn with_shard_size(mut self, shard_size: usize) -> Self {
        self.shard_size = shard_size;
        self
    }
    /// With other simulator parameters.
    pub fn with_sim(mut self, sim: SimConfig) -> Self {
        self.sim = sim;
        self
    }
    /// With another object library.
    pub fn with_library(mut self, library: ObjectLibrary) -> Self {
        self.library = library;
        self
    }
    /// Only shards `shards` (one task of a job array).
    pub fn with_shards(mut self, shards: Option<std::ops::Range<usize>>) -> Self {
        self.shards = shards;
        self
    }

    /// Tosses this run makes: all, or those of [`Self::shards`].
    pub fn tosses_to_make(&self) -> usize {
        let size = self.shard_size.max(1);
        let all = 0..self.n.div_ceil(size);
        let r = self.shards.clone().unwrap_or(all.clone());
        (r.start.min(all.end)..r.end.min(all.end))
            .map(|s| size.min(self.n - s * size))
            .sum()
    }
}

/// Errors of dataset generation and loading; each names the file or field.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// I/O on a path.
    #[error("{path}: {cause}")]
    Io {
        /// Path.
        path: PathBuf,
        /// Cause.
        /// (Not the error's `source()`: it is in the message already, and a chain would
        /// print it twice.)
        cause: std::io::Error,
    },
    /// npz encoding or decoding.
    #[error(transparent)]
    Npz(#[from] NpzError),
    /// The simulator refused (configuration, objects, grasps).
    #[error(transparent)]
    Sim(#[from] tossnet_sim::SimError),
    /// Invalid request or data.
    #[error("{0}")]
    Invalid(String),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> DataError + '_ {
    move |source| DataError::Io {
        path: path.to_path_buf(),
        cause: source,
    }
}

/// One shard as listed in the manifest.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ShardInfo {
    /// File name inside the dataset directory.
    pub file: String,
    /// Global index of its first toss.
    pub first_toss: usize,
    /// Tosses in it.
    pub count: usize,
}

fn recorded_sim_config<'de, D: serde::Deserializer<'de>>(d: D) -> Result<SimConfig, D::Error> {
    let value = serde_json::Value::deserialize(d)?;
    SimConfig::from_recorded(value).map_err(serde::de::Error::custom)
}

/// `manifest.json`: everything needed to interpret (and regenerate) the dataset.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Manifest {
    /// File layout version.
    pub schema_version: u32,
    /// Generator.
    pub generator: String,
    /// Preset name.
    pub preset: Preset,
    /// Seed.
    pub seed: u64,
    /// Tosses.
    pub n_tosses: usize,
    /// Tosses per shard.
    pub shard_size: usize,
    /// "complete" or "incomplete" (generation interrupted; re-run the same command).
    pub status: String,
    /// Simulator parameters (fields added since read as the simulator did before them:
    /// [`SimConfig::from_recorded`]).
    #[serde(deserialize_with = "recorded_sim_config")]
    pub sim_config: SimConfig,
    /// Objects of the preset in object_id order, with their computed mass properties.
    pub objects: serde_json::Value,
    /// Verified grasps per object (same order as objects).
    pub grasp_sets: Vec<GraspSet>,
    /// Fixed grip force of M_s, if any.
    pub fixed_grip_force_n: Option<f64>,
    /// Array name → [shape, dtype, unit, meaning], from [`crate::schema::SCHEMA`].
    pub arrays: serde_json::Value,
    /// Shards.
    pub shards: Vec<ShardInfo>,
    /// Arrays of the contract this dataset does not have: a recording has no simulator-only
    /// quantity (the plan, the residual F/T bias, the separation state, …); empty for
    /// simulated datasets (and then not written).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub absent: Vec<String>,
}

impl Manifest {
    /// The simulator's physics revision that made the dataset (from `generator`, "…, physics
    /// revision N"); None for data the simulator did not make (an imported recording).
    pub fn physics_revision(&self) -> Option<u32> {
        let (_, tail) = self.generator.rsplit_once("physics revision ")?;
        tail.trim().parse().ok()
    }

    /// The manifest of tosses of `objects` (in object_id order, with their verified grasp
    /// sets) made with `sim`: no shards yet, seed 0, "incomplete". [`generate`] fills in the
    /// rest; the applications describe their in-memory tosses with it.
    pub fn describe(
        preset: Preset,
        sim: &SimConfig,
        objects: &[&ObjectSpec],
        grasp_sets: Vec<GraspSet>,
    ) -> Result<Self, DataError> {
        let arrays: serde_json::Map<String, serde_json::Value> = SCHEMA
            .iter()
            .map(|a| {
                let spec = serde_json::json!([a.shape_symbol(), a.dtype.name(), a.unit, a.meaning]);
                (a.name.to_string(), spec)
            })
            .collect();
        Ok(Manifest {
            schema_version: SCHEMA_VERSION,
            generator: format!(
                "tossnet-data {}, physics revision {}",
                env!("CARGO_PKG_VERSION"),
                tossnet_sim::PHYSICS_REVISION
            ),
            preset,
            seed: 0,
            n_tosses: 0,
            shard_size: 1,
            status: "incomplete".into(),
            sim_config: sim.clone(),
            objects: serde_json::to_value(objects)
                .map_err(|e| DataError::Invalid(e.to_string()))?,
            grasp_sets,
            fixed_grip_force_n: None,
            arrays: serde_json::Value::Object(arrays),
            shards: Vec::new(),
            absent: Vec::new(),
        })
    }

    /// The object names, by `object_id` ("?" where the manifest has none).
    pub fn object_names(&self) -> Vec<String> {
        self.objects
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|o| o["name"].as_str().unwrap_or("?").to_string())
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Read and check `DIR/manifest.json`.
    pub fn load(dir: &Path) -> Result<Self, DataError> {
        let path = dir.join("manifest.json");
        let text = std::fs::read_to_string(&path).map_err(io(&path))?;
        let m: Manifest = serde_json::from_str(&text)
            .map_err(|e| DataError::Invalid(format!("{}: {e}", path.display())))?;
        if !(OLDEST_SCHEMA_VERSION..=SCHEMA_VERSION).contains(&m.schema_version) {
            return Err(DataError::Invalid(format!(
                "{}: schema_version {} not supported (this build reads {OLDEST_SCHEMA_VERSION} to {SCHEMA_VERSION})",
                path.display(),
                m.schema_version
            )));
        }
        Ok(m)
    }
}

/// Write `bytes` to `path` atomically ([`crate::npz::write_atomic`]: a uniquely named temporary
/// file in the same directory, so job-array tasks writing the same manifest never share one).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), DataError> {
    Ok(crate::npz::write_atomic(path, bytes)?)
}

/// Grasp/force redraws allowed for one toss before generation fails.
const MAX_REDRAWS: usize = 20;

/// Per-object rng stream for grasp sampling, disjoint from the per-toss streams.
const GRASP_STREAM: u64 = 1 << 62;

/// Sample the verified grasp sets of the preset's objects (deterministic by seed).
pub fn grasp_sets(
    objects: &[&ObjectSpec],
    sim: &SimConfig,
    seed: u64,
) -> Result<Vec<GraspSet>, DataError> {
    objects
        .par_iter()
        .enumerate()
        .map(|(i, o)| {
            let mut rng = Rng::derive(seed, GRASP_STREAM + i as u64);
            sample_grasps(o, &sim.grasp, &mut rng).map_err(DataError::from)
        })
        .collect()
}

/// Generate (or finish) a dataset; `on_toss` is called once per simulated toss.
pub fn generate(
    opts: &GenerateOptions,
    on_toss: &(dyn Fn() + Sync),
) -> Result<Manifest, DataError> {
    opts.sim
        .validate()
        .map_err(|e| DataError::Invalid(format!("config: {e}")))?;
    if opts.n == 0 {
        return Err(DataError::Invalid(
            "the toss count must be at least 1".into(),
        ));
    }
    if opts.shard_size == 0 {
        return Err(DataError::Invalid(
            "the shard size must be at least 1".into(),
        ));
    }
    let n_shards = opts.n.div_ceil(opts.shard_size);
    if let Some(r) = &opts.shards {
        if r.start >= r.end || r.end > n_shards {
            return Err(DataError::Invalid(format!(
                "shards {}..{}: not a non-empty range within the dataset's {n_shards} shards (0..{n_shards})",
                r.start, r.end
            )));
        }
    }
    let objects = opts.preset.objects(&opts.library)?;
    std::fs::create_dir_all(&opts.out).map_err(io(&opts.out))?;
    let grasps = grasp_sets(&objects, &opts.sim, opts.seed)?;
    let fixed_force = opts.preset.fixed_grasp().then(|| {
        let r = opts.sim.grasp.grip_force_n;
        0.5 * (r.lo + r.hi)
    });
    let shards: Vec<ShardInfo> = (0..n_shards)
        .map(|s| ShardInfo {
            file: format!("shard_{s:05}.npz"),
            first_toss: s * opts.shard_size,
            count: opts.shard_size.min(opts.n - s * opts.shard_size),
        })
        .collect();
    let mut manifest = Manifest::describe(opts.preset, &opts.sim, &objects, grasps)?;
    manifest.seed = opts.seed;
    manifest.n_tosses = opts.n;
    manifest.shard_size = opts.shard_size;
    manifest.fixed_grip_force_n = fixed_force;
    manifest.shards = shards.clone();
    let manifest_path = opts.out.join("manifest.json");
    if manifest_path.exists() {
        // Resume only a run with identical parameters; anything else would mix datasets.
        let old = Manifest::load(&opts.out)?;
        if !same_dataset(&old, &manifest) {
            return Err(DataError::Invalid(format!(
                "{}: holds a dataset made with other parameters; choose another output directory",
                manifest_path.display()
            )));
        }
    }
    let json =
        serde_json::to_vec_pretty(&manifest).map_err(|e| DataError::Invalid(e.to_string()))?;
    write_atomic(&manifest_path, &json)?;

    let wanted = opts.shards.clone().unwrap_or(0..n_shards);
    for shard in &shards[wanted.clone()] {
        let path = opts.out.join(&shard.file);
        if shard_complete(&path, shard.count) {
            for _ in 0..shard.count {
                on_toss();
            }
            continue;
        }
        let records: Result<Vec<_>, DataError> = (shard.first_toss..shard.first_toss + shard.count)
            .into_par_iter()
            .map(|i| {
                let mut rng = Rng::derive(opts.seed, i as u64);
                let object_id = rng.below(objects.len());
                let set = &manifest.grasp_sets[object_id];
                let obj = objects[object_id];
                // A grasp/force pair that keeps dropping the object is redrawn (a real robot
                // would regrasp); M_s has one fixed pair, so there it is an error.
                let mut redraws = 0;
                let (grasp_id, rec) = loop {
                    let (grasp_id, force) = match fixed_force {
                        Some(f) => (0, f),
                        None => (
                            rng.below(set.grasps.len()),
                            opts.sim.grasp.grip_force_n.sample(&mut rng),
                        ),
                    };
                    match simulate_toss(&opts.sim, obj, &set.grasps[grasp_id], force, &mut rng) {
                        Ok(rec) => break (grasp_id, rec),
                        Err(TossError::Dropped { .. })
                            if fixed_force.is_none() && redraws < MAX_REDRAWS =>
                        {
                            redraws += 1
                        }
                        Err(e) => {
                            return Err(DataError::Invalid(format!(
                                "toss {i} (object '{}'): {e}",
                                obj.name
                            )))
                        }
                    }
                };
                on_toss();
                let meta = TossMeta {
                    toss_index: i as u64,
                    object_id,
                    grasp_id,
                };
                Ok((meta, rec, obj.mass.clone()))
            })
            .collect();
        let w = shard_arrays(&records?)?;
        w.write_atomic(&path)?;
    }
    if wanted != (0..n_shards) {
        // A part of a job array: the manifest stays "incomplete" until `merge`.
        return Ok(manifest);
    }
    finish(&opts.out, manifest)
}

/// Splits and the manifest marked complete: the last step of a generation or a merge.
fn finish(out: &Path, mut manifest: Manifest) -> Result<Manifest, DataError> {
    write_splits(out, manifest.n_tosses, manifest.seed)?;
    manifest.status = "complete".into();
    let json =
        serde_json::to_vec_pretty(&manifest).map_err(|e| DataError::Invalid(e.to_string()))?;
    write_atomic(&out.join("manifest.json"), &json)?;
    Ok(manifest)
}

/// Whether two manifests describe the same dataset (every field but the status).
fn same_dataset(a: &Manifest, b: &Manifest) -> bool {
    let key = |m: &Manifest| {
        let mut m = m.clone();
        m.status = String::new();
        serde_json::to_string(&m).unwrap_or_default()
    };
    key(a) == key(b)
}

/// Join the parts of a dataset generated with [`GenerateOptions::shards`] (one directory per
/// job-array task, or one shared directory) into `out`: every part must hold the same
/// manifest, every shard must be complete in at least one part, and a shard found in several
/// parts must be the same bytes in each. Shards are copied into `out` (which may be one of
/// the parts); the splits and the complete manifest are written last.
pub fn merge(parts: &[PathBuf], out: &Path) -> Result<Manifest, DataError> {
    let Some(first) = parts.first() else {
        return Err(DataError::Invalid(
            "merge: no part directories given".into(),
        ));
    };
    let manifest = Manifest::load(first)?;
    for p in &parts[1..] {
        if !same_dataset(&Manifest::load(p)?, &manifest) {
            return Err(DataError::Invalid(format!(
                "{}: a part of another dataset than {} (the manifests differ)",
                p.join("manifest.json").display(),
                first.join("manifest.json").display()
            )));
        }
    }
    if out.join("manifest.json").exists() && !same_dataset(&Manifest::load(out)?, &manifest) {
        return Err(DataError::Invalid(format!(
            "{}: holds another dataset; choose a new output directory",
            out.join("manifest.json").display()
        )));
    }
    // Check everything before writing anything.
    let mut sources = Vec::with_capacity(manifest.shards.len());
    for shard in &manifest.shards {
        let holders: Vec<PathBuf> = parts
            .iter()
            .map(|p| p.join(&shard.file))
            .filter(|f| shard_complete(f, shard.count))
            .collect();
        let Some(src) = holders.first() else {
            return Err(DataError::Invalid(format!(
                "{}: complete in none of the parts",
                shard.file
            )));
        };
        let bytes = std::fs::read(src).map_err(io(src))?;
        for other in &holders[1..] {
            if std::fs::read(other).map_err(io(other))? != bytes {
                return Err(DataError::Invalid(format!(
                    "{}: differs from {} (parts of one dataset are the same bytes)",
                    other.display(),
                    src.display()
                )));
            }
        }
        sources.push(src.clone());
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    let json =
        serde_json::to_vec_pretty(&manifest).map_err(|e| DataError::Invalid(e.to_string()))?;
    write_atomic(&out.join("manifest.json"), &json)?;
    for (shard, src) in manifest.shards.iter().zip(&sources) {
        let dst = out.join(&shard.file);
        let bytes = std::fs::read(src).map_err(io(src))?;
        if !dst.exists() || std::fs::read(&dst).map_err(io(&dst))? != bytes {
            write_atomic(&dst, &bytes)?;
        }
    }
    finish(out, manifest)
}

/// A shard file that reads back with the expected number of tosses.
fn shard_complete(path: &Path, count: usize) -> bool {
    match read_npz(path) {
        Ok(a) => a
            .get(crate::schema::array::toss_index.name)
            .is_some_and(|t| t.shape == [count]),
        Err(_) => false,
    }
}
