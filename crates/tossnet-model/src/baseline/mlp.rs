//! The MLP baselines of Sec. IV-B: four hidden layers of 128 from one vector per toss — the
//! approximated initial object state (MLP) or TossNet's frozen embedding e (e-MLP) — to the
//! whole trajectory at once.

use crate::data::features::OUT_DIM;
use crate::train::TrajectoryNet;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

/// MLP hyperparameters.
#[derive(Config, Debug, PartialEq)]
pub struct MlpConfig {
    /// Width of every hidden layer.
    #[config(default = 128)]
    pub hidden: usize,
    /// Hidden layers.
    #[config(default = 4)]
    pub layers: usize,
}

/// x ↦ W_out ReLU(… ReLU(W_1 x + b_1) …) + b_out, reshaped to `[n, 6]` waypoints.
#[derive(Module, Debug)]
pub struct Mlp {
    hidden: Vec<Linear>,
    head: Linear,
    waypoints: usize,
}

impl MlpConfig {
    /// Random weights for `input` features and `waypoints` outputs of 6.
    pub fn init(&self, input: usize, waypoints: usize, device: &Device) -> Mlp {
        let hidden = (0..self.layers)
            .map(|k| {
                LinearConfig::new(if k == 0 { input } else { self.hidden }, self.hidden)
                    .init(device)
            })
            .collect();
        let last = if self.layers == 0 { input } else { self.hidden };
        Mlp {
            hidden,
            head: LinearConfig::new(last, waypoints * OUT_DIM).init(device),
            waypoints,
        }
    }
}

impl Mlp {
    /// `[B, D]` → `[B, n, 6]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<3> {
        let [b, _] = x.dims();
        let h = self.hidden.iter().fold(x, |h, l| relu(l.forward(h)));
        self.head.forward(h).reshape([b, self.waypoints, OUT_DIM])
    }
}

impl TrajectoryNet for Mlp {
    /// One input of `[B, 1, D]`.
    fn predict_batch(&self, inputs: Vec<Tensor<3>>) -> Tensor<3> {
        let x = inputs.into_iter().next().expect("the MLP takes one input");
        let [b, t, d] = x.dims();
        self.forward(x.reshape([b, t * d]))
    }
}
