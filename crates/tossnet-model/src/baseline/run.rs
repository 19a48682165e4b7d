//! Training and loading the baselines of Sec. IV-B as run directories, with the same splits,
//! folds, targets and metrics as TossNet: `RUN/config.json` (a [`BaselineConfig`]),
//! `RUN/normalization.json`, `RUN/state.json`, and the weights (`model.safetensors`) or the
//! fitted GPs (`gp.json`). Analy-TossNet is a TossNet variant (`model::Variant::AnalyTossNet`).
//!
//! Every learned baseline predicts the same normalized targets as TossNet (residuals over the
//! ballistic guess from the end-effector release state; see `features`) and is trained with the
//! same loop (`training::fit`: Eq. (4), Adam, early stopping on the validation split); only
//! the inputs and the network differ:
//!
//! | model | input per toss |
//! |---|---|
//! | `mlp` | the approximated initial object state of the Analytical baseline (nominal grasp carried rigidly to release): CoM position relative to the TCP, CoM velocity, 6-D orientation, angular velocity (15 values, world axes) |
//! | `e-mlp`, `e-gpr` | TossNet's embedding e (Eq. 1) from a trained run (`--embedding-run`), frozen |
//! | `atten-s2s`, `conv-s2s` | TossNet's input streams x, ẋ, f (10 ms bins, concatenated per step) |

use super::gpr::{Gp, GpConfig};
use super::mlp::{Mlp, MlpConfig};
use super::s2s::{AttenS2S, AttenS2SConfig, ConvS2S, ConvS2SConfig};
use super::{analytical, analytical_init, score, Trajectory};
use crate::data::batch::{batch, prepare_inputs, Prepared};
use crate::data::features::{build, rot6, to_trajectory, Features, InputWindow, OUT_DIM};
use crate::data::normalization::{modality_inputs, Normalization, RawInput};
use crate::metrics::TossErrors;
use crate::nn::model::{TossNetConfig, Variant};
use crate::predict::batched::TrainedRun;
use crate::train::checkpoint::{load_weights, read_json, write_json};
use crate::train::config::LoopConfig;
use crate::train::fit::open_run;
use crate::train::{fit, EpochLog, OptimizerConfig, RunDir, TrainState, TrajectoryNet};
use crate::ModelError;
use burn::prelude::*;
use std::path::{Path, PathBuf};
use tossnet_data::loader::{Subset, TossData};

tossnet_sim::named! {
    /// The baselines of Sec. IV-B (besides Analy-TossNet, a TossNet variant).
    pub enum BaselineKind as "baseline" {
        /// Newton–Euler flight with the true mass properties from the nominal grasp.
        Analytical = "analytical",
        /// MLP from the approximated initial object state.
        Mlp = "mlp",
        /// MLP from TossNet's embedding e.
        EMlp = "e-mlp",
        /// Gaussian processes from TossNet's embedding e.
        EGpr = "e-gpr",
        /// Transformer encoder–decoder.
        AttenS2S = "atten-s2s",
        /// Temporal-convolution encoder–decoder.
        ConvS2S = "conv-s2s",
    }
}

impl BaselineKind {
    /// Whether the input is a trained TossNet run's embedding.
    pub fn needs_embedding(&self) -> bool {
        matches!(self, Self::EMlp | Self::EGpr)
    }
}

/// Every setting of a baseline run.
#[derive(Config, Debug, PartialEq)]
pub struct BaselineConfig {
    /// Which baseline.
    pub baseline: BaselineKind,
    /// Input window before release [s] (the sequence baselines' inputs; the others ignore it).
    #[config(default = 1.0)]
    pub window_s: f64,
    /// The trained TossNet run whose embedding e feeds e-MLP and e-GPR (a directory with
    /// `fold-k` subdirectories is resolved to the run's fold).
    #[config(default = "None")]
    pub embedding_run: Option<String>,
    /// MLP and e-MLP network.
    #[config(default = "MlpConfig::new()")]
    pub mlp: MlpConfig,
    /// AttenS2S network.
    #[config(default = "AttenS2SConfig::new()")]
    pub atten: AttenS2SConfig,
    /// ConvS2S network.
    #[config(default = "ConvS2SConfig::new()")]
    pub conv: ConvS2SConfig,
    /// e-GPR hyperparameter search.
    #[config(default = "GpConfig::new()")]
    pub gp: GpConfig,
    /// The optimizer, the loss and the epoch loop (the baselines train at a constant learning
    /// rate; the seed also draws e-GPR's subset).
    #[config(default = "OptimizerConfig::new().with_lr_final_fraction(1.0)")]
    pub optimizer: OptimizerConfig,
    /// Cross-validation fold (None: the default 70/20/10 split).
    #[config(default = "None")]
    pub fold: Option<usize>,
}

impl BaselineConfig {
    /// Read a configuration written by a previous run (`RUN/config.json`) or by hand.
    pub fn read(path: &Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path).map_err(ModelError::io(path))?;
        let mut v: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| ModelError::file(path, e))?;
        if let Some(obj) = v.as_object_mut() {
            crate::train::config::migrate(obj);
        }
        serde_json::from_value(v).map_err(|e| ModelError::file(path, e))
    }

    fn loop_config(&self) -> LoopConfig {
        LoopConfig {
            optimizer: self.optimizer.clone(),
            loss: self.optimizer.loss.unwrap_or_default(),
            stochastic: false,
        }
    }

    /// The embedding run's directory for this run's fold.
    fn embedding_dir(&self) -> Result<PathBuf, ModelError> {
        let Some(dir) = &self.embedding_run else {
            return Err(ModelError::Run(format!(
                "embedding run {}: needs a trained TossNet run (its embedding e is the input)",
                self.baseline.name()
            )));
        };
        let dir = RunDir::new(Path::new(dir));
        Ok(match self.fold.map(|k| dir.fold(k)) {
            Some(fold) if fold.config().exists() => fold.dir().to_path_buf(),
            _ => dir.dir().to_path_buf(),
        })
    }

    fn load_embedding(&self) -> Result<Option<TrainedRun>, ModelError> {
        if !self.baseline.needs_embedding() {
            return Ok(None);
        }
        let dir = self.embedding_dir()?;
        let run =
            TrainedRun::load(&dir).map_err(|e| ModelError::Run(format!("embedding run: {e}")))?;
        if run.config.fold != self.fold {
            return Err(ModelError::Run(format!(
                "embedding run {}: was trained on fold {:?}, this run uses fold {:?} \
                 (its embedding of the test tosses would not be held out)",
                dir.display(),
                run.config.fold,
                self.fold
            )));
        }
        Ok(Some(run))
    }
}

/// Features of the approximated initial object state per toss (the MLP's input), `[n, 15]`.
pub const INIT_STATE_DIM: usize = 15;

/// The Analytical baseline's initial object state of every toss: CoM position relative to the
/// TCP (the targets are residuals over the TCP's ballistic path), CoM velocity, 6-D orientation
/// and angular velocity, world axes.
pub fn initial_states(data: &TossData) -> Vec<f32> {
    let mut out = Vec::with_capacity(data.len() * INIT_STATE_DIM);
    for i in 0..data.len() {
        let (s, _) = analytical_init(data, i);
        let tcp = data.release_tcp_pose().row(i);
        let p_tcp = nalgebra::Vector3::new(tcp[0] as f64, tcp[1] as f64, tcp[2] as f64);
        out.extend(
            (s.com_world - p_tcp)
                .iter()
                .chain(s.com_velocity_world.iter())
                .copied()
                .chain(rot6(&s.orientation_world))
                .chain(s.angular_velocity_world.iter().copied())
                .map(|x| x as f32),
        );
    }
    out
}

/// The unnormalized input streams of `kind` for the tosses of `data` (`f` built from them).
fn raw_inputs(
    cfg: &BaselineConfig,
    data: &TossData,
    f: &Features,
    embedding: Option<&TrainedRun>,
) -> Result<Vec<RawInput>, ModelError> {
    Ok(match cfg.baseline {
        BaselineKind::Analytical => Vec::new(),
        BaselineKind::Mlp => vec![(initial_states(data), 1, INIT_STATE_DIM)],
        BaselineKind::EMlp | BaselineKind::EGpr => {
            let run = embedding.expect("embedding run loaded");
            let (e, dim) = run.embed(data)?;
            vec![(e, 1, dim)]
        }
        BaselineKind::AttenS2S | BaselineKind::ConvS2S => {
            modality_inputs(f, &TossNetConfig::new(Variant::TossNet))
        }
    })
}

/// Input features per step of the sequence baselines (pose 10 + twist 7 + F/T 7).
fn step_features() -> usize {
    Variant::TossNet.modalities().iter().map(|m| m.dim()).sum()
}

/// A loaded baseline network.
enum Net {
    Analytical,
    Mlp(Mlp),
    Atten(AttenS2S),
    Conv(ConvS2S),
    Gp(Gp),
}

/// GP training rows: `subset` random rows of `n` (all when fewer), ascending.
fn gp_rows(n: usize, subset: usize, seed: u64) -> Vec<usize> {
    let mut rows: Vec<usize> = (0..n).collect();
    if subset < n {
        let mut rng = tossnet_sim::rng::Rng::derive(seed, 0x6770);
        for i in 0..subset {
            let j = i + rng.below(n - i);
            rows.swap(i, j);
        }
        rows.truncate(subset);
        rows.sort_unstable();
    }
    rows
}

/// Eq. (4) on normalized arrays (the loss `training::loss` computes on tensors).
fn plain_loss(pred: &[f64], p: &Prepared, w_p: f64, w_o: f64) -> f64 {
    let (mut sp, mut so, mut count) = (0.0, 0.0, 0.0);
    for (k, v) in p.features.valid.iter().enumerate() {
        if !v {
            continue;
        }
        count += 1.0;
        for c in 0..OUT_DIM {
            let d = pred[k * OUT_DIM + c] - p.target[k * OUT_DIM + c] as f64;
            if c < 3 {
                sp += d * d;
            } else {
                so += d * d;
            }
        }
    }
    (w_p * sp + w_o * so) / f64::max(count, 1.0)
}

fn gp_inputs(p: &Prepared, rows: &[usize]) -> Vec<f64> {
    let (d, _, dim) = &p.inputs[0];
    rows.iter()
        .flat_map(|&r| d[r * dim..(r + 1) * dim].iter().map(|&x| x as f64))
        .collect()
}

/// Train (or resume) a baseline run in `run_dir` on the dataset in `data_dir`.
pub fn train_baseline(
    data_dir: &Path,
    run_dir: &Path,
    cfg: &BaselineConfig,
    on_step: &mut dyn FnMut(usize, usize, f64),
    on_epoch: &mut dyn FnMut(&EpochLog),
) -> Result<TrainState, ModelError> {
    let files = RunDir::new(run_dir);
    let mut state = open_run(&files, |p| Ok(BaselineConfig::read(p)? == *cfg))?;
    if state.finished {
        return Ok(state);
    }
    let save_config = || {
        cfg.save(files.config())
            .map_err(|e| ModelError::file(&files.config(), e))
    };
    if cfg.baseline == BaselineKind::Analytical {
        // Nothing to learn: the run only records what was evaluated.
        TossData::load(data_dir, Subset::Test)?;
        save_config()?;
        state.finished = true;
        write_json(&files.state(), &state)?;
        return Ok(state);
    }
    let embedding = cfg.load_embedding()?;
    let win = InputWindow::new(cfg.window_s);
    let train_data = TossData::load(data_dir, Subset::Train(cfg.fold))?;
    let val_data = TossData::load(data_dir, Subset::Val(cfg.fold))?;
    if let Some(run) = &embedding {
        if !run.trained_on(&train_data)? {
            return Err(ModelError::Run(format!(
                "embedding run {}: was not trained on the training split of {} \
                 (its input normalization differs)",
                cfg.embedding_dir()?.display(),
                data_dir.display()
            )));
        }
    }
    let ftr = build(&train_data, win)?;
    let fva = build(&val_data, win)?;
    let raw_tr = raw_inputs(cfg, &train_data, &ftr, embedding.as_ref())?;
    let raw_va = raw_inputs(cfg, &val_data, &fva, embedding.as_ref())?;
    let traj_t_s = train_data.traj_t_s.clone();
    let tw = traj_t_s.len();
    drop((train_data, val_data));
    let norm = Normalization::fit_inputs(&raw_tr, &ftr, &traj_t_s);
    let train_p = prepare_inputs(ftr, raw_tr, &norm);
    let val_p = prepare_inputs(fva, raw_va, &norm);
    save_config()?;
    write_json(&files.normalization(), &norm)?;
    let device = crate::backend::device().autodiff();
    device.seed(cfg.optimizer.seed);
    let lc = cfg.loop_config();
    let input_dim = train_p.inputs[0].2;
    // The shared loop for whichever network this is.
    macro_rules! fit_net {
        ($net:expr) => {
            fit(
                $net, &train_p, &val_p, &lc, &files, state, on_step, on_epoch,
            )
        };
    }
    match cfg.baseline {
        BaselineKind::Analytical => unreachable!("handled above"),
        BaselineKind::Mlp | BaselineKind::EMlp => fit_net!(cfg.mlp.init(input_dim, tw, &device)),
        BaselineKind::AttenS2S => fit_net!(cfg.atten.init(step_features(), tw, &device)),
        BaselineKind::ConvS2S => fit_net!(cfg.conv.init(step_features(), tw, &device)),
        BaselineKind::EGpr => {
            let t0 = std::time::Instant::now();
            let rows = gp_rows(train_p.features.n, cfg.gp.subset, cfg.optimizer.seed);
            let l = tw * OUT_DIM;
            let y: Vec<f64> = rows
                .iter()
                .flat_map(|&r| train_p.target[r * l..(r + 1) * l].iter().map(|&v| v as f64))
                .collect();
            let gp = Gp::fit(&gp_inputs(&train_p, &rows), input_dim, &y, l, &cfg.gp);
            let all =
                |p: &Prepared| gp.predict(&gp_inputs(p, &(0..p.features.n).collect::<Vec<_>>()));
            let log = EpochLog {
                epoch: 1,
                train_loss: plain_loss(
                    &all(&train_p),
                    &train_p,
                    cfg.optimizer.w_p,
                    cfg.optimizer.w_o,
                ),
                val_loss: plain_loss(&all(&val_p), &val_p, cfg.optimizer.w_p, cfg.optimizer.w_o),
                seconds: t0.elapsed().as_secs_f64(),
            };
            write_json(&files.gp(), &gp)?;
            on_epoch(&log);
            state.best_val = Some(log.val_loss);
            state.best_epoch = 1;
            state.epochs_done = 1;
            state.log.push(log);
            state.finished = true;
            write_json(&files.state(), &state)?;
            Ok(state)
        }
    }
}

/// A trained baseline run ready for inference (CPU, f32; the GPs in f64).
pub struct BaselineRun {
    /// Its configuration.
    pub config: BaselineConfig,
    normalization: Option<Normalization>,
    embedding: Option<TrainedRun>,
    net: Net,
    device: Device,
}

impl BaselineRun {
    /// Load `RUN/config.json`, the normalization and the weights or GPs.
    pub fn load(run_dir: &Path) -> Result<Self, ModelError> {
        let files = RunDir::new(run_dir);
        let config = BaselineConfig::load(files.config())
            .map_err(|e| ModelError::file(&files.config(), e))?;
        let device = crate::backend::device();
        if config.baseline == BaselineKind::Analytical {
            return Ok(Self {
                config,
                normalization: None,
                embedding: None,
                net: Net::Analytical,
                device,
            });
        }
        let norm: Normalization = read_json(&files.normalization())?;
        let bad = |what: &str| {
            ModelError::Run(format!(
                "{}: {what} does not match the {} baseline in config.json",
                files.normalization().display(),
                config.baseline.name()
            ))
        };
        if norm.target.mean.len() != OUT_DIM || norm.traj_t_s.len() != norm.waypoints {
            return Err(bad("target normalization"));
        }
        let embedding = config.load_embedding()?;
        let dims: Vec<usize> = norm.inputs.iter().map(|n| n.mean.len()).collect();
        let expect: Vec<usize> = match config.baseline {
            BaselineKind::Mlp => vec![INIT_STATE_DIM],
            BaselineKind::EMlp | BaselineKind::EGpr => {
                vec![embedding.as_ref().unwrap().config.model.embedding]
            }
            _ => Variant::TossNet
                .modalities()
                .iter()
                .map(|m| m.dim())
                .collect(),
        };
        if dims != expect {
            return Err(bad("input normalization"));
        }
        let tw = norm.waypoints;
        let weights = |mut m: Net| -> Result<Net, ModelError> {
            match &mut m {
                Net::Mlp(x) => load_weights(x, &files.best())?,
                Net::Atten(x) => load_weights(x, &files.best())?,
                Net::Conv(x) => load_weights(x, &files.best())?,
                _ => {}
            }
            Ok(m)
        };
        let net = match config.baseline {
            BaselineKind::Analytical => unreachable!("returned above"),
            BaselineKind::Mlp | BaselineKind::EMlp => {
                weights(Net::Mlp(config.mlp.init(expect[0], tw, &device)))?
            }
            BaselineKind::AttenS2S => {
                weights(Net::Atten(config.atten.init(step_features(), tw, &device)))?
            }
            BaselineKind::ConvS2S => {
                weights(Net::Conv(config.conv.init(step_features(), tw, &device)))?
            }
            BaselineKind::EGpr => {
                let gp: Gp = read_json(&files.gp())?;
                if gp.dim != expect[0]
                    || gp.outputs.len() != tw * OUT_DIM
                    || gp.outputs.iter().any(|o| {
                        o.weights.len() * gp.dim != gp.inputs.len()
                            || o.lengthscale >= gp.lengthscales.len()
                    })
                {
                    return Err(ModelError::Run(format!(
                        "{}: GP shapes do not match the run",
                        files.gp().display()
                    )));
                }
                Net::Gp(gp)
            }
        };
        Ok(Self {
            config,
            normalization: Some(norm),
            embedding,
            net,
            device,
        })
    }

    /// Predicted (p_j, o_j) trajectories for every toss of `data`.
    pub fn predict(&self, data: &TossData) -> Result<Vec<Trajectory>, ModelError> {
        let Some(norm) = &self.normalization else {
            return Ok((0..data.len()).map(|i| analytical(data, i)).collect());
        };
        let f = build(data, InputWindow::new(self.config.window_s))?;
        if f.tw != norm.waypoints {
            return Err(ModelError::Run(format!(
                "{}: trajectories have {} waypoints, the model predicts {}",
                data.dir.display(),
                f.tw,
                norm.waypoints
            )));
        }
        let raw = raw_inputs(&self.config, data, &f, self.embedding.as_ref())?;
        let p = prepare_inputs(f, raw, norm);
        let l = p.features.tw * OUT_DIM;
        let rows: Vec<usize> = (0..p.features.n).collect();
        let mut y: Vec<f32> = Vec::with_capacity(rows.len() * l);
        for chunk in rows.chunks(256) {
            let part: Vec<f32> = match &self.net {
                Net::Gp(gp) => gp
                    .predict(&gp_inputs(&p, chunk))
                    .into_iter()
                    .map(|v| v as f32)
                    .collect(),
                net => {
                    let (x, _, _) = batch(&p, chunk, &self.device);
                    let out = match net {
                        Net::Mlp(m) => m.predict_batch(x),
                        Net::Atten(m) => m.predict_batch(x),
                        Net::Conv(m) => m.predict_batch(x),
                        Net::Gp(_) | Net::Analytical => unreachable!(),
                    };
                    out.into_data()
                        .try_to_vec::<f32>()
                        .map_err(|e| ModelError::Run(format!("{e:?}")))?
                }
            };
            y.extend(part);
        }
        norm.target.invert(&mut y);
        Ok(rows
            .iter()
            .map(|&r| {
                to_trajectory(
                    &y[r * l..(r + 1) * l],
                    &data.traj_t_s,
                    &p.features.reference[r],
                )
            })
            .collect())
    }

    /// Per-toss errors on `subset` of the dataset in `data_dir`.
    pub fn evaluate(&self, data_dir: &Path, subset: Subset) -> Result<Vec<TossErrors>, ModelError> {
        let data = TossData::load(data_dir, subset)?;
        Ok(score(&data, &self.predict(&data)?))
    }
}
