//! The physical decoder as one autodiff operation of the training graph (CPU `flex` backend):
//! parameters `[B, PARAMS]` → residuals `[B, n, 6]`.
//!
//! The forward pass runs [`flight::residuals`] per toss in f64 on dual numbers, which gives the
//! values and the Jacobian ∂residual/∂parameter `[n·6, PARAMS]` at once (rayon over tosses:
//! each row is computed alone, so the result does not depend on the thread count); the
//! backward pass contracts the incoming gradient with the saved Jacobian. The loss of Eq. (4)
//! thus back-propagates through the exact flight into the network that chose the parameters.
//!
//! Other backends get the values without a gradient (inference only): training refuses them
//! (`phys::train`).

use super::dual::{Dual, Scalar};
use super::flight::{residuals, Grid, TossContext, OUT, PARAMS};
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::{
    BalancedCheckpointing, CheckpointStrategy, NoCheckpointing,
};
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::{Autodiff, Flex};
use burn::prelude::*;
use rayon::prelude::*;

type FloatAd<C> = <Autodiff<Flex, C> as burn::backend::BackendTypes>::FloatTensorPrimitive;

fn to_vec(t: FlexTensor) -> Vec<f32> {
    let t = if t.as_slice::<f32>().is_some() {
        t
    } else {
        t.to_contiguous()
    };
    t.as_slice::<f32>()
        .expect("f32 parameters and gradients")
        .to_vec()
}

/// Values `[B, n, 6]` and, with `jacobian`, ∂values/∂params `[B, n·6, PARAMS]`, row by row.
fn run(
    params: &[f32],
    contexts: &[TossContext],
    grid: &Grid,
    jacobian: bool,
) -> (Vec<f32>, Vec<f32>) {
    let n = grid.t_s.len();
    let rows: Vec<(Vec<f32>, Vec<f32>)> = params
        .par_chunks_exact(PARAMS)
        .zip(contexts.par_iter())
        .map(|(p, ctx)| {
            if jacobian {
                let d: [Dual<PARAMS>; PARAMS] = std::array::from_fn(|k| Dual::var(p[k] as f64, k));
                let mut out = vec![[<Dual<PARAMS> as Scalar>::c(0.0); OUT]; n];
                residuals(&d, ctx, grid, &mut out);
                let vals = out.iter().flatten().map(|x| x.re as f32).collect();
                let jac = out
                    .iter()
                    .flatten()
                    .flat_map(|x| x.eps.iter().map(|&e| e as f32))
                    .collect();
                (vals, jac)
            } else {
                let v: [f64; PARAMS] = std::array::from_fn(|k| p[k] as f64);
                let mut out = vec![[0.0; OUT]; n];
                residuals(&v, ctx, grid, &mut out);
                (
                    out.iter().flatten().map(|&x| x as f32).collect(),
                    Vec::new(),
                )
            }
        })
        .collect();
    let mut vals = Vec::with_capacity(rows.len() * n * OUT);
    let mut jac = Vec::with_capacity(if jacobian {
        vals.capacity() * PARAMS
    } else {
        0
    });
    for (v, j) in rows {
        vals.extend(v);
        jac.extend(j);
    }
    (vals, jac)
}

/// The saved Jacobian `[B, n·6, PARAMS]`.
#[derive(Debug, Clone)]
struct Saved {
    jac: Vec<f32>,
    b: usize,
    outs: usize,
}

#[derive(Debug)]
struct FlightBackward;

impl Backward<Flex, 1> for FlightBackward {
    type State = Saved;

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let Saved { jac, b, outs } = ops.state;
        let g = to_vec(grads.consume::<Flex>(&ops.node));
        let [parent] = ops.parents;
        let Some(node) = parent else { return };
        let mut dp = vec![0f32; b * PARAMS];
        dp.par_chunks_exact_mut(PARAMS)
            .enumerate()
            .for_each(|(r, d)| {
                let gr = &g[r * outs..(r + 1) * outs];
                let jr = &jac[r * outs * PARAMS..(r + 1) * outs * PARAMS];
                for (gi, row) in gr.iter().zip(jr.chunks_exact(PARAMS)) {
                    for (dk, jk) in d.iter_mut().zip(row) {
                        *dk += gi * jk;
                    }
                }
            });
        grads.register::<Flex>(
            node.id,
            FlexTensor::from_data(TensorData::new(dp, [b, PARAMS])),
        );
    }
}

fn tracked<C: CheckpointStrategy>(
    params: FloatAd<C>,
    contexts: &[TossContext],
    grid: &Grid,
) -> FloatAd<C> {
    let (p, node) = params.into_parts();
    let p = to_vec(p);
    let b = p.len() / PARAMS;
    let outs = grid.t_s.len() * OUT;
    let shape = [b, grid.t_s.len(), OUT];
    match FlightBackward
        .prepare::<C>([node])
        .compute_bound()
        .stateful()
    {
        OpsKind::Tracked(prep) => {
            let (vals, jac) = run(&p, contexts, grid, true);
            prep.finish(
                Saved { jac, b, outs },
                FlexTensor::from_data(TensorData::new(vals, shape)),
            )
        }
        OpsKind::UnTracked(prep) => {
            let (vals, _) = run(&p, contexts, grid, false);
            prep.finish(FlexTensor::from_data(TensorData::new(vals, shape)))
        }
    }
}

/// The residuals `[B, n, 6]` of the flights with parameters `params` `[B, PARAMS]` and one
/// context per row, differentiable on the flex backend.
pub fn flight(params: Tensor<2>, contexts: &[TossContext], grid: &Grid) -> Tensor<3> {
    let [b, k] = params.dims();
    assert_eq!(k, PARAMS, "decoder parameters");
    assert_eq!(b, contexts.len(), "one context per row");
    macro_rules! autodiff {
        ($c:ty) => {
            if let Ok(p) = params.clone().try_into_primitive::<Autodiff<Flex, $c>>() {
                return Tensor::<3>::from_primitive::<Autodiff<Flex, $c>>(tracked::<$c>(
                    p, contexts, grid,
                ));
            }
        };
    }
    autodiff!(NoCheckpointing);
    autodiff!(BalancedCheckpointing);
    let device = params.device();
    let p: Vec<f32> = params
        .into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("f32 parameters");
    let (vals, _) = run(&p, contexts, grid, false);
    Tensor::<3>::from_data(TensorData::new(vals, [b, grid.t_s.len(), OUT]), &device)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::features::{Reference, ResidualFrame};
    use nalgebra::{UnitQuaternion, Vector3};

    fn setup(b: usize) -> (Vec<TossContext>, Grid, Vec<f32>) {
        let contexts = (0..b)
            .map(|i| {
                let r = Reference {
                    position: Vector3::new(0.4, 0.0, 0.5),
                    orientation: UnitQuaternion::from_euler_angles(0.2 * i as f64, -0.4, 0.9),
                    velocity: Vector3::new(1.0, 0.3 * i as f64, 2.0),
                    angular_velocity: Vector3::new(3.0, -1.0 + i as f64, 4.0),
                };
                TossContext::new(&r, 0.011)
            })
            .collect();
        let grid = Grid {
            t_s: (1..=20).map(|j| j as f64 * 0.01).collect(),
            dt_s: 5e-3,
            frame: ResidualFrame::Carried,
        };
        let mut p = Vec::new();
        for i in 0..b {
            let x = i as f32 * 0.1;
            p.extend([
                0.01,
                -0.02 + x * 0.01,
                0.05,
                0.02,
                0.0,
                -x * 0.1,
                0.1,
                -0.2,
                x,
                -7.0,
                -6.5 - x,
                -6.8,
                1.0,
                0.1,
                -0.2 + x,
                0.05,
            ]);
        }
        (contexts, grid, p)
    }

    #[test]
    fn gradient_through_the_flight_matches_finite_differences() {
        let (ctx, grid, p0) = setup(3);
        let device = Device::flex().autodiff();
        let probe: Vec<f32> = (0..3 * 20 * OUT)
            .map(|i| ((i * 7919) % 13) as f32 - 6.0)
            .collect();
        let probe_t = Tensor::<3>::from_data(TensorData::new(probe.clone(), [3, 20, OUT]), &device);
        let p = Tensor::<2>::from_data(TensorData::new(p0.clone(), [3, PARAMS]), &device)
            .require_grad();
        let y = flight(p.clone(), &ctx, &grid);
        let g = (y * probe_t).sum().backward();
        let grad: Vec<f32> = p.grad(&g).unwrap().into_data().try_to_vec::<f32>().unwrap();
        // Central differences of the probe-weighted sum in f64.
        let f = |pv: &[f32]| -> f64 {
            let (v, _) = run(pv, &ctx, &grid, false);
            v.iter()
                .zip(&probe)
                .map(|(a, b)| *a as f64 * *b as f64)
                .sum()
        };
        let mut worst = 0.0f64;
        for k in 0..p0.len() {
            let h = 1e-3f32;
            let (mut a, mut b) = (p0.clone(), p0.clone());
            a[k] += h;
            b[k] -= h;
            let fd = (f(&a) - f(&b)) / (2.0 * h as f64);
            worst = worst.max((grad[k] as f64 - fd).abs() / (1.0 + fd.abs()));
        }
        eprintln!("gradient vs finite differences: {worst:e}");
        assert!(worst < 3e-4, "gradient vs finite differences: {worst:e}");
    }

    #[test]
    fn plain_and_autodiff_paths_give_the_same_values() {
        let (ctx, grid, p0) = setup(4);
        let plain = Device::flex();
        let a = flight(
            Tensor::<2>::from_data(TensorData::new(p0.clone(), [4, PARAMS]), &plain),
            &ctx,
            &grid,
        );
        let ad = plain.autodiff();
        let b = flight(
            Tensor::<2>::from_data(TensorData::new(p0, [4, PARAMS]), &ad).require_grad(),
            &ctx,
            &grid,
        );
        let (a, b): (Vec<f32>, Vec<f32>) = (
            a.into_data().try_to_vec::<f32>().unwrap(),
            b.into_data().try_to_vec::<f32>().unwrap(),
        );
        assert_eq!(a, b);
    }
}
