//! The files of a run directory, in one place.

use std::path::{Path, PathBuf};

/// A run directory: every file a run writes, and the layout of a cross-validated run (one
/// `fold-k` run directory per fold).
#[derive(Clone, Debug)]
pub struct RunDir {
    dir: PathBuf,
}

impl RunDir {
    /// The run directory `dir`.
    pub fn new(dir: &Path) -> Self {
        Self {
            dir: dir.to_path_buf(),
        }
    }
    /// The directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
    /// `RUN/config.json`.
    pub fn config(&self) -> PathBuf {
        self.dir.join("config.json")
    }
    /// `RUN/normalization.json`.
    pub fn normalization(&self) -> PathBuf {
        self.dir.join("normalization.json")
    }
    /// `RUN/model.safetensors`: the best checkpoint.
    pub fn best(&self) -> PathBuf {
        self.dir.join("model.safetensors")
    }
    /// `RUN/last.safetensors`: the latest epoch (for resuming).
    pub fn last(&self) -> PathBuf {
        self.dir.join("last.safetensors")
    }
    /// `RUN/state.json`.
    pub fn state(&self) -> PathBuf {
        self.dir.join("state.json")
    }
    /// `RUN/last.optim.bpk`: Adam's moments and step counts at the latest epoch (burnpack).
    pub fn optimizer(&self) -> PathBuf {
        self.dir.join("last.optim.bpk")
    }
    /// `RUN/last.optim.json`: which epoch the optimizer file holds and the parameter ids it
    /// is keyed by, in the model's visiting order.
    pub fn optimizer_ids(&self) -> PathBuf {
        self.dir.join("last.optim.json")
    }
    /// `RUN/gp.json`: e-GPR's fitted Gaussian processes.
    pub fn gp(&self) -> PathBuf {
        self.dir.join("gp.json")
    }
    /// `RUN/memory.json`: phys-TossNet's recall memory (the training tosses' fitted flights).
    pub fn memory(&self) -> PathBuf {
        self.dir.join("memory.json")
    }
    /// `RUN/identification.json`: phys-TossNet's payload identification settings.
    pub fn identification(&self) -> PathBuf {
        self.dir.join("identification.json")
    }
    /// The run of fold `k` of a cross-validated run: `RUN/fold-k`.
    pub fn fold(&self, k: usize) -> RunDir {
        RunDir::new(&self.dir.join(format!("fold-{k}")))
    }
    /// The folds of a cross-validated run that have been started (hold a `config.json`), in
    /// order; empty for a single run.
    pub fn folds(&self) -> Vec<RunDir> {
        (0..tossnet_data::splits::FOLDS)
            .map(|k| self.fold(k))
            .filter(|f| f.config().exists())
            .collect()
    }
    /// Whether the directory holds a run or the folds of one.
    pub fn exists(&self) -> bool {
        self.config().exists() || !self.folds().is_empty()
    }
}
