//! The two sequence-to-sequence DNN baselines of Sec. IV-B, over TossNet's inputs (the 10 ms
//! bins of pose x, velocity ẋ and F/T f, concatenated per step: 24 features):
//!
//! - `AttenS2S` (Transformer): a linear step embedding plus sinusoidal positions, a Transformer
//!   encoder over the input steps, and a Transformer decoder whose n learned waypoint queries
//!   attend to each other and to the encoded steps; a linear head gives each waypoint. The n
//!   waypoints come out in one pass (no autoregression), as TossNet's do at release.
//! - `ConvS2S` (temporal convolutions): a causal, dilated residual convolution stack over the
//!   input steps (dilations 1, 2, 4, …: the receptive field covers the window), the embedding e
//!   read at the release step, then a convolutional decoder over the waypoint axis (e expanded to
//!   `[C, n]`, residual convolutions along j, a pointwise head).
//!
//! Dropout is off: the datasets are noise-augmented simulations and runs must be
//! deterministic.

use crate::data::features::OUT_DIM;
use crate::train::TrajectoryNet;
use burn::nn::conv::{Conv1d, Conv1dConfig};
use burn::nn::transformer::{
    TransformerDecoder, TransformerDecoderConfig, TransformerDecoderInput, TransformerEncoder,
    TransformerEncoderConfig, TransformerEncoderInput,
};
use burn::nn::{
    Embedding, EmbeddingConfig, Linear, LinearConfig, PaddingConfig1d, PositionalEncoding,
    PositionalEncodingConfig,
};
use burn::prelude::*;
use burn::tensor::activation::relu;

/// Longest input sequence the positional encoding covers (steps of 10 ms).
const MAX_STEPS: usize = 1024;

/// AttenS2S hyperparameters.
#[derive(Config, Debug, PartialEq)]
pub struct AttenS2SConfig {
    /// Model width.
    #[config(default = 64)]
    pub d_model: usize,
    /// Attention heads.
    #[config(default = 4)]
    pub heads: usize,
    /// Encoder layers.
    #[config(default = 2)]
    pub encoder_layers: usize,
    /// Decoder layers.
    #[config(default = 2)]
    pub decoder_layers: usize,
    /// Width of the position-wise feed-forward blocks.
    #[config(default = 128)]
    pub d_ff: usize,
}

/// Transformer encoder–decoder from input steps to waypoints.
#[derive(Module, Debug)]
pub struct AttenS2S {
    input: Linear,
    positions: PositionalEncoding,
    encoder: TransformerEncoder,
    queries: Embedding,
    decoder: TransformerDecoder,
    head: Linear,
}

impl AttenS2SConfig {
    /// Random weights for `features` per input step and `waypoints` outputs.
    pub fn init(&self, features: usize, waypoints: usize, device: &Device) -> AttenS2S {
        AttenS2S {
            input: LinearConfig::new(features, self.d_model).init(device),
            positions: PositionalEncodingConfig::new(self.d_model)
                .with_max_sequence_size(MAX_STEPS)
                .init(device),
            encoder: TransformerEncoderConfig::new(
                self.d_model,
                self.d_ff,
                self.heads,
                self.encoder_layers,
            )
            .with_dropout(0.0)
            .with_norm_first(true)
            .init(device),
            queries: EmbeddingConfig::new(waypoints, self.d_model).init(device),
            decoder: TransformerDecoderConfig::new(
                self.d_model,
                self.d_ff,
                self.heads,
                self.decoder_layers,
            )
            .with_dropout(0.0)
            .with_norm_first(true)
            .init(device),
            head: LinearConfig::new(self.d_model, OUT_DIM).init(device),
        }
    }
}

impl AttenS2S {
    /// `[B, T, F]` input steps → `[B, n, 6]` waypoints.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let [b, _, _] = x.dims();
        let memory = self.encoder.forward(TransformerEncoderInput::new(
            self.positions.forward(self.input.forward(x)),
        ));
        let [n, d] = self.queries.weight.dims();
        let queries = self
            .queries
            .weight
            .val()
            .unsqueeze_dim::<3>(0)
            .expand([b, n, d]);
        let y = self
            .decoder
            .forward(TransformerDecoderInput::new(queries, memory));
        self.head.forward(y)
    }
}

impl TrajectoryNet for AttenS2S {
    fn predict_batch(&self, inputs: Vec<Tensor<3>>) -> Tensor<3> {
        self.forward(Tensor::cat(inputs, 2))
    }
}

/// ConvS2S hyperparameters.
#[derive(Config, Debug, PartialEq)]
pub struct ConvS2SConfig {
    /// Channels of every convolution.
    #[config(default = 64)]
    pub channels: usize,
    /// Kernel size of the encoder (causal) convolutions.
    #[config(default = 3)]
    pub encoder_kernel: usize,
    /// Encoder layers; layer k is dilated by 2^k.
    #[config(default = 6)]
    pub encoder_layers: usize,
    /// Width of the embedding e.
    #[config(default = 128)]
    pub embedding: usize,
    /// Kernel size of the decoder convolutions (along the waypoints).
    #[config(default = 5)]
    pub decoder_kernel: usize,
    /// Decoder layers.
    #[config(default = 3)]
    pub decoder_layers: usize,
}

/// Temporal-convolution encoder–decoder from input steps to waypoints.
#[derive(Module, Debug)]
pub struct ConvS2S {
    input: Conv1d,
    encoder: Vec<Conv1d>,
    embed: Linear,
    expand: Linear,
    decoder: Vec<Conv1d>,
    head: Conv1d,
    channels: usize,
    waypoints: usize,
}

impl ConvS2SConfig {
    /// Random weights for `features` per input step and `waypoints` outputs.
    pub fn init(&self, features: usize, waypoints: usize, device: &Device) -> ConvS2S {
        let c = self.channels;
        let encoder = (0..self.encoder_layers)
            .map(|k| {
                let dilation = 1 << k;
                // Left padding only: step t sees steps ≤ t.
                let pad = dilation * (self.encoder_kernel - 1);
                Conv1dConfig::new(c, c, self.encoder_kernel)
                    .with_dilation(dilation)
                    .with_padding(PaddingConfig1d::Explicit(pad, 0))
                    .init(device)
            })
            .collect();
        let half = self.decoder_kernel / 2;
        let decoder = (0..self.decoder_layers)
            .map(|_| {
                Conv1dConfig::new(c, c, self.decoder_kernel)
                    .with_padding(PaddingConfig1d::Explicit(
                        half,
                        self.decoder_kernel - 1 - half,
                    ))
                    .init(device)
            })
            .collect();
        ConvS2S {
            input: Conv1dConfig::new(features, c, 1).init(device),
            encoder,
            embed: LinearConfig::new(c, self.embedding).init(device),
            expand: LinearConfig::new(self.embedding, c * waypoints).init(device),
            decoder,
            head: Conv1dConfig::new(c, OUT_DIM, 1).init(device),
            channels: c,
            waypoints,
        }
    }
}

impl ConvS2S {
    /// `[B, T, F]` input steps → `[B, n, 6]` waypoints.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let [b, t, _] = x.dims();
        let mut h = self.input.forward(x.swap_dims(1, 2));
        for conv in &self.encoder {
            h = h.clone() + relu(conv.forward(h));
        }
        // The release step (last column) has seen the whole window.
        let last = h.slice(s![.., .., t - 1..t]).reshape([b, self.channels]);
        let e = self.embed.forward(last).tanh();
        let mut z = self
            .expand
            .forward(e)
            .reshape([b, self.channels, self.waypoints]);
        for conv in &self.decoder {
            z = z.clone() + relu(conv.forward(z));
        }
        self.head.forward(z).swap_dims(1, 2)
    }
}

impl TrajectoryNet for ConvS2S {
    fn predict_batch(&self, inputs: Vec<Tensor<3>>) -> Tensor<3> {
        self.forward(Tensor::cat(inputs, 2))
    }
}
