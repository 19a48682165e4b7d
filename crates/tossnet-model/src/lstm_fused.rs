//! The LSTM gate update as one autodiff operation with its own backward pass (CPU `flex`
//! backend): (z `[B, 4H]`, c_prev `[B, H]`) → (h, c), c = σ(f)⊙c_prev + σ(i)⊙tanh(g),
//! h = σ(o)⊙tanh(c). Forward and backward are single passes over f32 slices with vectorized
//! activations (`fastmath`), compiled for AVX2+FMA when the CPU has it; the activated gates and
//! tanh(c) are stored once for the backward pass. On other backends (GPU) the same mathematics
//! runs as burn tensor ops ([`gates_generic`]).
//!
//! burn 0.22 reaches the backend primitive through its `extension` feature
//! (`Tensor::try_into_primitive` / `from_primitive`); the autodiff node is registered with
//! `burn_autodiff::ops::Backward`. An autodiff node has one output, so the op returns
//! [h | c] `[B, 2H]` and the caller's two slices bring their gradients back summed.

use crate::fastmath::{sigmoid_in_place, tanh_in_place};
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::{
    BalancedCheckpointing, CheckpointStrategy, NoCheckpointing,
};
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::{Autodiff, Flex};
use burn::prelude::*;
use burn::tensor::activation::sigmoid;
use burn::tensor::DType;

type FloatAd<C> = <Autodiff<Flex, C> as burn::backend::BackendTypes>::FloatTensorPrimitive;

/// A contiguous f32 flex tensor (copies only a strided one).
fn contiguous(t: FlexTensor) -> Option<FlexTensor> {
    if t.dtype() != DType::F32 {
        return None;
    }
    Some(if t.as_slice::<f32>().is_some() {
        t
    } else {
        t.to_contiguous()
    })
}

fn data(t: &FlexTensor) -> &[f32] {
    t.as_slice::<f32>()
        .expect("contiguous f32 (checked by `contiguous`)")
}

fn flex(v: Vec<f32>, shape: [usize; 2]) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(v, shape.to_vec()))
}

/// Forward kernel: [h | c] `[B, 2H]`, activated gates `[B, 4H]`, tanh(c) `[B, H]`.
#[inline(always)]
fn forward_impl(z: &[f32], cp: &[f32], b: usize, h: usize) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let mut act = z.to_vec();
    let mut hc = vec![0f32; b * 2 * h];
    let mut tc = vec![0f32; b * h];
    for r in 0..b {
        let a = &mut act[r * 4 * h..(r + 1) * 4 * h];
        sigmoid_in_place(&mut a[..2 * h]);
        tanh_in_place(&mut a[2 * h..3 * h]);
        sigmoid_in_place(&mut a[3 * h..]);
        let (i, rest) = a.split_at(h);
        let (f, rest) = rest.split_at(h);
        let (g, o) = rest.split_at(h);
        let (ho, co) = hc[r * 2 * h..(r + 1) * 2 * h].split_at_mut(h);
        let cp = &cp[r * h..(r + 1) * h];
        let t = &mut tc[r * h..(r + 1) * h];
        for j in 0..h {
            co[j] = f[j] * cp[j] + i[j] * g[j];
            t[j] = co[j];
        }
        tanh_in_place(t);
        for j in 0..h {
            ho[j] = o[j] * t[j];
        }
    }
    (hc, act, tc)
}

/// Backward kernel: (dz `[B, 4H]`, dc_prev `[B, H]`) from d[h | c] and the saved values.
#[inline(always)]
fn backward_impl(
    dhc: &[f32],
    act: &[f32],
    cp: &[f32],
    tc: &[f32],
    b: usize,
    h: usize,
) -> (Vec<f32>, Vec<f32>) {
    let mut dz = vec![0f32; b * 4 * h];
    let mut dcp = vec![0f32; b * h];
    for r in 0..b {
        let a = &act[r * 4 * h..(r + 1) * 4 * h];
        let (i, f, g, o) = (&a[..h], &a[h..2 * h], &a[2 * h..3 * h], &a[3 * h..]);
        let (dh, dc) = dhc[r * 2 * h..(r + 1) * 2 * h].split_at(h);
        let (cp, t) = (&cp[r * h..(r + 1) * h], &tc[r * h..(r + 1) * h]);
        let dz = &mut dz[r * 4 * h..(r + 1) * 4 * h];
        let dcp = &mut dcp[r * h..(r + 1) * h];
        for j in 0..h {
            let dct = dc[j] + dh[j] * o[j] * (1.0 - t[j] * t[j]);
            dz[j] = dct * g[j] * i[j] * (1.0 - i[j]);
            dz[h + j] = dct * cp[j] * f[j] * (1.0 - f[j]);
            dz[2 * h + j] = dct * i[j] * (1.0 - g[j] * g[j]);
            dz[3 * h + j] = dh[j] * t[j] * o[j] * (1.0 - o[j]);
            dcp[j] = dct * f[j];
        }
    }
    (dz, dcp)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn forward_avx2(
    z: &[f32],
    cp: &[f32],
    b: usize,
    h: usize,
) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    forward_impl(z, cp, b, h)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn backward_avx2(
    dhc: &[f32],
    act: &[f32],
    cp: &[f32],
    tc: &[f32],
    b: usize,
    h: usize,
) -> (Vec<f32>, Vec<f32>) {
    backward_impl(dhc, act, cp, tc, b, h)
}

fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

fn forward_kernel(z: &[f32], cp: &[f32], b: usize, h: usize) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU supports AVX2 and FMA (checked at run time).
        return unsafe { forward_avx2(z, cp, b, h) };
    }
    forward_impl(z, cp, b, h)
}

fn backward_kernel(
    dhc: &[f32],
    act: &[f32],
    cp: &[f32],
    tc: &[f32],
    b: usize,
    h: usize,
) -> (Vec<f32>, Vec<f32>) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU supports AVX2 and FMA (checked at run time).
        return unsafe { backward_avx2(dhc, act, cp, tc, b, h) };
    }
    backward_impl(dhc, act, cp, tc, b, h)
}

/// What the backward pass needs.
#[derive(Debug, Clone)]
struct Saved {
    act: FlexTensor,
    c_prev: FlexTensor,
    tanh_c: FlexTensor,
    b: usize,
    h: usize,
}

#[derive(Debug)]
struct GatesBackward;

impl Backward<Flex, 2> for GatesBackward {
    type State = Saved;

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _: &mut Checkpointer) {
        let Saved {
            act,
            c_prev,
            tanh_c,
            b,
            h,
        } = ops.state;
        let grad = contiguous(grads.consume::<Flex>(&ops.node)).expect("f32 gradient");
        let [z_parent, c_parent] = ops.parents;
        if z_parent.is_none() && c_parent.is_none() {
            return;
        }
        let (dz, dcp) =
            backward_kernel(data(&grad), data(&act), data(&c_prev), data(&tanh_c), b, h);
        if let Some(node) = z_parent {
            grads.register::<Flex>(node.id, flex(dz, [b, 4 * h]));
        }
        if let Some(node) = c_parent {
            grads.register::<Flex>(node.id, flex(dcp, [b, h]));
        }
    }
}

fn gates_autodiff<C: CheckpointStrategy>(z: FloatAd<C>, c_prev: FloatAd<C>) -> Option<FloatAd<C>> {
    let (z, gz) = z.into_parts();
    let (cp, gc) = c_prev.into_parts();
    let (z, cp) = (contiguous(z)?, contiguous(cp)?);
    let (b, h) = (cp.layout().shape()[0], cp.layout().shape()[1]);
    let (hc, act, tc) = forward_kernel(data(&z), data(&cp), b, h);
    let out = flex(hc, [b, 2 * h]);
    Some(
        match GatesBackward
            .prepare::<C>([gz, gc])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => prep.finish(
                Saved {
                    act: flex(act, [b, 4 * h]),
                    c_prev: cp,
                    tanh_c: flex(tc, [b, h]),
                    b,
                    h,
                },
                out,
            ),
            OpsKind::UnTracked(prep) => prep.finish(out),
        },
    )
}

/// [h | c] through the fused op, if the tensors live on the flex backend (with or without
/// autodiff); None on other backends.
fn fused(z: &Tensor<2>, c_prev: &Tensor<2>) -> Option<Tensor<2>> {
    macro_rules! autodiff {
        ($c:ty) => {
            if let (Ok(zp), Ok(cp)) = (
                z.clone().try_into_primitive::<Autodiff<Flex, $c>>(),
                c_prev.clone().try_into_primitive::<Autodiff<Flex, $c>>(),
            ) {
                return gates_autodiff::<$c>(zp, cp)
                    .map(Tensor::<2>::from_primitive::<Autodiff<Flex, $c>>);
            }
        };
    }
    autodiff!(NoCheckpointing);
    autodiff!(BalancedCheckpointing);
    let zp = contiguous(z.clone().try_into_primitive::<Flex>().ok()?)?;
    let cp = contiguous(c_prev.clone().try_into_primitive::<Flex>().ok()?)?;
    let (b, h) = (cp.layout().shape()[0], cp.layout().shape()[1]);
    let (hc, _, _) = forward_kernel(data(&zp), data(&cp), b, h);
    Some(Tensor::<2>::from_primitive::<Flex>(flex(hc, [b, 2 * h])))
}

/// The gate update with burn tensor ops (any backend; the reference for the fused op).
pub fn gates_generic(z: Tensor<2>, c_prev: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
    let mut g = z.chunk(4, 1).into_iter();
    let (i, f, gc, o) = (
        sigmoid(g.next().unwrap()),
        sigmoid(g.next().unwrap()),
        g.next().unwrap().tanh(),
        sigmoid(g.next().unwrap()),
    );
    let c = f * c_prev + i * gc;
    (o * c.clone().tanh(), c)
}

/// The gate update: fused on the flex CPU backend, generic elsewhere.
pub fn gates(z: Tensor<2>, c_prev: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
    let [b, h] = c_prev.dims();
    match fused(&z, &c_prev) {
        Some(hc) => (
            hc.clone().slice(s![0..b, 0..h]),
            hc.slice(s![0..b, h..2 * h]),
        ),
        None => gates_generic(z, c_prev),
    }
}

// ---------------------------------------------------------------------------------------------
// Whole-sequence recurrence: the encoders' backpropagation through time in one operation.
// ---------------------------------------------------------------------------------------------

/// Row-major `[rows, cols]` view for gemm: (pointer, row stride, column stride).
#[derive(Clone, Copy)]
struct Mat {
    ptr: *const f32,
    rs: isize,
    cs: isize,
}

/// dst (`m × n`, row stride `dst_rs`) = [dst +] lhs (`m × k`) · rhs (`k × n`) (gemm's own
/// argument list, minus the constants).
#[allow(clippy::too_many_arguments)]
///
/// # Safety
/// Every view must cover the elements its strides address for the given sizes.
unsafe fn matmul(
    m: usize,
    n: usize,
    k: usize,
    dst: *mut f32,
    dst_rs: isize,
    acc: bool,
    lhs: Mat,
    rhs: Mat,
) {
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst,
            1,
            dst_rs,
            acc,
            lhs.ptr,
            lhs.cs,
            lhs.rs,
            rhs.ptr,
            rhs.cs,
            rhs.rs,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// Values saved by the sequence forward pass, `[B, T, ·]` row-major.
#[derive(Debug, Clone)]
struct SeqSaved {
    /// Activated gates σ(i), σ(f), tanh(g), σ(o) `[B, T, 4H]`.
    act: Vec<f32>,
    /// c_{t−1} `[B, T, H]`.
    c_prev: Vec<f32>,
    /// tanh(c_t) `[B, T, H]`.
    tanh_c: Vec<f32>,
    /// h_{t−1} `[B, T, H]`.
    h_prev: Vec<f32>,
    /// W_h `[H, 4H]`.
    w_h: Vec<f32>,
    b: usize,
    t: usize,
    h: usize,
}

/// Forward over the sequence from a zero state: [h_T | c_T] `[B, 2H]` and the saved values.
#[inline(always)]
fn seq_forward_impl(xw: &[f32], w_h: &[f32], b: usize, t: usize, h: usize) -> (Vec<f32>, SeqSaved) {
    let g4 = 4 * h;
    let mut act = xw.to_vec();
    let mut c_prev = vec![0f32; b * t * h];
    let mut tanh_c = vec![0f32; b * t * h];
    let mut h_prev = vec![0f32; b * t * h];
    let mut c_state = vec![0f32; b * h];
    let mut h_state = vec![0f32; b * h];
    let w = Mat {
        ptr: w_h.as_ptr(),
        rs: g4 as isize,
        cs: 1,
    };
    for s in 0..t {
        if s > 0 {
            // z_s = xw_s + h_{s−1} W_h, accumulated in place in `act`.
            // SAFETY: act row (r, s) is g4 values at (r·t + s)·g4, h_prev row (r, s) is h
            // values at (r·t + s)·h, for r < b; w_h is h × g4 row-major.
            unsafe {
                matmul(
                    b,
                    g4,
                    h,
                    act.as_mut_ptr().add(s * g4),
                    (t * g4) as isize,
                    true,
                    Mat {
                        ptr: h_prev.as_ptr().add(s * h),
                        rs: (t * h) as isize,
                        cs: 1,
                    },
                    w,
                );
            }
        }
        for r in 0..b {
            let row = (r * t + s) * g4;
            let a = &mut act[row..row + g4];
            sigmoid_in_place(&mut a[..2 * h]);
            tanh_in_place(&mut a[2 * h..3 * h]);
            sigmoid_in_place(&mut a[3 * h..]);
            let k = (r * t + s) * h;
            let c = &mut c_state[r * h..(r + 1) * h];
            c_prev[k..k + h].copy_from_slice(c);
            let tc = &mut tanh_c[k..k + h];
            for j in 0..h {
                c[j] = a[h + j] * c[j] + a[j] * a[2 * h + j];
                tc[j] = c[j];
            }
            tanh_in_place(tc);
            let hs = &mut h_state[r * h..(r + 1) * h];
            for j in 0..h {
                hs[j] = a[3 * h + j] * tc[j];
            }
            if s + 1 < t {
                h_prev[k + h..k + 2 * h].copy_from_slice(hs);
            }
        }
    }
    let mut hc = Vec::with_capacity(b * 2 * h);
    for r in 0..b {
        hc.extend_from_slice(&h_state[r * h..(r + 1) * h]);
        hc.extend_from_slice(&c_state[r * h..(r + 1) * h]);
    }
    (
        hc,
        SeqSaved {
            act,
            c_prev,
            tanh_c,
            h_prev,
            w_h: w_h.to_vec(),
            b,
            t,
            h,
        },
    )
}

/// Backpropagation through time: (d xw `[B, T, 4H]`, d W_h `[H, 4H]`) from d[h_T | c_T].
#[inline(always)]
fn seq_backward_impl(d_hc: &[f32], sv: &SeqSaved) -> (Vec<f32>, Vec<f32>) {
    let (b, t, h) = (sv.b, sv.t, sv.h);
    let g4 = 4 * h;
    let mut dxw = vec![0f32; b * t * g4];
    let mut dh = vec![0f32; b * h];
    let mut dc = vec![0f32; b * h];
    for r in 0..b {
        dh[r * h..(r + 1) * h].copy_from_slice(&d_hc[r * 2 * h..r * 2 * h + h]);
        dc[r * h..(r + 1) * h].copy_from_slice(&d_hc[r * 2 * h + h..(r + 1) * 2 * h]);
    }
    for s in (0..t).rev() {
        for r in 0..b {
            let row = (r * t + s) * g4;
            let a = &sv.act[row..row + g4];
            let (i, f, g, o) = (&a[..h], &a[h..2 * h], &a[2 * h..3 * h], &a[3 * h..]);
            let k = (r * t + s) * h;
            let (cp, tc) = (&sv.c_prev[k..k + h], &sv.tanh_c[k..k + h]);
            let dz = &mut dxw[row..row + g4];
            let (dh, dc) = (&dh[r * h..(r + 1) * h], &mut dc[r * h..(r + 1) * h]);
            for j in 0..h {
                let dct = dc[j] + dh[j] * o[j] * (1.0 - tc[j] * tc[j]);
                dz[j] = dct * g[j] * i[j] * (1.0 - i[j]);
                dz[h + j] = dct * cp[j] * f[j] * (1.0 - f[j]);
                dz[2 * h + j] = dct * i[j] * (1.0 - g[j] * g[j]);
                dz[3 * h + j] = dh[j] * tc[j] * o[j] * (1.0 - o[j]);
                dc[j] = dct * f[j];
            }
        }
        if s > 0 {
            // dh_{s−1} = dz_s W_hᵀ.
            // SAFETY: dxw rows (r, s) are g4 values at (r·t + s)·g4; W_hᵀ is read from the
            // h × g4 row-major w_h with swapped strides; dh is b × h row-major.
            unsafe {
                matmul(
                    b,
                    h,
                    g4,
                    dh.as_mut_ptr(),
                    h as isize,
                    false,
                    Mat {
                        ptr: dxw.as_ptr().add(s * g4),
                        rs: (t * g4) as isize,
                        cs: 1,
                    },
                    Mat {
                        ptr: sv.w_h.as_ptr(),
                        rs: 1,
                        cs: g4 as isize,
                    },
                );
            }
        }
    }
    // dW_h = Σ_{r,s} h_{s−1}ᵀ dz_s: one product over all B·T rows.
    let mut dw = vec![0f32; h * g4];
    // SAFETY: h_prev is (b·t) × h row-major (read transposed), dxw (b·t) × g4, dw h × g4.
    unsafe {
        matmul(
            h,
            g4,
            b * t,
            dw.as_mut_ptr(),
            g4 as isize,
            false,
            Mat {
                ptr: sv.h_prev.as_ptr(),
                rs: 1,
                cs: h as isize,
            },
            Mat {
                ptr: dxw.as_ptr(),
                rs: g4 as isize,
                cs: 1,
            },
        );
    }
    (dxw, dw)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn seq_forward_avx2(
    xw: &[f32],
    w_h: &[f32],
    b: usize,
    t: usize,
    h: usize,
) -> (Vec<f32>, SeqSaved) {
    seq_forward_impl(xw, w_h, b, t, h)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn seq_backward_avx2(d_hc: &[f32], sv: &SeqSaved) -> (Vec<f32>, Vec<f32>) {
    seq_backward_impl(d_hc, sv)
}

fn seq_forward(xw: &[f32], w_h: &[f32], b: usize, t: usize, h: usize) -> (Vec<f32>, SeqSaved) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU supports AVX2 and FMA (checked at run time).
        return unsafe { seq_forward_avx2(xw, w_h, b, t, h) };
    }
    seq_forward_impl(xw, w_h, b, t, h)
}

fn seq_backward(d_hc: &[f32], sv: &SeqSaved) -> (Vec<f32>, Vec<f32>) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU supports AVX2 and FMA (checked at run time).
        return unsafe { seq_backward_avx2(d_hc, sv) };
    }
    seq_backward_impl(d_hc, sv)
}

#[derive(Debug)]
struct SeqBackward;

impl Backward<Flex, 2> for SeqBackward {
    type State = SeqSaved;

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _: &mut Checkpointer) {
        let sv = ops.state;
        let grad = contiguous(grads.consume::<Flex>(&ops.node)).expect("f32 gradient");
        let [xw_parent, w_parent] = ops.parents;
        if xw_parent.is_none() && w_parent.is_none() {
            return;
        }
        let (dxw, dw) = seq_backward(data(&grad), &sv);
        if let Some(node) = xw_parent {
            let shape = vec![sv.b, sv.t, 4 * sv.h];
            grads.register::<Flex>(node.id, FlexTensor::from_data(TensorData::new(dxw, shape)));
        }
        if let Some(node) = w_parent {
            grads.register::<Flex>(node.id, flex(dw, [sv.h, 4 * sv.h]));
        }
    }
}

fn seq_autodiff<C: CheckpointStrategy>(xw: FloatAd<C>, w_h: FloatAd<C>) -> Option<FloatAd<C>> {
    let (xw, gx) = xw.into_parts();
    let (w, gw) = w_h.into_parts();
    let (xw, w) = (contiguous(xw)?, contiguous(w)?);
    let shape = xw.layout().shape().to_vec();
    let (b, t, g4) = (shape[0], shape[1], shape[2]);
    let (hc, saved) = seq_forward(data(&xw), data(&w), b, t, g4 / 4);
    let out = flex(hc, [b, g4 / 2]);
    Some(
        match SeqBackward
            .prepare::<C>([gx, gw])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => prep.finish(saved, out),
            OpsKind::UnTracked(prep) => prep.finish(out),
        },
    )
}

/// [h_T | c_T] of the recurrence over `xw` `[B, T, 4H]` (input part of the gates, bias included)
/// with hidden weight `w_h` `[H, 4H]`, from a zero state: fused on flex, None elsewhere.
fn sequence_fused(xw: &Tensor<3>, w_h: &Tensor<2>) -> Option<Tensor<2>> {
    macro_rules! autodiff {
        ($c:ty) => {
            if let (Ok(xp), Ok(wp)) = (
                xw.clone().try_into_primitive::<Autodiff<Flex, $c>>(),
                w_h.clone().try_into_primitive::<Autodiff<Flex, $c>>(),
            ) {
                return seq_autodiff::<$c>(xp, wp)
                    .map(Tensor::<2>::from_primitive::<Autodiff<Flex, $c>>);
            }
        };
    }
    autodiff!(NoCheckpointing);
    autodiff!(BalancedCheckpointing);
    let xp = contiguous(xw.clone().try_into_primitive::<Flex>().ok()?)?;
    let wp = contiguous(w_h.clone().try_into_primitive::<Flex>().ok()?)?;
    let shape = xp.layout().shape().to_vec();
    let (b, t, g4) = (shape[0], shape[1], shape[2]);
    let (hc, _) = seq_forward(data(&xp), data(&wp), b, t, g4 / 4);
    Some(Tensor::<2>::from_primitive::<Flex>(flex(hc, [b, g4 / 2])))
}

/// Final (h_T, c_T) of an LSTM over `xw` `[B, T, 4H]` (x_t W_x + b, all steps) with hidden
/// weight `w_h` `[H, 4H]`, from a zero state. One fused operation with its own
/// backpropagation through time on the flex CPU backend; per-step tensor ops elsewhere.
pub fn sequence(xw: Tensor<3>, w_h: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
    let [b, t, g4] = xw.dims();
    let h = g4 / 4;
    if let Some(hc) = sequence_fused(&xw, &w_h) {
        return (
            hc.clone().slice(s![0..b, 0..h]),
            hc.slice(s![0..b, h..2 * h]),
        );
    }
    let device = xw.device();
    let mut hc = (
        Tensor::zeros([b, h], &device),
        Tensor::zeros([b, h], &device),
    );
    for k in 0..t {
        let z = xw.clone().slice(s![.., k..k + 1, ..]).reshape([b, g4])
            + hc.0.clone().matmul(w_h.clone());
        hc = gates_generic(z, hc.1);
    }
    hc
}
