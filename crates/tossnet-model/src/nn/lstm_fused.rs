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

use crate::nn::fastmath::{sigmoid_in_place, tanh_in_place};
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

/// One row of the gate update: `a` (4H pre-activations i, f, g, o) is activated in place,
/// `c` goes from c_prev to c, `tc` receives tanh(c) and `h` the new hidden state.
#[inline(always)]
fn cell_row(a: &mut [f32], c: &mut [f32], tc: &mut [f32], h: &mut [f32]) {
    let n = c.len();
    sigmoid_in_place(&mut a[..2 * n]);
    tanh_in_place(&mut a[2 * n..3 * n]);
    sigmoid_in_place(&mut a[3 * n..]);
    for m in 0..n {
        c[m] = a[n + m] * c[m] + a[m] * a[2 * n + m];
        tc[m] = c[m];
    }
    tanh_in_place(tc);
    for m in 0..n {
        h[m] = a[3 * n + m] * tc[m];
    }
}

/// One row of the gate update's backward pass: `dz` (4H) from the activated gates `a`, c_prev
/// `cp`, tanh(c) `tc` and the incoming dh; `dc` goes from dc to dc_prev.
#[inline(always)]
fn cell_row_backward(
    a: &[f32],
    cp: &[f32],
    tc: &[f32],
    dh: &[f32],
    dc: &mut [f32],
    dz: &mut [f32],
) {
    let n = dc.len();
    let (i, f, g, o) = (&a[..n], &a[n..2 * n], &a[2 * n..3 * n], &a[3 * n..]);
    for m in 0..n {
        let dct = dc[m] + dh[m] * o[m] * (1.0 - tc[m] * tc[m]);
        dz[m] = dct * g[m] * i[m] * (1.0 - i[m]);
        dz[n + m] = dct * cp[m] * f[m] * (1.0 - f[m]);
        dz[2 * n + m] = dct * i[m] * (1.0 - g[m] * g[m]);
        dz[3 * n + m] = dh[m] * tc[m] * o[m] * (1.0 - o[m]);
        dc[m] = dct * f[m];
    }
}

/// Forward kernel: [h | c] `[B, 2H]`, activated gates `[B, 4H]`, tanh(c) `[B, H]`.
#[inline(always)]
fn forward_impl(z: &[f32], cp: &[f32], b: usize, h: usize) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let mut act = z.to_vec();
    let mut hc = vec![0f32; b * 2 * h];
    let mut tc = vec![0f32; b * h];
    for r in 0..b {
        let (ho, co) = hc[r * 2 * h..(r + 1) * 2 * h].split_at_mut(h);
        co.copy_from_slice(&cp[r * h..(r + 1) * h]);
        cell_row(
            &mut act[r * 4 * h..(r + 1) * 4 * h],
            co,
            &mut tc[r * h..(r + 1) * h],
            ho,
        );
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
        let (dh, dc) = dhc[r * 2 * h..(r + 1) * 2 * h].split_at(h);
        let dcp = &mut dcp[r * h..(r + 1) * h];
        dcp.copy_from_slice(dc);
        cell_row_backward(
            &act[r * 4 * h..(r + 1) * 4 * h],
            &cp[r * h..(r + 1) * h],
            &tc[r * h..(r + 1) * h],
            dh,
            dcp,
            &mut dz[r * 4 * h..(r + 1) * 4 * h],
        );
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

/// Whether the fused operations run for tensors on `t`'s device (flex CPU backend, with or
/// without autodiff).
pub fn available<const D: usize>(t: &Tensor<D>) -> bool {
    t.clone()
        .try_into_primitive::<Autodiff<Flex, NoCheckpointing>>()
        .is_ok()
        || t.clone()
            .try_into_primitive::<Autodiff<Flex, BalancedCheckpointing>>()
            .is_ok()
        || t.clone().try_into_primitive::<Flex>().is_ok()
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
            let k = (r * t + s) * h;
            let c = &mut c_state[r * h..(r + 1) * h];
            c_prev[k..k + h].copy_from_slice(c);
            let hs = &mut h_state[r * h..(r + 1) * h];
            cell_row(&mut act[row..row + g4], c, &mut tanh_c[k..k + h], hs);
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
            let k = (r * t + s) * h;
            cell_row_backward(
                &sv.act[row..row + g4],
                &sv.c_prev[k..k + h],
                &sv.tanh_c[k..k + h],
                &dh[r * h..(r + 1) * h],
                &mut dc[r * h..(r + 1) * h],
                &mut dxw[row..row + g4],
            );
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
pub fn sequence_fused(xw: &Tensor<3>, w_h: &Tensor<2>) -> Option<Tensor<2>> {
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

// ---------------------------------------------------------------------------------------------
// The autoregressive decoder (Eq. 2) in one operation: z_j = ctx + [ŷ_{j−1}, h_{j−1}] W_d,
// LSTM update, ŷ_j = h_j W_head + b_head, for j = 0 … n−1 from ŷ_{−1} = 0, h_{−1} = c_{−1} = 0.
// ---------------------------------------------------------------------------------------------

/// Decoder values saved for the backward pass, step-major `[n, B, ·]`.
#[derive(Debug, Clone)]
struct DecSaved {
    /// Activated gates `[n, B, 4H]`.
    act: Vec<f32>,
    /// c_{j−1} `[n, B, H]`.
    c_prev: Vec<f32>,
    /// tanh(c_j) `[n, B, H]`.
    tanh_c: Vec<f32>,
    /// [ŷ_{j−1}, h_{j−1}] `[n, B, O + H]`.
    yh_prev: Vec<f32>,
    /// h_j `[n, B, H]`.
    h_cur: Vec<f32>,
    w_d: Vec<f32>,
    w_head: Vec<f32>,
    b: usize,
    n: usize,
    h: usize,
    o: usize,
}

/// Forward: ŷ `[B, n, O]` and the saved values.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn dec_forward_impl(
    ctx: &[f32],
    w_d: &[f32],
    w_head: &[f32],
    b_head: &[f32],
    b: usize,
    n: usize,
    h: usize,
    o: usize,
) -> (Vec<f32>, DecSaved) {
    let (g4, k) = (4 * h, o + h);
    let mut act = vec![0f32; n * b * g4];
    let mut c_prev = vec![0f32; n * b * h];
    let mut tanh_c = vec![0f32; n * b * h];
    let mut yh_prev = vec![0f32; n * b * k];
    let mut h_cur = vec![0f32; n * b * h];
    let mut c_state = vec![0f32; b * h];
    let mut y_out = vec![0f32; b * n * o];
    let mut y_step = vec![0f32; b * o];
    for j in 0..n {
        let z = &mut act[j * b * g4..(j + 1) * b * g4];
        for r in 0..b {
            z[r * g4..(r + 1) * g4].copy_from_slice(&ctx[r * g4..(r + 1) * g4]);
        }
        if j > 0 {
            // SAFETY: z is b × g4, yh_prev block j is b × k, w_d is k × g4 (all row-major).
            unsafe {
                matmul(
                    b,
                    g4,
                    k,
                    z.as_mut_ptr(),
                    g4 as isize,
                    true,
                    Mat {
                        ptr: yh_prev.as_ptr().add(j * b * k),
                        rs: k as isize,
                        cs: 1,
                    },
                    Mat {
                        ptr: w_d.as_ptr(),
                        rs: g4 as isize,
                        cs: 1,
                    },
                );
            }
        }
        for r in 0..b {
            let q = (j * b + r) * h;
            let c = &mut c_state[r * h..(r + 1) * h];
            c_prev[q..q + h].copy_from_slice(c);
            cell_row(
                &mut z[r * g4..(r + 1) * g4],
                c,
                &mut tanh_c[q..q + h],
                &mut h_cur[q..q + h],
            );
        }
        // ŷ_j = h_j W_head + b_head.
        for r in 0..b {
            y_step[r * o..(r + 1) * o].copy_from_slice(b_head);
        }
        // SAFETY: h_cur block j is b × h, w_head h × o, y_step b × o (row-major).
        unsafe {
            matmul(
                b,
                o,
                h,
                y_step.as_mut_ptr(),
                o as isize,
                true,
                Mat {
                    ptr: h_cur.as_ptr().add(j * b * h),
                    rs: h as isize,
                    cs: 1,
                },
                Mat {
                    ptr: w_head.as_ptr(),
                    rs: o as isize,
                    cs: 1,
                },
            );
        }
        for r in 0..b {
            let y = &y_step[r * o..(r + 1) * o];
            y_out[(r * n + j) * o..(r * n + j + 1) * o].copy_from_slice(y);
            if j + 1 < n {
                let q = ((j + 1) * b + r) * k;
                yh_prev[q..q + o].copy_from_slice(y);
                yh_prev[q + o..q + k].copy_from_slice(&h_cur[(j * b + r) * h..(j * b + r + 1) * h]);
            }
        }
    }
    (
        y_out,
        DecSaved {
            act,
            c_prev,
            tanh_c,
            yh_prev,
            h_cur,
            w_d: w_d.to_vec(),
            w_head: w_head.to_vec(),
            b,
            n,
            h,
            o,
        },
    )
}

/// Backward: (d ctx `[B, 4H]`, d W_d `[O + H, 4H]`, d W_head `[H, O]`, d b_head `[O]`) from
/// d ŷ `[B, n, O]`.
#[inline(always)]
fn dec_backward_impl(dy_out: &[f32], sv: &DecSaved) -> [Vec<f32>; 4] {
    let (b, n, h, o) = (sv.b, sv.n, sv.h, sv.o);
    let (g4, k) = (4 * h, o + h);
    let mut dz = vec![0f32; n * b * g4];
    let mut dy = vec![0f32; n * b * o];
    // Gradients arriving at step j from step j + 1: d[ŷ_j, h_j] = dz_{j+1} W_dᵀ, and dc_j.
    let mut dyh_next = vec![0f32; b * k];
    let mut dc = vec![0f32; b * h];
    let mut dh = vec![0f32; b * h];
    for j in (0..n).rev() {
        for r in 0..b {
            let q = (j * b + r) * o;
            for m in 0..o {
                dy[q + m] = dy_out[(r * n + j) * o + m] + dyh_next[r * k + m];
            }
            dh[r * h..(r + 1) * h].copy_from_slice(&dyh_next[r * k + o..(r + 1) * k]);
        }
        // dh_j += dŷ_j W_headᵀ.
        // SAFETY: dy block j is b × o, w_head h × o read transposed, dh b × h.
        unsafe {
            matmul(
                b,
                h,
                o,
                dh.as_mut_ptr(),
                h as isize,
                true,
                Mat {
                    ptr: dy.as_ptr().add(j * b * o),
                    rs: o as isize,
                    cs: 1,
                },
                Mat {
                    ptr: sv.w_head.as_ptr(),
                    rs: 1,
                    cs: o as isize,
                },
            );
        }
        for r in 0..b {
            let q = (j * b + r) * h;
            let row = (j * b + r) * g4;
            cell_row_backward(
                &sv.act[row..row + g4],
                &sv.c_prev[q..q + h],
                &sv.tanh_c[q..q + h],
                &dh[r * h..(r + 1) * h],
                &mut dc[r * h..(r + 1) * h],
                &mut dz[row..row + g4],
            );
        }
        if j > 0 {
            // SAFETY: dz block j is b × g4, w_d k × g4 read transposed, dyh_next b × k.
            unsafe {
                matmul(
                    b,
                    k,
                    g4,
                    dyh_next.as_mut_ptr(),
                    k as isize,
                    false,
                    Mat {
                        ptr: dz.as_ptr().add(j * b * g4),
                        rs: g4 as isize,
                        cs: 1,
                    },
                    Mat {
                        ptr: sv.w_d.as_ptr(),
                        rs: 1,
                        cs: g4 as isize,
                    },
                );
            }
        }
    }
    let mut dctx = vec![0f32; b * g4];
    for j in 0..n {
        for (x, d) in dctx.iter_mut().zip(&dz[j * b * g4..(j + 1) * b * g4]) {
            *x += d;
        }
    }
    let mut dw_d = vec![0f32; k * g4];
    let mut dw_head = vec![0f32; h * o];
    // SAFETY: yh_prev is (n·b) × k, dz (n·b) × g4, h_cur (n·b) × h, dy (n·b) × o, row-major,
    // the left factors read transposed.
    unsafe {
        matmul(
            k,
            g4,
            n * b,
            dw_d.as_mut_ptr(),
            g4 as isize,
            false,
            Mat {
                ptr: sv.yh_prev.as_ptr(),
                rs: 1,
                cs: k as isize,
            },
            Mat {
                ptr: dz.as_ptr(),
                rs: g4 as isize,
                cs: 1,
            },
        );
        matmul(
            h,
            o,
            n * b,
            dw_head.as_mut_ptr(),
            o as isize,
            false,
            Mat {
                ptr: sv.h_cur.as_ptr(),
                rs: 1,
                cs: h as isize,
            },
            Mat {
                ptr: dy.as_ptr(),
                rs: o as isize,
                cs: 1,
            },
        );
    }
    let mut db = vec![0f32; o];
    for row in dy.chunks_exact(o) {
        for (x, d) in db.iter_mut().zip(row) {
            *x += d;
        }
    }
    [dctx, dw_d, dw_head, db]
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn dec_forward_avx2(
    ctx: &[f32],
    w_d: &[f32],
    w_head: &[f32],
    b_head: &[f32],
    b: usize,
    n: usize,
    h: usize,
    o: usize,
) -> (Vec<f32>, DecSaved) {
    dec_forward_impl(ctx, w_d, w_head, b_head, b, n, h, o)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn dec_backward_avx2(dy: &[f32], sv: &DecSaved) -> [Vec<f32>; 4] {
    dec_backward_impl(dy, sv)
}

#[allow(clippy::too_many_arguments)]
fn dec_forward(
    ctx: &[f32],
    w_d: &[f32],
    w_head: &[f32],
    b_head: &[f32],
    b: usize,
    n: usize,
    h: usize,
    o: usize,
) -> (Vec<f32>, DecSaved) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU supports AVX2 and FMA (checked at run time).
        return unsafe { dec_forward_avx2(ctx, w_d, w_head, b_head, b, n, h, o) };
    }
    dec_forward_impl(ctx, w_d, w_head, b_head, b, n, h, o)
}

fn dec_backward(dy: &[f32], sv: &DecSaved) -> [Vec<f32>; 4] {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU supports AVX2 and FMA (checked at run time).
        return unsafe { dec_backward_avx2(dy, sv) };
    }
    dec_backward_impl(dy, sv)
}

#[derive(Debug)]
struct DecBackward;

impl Backward<Flex, 4> for DecBackward {
    type State = DecSaved;

    fn backward(self, ops: Ops<Self::State, 4>, grads: &mut Gradients, _: &mut Checkpointer) {
        let sv = ops.state;
        let grad = contiguous(grads.consume::<Flex>(&ops.node)).expect("f32 gradient");
        if ops.parents.iter().all(Option::is_none) {
            return;
        }
        let [dctx, dw_d, dw_head, db] = dec_backward(data(&grad), &sv);
        let (h, o) = (sv.h, sv.o);
        let shapes = [vec![sv.b, 4 * h], vec![o + h, 4 * h], vec![h, o], vec![o]];
        for ((parent, g), shape) in ops
            .parents
            .into_iter()
            .zip([dctx, dw_d, dw_head, db])
            .zip(shapes)
        {
            if let Some(node) = parent {
                grads.register::<Flex>(node.id, FlexTensor::from_data(TensorData::new(g, shape)));
            }
        }
    }
}

fn dec_autodiff<C: CheckpointStrategy>(
    ctx: FloatAd<C>,
    w_d: FloatAd<C>,
    w_head: FloatAd<C>,
    b_head: FloatAd<C>,
    n: usize,
) -> Option<FloatAd<C>> {
    let (ctx, g0) = ctx.into_parts();
    let (w_d, g1) = w_d.into_parts();
    let (w_head, g2) = w_head.into_parts();
    let (b_head, g3) = b_head.into_parts();
    let (ctx, w_d, w_head, b_head) = (
        contiguous(ctx)?,
        contiguous(w_d)?,
        contiguous(w_head)?,
        contiguous(b_head)?,
    );
    let (b, g4) = (ctx.layout().shape()[0], ctx.layout().shape()[1]);
    let (h, o) = (g4 / 4, b_head.layout().shape()[0]);
    let (y, saved) = dec_forward(
        data(&ctx),
        data(&w_d),
        data(&w_head),
        data(&b_head),
        b,
        n,
        h,
        o,
    );
    let out = FlexTensor::from_data(TensorData::new(y, vec![b, n, o]));
    Some(
        match DecBackward
            .prepare::<C>([g0, g1, g2, g3])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => prep.finish(saved, out),
            OpsKind::UnTracked(prep) => prep.finish(out),
        },
    )
}

/// The whole autoregressive decoder as one fused operation on the flex backend: ŷ `[B, n, O]`
/// from the context term `ctx` `[B, 4H]` (e W_e + b), the step weight `w_d` `[O + H, 4H]`
/// (rows: ŷ_{j−1} then h_{j−1}) and the head (`w_head` `[H, O]`, `b_head` `[O]`). None on other
/// backends (the caller steps with tensor ops).
pub fn decoder_sequence(
    ctx: &Tensor<2>,
    w_d: &Tensor<2>,
    w_head: &Tensor<2>,
    b_head: &Tensor<1>,
    n: usize,
) -> Option<Tensor<3>> {
    macro_rules! autodiff {
        ($c:ty) => {
            if let (Ok(a), Ok(b), Ok(c), Ok(d)) = (
                ctx.clone().try_into_primitive::<Autodiff<Flex, $c>>(),
                w_d.clone().try_into_primitive::<Autodiff<Flex, $c>>(),
                w_head.clone().try_into_primitive::<Autodiff<Flex, $c>>(),
                b_head.clone().try_into_primitive::<Autodiff<Flex, $c>>(),
            ) {
                return dec_autodiff::<$c>(a, b, c, d, n)
                    .map(Tensor::<3>::from_primitive::<Autodiff<Flex, $c>>);
            }
        };
    }
    autodiff!(NoCheckpointing);
    autodiff!(BalancedCheckpointing);
    let p = |t: Tensor<2>| contiguous(t.try_into_primitive::<Flex>().ok()?);
    let (ctx, w_d, w_head) = (p(ctx.clone())?, p(w_d.clone())?, p(w_head.clone())?);
    let b_head = contiguous(b_head.clone().try_into_primitive::<Flex>().ok()?)?;
    let (b, g4) = (ctx.layout().shape()[0], ctx.layout().shape()[1]);
    let (h, o) = (g4 / 4, b_head.layout().shape()[0]);
    let (y, _) = dec_forward(
        data(&ctx),
        data(&w_d),
        data(&w_head),
        data(&b_head),
        b,
        n,
        h,
        o,
    );
    Some(Tensor::<3>::from_primitive::<Flex>(FlexTensor::from_data(
        TensorData::new(y, vec![b, n, o]),
    )))
}
