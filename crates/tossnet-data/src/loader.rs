//! Loading tosses back from a dataset directory for training and evaluation.
//!
//! Everything the models read is gathered into flat row-major f32 arrays (one row per toss),
//! with the per-toss shapes recorded once. Only the arrays models and metrics use are loaded.

use crate::dataset::{DataError, Manifest};
use crate::npz::{read_npz, NpyArray};
use crate::schema::{array, ArraySpec};
use crate::splits::{default_split, fold_split, Split};
use std::path::{Path, PathBuf};

/// The arrays a [`TossData`] holds: one accessor each, generated from the contract
/// ([`crate::schema::array`]), so a misspelt name does not compile.
macro_rules! columns {
    (required: $($r:ident),* $(,)?; optional: $($o:ident),* $(,)?;) => {
        /// The loaded arrays, one field per array of the contract that models read.
        #[derive(Clone, Debug, Default, PartialEq)]
        pub struct Columns {
            $(#[doc = concat!("`", stringify!($r), "`: see [`crate::schema::array::", stringify!($r), "`].")]
            pub $r: Column,)*
            $(#[doc = concat!("`", stringify!($o), "`, in datasets of schema ≥ its `since_schema`: see [`crate::schema::array::", stringify!($o), "`].")]
            pub $o: Option<Column>,)*
        }

        /// Arrays every dataset has, loaded for every toss.
        pub const LOADED: &[&ArraySpec] = &[$(&array::$r),*];
        /// Arrays loaded when the dataset has them (a newer schema).
        pub const OPTIONAL: &[&ArraySpec] = &[$(&array::$o),*];

        impl TossData {
            $(#[doc = concat!("`", stringify!($r), "`: see [`crate::schema::array::", stringify!($r), "`].")]
            pub fn $r(&self) -> &Column {
                &self.arrays.$r
            })*
            $(#[doc = concat!("`", stringify!($o), "` if the dataset has it: see [`crate::schema::array::", stringify!($o), "`].")]
            pub fn $o(&self) -> Option<&Column> {
                self.arrays.$o.as_ref()
            })*
        }

        impl Columns {
            /// Every loaded array with its spec, in the contract's order of [`LOADED`] then
            /// [`OPTIONAL`] (those the dataset has).
            pub fn each(&self) -> Vec<(&'static ArraySpec, &Column)> {
                let mut v: Vec<(&'static ArraySpec, &Column)> =
                    vec![$((&array::$r, &self.$r)),*];
                $(if let Some(c) = &self.$o {
                    v.push((&array::$o, c));
                })*
                v
            }
            fn required_mut(&mut self, spec: &ArraySpec) -> &mut Column {
                match spec.name {
                    $(stringify!($r) => &mut self.$r,)*
                    other => unreachable!("'{other}' is not a loaded array"),
                }
            }
            fn optional_mut(&mut self, spec: &ArraySpec) -> &mut Option<Column> {
                match spec.name {
                    $(stringify!($o) => &mut self.$o,)*
                    other => unreachable!("'{other}' is not an optional array"),
                }
            }
        }
    };
}

columns! {
    required: robot_t_s, robot_pose, robot_twist, ft_t_s, ft_wrench, sync, traj_pos,
        traj_rotvec, traj_delta_rotvec, traj_valid, release_tcp_pose, release_tcp_twist,
        grasp_object_in_gripper, com_in_object_m, mass_kg, inertia_com_object_kg_m2,
        release_com_world, release_object_quat_world, release_com_velocity_world,
        release_angular_velocity_world, object_id, object_in_gripper_release,
        slip_translation_m, slip_rotation_rad;
    optional: gripper_width_m, ft_after_t_s, ft_after_wrench;
}

/// One loaded array: f32 rows of `row_shape` each (booleans become 0/1, ids become f32).
#[derive(Clone, Debug, Default, PartialEq)]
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
    /// The arrays, one field each.
    pub arrays: Columns,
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
    /// The subset of the default split named `name` (`test`, `val`, `train`, `all`: the names
    /// `tossnet eval --split` and its `--json` files use); None for another name.
    pub fn named(name: &str) -> Option<Self> {
        Some(match name {
            "test" => Subset::Test,
            "val" => Subset::Val(None),
            "train" => Subset::Train(None),
            "all" => Subset::All,
            _ => return None,
        })
    }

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
        let mut arrays = Columns::default();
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
            let file = read_npz(&path)?;
            let get = |spec: &ArraySpec| -> Result<&NpyArray, DataError> {
                file.get(spec.name).ok_or_else(|| {
                    DataError::Invalid(format!("{}: missing array '{}'", path.display(), spec.name))
                })
            };
            if sync_t.is_empty() {
                sync_t = get(&array::sync_t_s)?.to_f32();
                traj_t = get(&array::traj_t_s)?.to_f32();
            }
            let first_shard = order.is_empty();
            let rows = &want[lo..hi];
            add_shard(&mut arrays, &file, &path, shard, rows, first_shard)?;
            order.extend_from_slice(rows);
        }
        for spec in OPTIONAL.iter().copied() {
            if arrays
                .optional_mut(spec)
                .as_ref()
                .is_some_and(|c| c.data.len() != order.len() * c.row_len())
            {
                return Err(DataError::Invalid(format!(
                    "{}: array '{}' is in some shards only",
                    dir.display(),
                    spec.name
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
            arrays,
        })
    }

    /// Tosses simulated in memory (the applications' mocked and executed throws) as a dataset
    /// shard of them would load: the same arrays, through the same contract checks, without
    /// files. `manifest` says how they were made ([`Manifest::describe`]); its toss count and
    /// shard list are set here.
    pub fn from_records(
        mut manifest: Manifest,
        records: &[(
            crate::shard::TossMeta,
            tossnet_sim::toss::TossRecord,
            tossnet_sim::object::MassProperties,
        )],
    ) -> Result<Self, DataError> {
        if records.is_empty() {
            return Err(DataError::Invalid("no tosses to load".into()));
        }
        let label = "(in-memory tosses)";
        let bytes = crate::shard::shard_arrays(records)?.to_bytes()?;
        let file = crate::npz::read_npz_bytes(&bytes, label)?;
        let n = records.len();
        let shard = crate::dataset::ShardInfo {
            file: label.into(),
            first_toss: 0,
            count: n,
        };
        manifest.n_tosses = n;
        manifest.shard_size = n;
        manifest.shards = vec![shard.clone()];
        manifest.status = "complete".into();
        let rows: Vec<usize> = (0..n).collect();
        let mut arrays = Columns::default();
        let path = Path::new(label);
        add_shard(&mut arrays, &file, path, &shard, &rows, true)?;
        let t = |spec: &ArraySpec| {
            file.get(spec.name).map(NpyArray::to_f32).ok_or_else(|| {
                DataError::Invalid(format!("{label}: missing array '{}'", spec.name))
            })
        };
        Ok(Self {
            dir: PathBuf::from(label),
            manifest,
            indices: rows,
            sync_t_s: t(&array::sync_t_s)?,
            traj_t_s: t(&array::traj_t_s)?,
            arrays,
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
}

/// Append the rows `rows` (global indices inside `shard`) of array `a` to `col`, checking its
/// row count, its per-toss shape against the other shards, and that it holds no NaN or Inf.
/// Append rows `rows` (global indices) of one shard's arrays, checked against the contract.
fn add_shard(
    arrays: &mut Columns,
    file: &std::collections::BTreeMap<String, NpyArray>,
    path: &Path,
    shard: &crate::dataset::ShardInfo,
    rows: &[usize],
    first_shard: bool,
) -> Result<(), DataError> {
    let get = |spec: &ArraySpec| -> Result<&NpyArray, DataError> {
        file.get(spec.name).ok_or_else(|| {
            DataError::Invalid(format!("{}: missing array '{}'", path.display(), spec.name))
        })
    };
    for spec in LOADED.iter().copied() {
        append(
            arrays.required_mut(spec),
            spec,
            get(spec)?,
            path,
            shard,
            rows,
        )?;
    }
    // An optional array: present in every loaded shard or in none.
    for spec in OPTIONAL.iter().copied() {
        let slot = arrays.optional_mut(spec);
        if let Some(a) = file
            .get(spec.name)
            .filter(|_| first_shard || slot.is_some())
        {
            append(
                slot.get_or_insert_with(Column::default),
                spec,
                a,
                path,
                shard,
                rows,
            )?;
        }
    }
    Ok(())
}

fn append(
    col: &mut Column,
    spec: &ArraySpec,
    a: &NpyArray,
    path: &Path,
    shard: &crate::dataset::ShardInfo,
    rows: &[usize],
) -> Result<(), DataError> {
    let name = spec.name;
    // The contract: dtype, rank and the fixed axes (the toss axis is checked below, the sample
    // counts across shards).
    let fixed_ok = spec
        .dims
        .iter()
        .zip(&a.shape)
        .all(|(d, &n)| !matches!(d, crate::schema::Dim::Fixed(k) if *k != n));
    if a.dtype_name() != spec.dtype.name() || a.shape.len() != spec.dims.len() || !fixed_ok {
        return Err(DataError::Invalid(format!(
            "{}: array '{name}' is {} {:?}, the dataset contract says {} {}",
            path.display(),
            a.dtype_name(),
            a.shape,
            spec.dtype.name(),
            spec.shape_symbol()
        )));
    }
    if a.shape.first() != Some(&shard.count) {
        return Err(DataError::Invalid(format!(
            "{}: array '{name}' has {:?} rows, manifest says {}",
            path.display(),
            a.shape.first(),
            shard.count
        )));
    }
    let row_shape = a.shape[1..].to_vec();
    if col.data.is_empty() && col.row_shape.is_empty() {
        col.row_shape = row_shape.clone();
    }
    if col.row_shape != row_shape {
        return Err(DataError::Invalid(format!(
            "{}: array '{name}' rows are {row_shape:?}, other shards have {:?}",
            path.display(),
            col.row_shape
        )));
    }
    let data = a.to_f32();
    if data.iter().any(|x| !x.is_finite()) {
        return Err(DataError::Invalid(format!(
            "{}: array '{name}' holds NaN or Inf",
            path.display()
        )));
    }
    let l: usize = row_shape.iter().product();
    for &i in rows {
        let r = i - shard.first_toss;
        col.data.extend_from_slice(&data[r * l..(r + 1) * l]);
    }
    Ok(())
}
