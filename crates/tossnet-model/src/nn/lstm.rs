//! LSTM with its four gates packed into one matrix, for training speed.
//!
//! burn's `nn::Lstm` steps with eight small matrix products (input and hidden transform per
//! gate) and writes every hidden state into a `[B, T, H]` output with `slice_assign`, whose
//! backward pass touches the whole output at every step. TossNet only needs the final state of
//! each encoder, so a step here is one product z = [x_t, h] W + b with W `[F + H, 4H]`
//! (gate blocks i, f, g, o), the gate nonlinearities, and nothing stored but (h, c).
//! Same mathematics as `nn::Lstm` (sigmoid gates, tanh cell and output, forget gate, no clip);
//! [`PackedLstm::from_lstm`] packs a burn LSTM exactly, which the tests use to check equality
//! of outputs and gradients against the generic path. The gate nonlinearities and the state
//! update run as one fused operation with its own backward pass (`lstm_fused`).

use burn::module::Param;
use burn::nn::{Linear, LinearConfig, Lstm, LstmConfig};
use burn::prelude::*;

/// One LSTM layer with packed gates.
#[derive(Module, Debug)]
pub struct PackedLstm {
    /// [x, h] → the four gates' pre-activations.
    pub(crate) gates: Linear,
    /// Input size F.
    pub(crate) d_input: usize,
    /// Hidden size H.
    pub(crate) d_hidden: usize,
    /// Whether the fused CPU operations run (where the backend allows); false: burn's tensor
    /// ops, the same math (for comparisons).
    pub(crate) fused: bool,
}

/// A burn linear layer from weight `[in, out]` and optional bias.
fn linear(weight: Tensor<2>, bias: Option<Tensor<1>>, device: &Device) -> Linear {
    let [d_in, d_out] = weight.dims();
    let mut l = LinearConfig::new(d_in, d_out)
        .with_bias(bias.is_some())
        .init(device);
    // Parameters must be leaves of the autodiff graph: rebuild them from their values.
    let leaf = |t: Tensor<2>| Tensor::<2>::from_data(t.into_data(), device);
    l.weight = Param::from_tensor(leaf(weight));
    l.bias = bias.map(|b| Param::from_tensor(Tensor::<1>::from_data(b.into_data(), device)));
    l
}

fn plain<const D: usize>(t: Tensor<D>) -> Tensor<D> {
    t.detach()
}

impl PackedLstm {
    /// A fresh layer, initialized exactly like `nn::Lstm` (Xavier-normal per gate).
    pub fn new(d_input: usize, d_hidden: usize, device: &Device) -> Self {
        Self::from_lstm(
            &LstmConfig::new(d_input, d_hidden, true).init(device),
            device,
        )
    }

    /// Pack a burn LSTM's weights (gate blocks i, f, g, o).
    pub fn from_lstm(l: &Lstm, device: &Device) -> Self {
        let gates = [
            &l.input_gate,
            l.forget_gate
                .as_ref()
                .expect("TossNet LSTMs have a forget gate"),
            &l.cell_gate,
            &l.output_gate,
        ];
        let d_input = gates[0].input_transform.weight.val().dims()[0];
        let mut w = Vec::with_capacity(4);
        let mut b = Vec::with_capacity(4);
        for g in gates {
            let (x, h) = (&g.input_transform, &g.hidden_transform);
            w.push(Tensor::cat(
                vec![plain(x.weight.val()), plain(h.weight.val())],
                0,
            ));
            let bias = |l: &Linear| {
                l.bias
                    .as_ref()
                    .map(|p| plain(p.val()))
                    .unwrap_or_else(|| Tensor::zeros([l.weight.val().dims()[1]], device))
            };
            b.push(bias(x) + bias(h));
        }
        Self {
            gates: linear(Tensor::cat(w, 1), Some(Tensor::cat(b, 0)), device),
            d_input,
            d_hidden: l.d_hidden,
            fused: true,
        }
    }

    /// The packed gate weight `[F + H, 4H]` (blocks i, f, g, o along the columns).
    pub fn gates_weight(&self) -> Tensor<2> {
        self.gates.weight.val()
    }

    /// The packed gate bias `[4H]` (zeros if the layer has none).
    pub fn gates_bias(&self) -> Tensor<1> {
        self.gates.bias.as_ref().map_or_else(
            || Tensor::zeros([4 * self.d_hidden], &self.gates.weight.val().device()),
            |b| b.val(),
        )
    }

    /// The same layer with the fused CPU operations on or off.
    pub fn with_fused(mut self, fused: bool) -> Self {
        self.fused = fused;
        self
    }

    /// The same layer with another gate weight (finite-difference checks).
    pub fn with_gates_weight(&self, weight: Tensor<2>) -> Self {
        let device = weight.device();
        Self {
            gates: linear(
                weight,
                self.gates.bias.as_ref().map(|b| plain(b.val())),
                &device,
            ),
            d_input: self.d_input,
            d_hidden: self.d_hidden,
            fused: self.fused,
        }
    }

    /// One step from pre-activations `z` `[B, 4H]` (input part already added) and state.
    pub fn update(&self, z: Tensor<2>, h_c: (Tensor<2>, Tensor<2>)) -> (Tensor<2>, Tensor<2>) {
        if self.fused {
            crate::nn::lstm_fused::gates(z, h_c.1)
        } else {
            crate::nn::lstm_fused::gates_generic(z, h_c.1)
        }
    }

    /// One step on input `x` `[B, F]` from state (h, c); `extra` is added to the
    /// pre-activations (the decoder's constant context term).
    pub fn step(
        &self,
        x: Tensor<2>,
        h_c: (Tensor<2>, Tensor<2>),
        extra: Option<Tensor<2>>,
    ) -> (Tensor<2>, Tensor<2>) {
        let mut z = self.gates.forward(Tensor::cat(vec![x, h_c.0.clone()], 1));
        if let Some(e) = extra {
            z = z + e;
        }
        self.update(z, h_c)
    }

    /// Run over a whole `[B, T, F]` sequence from a zero state; the final (h, c). The input
    /// part of the gates is one product over all steps; the recurrence is one fused operation
    /// (`lstm_fused::sequence`).
    pub fn forward_final(&self, x: Tensor<3>) -> (Tensor<2>, Tensor<2>) {
        if !self.fused || !crate::nn::lstm_fused::available(&x) {
            // Other backends: per-step tensor ops, slicing the (gradient-free) input.
            return self.forward_final_stepwise(x);
        }
        let [b, t, f] = x.dims();
        let w = self.gates.weight.val();
        let w_x = w.clone().slice(s![0..f, ..]);
        let w_h = w.slice(s![f..f + self.d_hidden, ..]);
        let mut xw = x.reshape([b * t, f]).matmul(w_x);
        if let Some(bias) = &self.gates.bias {
            xw = xw + bias.val().unsqueeze_dim::<2>(0);
        }
        crate::nn::lstm_fused::sequence(xw.reshape([b, t, 4 * self.d_hidden]), w_h)
    }

    /// [`PackedLstm::forward_final`] step by step through [`PackedLstm::step`] (the reference
    /// the fused sequence is tested against).
    pub fn forward_final_stepwise(&self, x: Tensor<3>) -> (Tensor<2>, Tensor<2>) {
        let [b, t, f] = x.dims();
        let device = x.device();
        let mut h_c = (
            Tensor::zeros([b, self.d_hidden], &device),
            Tensor::zeros([b, self.d_hidden], &device),
        );
        for k in 0..t {
            let xk = x.clone().slice(s![.., k..k + 1, ..]).reshape([b, f]);
            h_c = self.step(xk, h_c, None);
        }
        h_c
    }
}

/// Split a packed decoder over [e, ŷ] into the context part (e → gates, with the bias: computed
/// once per sequence) and the per-step part over [ŷ, h].
pub fn split_context(l: PackedLstm, d_context: usize, device: &Device) -> (Linear, PackedLstm) {
    let w = l.gates.weight.val();
    let [rows, cols] = w.dims();
    let ctx = linear(
        plain(w.clone().slice(s![0..d_context, ..])),
        l.gates.bias.as_ref().map(|b| plain(b.val())),
        device,
    );
    let step = PackedLstm {
        gates: linear(plain(w.slice(s![d_context..rows, ..])), None, device),
        d_input: l.d_input - d_context,
        d_hidden: l.d_hidden,
        fused: true,
    };
    debug_assert_eq!(cols, 4 * l.d_hidden);
    (ctx, step)
}
