//! TossNet (paper Sec. III-C, Fig. 9): single-modal LSTM encoders, multimodal fusion, and an
//! autoregressive LSTM decoder of the mock-frame trajectory.
//!
//! e = tanh(W_fuse [e_x, e_ẋ, e_f(, e_c)] + b)           (Eq. 1, multimodal fusion)
//! h_j = LSTM_dec([e, ŷ_{j−1}], h_{j−1}),  ŷ_j = W_out h_j  (Eq. 2, autoregressive decoder)
//!
//! Variants: TossNet (x, ẋ, f), syn-TossNet (+ the synchronized stream c, cascaded fusion =
//! per-timestep concatenation), r-TossNet (x, ẋ) and ft-TossNet (f).

use crate::nn::lstm::{split_context, PackedLstm};
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use serde::{Deserialize, Serialize};

/// One proprioceptive input stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Modality {
    /// End-effector pose x.
    Pose,
    /// End-effector velocity ẋ.
    Twist,
    /// Wrist force/torque f.
    Ft,
    /// Synchronized multimodal stream c.
    Sync,
    /// The payload identification's estimate (phys-TossNet; one step per toss).
    Static,
}

impl Modality {
    /// Features per sample.
    pub fn dim(&self) -> usize {
        use crate::data::features::*;
        match self {
            Modality::Pose => POSE_DIM,
            Modality::Twist => TWIST_DIM,
            Modality::Ft => FT_DIM,
            Modality::Sync => SYNC_DIM,
            Modality::Static => crate::phys::data::STATIC_DIM,
        }
    }
}

tossnet_sim::named! {
    /// The model variants of the paper (Tables V–VIII).
    pub enum Variant as "model" {
        /// Asynchronous TossNet: x, ẋ, f.
        TossNet = "tossnet",
        /// syn-TossNet: x, ẋ, f and the synchronized stream.
        SynTossNet = "syn-tossnet",
        /// r-TossNet: robot motion only.
        RTossNet = "r-tossnet",
        /// ft-TossNet: F/T only.
        FtTossNet = "ft-tossnet",
        /// Analy-TossNet (Sec. IV-B): TossNet's inputs and network, trained on residuals over the
        /// Analytical flight (true mass properties, nominal grasp) instead of the ballistic guess.
        AnalyTossNet = "analy-tossnet",
        /// phys-TossNet (issue 17): TossNet's encoders and the identification's estimate feed a
        /// head that emits the release state and inertia; the exact flight is the decoder.
        PhysTossNet = "phys-tossnet",
    }
}

impl Variant {
    /// Whether the outputs are residuals over the Analytical flight (else over the ballistic
    /// guess from the end-effector release state).
    pub fn over_analytical(&self) -> bool {
        matches!(self, Self::AnalyTossNet)
    }
    /// Encoded modalities, in input order.
    pub fn modalities(&self) -> &'static [Modality] {
        use Modality::*;
        match self {
            Self::TossNet | Self::AnalyTossNet => &[Pose, Twist, Ft],
            Self::SynTossNet => &[Pose, Twist, Ft, Sync],
            Self::RTossNet => &[Pose, Twist],
            Self::FtTossNet => &[Ft],
            Self::PhysTossNet => &[Pose, Twist, Ft, Static],
        }
    }
}

/// Architecture hyperparameters.
#[derive(Config, Debug, PartialEq)]
pub struct TossNetConfig {
    /// Which variant.
    pub variant: Variant,
    /// Hidden size of each encoder LSTM.
    #[config(default = 128)]
    pub encoder_hidden: usize,
    /// Width of the fused toss embedding e.
    #[config(default = 128)]
    pub embedding: usize,
    /// Hidden size of the decoder LSTM.
    #[config(default = 128)]
    pub decoder_hidden: usize,
    /// Waypoints to generate (n).
    #[config(default = 60)]
    pub waypoints: usize,
    /// Dropout probability on the encoders' final states before the fusion, in training only
    /// (regularizes the robot-motion encoders, which overfit; 0: off).
    #[config(default = 0.0)]
    pub dropout: f64,
    /// phys-TossNet's head and decoder (unused by the other variants).
    #[config(default = "crate::phys::model::PhysConfig::new()")]
    pub phys: crate::phys::model::PhysConfig,
    /// The fused CPU operations for the LSTMs (false: burn's tensor ops, the same math; for
    /// comparisons and benchmarks). Other backends always use tensor ops.
    #[config(default = true)]
    pub fused: bool,
}

/// The network.
#[derive(Module, Debug)]
pub struct TossNet {
    pub(crate) encoders: Vec<PackedLstm>,
    pub(crate) fusion: Linear,
    /// Decoder input e → gates (with the bias): constant over the n steps.
    pub(crate) decoder_context: Linear,
    /// Decoder step over [ŷ_{j−1}, h_{j−1}].
    pub(crate) decoder: PackedLstm,
    pub(crate) head: Linear,
    pub(crate) decoder_hidden: usize,
    pub(crate) waypoints: usize,
    pub(crate) dropout: f64,
}

/// Output values per waypoint.
pub const OUT: usize = crate::data::features::OUT_DIM;

impl TossNetConfig {
    /// Build with random weights on `device`.
    pub fn init(&self, device: &Device) -> TossNet {
        let mods = self.variant.modalities();
        let encoders = mods
            .iter()
            .map(|m| PackedLstm::new(m.dim(), self.encoder_hidden, device).with_fused(self.fused))
            .collect();
        let fusion =
            LinearConfig::new(self.encoder_hidden * mods.len(), self.embedding).init(device);
        let (decoder_context, decoder) = split_context(
            PackedLstm::new(self.embedding + OUT, self.decoder_hidden, device)
                .with_fused(self.fused),
            self.embedding,
            device,
        );
        TossNet {
            encoders,
            fusion,
            decoder_context,
            decoder,
            head: LinearConfig::new(self.decoder_hidden, OUT).init(device),
            decoder_hidden: self.decoder_hidden,
            waypoints: self.waypoints,
            dropout: self.dropout,
        }
    }
}

impl TossNet {
    /// Encoder `k` over a whole `[B, T, F]` stream from a zero state: its final (h, c).
    pub fn encode(&self, k: usize, x: Tensor<3>) -> (Tensor<2>, Tensor<2>) {
        self.encoders[k].forward_final(x)
    }

    /// Multimodal fusion of the encoders' final hidden states into e `[B, E]`.
    pub fn fuse(&self, finals: Vec<Tensor<2>>) -> Tensor<2> {
        let h = training_dropout(Tensor::cat(finals, 1), self.dropout);
        self.fusion.forward(h).tanh()
    }

    /// Autoregressive decoder: n waypoints `[B, n, 6]` (normalized) from e. One fused
    /// operation on the CPU backend (`lstm_fused::decoder_sequence`), steps otherwise.
    pub fn decode(&self, e: Tensor<2>) -> Tensor<3> {
        // The e part of the decoder input is the same at every step: one product per toss.
        let context = self.decoder_context.forward(e);
        let bias = self
            .head
            .bias
            .as_ref()
            .map(|b| b.val())
            .unwrap_or_else(|| Tensor::zeros([OUT], &context.device()));
        if !self.decoder.fused {
            return self.decode_steps(context);
        }
        crate::nn::lstm_fused::decoder_sequence(
            &context,
            &self.decoder.gates_weight(),
            &self.head.weight.val(),
            &bias,
            self.waypoints,
        )
        .unwrap_or_else(|| self.decode_steps(context))
    }

    /// The decoder step by step with tensor ops, from its context term (GPU backends; the
    /// reference for the fused decoder).
    pub fn decode_steps(&self, context: Tensor<2>) -> Tensor<3> {
        let [b, _] = context.dims();
        let device = context.device();
        let mut h_c = (
            Tensor::<2>::zeros([b, self.decoder_hidden], &device),
            Tensor::<2>::zeros([b, self.decoder_hidden], &device),
        );
        let mut prev = Tensor::<2>::zeros([b, OUT], &device);
        let mut outs = Vec::with_capacity(self.waypoints);
        for _ in 0..self.waypoints {
            h_c = self.decoder.step(prev, h_c, Some(context.clone()));
            let y = self.head.forward(h_c.0.clone());
            prev = y.clone();
            outs.push(y);
        }
        Tensor::stack(outs, 1)
    }

    /// The decoder's context term e W_e + b (for tests of the fused decoder).
    pub fn decoder_context(&self, e: Tensor<2>) -> Tensor<2> {
        self.decoder_context.forward(e)
    }

    /// The toss embedding e `[B, E]` of Eq. (1) from one `[B, T_k, F_k]` tensor per modality.
    pub fn embed(&self, inputs: Vec<Tensor<3>>) -> Tensor<2> {
        let finals = inputs
            .into_iter()
            .enumerate()
            .map(|(k, x)| self.encode(k, x).0)
            .collect();
        self.fuse(finals)
    }

    /// Batched forward pass over one `[B, T_k, F_k]` tensor per modality.
    pub fn forward(&self, inputs: Vec<Tensor<3>>) -> Tensor<3> {
        self.decode(self.embed(inputs))
    }
}

/// Inverted dropout with probability `p`, only on an autodiff device (training): evaluation,
/// `valid()` models and the streaming predictor see `x` unchanged.
fn training_dropout<const D: usize>(x: Tensor<D>, p: f64) -> Tensor<D> {
    if p <= 0.0 || !x.device().is_autodiff() {
        return x;
    }
    let keep = 1.0 - p;
    let mask = x.random_like(burn::tensor::Distribution::Bernoulli(keep));
    x * mask * (1.0 / keep)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    fn max_abs<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
        (a - b).abs().max().into_scalar::<f32>()
    }

    #[test]
    fn dropout_acts_only_in_training_and_keeps_the_mean() {
        let plain = Device::flex();
        let x = Tensor::<2>::ones([200, 100], &plain);
        // Evaluation (plain device): unchanged.
        assert_eq!(max_abs(training_dropout(x.clone(), 0.3), x.clone()), 0.0);
        let device = plain.autodiff();
        device.seed(11);
        let y = training_dropout(Tensor::<2>::ones([200, 100], &device), 0.3);
        let v: Vec<f32> = y.into_data().try_to_vec::<f32>().unwrap();
        let zeros = v.iter().filter(|&&a| a == 0.0).count() as f64 / v.len() as f64;
        // Kept entries are scaled by 1/(1 − p), so the expectation is unchanged.
        let kept_ok = v.iter().all(|&a| a == 0.0 || (a - 1.0 / 0.7).abs() < 1e-6);
        let mean = v.iter().map(|&a| a as f64).sum::<f64>() / v.len() as f64;
        // 20 000 Bernoulli draws: the zero fraction has a standard deviation of 0.0032.
        assert!((zeros - 0.3).abs() < 0.015, "zero fraction {zeros}");
        assert!(kept_ok && (mean - 1.0).abs() < 0.03, "mean {mean}");
    }

    #[test]
    fn fused_decoder_equals_the_stepwise_decoder_with_gradients() {
        let device = Device::flex().autodiff();
        device.seed(5);
        let model = TossNetConfig::new(Variant::TossNet)
            .with_encoder_hidden(6)
            .with_embedding(5)
            .with_decoder_hidden(7)
            .with_waypoints(9)
            .init(&device);
        let e0 = Tensor::<2>::random([3, 5], Distribution::Normal(0.0, 1.0), &device).into_data();
        let probe = Tensor::<3>::random([3, 9, OUT], Distribution::Normal(0.0, 1.0), &device);
        let run = |fused: bool| {
            let e = Tensor::<2>::from_data(e0.clone(), &device).require_grad();
            let y = if fused {
                model.decode(e.clone())
            } else {
                model.decode_steps(model.decoder_context(e.clone()))
            };
            let g = (y.clone() * probe.clone()).sum().backward();
            let grads = [
                e.grad(&g).unwrap(),
                model.decoder.gates_weight().grad(&g).unwrap(),
                model.head.weight.val().grad(&g).unwrap(),
                model.decoder_context.weight.val().grad(&g).unwrap(),
            ];
            let db = model.head.bias.as_ref().unwrap().val().grad(&g).unwrap();
            (y, grads, db)
        };
        // The fused path must be the one taken on this device, or the check below is void.
        let ctx = model.decoder_context(Tensor::<2>::from_data(e0.clone(), &device));
        let bias = model.head.bias.as_ref().unwrap().val();
        let w = (model.decoder.gates_weight(), model.head.weight.val());
        assert!(crate::nn::lstm_fused::decoder_sequence(&ctx, &w.0, &w.1, &bias, 9).is_some());
        let (ya, ga, dba) = run(true);
        let (yb, gb, dbb) = run(false);
        let mut worst = max_abs(ya, yb).max(max_abs(
            dba.unsqueeze_dim::<2>(0),
            dbb.unsqueeze_dim::<2>(0),
        ));
        for (a, b) in ga.into_iter().zip(gb) {
            worst = worst.max(max_abs(a, b));
        }
        assert!(worst < 1e-5, "fused decoder differs by {worst:e}");
    }
}
