//! The epoch loop: Adam on the loss over shuffled mini-batches, validation after each epoch,
//! the best and the last checkpoint, resumable runs, early stopping; and TossNet's training
//! entry point.

use super::checkpoint::{load_optimizer, load_weights, save_optimizer, save_weights, write_json};
use super::config::{LoopConfig, TrainConfig};
use super::loss::{loss, loss_of};
use super::run_dir::RunDir;
use crate::data::batch::{batch, prepare, rebase_on_analytical, Prepared};
use crate::data::features::{build, targets_to_frame, InputWindow};
use crate::data::normalization::Normalization;
use crate::nn::model::TossNet;
use crate::ModelError;
use burn::optim::GradientsParams;
use burn::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;
use tossnet_data::loader::{Subset, TossData};
use tossnet_sim::rng::Rng;

/// A network trained by [`fit`]: one `[B, T_k, F_k]` input per stream to `[B, n, 6]` normalized
/// outputs, scored by Eq. (4).
pub trait TrajectoryNet: Module {
    /// Batched forward pass.
    fn predict_batch(&self, inputs: Vec<Tensor<3>>) -> Tensor<3>;
}

impl TrajectoryNet for TossNet {
    fn predict_batch(&self, inputs: Vec<Tensor<3>>) -> Tensor<3> {
        self.forward(inputs)
    }
}

/// Per-epoch record.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EpochLog {
    /// Epoch (1-based).
    pub epoch: usize,
    /// Mean training loss.
    pub train_loss: f64,
    /// Validation loss.
    pub val_loss: f64,
    /// Wall time of the epoch [s].
    pub seconds: f64,
}

/// Resumable training state (`state.json`).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct TrainState {
    /// Epochs completed.
    pub epochs_done: usize,
    /// Best validation loss so far.
    pub best_val: Option<f64>,
    /// Epoch of the best checkpoint.
    pub best_epoch: usize,
    /// Epochs since the last improvement.
    pub stale: usize,
    /// History.
    pub log: Vec<EpochLog>,
    /// Set once early stopping or the epoch limit ended training.
    pub finished: bool,
}

/// Mean loss of `model` (inference mode) over `p`.
pub fn evaluate_loss<M: TrajectoryNet>(
    model: &M,
    p: &Prepared,
    cfg: &LoopConfig,
    device: &Device,
) -> f64 {
    let rows: Vec<usize> = (0..p.features.n).collect();
    let (mut total, mut count) = (0.0, 0.0);
    for chunk in rows.chunks(cfg.optimizer.batch_size.max(1)) {
        let (x, y, m) = batch(p, chunk, device);
        let l = loss_of(
            cfg.loss,
            model.predict_batch(x),
            y,
            m,
            cfg.optimizer.w_p,
            cfg.optimizer.w_o,
        )
        .into_scalar::<f32>() as f64;
        total += l * chunk.len() as f64;
        count += chunk.len() as f64;
    }
    total / count.max(1.0)
}

/// Open a run directory: refuse one started with another configuration (`same` compares the
/// saved `config.json` with the requested one), and return the saved training state.
pub fn open_run(
    files: &RunDir,
    same: impl FnOnce(&Path) -> Result<bool, ModelError>,
) -> Result<TrainState, ModelError> {
    std::fs::create_dir_all(files.dir()).map_err(ModelError::io(files.dir()))?;
    let mut state = TrainState::default();
    if files.config().exists() {
        if !same(&files.config())? {
            return Err(ModelError::file(
                &files.config(),
                "the run was started with another configuration; choose another run directory",
            ));
        }
        if files.state().exists() {
            state = super::checkpoint::read_json(&files.state())?;
        }
    }
    Ok(state)
}

/// Where a training of a [`TrainConfig`] begins: the run directory's saved state, the training
/// and validation splits of its fold, the input window.
pub(crate) struct Start {
    /// The saved state (a fresh one for a new run).
    pub state: TrainState,
    /// The training split.
    pub train: TossData,
    /// The validation split.
    pub val: TossData,
    /// The input window for the data's robot.
    pub window: InputWindow,
}

/// A run already finished, or one to train.
pub(crate) enum Begun {
    /// Nothing left to do.
    Finished(TrainState),
    /// Train from here.
    Start(Box<Start>),
}

/// Open the run directory (refusing one started with another configuration) and, unless it
/// is finished, load the splits.
pub(crate) fn begin(
    data_dir: &Path,
    files: &RunDir,
    cfg: &TrainConfig,
) -> Result<Begun, ModelError> {
    let state = open_run(files, |p| Ok(TrainConfig::read(p)? == *cfg))?;
    if state.finished {
        return Ok(Begun::Finished(state));
    }
    let train = TossData::load(data_dir, Subset::Train(cfg.fold))?;
    let val = TossData::load(data_dir, Subset::Val(cfg.fold))?;
    let window = InputWindow {
        window_s: cfg.window_s,
        ft_tool: cfg.ft_tool(&train.manifest.sim_config.robot),
        release: cfg.release_estimate,
    };
    Ok(Begun::Start(Box::new(Start {
        state,
        train,
        val,
        window,
    })))
}

/// Train (or resume) a run in `run_dir` on the dataset in `data_dir`.
pub fn train(
    data_dir: &Path,
    run_dir: &Path,
    cfg: &TrainConfig,
    on_step: &mut dyn FnMut(usize, usize, f64),
    on_epoch: &mut dyn FnMut(&EpochLog),
) -> Result<TrainState, ModelError> {
    if cfg.model.variant == crate::nn::model::Variant::PhysTossNet {
        return crate::phys::train::train(data_dir, run_dir, cfg, on_step, on_epoch);
    }
    let files = RunDir::new(run_dir);
    let (state, train_data, val_data, win) = match begin(data_dir, &files, cfg)? {
        Begun::Finished(state) => return Ok(state),
        Begun::Start(s) => (s.state, s.train, s.val, s.window),
    };
    let mut model_cfg = cfg.model.clone();
    model_cfg.waypoints = train_data.traj_t_s.len();
    let mut ftr = build(&train_data, win)?;
    let mut fva = build(&val_data, win)?;
    let traj_t_s = train_data.traj_t_s.clone();
    if model_cfg.variant.over_analytical() {
        rebase_on_analytical(&mut ftr, &train_data);
        rebase_on_analytical(&mut fva, &val_data);
    }
    let frame = cfg.target_frame();
    targets_to_frame(&mut ftr, &traj_t_s, frame);
    targets_to_frame(&mut fva, &traj_t_s, frame);
    drop((train_data, val_data));
    let mut norm = Normalization::fit(&ftr, &traj_t_s, &model_cfg);
    norm.residual_frame = frame;
    norm.ft_tool = win.ft_tool;
    norm.release = win.release;
    let train_p = prepare(ftr, &model_cfg, &norm);
    let val_p = prepare(fva, &model_cfg, &norm);
    super::checkpoint::save_run(&files, cfg, &norm)?;

    let device = crate::backend::device().autodiff();
    device.seed(cfg.optimizer.seed);
    let model = model_cfg.init(&device);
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

/// The epoch loop shared by every gradient-trained model: Adam on Eq. (4) over shuffled
/// mini-batches, validation loss after each epoch, the best and the last checkpoint, the state
/// saved every epoch (a run resumes from `last.safetensors`), early stopping. `model` lives on
/// an autodiff device and is replaced by the last checkpoint when resuming.
#[allow(clippy::too_many_arguments)]
pub fn fit<M: TrajectoryNet>(
    mut model: M,
    train_p: &Prepared,
    val_p: &Prepared,
    cfg: &LoopConfig,
    files: &RunDir,
    mut state: TrainState,
    on_step: &mut dyn FnMut(usize, usize, f64),
    on_epoch: &mut dyn FnMut(&EpochLog),
) -> Result<TrainState, ModelError> {
    let plain = crate::backend::device();
    let device = plain.clone().autodiff();
    let mut optim = cfg.optimizer.adam().init();
    if state.epochs_done > 0 {
        load_weights(&mut model, &files.last())?;
        // Adam's moments come back with the weights, so a resumed run ends where an
        // uninterrupted one does (runs saved before this restart them).
        (model, optim, _) = load_optimizer(files, model, optim, state.epochs_done)?;
    }
    let n = train_p.features.n;
    let steps = n.div_ceil(cfg.optimizer.batch_size.max(1));
    for epoch in state.epochs_done + 1..=cfg.optimizer.epochs {
        let t0 = std::time::Instant::now();
        if cfg.stochastic {
            // Dropout masks from the epoch alone, so a resumed run draws what an uninterrupted
            // one would. Only then: burn initializes weights lazily, and reseeding here would
            // change the initial weights of deterministic runs too.
            device.seed(Rng::derive(cfg.optimizer.seed, epoch as u64 | 1 << 32).next_u64());
        }
        let mut order: Vec<usize> = (0..n).collect();
        let mut rng = Rng::derive(cfg.optimizer.seed, epoch as u64);
        for i in (1..n).rev() {
            order.swap(i, rng.below(i + 1));
        }
        let mut sum = 0.0;
        let lr = cfg.optimizer.learning_rate_at(epoch);
        for (s, rows) in order.chunks(cfg.optimizer.batch_size.max(1)).enumerate() {
            let (x, y, m) = batch(train_p, rows, &device);
            let l = loss_of(
                cfg.loss,
                model.predict_batch(x),
                y,
                m,
                cfg.optimizer.w_p,
                cfg.optimizer.w_o,
            );
            let lv = l.clone().into_scalar::<f32>() as f64;
            let grads = GradientsParams::from_grads(l.backward(), &model);
            model = optim.step(lr, model, grads);
            sum += lv * rows.len() as f64;
            on_step(s + 1, steps, lv);
        }
        let val = evaluate_loss(&model.valid(), val_p, cfg, &plain);
        let log = EpochLog {
            epoch,
            train_loss: sum / n as f64,
            val_loss: val,
            seconds: t0.elapsed().as_secs_f64(),
        };
        on_epoch(&log);
        state.log.push(log);
        state.epochs_done = epoch;
        let improved = state.best_val.is_none_or(|b| val < b);
        if improved {
            state.best_val = Some(val);
            state.best_epoch = epoch;
            state.stale = 0;
            save_weights(&model.valid(), &files.best())?;
        } else {
            state.stale += 1;
        }
        save_weights(&model.valid(), &files.last())?;
        save_optimizer(files, &model, &optim, epoch)?;
        state.finished = state.stale >= cfg.optimizer.patience || epoch == cfg.optimizer.epochs;
        write_json(&files.state(), &state)?;
        if state.finished {
            break;
        }
    }
    state.finished = true;
    write_json(&files.state(), &state)?;
    Ok(state)
}

/// Wall time [ms] of `steps` training steps (forward, Eq. 4 loss, backward, Adam) on batches
/// of `data`, after two warm-up steps: what `tossnet bench train` reports.
pub fn time_steps(
    data: &TossData,
    cfg: &TrainConfig,
    steps: usize,
) -> Result<Vec<f64>, ModelError> {
    let mut model_cfg = cfg.model.clone();
    model_cfg.waypoints = data.traj_t_s.len();
    let f = build(
        data,
        InputWindow {
            window_s: cfg.window_s,
            ft_tool: cfg.ft_tool(&data.manifest.sim_config.robot),
            release: cfg.release_estimate,
        },
    )?;
    let norm = Normalization::fit(&f, &data.traj_t_s, &model_cfg);
    let p = prepare(f, &model_cfg, &norm);
    let device = crate::backend::device().autodiff();
    device.seed(cfg.optimizer.seed);
    let mut model = model_cfg.init(&device);
    let mut optim = cfg.optimizer.adam().init();
    let n = p.features.n;
    let mut rng = Rng::derive(cfg.optimizer.seed, 1);
    let mut times = Vec::with_capacity(steps);
    for s in 0..steps + 2 {
        let rows: Vec<usize> = (0..cfg.optimizer.batch_size)
            .map(|_| rng.below(n))
            .collect();
        let t0 = std::time::Instant::now();
        let (x, y, m) = batch(&p, &rows, &device);
        let l = loss(model.forward(x), y, m, cfg.optimizer.w_p, cfg.optimizer.w_o);
        let grads = GradientsParams::from_grads(l.backward(), &model);
        model = optim.step(cfg.optimizer.learning_rate, model, grads);
        if s >= 2 {
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    Ok(times)
}
