//! Normalized, model-ready arrays of a split, and their mini-batches as tensors.

use super::features::{rebase, Features, OUT_DIM};
use super::normalization::{modality_inputs, Normalization, RawInput};
use crate::nn::model::TossNetConfig;
use burn::prelude::*;
use tossnet_data::loader::TossData;

/// Analy-TossNet's targets: residuals over the Analytical flight of every toss of `data`.
pub fn rebase_on_analytical(f: &mut Features, data: &TossData) {
    let truth: Vec<_> = (0..data.len())
        .map(|i| crate::baseline::truth(data, i).0)
        .collect();
    let bases: Vec<_> = (0..data.len())
        .map(|i| crate::baseline::analytical(data, i))
        .collect();
    rebase(f, &truth, &bases);
}

/// Normalized, model-ready arrays of a split.
pub struct Prepared {
    /// Raw features (with the release references).
    pub features: Features,
    /// Normalized inputs, one per modality.
    pub inputs: Vec<(Vec<f32>, usize, usize)>,
    /// Normalized targets `[n, tw, 6]`.
    pub target: Vec<f32>,
}

/// Normalize `f` for `cfg`'s modalities.
pub fn prepare(f: Features, cfg: &TossNetConfig, norm: &Normalization) -> Prepared {
    let raw = modality_inputs(&f, cfg);
    prepare_inputs(f, raw, norm)
}

/// Normalize raw input streams and `f`'s targets.
pub fn prepare_inputs(f: Features, raw: Vec<RawInput>, norm: &Normalization) -> Prepared {
    let inputs = raw
        .into_iter()
        .zip(&norm.inputs)
        .map(|((mut d, t, dim), n)| {
            n.apply(&mut d);
            (d, t, dim)
        })
        .collect();
    let mut target = f.target.clone();
    norm.target.apply(&mut target);
    Prepared {
        features: f,
        inputs,
        target,
    }
}

/// Tensors of the rows `rows` of `p` on `device`: inputs, targets, valid mask `[B, n, 1]`.
pub fn batch(
    p: &Prepared,
    rows: &[usize],
    device: &Device,
) -> (Vec<Tensor<3>>, Tensor<3>, Tensor<3>) {
    let b = rows.len();
    let inputs = p
        .inputs
        .iter()
        .map(|(d, t, dim)| {
            let l = t * dim;
            let mut v = Vec::with_capacity(b * l);
            for &r in rows {
                v.extend_from_slice(&d[r * l..(r + 1) * l]);
            }
            Tensor::<3>::from_data(TensorData::new(v, [b, *t, *dim]), device)
        })
        .collect();
    let tw = p.features.tw;
    let l = tw * OUT_DIM;
    let mut y = Vec::with_capacity(b * l);
    let mut mask = Vec::with_capacity(b * tw);
    for &r in rows {
        y.extend_from_slice(&p.target[r * l..(r + 1) * l]);
        mask.extend(
            p.features.valid[r * tw..(r + 1) * tw]
                .iter()
                .map(|&v| v as u8 as f32),
        );
    }
    (
        inputs,
        Tensor::<3>::from_data(TensorData::new(y, [b, tw, OUT_DIM]), device),
        Tensor::<3>::from_data(TensorData::new(mask, [b, tw, 1]), device),
    )
}
