//! The loss of Eq. (4) and its Euclidean form.

use burn::prelude::*;
use serde::{Deserialize, Serialize};

/// How the per-waypoint errors of Eq. (4) are summed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LossKind {
    /// Eq. (4): squared L2 of the normalized position and orientation residuals.
    #[default]
    Squared,
    /// The L2 norms themselves (√(‖·‖² + ε)), what the rooted ADE averages: an outlier toss
    /// (a slip, a chattering grasp) weighs in proportion to its error, not its square.
    Euclidean,
}

/// Eq. (4) on normalized targets over valid waypoints:
/// w_p Σ_j ‖p_j − p̂_j‖² / n + w_o Σ_j ‖o_j − ô_j‖² / n, averaged over the batch.
pub fn loss(pred: Tensor<3>, y: Tensor<3>, mask: Tensor<3>, w_p: f64, w_o: f64) -> Tensor<1> {
    loss_of(LossKind::Squared, pred, y, mask, w_p, w_o)
}

/// The loss `kind` on normalized targets over valid waypoints (see [`LossKind`]).
pub fn loss_of(
    kind: LossKind,
    pred: Tensor<3>,
    y: Tensor<3>,
    mask: Tensor<3>,
    w_p: f64,
    w_o: f64,
) -> Tensor<1> {
    let n = mask.clone().sum();
    let se = (pred - y).powi_scalar(2);
    let part = |r: std::ops::Range<usize>| -> Tensor<1> {
        let e = se.clone().slice(s![.., .., r]);
        let e = match kind {
            LossKind::Squared => e,
            // ε keeps the gradient finite at an exact prediction (1e-6 of a normalized unit).
            LossKind::Euclidean => e.sum_dim(2).add_scalar(1e-12).sqrt(),
        };
        (e * mask.clone()).sum() / n.clone()
    };
    part(0..3).mul_scalar(w_p) + part(3..6).mul_scalar(w_o)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn losses_on_a_known_residual() {
        let d = Device::flex();
        // Two waypoints: position error (3, 4, 0) and orientation error (0, 0, 2) on the first,
        // a masked-out second one with a huge error.
        let pred = Tensor::<3>::from_data(
            TensorData::new(
                vec![
                    3.0f32, 4.0, 0.0, 0.0, 0.0, 2.0, 9e3, 0.0, 0.0, 0.0, 0.0, 0.0,
                ],
                [1, 2, 6],
            ),
            &d,
        );
        let y = Tensor::<3>::zeros([1, 2, 6], &d);
        let mask = Tensor::<3>::from_data(TensorData::new(vec![1.0f32, 0.0], [1, 2, 1]), &d);
        let l = |k: LossKind, w_p: f64, w_o: f64| {
            loss_of(k, pred.clone(), y.clone(), mask.clone(), w_p, w_o).into_scalar::<f32>()
        };
        assert_eq!(l(LossKind::Squared, 1.0, 1.0), 25.0 + 4.0);
        assert!((l(LossKind::Euclidean, 1.0, 1.0) - 7.0).abs() < 1e-5);
        assert!((l(LossKind::Euclidean, 2.0, 0.5) - 11.0).abs() < 1e-5);
    }
}
