//! Using a trained run: load it, predict trajectories, score them with the paper's metrics.

use crate::baseline::{analytical, Trajectory};
use crate::data::batch::{batch, prepare};
use crate::data::features::{
    build, on_base, targets_to_frame, to_trajectory_in, InputWindow, OUT_DIM,
};
use crate::data::normalization::Normalization;
use crate::metrics::TossErrors;
use crate::nn::model::TossNet;
use crate::train::checkpoint::load_weights;
use crate::train::{RunDir, TrainConfig};
use crate::ModelError;
use burn::prelude::*;
use std::path::Path;
use tossnet_data::loader::{Subset, TossData};

/// A trained run ready for inference (CPU, f32).
pub struct TrainedRun {
    /// Training configuration (architecture, window, …).
    pub config: TrainConfig,
    /// Input/target normalization.
    pub normalization: Normalization,
    /// The network.
    pub model: TossNet,
    /// Device.
    pub device: Device,
}

impl TrainedRun {
    /// Load `RUN/config.json`, `RUN/normalization.json` and the best checkpoint.
    pub fn load(run_dir: &Path) -> Result<Self, ModelError> {
        let files = RunDir::new(run_dir);
        let (config, normalization) = crate::train::checkpoint::read_run(&files)?;
        if config.model.variant == crate::nn::model::Variant::PhysTossNet {
            return Err(ModelError::Run(format!(
                "{}: a phys-tossnet run (load it with predict::run::Run or phys::train::PhysRun)",
                files.config().display()
            )));
        }
        let mods = config.model.variant.modalities();
        if normalization.inputs.len() != mods.len()
            || normalization
                .inputs
                .iter()
                .zip(mods)
                .any(|(n, m)| n.mean.len() != m.dim())
            || normalization.target.mean.len() != OUT_DIM
        {
            return Err(ModelError::Run(format!(
                "{}: normalization does not match the model variant in config.json",
                files.normalization().display()
            )));
        }
        let device = crate::backend::device();
        let mut model_cfg = config.model.clone();
        model_cfg.waypoints = normalization.waypoints;
        let mut model = model_cfg.init(&device);
        load_weights(&mut model, &files.best())?;
        Ok(Self {
            config,
            normalization,
            model,
            device,
        })
    }

    /// An untrained run: random weights (seeded), normalization fitted on `data` (for
    /// benchmarks and equality tests, where the weights' values do not matter).
    pub fn untrained(data: &TossData, config: TrainConfig, seed: u64) -> Result<Self, ModelError> {
        let mut model_cfg = config.model.clone();
        model_cfg.waypoints = data.traj_t_s.len();
        let win = InputWindow {
            window_s: config.window_s,
            ft_tool: config.ft_tool(&data.manifest.sim_config.robot),
            release: config.release_estimate,
        };
        let mut f = build(data, win)?;
        let frame = config.target_frame();
        targets_to_frame(&mut f, &data.traj_t_s, frame);
        let mut normalization = Normalization::fit(&f, &data.traj_t_s, &model_cfg);
        normalization.residual_frame = frame;
        normalization.ft_tool = win.ft_tool;
        normalization.release = win.release;
        let device = crate::backend::device();
        device.seed(seed);
        Ok(Self {
            model: model_cfg.init(&device),
            config,
            normalization,
            device,
        })
    }

    /// The inputs this run was trained on: its window, F/T compensated as in training.
    pub fn input_window(&self) -> InputWindow {
        InputWindow {
            window_s: self.config.window_s,
            ft_tool: self.normalization.ft_tool,
            release: self.normalization.release,
        }
    }

    /// Predicted (p_j, o_j) trajectories for every toss of `data`.
    pub fn predict(&self, data: &TossData) -> Result<Vec<Trajectory>, ModelError> {
        let f = build(data, self.input_window())?;
        if f.tw != self.normalization.waypoints {
            return Err(ModelError::Run(format!(
                "{}: trajectories have {} waypoints, the model predicts {}",
                data.dir.display(),
                f.tw,
                self.normalization.waypoints
            )));
        }
        let mut model_cfg = self.config.model.clone();
        model_cfg.waypoints = f.tw;
        let p = prepare(f, &model_cfg, &self.normalization);
        let bases: Option<Vec<Trajectory>> = model_cfg
            .variant
            .over_analytical()
            .then(|| (0..data.len()).map(|i| analytical(data, i)).collect());
        let rows: Vec<usize> = (0..p.features.n).collect();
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
            let l = p.features.tw * OUT_DIM;
            for (k, &r) in chunk.iter().enumerate() {
                let row = &y[k * l..(k + 1) * l];
                out.push(match &bases {
                    Some(b) => on_base(row, &b[r]),
                    None => to_trajectory_in(
                        row,
                        &data.traj_t_s,
                        &p.features.reference[r],
                        self.normalization.residual_frame,
                    ),
                });
            }
        }
        Ok(out)
    }

    /// The toss embedding e (Eq. 1) of every toss of `data`: `[n, E]` row-major (the input of
    /// the e-MLP and e-GPR baselines).
    pub fn embed(&self, data: &TossData) -> Result<(Vec<f32>, usize), ModelError> {
        let f = build(data, self.input_window())?;
        let p = prepare(f, &self.config.model, &self.normalization);
        let rows: Vec<usize> = (0..p.features.n).collect();
        let mut out = Vec::with_capacity(rows.len() * self.config.model.embedding);
        for chunk in rows.chunks(256) {
            let (x, _, _) = batch(&p, chunk, &self.device);
            out.extend(
                self.model
                    .embed(x)
                    .into_data()
                    .try_to_vec::<f32>()
                    .map_err(|e| ModelError::Run(format!("{e:?}")))?,
            );
        }
        Ok((out, self.config.model.embedding))
    }

    /// Whether this run was trained on the training split of `train_data` (the normalization
    /// it saved is the one fitted there), so its embeddings of other splits are held out.
    pub fn trained_on(&self, train_data: &TossData) -> Result<bool, ModelError> {
        let f = build(train_data, self.input_window())?;
        let norm = Normalization::fit(&f, &train_data.traj_t_s, &self.config.model);
        let close = |a: &[f32], b: &[f32]| {
            a.len() == b.len()
                && a.iter()
                    .zip(b)
                    .all(|(x, y)| (x - y).abs() <= 1e-4 * (1.0 + x.abs()))
        };
        Ok(norm.inputs.len() == self.normalization.inputs.len()
            && norm
                .inputs
                .iter()
                .zip(&self.normalization.inputs)
                .all(|(a, b)| close(&a.mean, &b.mean) && close(&a.std, &b.std)))
    }

    /// Per-toss errors on `subset` of the dataset in `data_dir`.
    pub fn evaluate(&self, data_dir: &Path, subset: Subset) -> Result<Vec<TossErrors>, ModelError> {
        let data = TossData::load(data_dir, subset)?;
        Ok(crate::baseline::score(&data, &self.predict(&data)?))
    }
}
