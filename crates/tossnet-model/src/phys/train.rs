//! Training and using phys-TossNet runs: the same run directory, loss (Eq. 4 on the normalized
//! residual targets), epoch loop and checkpoints as TossNet (`training::fit`), with the
//! identification features and the decoder context added to the inputs.

use super::data::{contexts, identification, IdentifySetup, CONTEXT_DIM};
use super::flight::{Grid, TossContext, PARAMS};
use super::model::PhysTossNet;
use super::recall::{priors, Memory};
use crate::baseline::{nominal_separation_s, Trajectory};
use crate::data::batch::{batch, prepare, Prepared};
use crate::data::features::{
    build, targets_to_frame, to_trajectory_in, Features, InputWindow, OUT_DIM,
};
use crate::data::normalization::Normalization;
use crate::metrics::TossErrors;
use crate::train::checkpoint::{load_weights, write_json};
use crate::train::fit::{begin, Begun};
use crate::train::{fit, EpochLog, RunDir, TrainConfig, TrainState};
use crate::ModelError;
use burn::prelude::*;
use std::path::Path;
use tossnet_data::loader::{Subset, TossData};

/// The decoder's grid of a run normalized by `norm`.
pub fn grid(cfg: &TrainConfig, norm: &Normalization) -> Grid {
    Grid {
        t_s: norm.traj_t_s.iter().map(|&t| t as f64).collect(),
        dt_s: cfg.model.phys.flight_dt_s,
        frame: norm.residual_frame,
    }
}

/// Features of `data` with the identification features (by `setup`) set.
fn features(
    data: &TossData,
    win: InputWindow,
    setup: &IdentifySetup,
) -> Result<Features, ModelError> {
    let mut f = build(data, win)?;
    f.statics = identification(data, setup);
    Ok(f)
}

/// Normalized inputs of `f` with the (unnormalized) decoder context, with priors `prior`, as
/// the last stream.
fn prepared(
    f: Features,
    cfg: &TrainConfig,
    norm: &Normalization,
    prior: &[[f32; PARAMS]],
) -> Prepared {
    let ctx = contexts(&f, norm.separation_s, prior);
    let mut p = prepare(f, &cfg.model, norm);
    p.inputs.push((ctx, 1, CONTEXT_DIM));
    p
}

fn init(cfg: &TrainConfig, norm: &Normalization, device: &Device) -> PhysTossNet {
    cfg.model.phys.init(
        &cfg.model,
        grid(cfg, norm),
        &norm.target.mean,
        &norm.target.std,
        device,
    )
}

/// Train (or resume) a phys-TossNet run in `run_dir` on the dataset in `data_dir`.
pub fn train(
    data_dir: &Path,
    run_dir: &Path,
    cfg: &TrainConfig,
    on_step: &mut dyn FnMut(usize, usize, f64),
    on_epoch: &mut dyn FnMut(&EpochLog),
) -> Result<TrainState, ModelError> {
    if crate::backend::name() != "flex (CPU)" {
        return Err(ModelError::Run(format!(
            "phys-tossnet trains on the flex CPU backend only (its flight operation has no {} \
             kernel); build without the GPU feature",
            crate::backend::name()
        )));
    }
    if cfg.model.variant.over_analytical() {
        return Err(ModelError::Run(
            "phys-tossnet: residuals over the Analytical flight are not supported".into(),
        ));
    }
    let files = RunDir::new(run_dir);
    let (state, train_data, val_data, win) = match begin(data_dir, &files, cfg)? {
        Begun::Finished(state) => return Ok(state),
        Begun::Start(s) => (s.state, s.train, s.val, s.window),
    };
    let setup = IdentifySetup::with_window(&train_data, win.window_s);
    let mut ftr = features(&train_data, win, &setup)?;
    let mut fva = features(&val_data, win, &setup)?;
    let traj_t_s = train_data.traj_t_s.clone();
    let frame = cfg.target_frame();
    targets_to_frame(&mut ftr, &traj_t_s, frame);
    targets_to_frame(&mut fva, &traj_t_s, frame);
    let separation_s = nominal_separation_s(&train_data);
    drop((train_data, val_data));
    // The recall memory: the training tosses' labels inverted (kept in the run, so that a
    // resumed run does not invert again; it is the same whenever it is built).
    let (memory, built) = if !cfg.model.phys.recall {
        (None, false)
    } else if files.memory().exists() {
        (Some(read_memory(&files.memory())?), false)
    } else {
        (Some(build_memory(&ftr, &traj_t_s, cfg, separation_s)), true)
    };
    let (drop, seed) = (cfg.model.phys.recall_dropout, cfg.optimizer.seed);
    let prior_tr = priors(memory.as_ref(), &mut ftr.statics, true, drop, seed);
    let prior_va = priors(memory.as_ref(), &mut fva.statics, false, drop, seed ^ 1);
    let mut norm = Normalization::fit(&ftr, &traj_t_s, &cfg.model);
    norm.residual_frame = frame;
    norm.ft_tool = win.ft_tool;
    norm.release = win.release;
    norm.separation_s = separation_s;
    let train_p = prepared(ftr, cfg, &norm, &prior_tr);
    let val_p = prepared(fva, cfg, &norm, &prior_va);
    crate::train::checkpoint::save_run(&files, cfg, &norm)?;
    write_json(&files.identification(), &setup)?;
    if let Some(m) = memory.as_ref().filter(|_| built) {
        // Compact: one entry per training toss.
        let path = files.memory();
        let bytes = serde_json::to_vec(m).map_err(|e| ModelError::file(&path, e))?;
        tossnet_data::dataset::write_atomic(&path, &bytes)?;
    }
    let device = crate::backend::device().autodiff();
    device.seed(cfg.optimizer.seed);
    let model = init(cfg, &norm, &device);
    fit(
        model,
        &train_p,
        &val_p,
        &cfg.loop_config(),
        &files,
        state,
        on_step,
        on_epoch,
    )
}

/// A trained phys-TossNet run ready for inference (CPU, f32).
pub struct PhysRun {
    /// Training configuration.
    pub config: TrainConfig,
    /// Input/target normalization.
    pub normalization: Normalization,
    /// The network.
    pub model: PhysTossNet,
    /// The robot the identification assumes.
    pub setup: IdentifySetup,
    /// The training tosses' fitted flights the prior is recalled from (None: the
    /// identification's prior).
    pub memory: Option<Memory>,
    /// Device.
    pub device: Device,
}

impl PhysRun {
    /// Load `RUN/config.json`, `RUN/normalization.json` and the best checkpoint.
    pub fn load(run_dir: &Path) -> Result<Self, ModelError> {
        let files = RunDir::new(run_dir);
        let (config, normalization) = crate::train::checkpoint::read_run(&files)?;
        let mods = config.model.variant.modalities();
        if normalization.inputs.len() != mods.len()
            || normalization
                .inputs
                .iter()
                .zip(mods)
                .any(|(n, m)| n.mean.len() != m.dim())
            || normalization.target.mean.len() != OUT_DIM
            || normalization.traj_t_s.len() != normalization.waypoints
        {
            return Err(ModelError::Run(format!(
                "{}: normalization does not match the phys-tossnet model in config.json",
                files.normalization().display()
            )));
        }
        let setup = crate::train::checkpoint::read_json(&files.identification())?;
        let memory = if config.model.phys.recall {
            Some(read_memory(&files.memory())?)
        } else {
            None
        };
        let device = crate::backend::device();
        let mut model = init(&config, &normalization, &device);
        load_weights(&mut model, &files.best())?;
        Ok(Self {
            config,
            normalization,
            model,
            setup,
            memory,
            device,
        })
    }

    /// An untrained run (seeded random encoders, a zero head, no memory: the
    /// Identified-Analytical flight), normalization fitted on `data`.
    pub fn untrained(data: &TossData, config: TrainConfig, seed: u64) -> Result<Self, ModelError> {
        let win = InputWindow {
            window_s: config.window_s,
            ft_tool: config.ft_tool(&data.manifest.sim_config.robot),
            release: config.release_estimate,
        };
        let setup = IdentifySetup::with_window(data, win.window_s);
        let mut f = features(data, win, &setup)?;
        priors(None, &mut f.statics, false, 0.0, 0);
        let frame = config.target_frame();
        targets_to_frame(&mut f, &data.traj_t_s, frame);
        let mut normalization = Normalization::fit(&f, &data.traj_t_s, &config.model);
        normalization.residual_frame = frame;
        normalization.ft_tool = win.ft_tool;
        normalization.release = win.release;
        normalization.separation_s = nominal_separation_s(data);
        let device = crate::backend::device();
        device.seed(seed);
        Ok(Self {
            model: init(&config, &normalization, &device),
            config,
            normalization,
            setup,
            memory: None,
            device,
        })
    }

    /// The model's inputs for every toss of `data` (identification included), batched by
    /// `training::batch`.
    pub fn prepare(&self, data: &TossData) -> Result<Prepared, ModelError> {
        let win = InputWindow {
            window_s: self.config.window_s,
            ft_tool: self.normalization.ft_tool,
            release: self.normalization.release,
        };
        let mut f = features(data, win, &self.setup)?;
        let prior = priors(self.memory.as_ref(), &mut f.statics, false, 0.0, 0);
        if f.tw != self.normalization.waypoints {
            return Err(ModelError::Run(format!(
                "{}: trajectories have {} waypoints, the model predicts {}",
                data.dir.display(),
                f.tw,
                self.normalization.waypoints
            )));
        }
        Ok(prepared(f, &self.config, &self.normalization, &prior))
    }

    /// The decoder parameters θ the network chose for every toss of `data` (see
    /// [`super::flight`] for their layout).
    pub fn parameters(
        &self,
        data: &TossData,
    ) -> Result<Vec<[f32; super::flight::PARAMS]>, ModelError> {
        let p = self.prepare(data)?;
        let rows: Vec<usize> = (0..p.features.n).collect();
        let mut out = Vec::with_capacity(rows.len());
        for chunk in rows.chunks(256) {
            let (x, _, _) = batch(&p, chunk, &self.device);
            let theta: Vec<f32> = self
                .model
                .parameters(x)
                .0
                .into_data()
                .try_to_vec::<f32>()
                .map_err(|e| ModelError::Run(format!("{e:?}")))?;
            out.extend(
                theta
                    .chunks_exact(super::flight::PARAMS)
                    .map(|r| std::array::from_fn(|k| r[k])),
            );
        }
        Ok(out)
    }

    /// Predicted (p_j, o_j) trajectories for every toss of `data`.
    pub fn predict(&self, data: &TossData) -> Result<Vec<Trajectory>, ModelError> {
        let p = self.prepare(data)?;
        let rows: Vec<usize> = (0..p.features.n).collect();
        let l = p.features.tw * OUT_DIM;
        let mut out = Vec::with_capacity(rows.len());
        for chunk in rows.chunks(256) {
            let (x, _, _) = batch(&p, chunk, &self.device);
            let mut y: Vec<f32> = self
                .model
                .forward(x)
                .into_data()
                .try_to_vec::<f32>()
                .map_err(|e| ModelError::Run(format!("{e:?}")))?;
            self.normalization.target.invert(&mut y);
            for (k, &r) in chunk.iter().enumerate() {
                out.push(to_trajectory_in(
                    &y[k * l..(k + 1) * l],
                    &data.traj_t_s,
                    &p.features.reference[r],
                    self.normalization.residual_frame,
                ));
            }
        }
        Ok(out)
    }

    /// Per-toss errors on `subset` of the dataset in `data_dir`.
    pub fn evaluate(&self, data_dir: &Path, subset: Subset) -> Result<Vec<TossErrors>, ModelError> {
        let data = TossData::load(data_dir, subset)?;
        Ok(crate::baseline::score(&data, &self.predict(&data)?))
    }
}

/// The decoder contexts of `f`'s tosses (through f32, as the batched inputs carry them).
fn tosses_contexts(f: &Features, separation_s: f64) -> Vec<TossContext> {
    let none = [0.0f32; PARAMS];
    f.reference
        .iter()
        .map(|r| TossContext::unpack(&super::data::context_row(r, separation_s, &none, false)))
        .collect()
}

/// Read and check `RUN/memory.json`.
fn read_memory(path: &Path) -> Result<Memory, ModelError> {
    let m: Memory = crate::train::checkpoint::read_json(path)?;
    m.validate().map_err(|e| ModelError::file(path, e))?;
    Ok(m)
}

/// The recall memory of features `f` (targets in the run's frame, identification set) at
/// waypoints `traj_t_s`: every toss's label inverted.
/// The decoder's waypoints and step for targets at `traj_t_s`, as the memory inverts them.
fn memory_grid(traj_t_s: &[f32], cfg: &TrainConfig) -> Grid {
    Grid {
        t_s: traj_t_s.iter().map(|&t| t as f64).collect(),
        dt_s: cfg.model.phys.flight_dt_s,
        frame: cfg.target_frame(),
    }
}

fn build_memory(f: &Features, traj_t_s: &[f32], cfg: &TrainConfig, separation_s: f64) -> Memory {
    Memory::build(
        f,
        &tosses_contexts(f, separation_s),
        &memory_grid(traj_t_s, cfg),
        cfg.model.phys.recall_settings(),
    )
}

/// The features of every toss of `data` with its targets in the run's frame, as `train`
/// inverts them for the memory.
fn labelled_features(data: &TossData, cfg: &TrainConfig) -> Result<Features, ModelError> {
    let win = InputWindow {
        window_s: cfg.window_s,
        ft_tool: cfg.ft_tool(&data.manifest.sim_config.robot),
        release: cfg.release_estimate,
    };
    let mut f = features(data, win, &IdentifySetup::with_window(data, win.window_s))?;
    targets_to_frame(&mut f, &data.traj_t_s, cfg.target_frame());
    Ok(f)
}

/// `memory` (of the tosses of `data`, as [`memory_of`] builds it) with its representatives'
/// inertias refitted jointly ([`Memory::refit`], `iterations` iterations) where `iterations`
/// is given, then its release corrections validated ([`Memory::validate_release`]) where
/// `validate` is set.
pub fn refit_memory(
    data: &TossData,
    cfg: &TrainConfig,
    memory: &mut Memory,
    iterations: Option<usize>,
    validate: bool,
) -> Result<(), ModelError> {
    let f = labelled_features(data, cfg)?;
    let contexts = tosses_contexts(&f, nominal_separation_s(data));
    let grid = memory_grid(&data.traj_t_s, cfg);
    if let Some(n) = iterations {
        memory.refit(&f, &contexts, &grid, n);
    }
    if validate {
        memory.validate_release(&f, &contexts, &grid);
    }
    Ok(())
}

/// The recall memory of every toss of `data` (what `train` keeps as `RUN/memory.json` for the
/// training split), with the identification of `data`'s robot.
pub fn memory_of(data: &TossData, cfg: &TrainConfig) -> Result<Memory, ModelError> {
    let f = labelled_features(data, cfg)?;
    Ok(build_memory(
        &f,
        &data.traj_t_s,
        cfg,
        nominal_separation_s(data),
    ))
}
