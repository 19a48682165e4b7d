//! The packed LSTM used for training equals burn's generic `nn::Lstm` in outputs and gradients,
//! and its gradients match finite differences.

use burn::nn::LstmConfig;
use burn::prelude::*;
use burn::tensor::Distribution;
use tossnet_model::nn::lstm::PackedLstm;

const B: usize = 3;
const T: usize = 9;
const F: usize = 5;
const H: usize = 6;

fn max_abs(a: Tensor<2>, b: Tensor<2>) -> f32 {
    (a - b).abs().max().into_scalar::<f32>()
}

#[test]
fn packed_lstm_equals_generic_in_outputs_and_gradients() {
    let device = Device::flex().autodiff();
    device.seed(7);
    let generic = LstmConfig::new(F, H, true).init(&device);
    let packed = PackedLstm::from_lstm(&generic, &device);
    let x = Tensor::<3>::random([B, T, F], Distribution::Normal(0.0, 1.0), &device);
    let probe = Tensor::<2>::random([B, H], Distribution::Normal(0.0, 1.0), &device);

    // The fused recurrence must be the path taken on this device, or the check is void.
    let xw = Tensor::<3>::zeros([B, T, 4 * H], &device);
    let w_h = Tensor::<2>::zeros([H, 4 * H], &device);
    assert!(tossnet_model::nn::lstm_fused::sequence_fused(&xw, &w_h).is_some());
    let g_state = generic.forward(x.clone(), None).1;
    let (h, c) = packed.forward_final(x);
    let dh = max_abs(g_state.hidden.clone(), h.clone());
    let dc = max_abs(g_state.cell.clone(), c.clone());
    assert!(
        dh < 1e-6 && dc < 1e-6,
        "forward differs: h {dh:e}, c {dc:e}"
    );

    // Gradients of the same scalar through both paths.
    let lg = (g_state.hidden * probe.clone()).sum() + g_state.cell.sum();
    let lp = (h * probe.clone()).sum() + c.sum();
    let gg = lg.backward();
    let gp = lp.backward();
    let w = packed.gates_weight().grad(&gp).unwrap(); // [F + H, 4H]
    let b = packed.gates_bias().grad(&gp).unwrap(); // [4H]
    let gates = [
        &generic.input_gate,
        generic.forget_gate.as_ref().unwrap(),
        &generic.cell_gate,
        &generic.output_gate,
    ];
    let mut worst = 0.0f32;
    for (k, g) in gates.iter().enumerate() {
        let cols = k * H..(k + 1) * H;
        let wx = g.input_transform.weight.val().grad(&gg).unwrap();
        let wh = g.hidden_transform.weight.val().grad(&gg).unwrap();
        let bx = g
            .input_transform
            .bias
            .as_ref()
            .unwrap()
            .val()
            .grad(&gg)
            .unwrap();
        worst = worst
            .max(max_abs(wx, w.clone().slice(s![0..F, cols.clone()])))
            .max(max_abs(wh, w.clone().slice(s![F..F + H, cols.clone()])))
            .max(max_abs(
                bx.unsqueeze_dim::<2>(0),
                b.clone().slice(s![cols]).unsqueeze_dim::<2>(0),
            ));
    }
    eprintln!("max |Δ gradient| packed vs generic: {worst:e}");
    assert!(worst < 1e-4, "gradients differ by {worst:e}");
}

#[test]
fn packed_lstm_gradient_matches_finite_differences() {
    let device = Device::flex().autodiff();
    device.seed(3);
    let lstm = PackedLstm::new(F, H, &device);
    let x = Tensor::<3>::random([B, T, F], Distribution::Normal(0.0, 1.0), &device);
    let probe = Tensor::<2>::random([B, H], Distribution::Normal(0.0, 1.0), &device);
    let loss = |l: &PackedLstm| {
        let (h, c) = l.forward_final(x.clone());
        (h * probe.clone()).sum() + (c.clone() * c).sum() * 0.5
    };
    let grads = loss(&lstm).backward();
    let g: Vec<f32> = lstm
        .gates_weight()
        .grad(&grads)
        .unwrap()
        .into_data()
        .try_to_vec()
        .unwrap();
    let w0: Vec<f32> = lstm.gates_weight().into_data().try_to_vec().unwrap();
    let eps = 1e-2f32;
    let mut checked = 0;
    // A spread of entries: input and hidden rows, every gate block.
    for idx in (0..w0.len()).step_by(37) {
        let at = |delta: f32| {
            let mut w = w0.clone();
            w[idx] += delta;
            let l = lstm.with_gates_weight(Tensor::<2>::from_data(
                TensorData::new(w, [F + H, 4 * H]),
                &device,
            ));
            loss(&l).into_scalar::<f32>() as f64
        };
        let fd = (at(eps) - at(-eps)) / (2.0 * eps as f64);
        let err = (fd - g[idx] as f64).abs();
        assert!(
            err < 2e-3 + 2e-2 * fd.abs(),
            "entry {idx}: finite difference {fd:e}, gradient {:e}",
            g[idx]
        );
        checked += 1;
    }
    assert!(checked >= 4);
}

#[test]
fn fused_gate_update_equals_tensor_ops_with_gradients() {
    use tossnet_model::nn::lstm_fused::{gates, gates_generic};
    let device = Device::flex().autodiff();
    device.seed(11);
    let (b, h) = (5, 7);
    let z0 = Tensor::<2>::random([b, 4 * h], Distribution::Normal(0.0, 2.0), &device).into_data();
    let c0 = Tensor::<2>::random([b, h], Distribution::Normal(0.0, 1.0), &device).into_data();
    let wh = Tensor::<2>::random([b, h], Distribution::Normal(0.0, 1.0), &device);
    type Gate = fn(Tensor<2>, Tensor<2>) -> (Tensor<2>, Tensor<2>);
    let run = |f: Gate| {
        let z = Tensor::<2>::from_data(z0.clone(), &device).require_grad();
        let c = Tensor::<2>::from_data(c0.clone(), &device).require_grad();
        // Two chained steps: c and h of the first feed the second.
        let (h1, c1) = f(z.clone(), c.clone());
        let (h2, c2) = f(z.clone() * 0.5 + h1.clone().repeat_dim(1, 4), c1.clone());
        let loss = (h2.clone() * wh.clone()).sum() + c2.clone().sum() + (h1 * c1).sum();
        let g = loss.backward();
        (h2, c2, z.grad(&g).unwrap(), c.grad(&g).unwrap())
    };
    let (ha, ca, dza, dca) = run(gates);
    let (hb, cb, dzb, dcb) = run(gates_generic);
    let worst = max_abs(ha, hb)
        .max(max_abs(ca, cb))
        .max(max_abs(dza, dzb))
        .max(max_abs(dca, dcb));
    eprintln!("fused vs generic gate update, max |Δ| over h, c, dz, dc: {worst:e}");
    assert!(worst < 1e-5, "fused gate update differs by {worst:e}");
    // Plain (inference) device: forward only, same values.
    let plain = Device::flex();
    let z = Tensor::<2>::from_data(z0, &plain);
    let c = Tensor::<2>::from_data(c0, &plain);
    let (hf, cf) = gates(z.clone(), c.clone());
    let (hg, cg) = gates_generic(z, c);
    assert!(max_abs(hf, hg).max(max_abs(cf, cg)) < 1e-6);
}
