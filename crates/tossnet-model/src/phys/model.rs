//! The phys-TossNet network: TossNet's encoders and fusion, a head reading the fused toss
//! embedding and the identification's estimate, and the physical decoder.
//!
//! e = tanh(W_fuse [e_x, e_ẋ, e_f] + b)                     (Eq. 1, as TossNet)
//! u = W₂ tanh(W₁ [e, s] + b₁) + b₂                         (s: identification features)
//! θ = θ₀ + σ ⊙ (1 − r·f) ⊙ u                               (θ₀: recalled from the training
//!                                                           tosses, or the identified CoM,
//!                                                           rigid release, a sphere; σ: the
//!                                                           parameters' scales; r = 1 for a
//!                                                           recalled θ₀; f = 1 on the inertia
//!                                                           and axes)
//! ŷ = (flight(θ) − μ) / σ_y                                (the exact flight, normalized as the
//!                                                           targets)
//!
//! W₂ and b₂ start at zero, so an untrained network predicts its prior's flight: without a
//! memory the Identified-Analytical flight carried through the gripper's latency, with
//! constant spin.
//!
//! Why f: a recalled inertia comes from the labelled flights of training tosses of the same
//! object and grasp; the window holds no information on the inertia (docs/identification.md),
//! so a head allowed to move it only learns, from the tosses that recall nothing, to move it
//! for those that do (2026-12-23: cuboid 0.020 rad against the prior's 0.006). The head still
//! corrects the recalled CoM and release, which the window shows.

use super::data::{CONTEXT_DIM, STATIC_DIM};
use super::flight::{Grid, TossContext, AXES, COM, CONTEXT, DV, DW, LOG_S, OUT, PARAMS};
use crate::nn::lstm::PackedLstm;
use crate::nn::model::TossNetConfig;
use burn::nn::{Initializer, Linear, LinearConfig};
use burn::prelude::*;

/// phys-TossNet's own hyperparameters (beside the encoders' in [`TossNetConfig`]).
#[derive(Config, Debug, PartialEq)]
pub struct PhysConfig {
    /// Hidden width of the head.
    #[config(default = 128)]
    pub head_hidden: usize,
    /// Largest RK4 step of the flight in training and prediction [s] (the simulator's is
    /// 0.1 ms; at 2.5 ms RK4's error is below 1e-5 rad over 0.6 s of a 20 rad/s tumble).
    #[config(default = 2.5e-3)]
    pub flight_dt_s: f64,
    /// Scale of the head's CoM correction [m].
    #[config(default = 0.01)]
    pub com_scale_m: f64,
    /// Scale of the release velocity correction [m/s].
    #[config(default = 0.05)]
    pub velocity_scale_m_s: f64,
    /// Scale of the release angular velocity correction [rad/s].
    #[config(default = 0.5)]
    pub angular_velocity_scale_rad_s: f64,
    /// Start each toss from the prior recalled from the training tosses whose sensed object
    /// matches ([`super::recall`]); false: from the identification alone.
    #[config(default = true)]
    pub recall: bool,
    /// Matched training tosses a recall takes (the median release of, the best inertia among;
    /// at most `recall::MAX_NEIGHBOURS`).
    #[config(default = 32)]
    pub recall_neighbours: usize,
    /// Largest d² of a match; 0: calibrated on the training tosses (the 0.99 quantile of
    /// their nearest d² to each other).
    #[config(default = 0.0)]
    pub recall_gate: f64,
    /// Standard deviation of the gripper's reported width in the match [m].
    #[config(default = 5e-4)]
    pub recall_width_std_m: f64,
    /// Levenberg–Marquardt iterations per start when a training label is inverted.
    #[config(default = 15)]
    pub recall_iterations: usize,
    /// Prior σ of each log second moment about a sphere's in the inversion.
    #[config(default = 30.0)]
    pub recall_inertia_prior: f64,
    /// Prior σ of the release velocity correction in the inversion [m/s].
    #[config(default = 0.5)]
    pub recall_velocity_prior_m_s: f64,
    /// Prior σ of the release angular velocity correction in the inversion [rad/s].
    #[config(default = 5.0)]
    pub recall_angular_velocity_prior_rad_s: f64,
    /// Levenberg–Marquardt iterations of the joint refit of a representative's inertia on its
    /// matches' flights (`recall::Memory::refine`); 0: none.
    #[config(default = 5)]
    pub recall_refine_iterations: usize,
    /// Fraction of the training and validation tosses that keep the identification's prior
    /// (fixed per toss by a hash of its row and the optimizer seed): the head learns both the
    /// recalled tosses and those of objects the memory does not hold.
    #[config(default = 0.5)]
    pub recall_dropout: f64,
    /// Keep a recalled prior's inertia and axes out of the head's reach (the head corrects
    /// only the CoM and release of a recalled toss; false: everything, as runs saved before it did).
    #[config(default = true)]
    pub recall_keep_inertia: bool,
    /// Keep a recall's median release corrections only where they helped its matches' own
    /// recalls (`recall::Memory::release_gain`); false: always, as runs saved before it did.
    #[config(default = true)]
    pub recall_validate_release: bool,
    /// With `recall_validate_release`: validate a recall's position (CoM, δv) and orientation
    /// (δω, inertia, axes) apart, each on its own outputs, and recall one without the other
    /// (`recall::Memory::part_gain`); false: the whole recall, as runs saved before it did.
    #[config(default = true)]
    pub recall_validate_parts: bool,
    /// A learned per-waypoint residual on top of the flight (issue 17 §3's option): ŷ gains
    /// W_r h + b_r, h the head's hidden layer, in the targets' normalized space; zero at
    /// initialization, so an untrained run is still its prior's flight. False: the flight
    /// alone, as runs saved before it (2026-12-24).
    #[config(default = false)]
    pub waypoint_residual: bool,
}

impl PhysConfig {
    /// The recall's settings.
    pub fn recall_settings(&self) -> super::recall::RecallSettings {
        super::recall::RecallSettings {
            neighbours: self.recall_neighbours,
            gate: self.recall_gate,
            width_std_m: self.recall_width_std_m,
            iterations: self.recall_iterations,
            inertia_prior: self.recall_inertia_prior,
            velocity_prior_m_s: self.recall_velocity_prior_m_s,
            angular_velocity_prior_rad_s: self.recall_angular_velocity_prior_rad_s,
            refine_iterations: self.recall_refine_iterations,
            validate_release: self.recall_validate_release,
            validate_parts: self.recall_validate_parts,
        }
    }
}

/// The network.
#[derive(Module, Debug)]
pub struct PhysTossNet {
    pub(crate) encoders: Vec<PackedLstm>,
    pub(crate) fusion: Linear,
    pub(crate) hidden: Linear,
    pub(crate) out: Linear,
    /// The per-waypoint residual layer (`PhysConfig::waypoint_residual`): h → `[n·6]`.
    pub(crate) residual: Option<Linear>,
    /// σ of θ = θ₀ + σ ⊙ (1 − r·f) ⊙ u.
    #[module(skip)]
    pub(crate) scale: [f32; PARAMS],
    /// f: 1 where the head leaves a recalled θ₀ as it is.
    #[module(skip)]
    pub(crate) frozen_when_recalled: [f32; PARAMS],
    /// Waypoints, step and residual frame of the decoder.
    #[module(skip)]
    pub(crate) grid: Grid,
    /// Target normalization μ, σ_y per output.
    #[module(skip)]
    pub(crate) target_mean: [f32; OUT],
    #[module(skip)]
    pub(crate) target_std: [f32; OUT],
}

impl PhysConfig {
    /// Build with random encoder weights and a zero head output layer, for a decoder on `grid`
    /// and targets normalized by (`mean`, `std`).
    pub fn init(
        &self,
        net: &TossNetConfig,
        grid: Grid,
        mean: &[f32],
        std: &[f32],
        device: &Device,
    ) -> PhysTossNet {
        let mods = net.variant.modalities();
        // The streams the encoders read: every modality but the identification features.
        let encoded: Vec<_> = mods
            .iter()
            .filter(|m| **m != crate::nn::model::Modality::Static)
            .collect();
        let encoders = encoded
            .iter()
            .map(|m| PackedLstm::new(m.dim(), net.encoder_hidden, device).with_fused(net.fused))
            .collect();
        let fusion =
            LinearConfig::new(net.encoder_hidden * encoded.len(), net.embedding).init(device);
        let hidden = LinearConfig::new(net.embedding + STATIC_DIM, self.head_hidden).init(device);
        let out = LinearConfig::new(self.head_hidden, PARAMS)
            .with_initializer(Initializer::Zeros)
            .init(device);
        let residual = self.waypoint_residual.then(|| {
            LinearConfig::new(self.head_hidden, grid.t_s.len() * OUT)
                .with_initializer(Initializer::Zeros)
                .init(device)
        });
        let mut scale = [1.0f32; PARAMS];
        scale[COM..COM + 3].fill(self.com_scale_m as f32);
        scale[DV..DV + 3].fill(self.velocity_scale_m_s as f32);
        scale[DW..DW + 3].fill(self.angular_velocity_scale_rad_s as f32);
        let mut frozen_when_recalled = [0.0f32; PARAMS];
        if self.recall_keep_inertia {
            frozen_when_recalled[LOG_S..AXES + 4].fill(1.0);
        }
        let arr = |v: &[f32]| std::array::from_fn(|k| v[k]);
        PhysTossNet {
            encoders,
            fusion,
            hidden,
            out,
            residual,
            scale,
            frozen_when_recalled,
            grid,
            target_mean: arr(mean),
            target_std: arr(std),
        }
    }
}

/// θ₀ of one toss, from its context row: recalled from the training tosses
/// ([`super::recall`]) or the identified CoM with no corrections and a sphere
/// ([`super::recall::identified_prior`]).
pub(crate) fn prior(ctx_row: &[f32]) -> [f32; PARAMS] {
    debug_assert_eq!(ctx_row.len(), CONTEXT_DIM);
    std::array::from_fn(|k| ctx_row[CONTEXT + k])
}

impl PhysTossNet {
    /// Drop the per-waypoint residual: the trained θ's flight alone (an ablation of a run
    /// trained with `PhysConfig::waypoint_residual`).
    pub fn without_residual(mut self) -> Self {
        self.residual = None;
        self
    }

    /// The decoder parameters θ `[B, PARAMS]` from the inputs (pose, twist, F/T `[B, T, F]`,
    /// identification features `[B, 1, STATIC_DIM]`, context `[B, 1, CONTEXT_DIM]`), and each
    /// toss's context.
    pub fn parameters(&self, inputs: Vec<Tensor<3>>) -> (Tensor<2>, Vec<TossContext>) {
        let (theta, contexts, _) = self.parameters_and_hidden(inputs);
        (theta, contexts)
    }

    /// [`PhysTossNet::parameters`] and the head's hidden layer h `[B, head_hidden]`.
    fn parameters_and_hidden(
        &self,
        mut inputs: Vec<Tensor<3>>,
    ) -> (Tensor<2>, Vec<TossContext>, Tensor<2>) {
        let context = inputs.pop().expect("context input");
        let statics = inputs.pop().expect("identification input");
        let [b, _, _] = context.dims();
        let device = context.device();
        let ctx: Vec<f32> = context
            .into_data()
            .convert::<f32>()
            .try_to_vec::<f32>()
            .expect("f32 context");
        let contexts = ctx
            .chunks_exact(CONTEXT_DIM)
            .map(TossContext::unpack)
            .collect();
        let prior: Vec<f32> = ctx.chunks_exact(CONTEXT_DIM).flat_map(prior).collect();
        let theta0 = Tensor::<2>::from_data(TensorData::new(prior, [b, PARAMS]), &device);
        // σ ⊙ (1 − r·f) per toss.
        let reach: Vec<f32> = ctx
            .chunks_exact(CONTEXT_DIM)
            .flat_map(|row| {
                let r = row[CONTEXT + PARAMS];
                (0..PARAMS).map(move |k| self.scale[k] * (1.0 - r * self.frozen_when_recalled[k]))
            })
            .collect();
        let reach = Tensor::<2>::from_data(TensorData::new(reach, [b, PARAMS]), &device);
        let finals = inputs
            .into_iter()
            .zip(&self.encoders)
            .map(|(x, l)| l.forward_final(x).0)
            .collect();
        let e = self.fusion.forward(Tensor::cat(finals, 1)).tanh();
        let z = Tensor::cat(vec![e, statics.reshape([b, STATIC_DIM])], 1);
        let h = self.hidden.forward(z).tanh();
        let u = self.out.forward(h.clone());
        (theta0 + u * reach, contexts, h)
    }

    /// Normalized residuals `[B, n, 6]` (the targets' space) from the inputs.
    pub fn forward(&self, inputs: Vec<Tensor<3>>) -> Tensor<3> {
        let (theta, contexts, h) = self.parameters_and_hidden(inputs);
        let device = theta.device();
        let [b, _] = theta.dims();
        let raw = super::op::flight(theta, &contexts, &self.grid);
        let row = |v: &[f32; OUT]| {
            Tensor::<1>::from_data(TensorData::new(v.to_vec(), [OUT]), &device)
                .unsqueeze_dim::<2>(0)
                .unsqueeze_dim::<3>(0)
        };
        let y = (raw - row(&self.target_mean)) / row(&self.target_std);
        match &self.residual {
            Some(r) => y + r.forward(h).reshape([b, self.grid.t_s.len(), OUT]),
            None => y,
        }
    }
}

impl crate::train::TrajectoryNet for PhysTossNet {
    fn predict_batch(&self, inputs: Vec<Tensor<3>>) -> Tensor<3> {
        self.forward(inputs)
    }
}
