//! Loading tosses back from a dataset directory for training and evaluation.
//!
//! Everything the models read is gathered into flat row-major f32 arrays (one row per toss),
//! with the per-toss shapes recorded once. Only the arrays models and metrics use are loaded.

use crate::dataset::{DataError, Manifest};
use crate::npz::{read_npz, NpyArray};
use crate::splits::{default_split, fold_split, Split};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Names of the arrays a [`TossData`] holds, in this order.
pub const LOADED: &[&str] = &[
    "robot_t_s",
    "robot_pose",
    "robot_twist",
    "ft_t_s",
    "ft_wrench",
    "sync",
    "traj_pos",
    "traj_rotvec",
    "traj_delta_rotvec",
    "traj_valid",
    "release_tcp_pose",
    "release_tcp_twist",
    "grasp_object_in_gripper",
    "com_in_object_m",
    "mass_kg",
    "inertia_com_object_kg_m2",
    "release_com_world",
    "release_object_quat_world",
    "release_com_velocity_world",
    "release_angular_velocity_world",
    "object_id",
    "object_in_gripper_release",
    "slip_translation_m",
    "slip_rotation_rad",
];

/// Arrays loaded when the dataset has them (a newer schema): `gripper_width_m` (schema 3).
pub const OPTIONAL: &[&str] = &["gripper_width_m"];

/// One loaded array: f32 rows of `row_shape` each (booleans become 0/1, ids become f32).
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    /// Shape of one toss's slice (the leading toss axis removed).
    pub row_shape: Vec<usize>,
    /// Row-major data, `n × prod(row_shape)`.
    pub data: Vec<f32>,
}

impl Column {
    /// Elements per toss.
    pub fn row_len(&self) -> usize {
        self.row_shape.iter().product()
    }
    /// The slice of toss `i`.
    pub fn row(&self, i: usize) -> &[f32] {
        let l = self.row_len();
        &self.data[i * l..(i + 1) * l]
    }
}

/// A set of tosses in memory.
#[derive(Clone, Debug)]
pub struct TossData {
    /// Dataset directory.
    pub dir: PathBuf,
    /// The manifest.
    pub manifest: Manifest,
    /// Global toss indices, in row order.
    pub indices: Vec<usize>,
    /// Synchronized clock (shared by all tosses) [s].
    pub sync_t_s: Vec<f32>,
    /// Waypoint times [s].
    pub traj_t_s: Vec<f32>,
    /// Arrays by name (see [`LOADED`]).
    pub columns: BTreeMap<String, Column>,
}

/// Which tosses of a dataset to load.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Subset {
    /// Every toss.
    All,
    /// Training part of the default 70/20/10 split, or of fold k.
    Train(Option<usize>),
    /// Validation part.
    Val(Option<usize>),
    /// Test part (shared by all folds).
    Test,
}

impl Subset {
    /// Global indices of this subset for a dataset of `n` tosses made with `seed`.
    pub fn indices(&self, n: usize, seed: u64) -> Vec<usize> {
        let split = |fold: Option<usize>| -> Split {
            match fold {
                Some(k) => fold_split(n, seed, k),
                None => default_split(n, seed),
            }
        };
        match *self {
            Subset::All => (0..n).collect(),
            Subset::Train(f) => split(f).train,
            Subset::Val(f) => split(f).val,
            Subset::Test => default_split(n, seed).test,
        }
    }
}

fn to_f32(a: &NpyArray) -> Option<Vec<f32>> {
    use crate::npz::NpyData::*;
    Some(match &a.data {
        F32(v) => v.clone(),
        F64(v) => v.iter().map(|&x| x as f32).collect(),
        I32(v) => v.iter().map(|&x| x as f32).collect(),
        I64(v) => v.iter().map(|&x| x as f32).collect(),
        U8(v) => v.iter().map(|&x| x as f32).collect(),
        Bool(v) => v.iter().map(|&x| x as u8 as f32).collect(),
    })
}

impl TossData {
    /// Load `subset` of the dataset in `dir`.
    pub fn load(dir: &Path, subset: Subset) -> Result<Self, DataError> {
        let manifest = Manifest::load(dir)?;
        if manifest.status != "complete" {
            return Err(DataError::Invalid(format!(
                "{}: dataset is incomplete (generation was interrupted); re-run the same `tossnet simulate` command",
                dir.join("manifest.json").display()
            )));
        }
        let indices = subset.indices(manifest.n_tosses, manifest.seed);
        let mut columns: BTreeMap<String, Column> = BTreeMap::new();
        let (mut sync_t, mut traj_t) = (Vec::new(), Vec::new());
        let mut want = indices.clone();
        want.sort_unstable();
        let mut order: Vec<usize> = Vec::with_capacity(indices.len());
        for shard in &manifest.shards {
            let lo = want.partition_point(|&i| i < shard.first_toss);
            let hi = want.partition_point(|&i| i < shard.first_toss + shard.count);
            if lo == hi {
                continue;
            }
            let path = dir.join(&shard.file);
            let arrays = read_npz(&path)?;
            let get = |name: &str| -> Result<&NpyArray, DataError> {
                arrays.get(name).ok_or_else(|| {
                    DataError::Invalid(format!("{}: missing array '{name}'", path.display()))
                })
            };
            if sync_t.is_empty() {
                sync_t = to_f32(get("sync_t_s")?).unwrap_or_default();
                traj_t = to_f32(get("traj_t_s")?).unwrap_or_default();
            }
            let first_shard = order.is_empty();
            // An optional array: present in every loaded shard or in none.
            let optional: Vec<&str> = OPTIONAL
                .iter()
                .copied()
                .filter(|n| arrays.contains_key(*n) && (first_shard || columns.contains_key(*n)))
                .collect();
            for name in LOADED.iter().copied().chain(optional) {
                let a = get(name)?;
                if a.shape.first() != Some(&shard.count) {
                    return Err(DataError::Invalid(format!(
                        "{}: array '{name}' has {:?} rows, manifest says {}",
                        path.display(),
                        a.shape.first(),
                        shard.count
                    )));
                }
                let row_shape = a.shape[1..].to_vec();
                let data = to_f32(a).unwrap_or_default();
                if data.iter().any(|x| !x.is_finite()) {
                    return Err(DataError::Invalid(format!(
                        "{}: array '{name}' holds NaN or Inf",
                        path.display()
                    )));
                }
                let col = columns.entry(name.to_string()).or_insert_with(|| Column {
                    row_shape: row_shape.clone(),
                    data: Vec::new(),
                });
                if col.row_shape != row_shape {
                    return Err(DataError::Invalid(format!(
                        "{}: array '{name}' rows are {row_shape:?}, other shards have {:?}",
                        path.display(),
                        col.row_shape
                    )));
                }
                let l: usize = row_shape.iter().product();
                for &i in &want[lo..hi] {
                    let r = i - shard.first_toss;
                    col.data.extend_from_slice(&data[r * l..(r + 1) * l]);
                }
            }
            order.extend_from_slice(&want[lo..hi]);
        }
        for name in OPTIONAL {
            if columns
                .get(*name)
                .is_some_and(|c| c.data.len() != order.len() * c.row_len())
            {
                return Err(DataError::Invalid(format!(
                    "{}: array '{name}' is in some shards only",
                    dir.display()
                )));
            }
        }
        if order.len() != indices.len() {
            return Err(DataError::Invalid(format!(
                "{}: {} of {} requested tosses found in the shards",
                dir.display(),
                order.len(),
                indices.len()
            )));
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            manifest,
            indices: order,
            sync_t_s: sync_t,
            traj_t_s: traj_t,
            columns,
        })
    }

    /// Number of tosses.
    pub fn len(&self) -> usize {
        self.indices.len()
    }

    /// True when no toss was loaded.
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }

    /// Column `name` (one of [`LOADED`]).
    pub fn column(&self, name: &str) -> &Column {
        &self.columns[name]
    }
    /// One of the [`OPTIONAL`] arrays, if the dataset has it.
    pub fn optional_column(&self, name: &str) -> Option<&Column> {
        self.columns.get(name)
    }
}
