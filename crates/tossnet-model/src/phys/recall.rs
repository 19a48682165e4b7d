//! A prior learned over the training tosses: each training toss's decoder parameters θ*,
//! fitted to its own labelled flight, kept in a memory keyed by what the robot sensed of the
//! object (identified mass and CoM, reported grasp width); a new toss whose key falls inside a
//! stored toss's uncertainty starts from that toss's θ* instead of from the identification
//! alone.
//!
//! Why: the F/T window pins the CoM to ≈ 1 mm (the residual F/T bias) and says nothing of the
//! inertia (docs/identification.md), while the labelled flight of a training toss pins both —
//! the CoM at t = 0 from the first waypoints, the inertia's ratios and principal axes from 0.6 s
//! of tumbling, and the opening gripper's push on the object as δv, δω. A robot that tosses the
//! same objects again can recognize them from its own senses: the same object held the same way
//! weighs the same and has its CoM at the same place in the hand, to within the identification's
//! error. An object the memory does not hold (the unseen set) matches nothing and keeps the
//! identification's prior.
//!
//! **Inverting a label** ([`invert`]): Levenberg–Marquardt on the decoder's residuals,
//! min_θ Σ_j valid_j Σ_k w_k (flight_jk(θ) − y_jk)², the Jacobian from the dual-number decoder
//! (exact), the gauge freedoms (the axes quaternion's norm, the second moments' common scale)
//! removed after every accepted step, from several starts (the sphere, and one moment
//! stretched or flattened along each gripper axis: a sphere gives the axes no gradient), the
//! lowest cost kept, and a weak prior pulling the second moments to a sphere's and the
//! corrections to 0 (it decides only where the flight does not). Rows are weighted by 1/σ of each output over the training targets, the
//! space the loss works in.
//!
//! **Recalling** ([`Memory::recall`]): d² = Σ_i (k_i − k'_i)² / (σ_i² + σ'_i²) over the key
//! (mass, CoM (3), width), the `neighbours` nearest stored tosses with d² ≤ `gate` (calibrated on
//! the memory itself: the 0.99 quantile of its tosses' nearest d² to the others); the CoM and
//! release corrections are their component-wise median, the inertia and axes the nearest one's (axes of
//! different fits may differ by a symmetry of the body, so they are not averaged). A training
//! toss recalls without itself (leave one out), as a test toss would.

use super::dual::{Dual, Scalar};
use super::flight::{residuals, Grid, TossContext, AXES, COM, DV, DW, LOG_S, OUT, PARAMS};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Values of a memory key: mass [kg], CoM in the TCP frame (3) [m], grasp width [m].
pub const KEY: usize = 5;

/// How labels are inverted and tosses recalled.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecallSettings {
    /// Stored tosses a recall averages over (at most [`MAX_NEIGHBOURS`]).
    pub neighbours: usize,
    /// Largest d² of a match; ≤ 0 when building: calibrated as the [`GATE_QUANTILE`] quantile
    /// of the stored tosses' own nearest d² (each without itself), which is what a toss of an
    /// object and grasp the memory holds gives.
    pub gate: f64,
    /// Standard deviation of the reported grasp width [m].
    pub width_std_m: f64,
    /// Levenberg–Marquardt iterations per start.
    pub iterations: usize,
    /// Prior σ of each log second moment about the sphere's (0): a flight that does not show
    /// an anisotropy (a body spinning about a principal axis spins steadily whatever its
    /// moments) keeps the sphere rather than an arbitrary inertia another toss would inherit.
    pub inertia_prior: f64,
    /// Prior σ of the release velocity correction [m/s].
    pub velocity_prior_m_s: f64,
    /// Prior σ of the release angular velocity correction [rad/s].
    pub angular_velocity_prior_rad_s: f64,
    /// Levenberg–Marquardt iterations of the joint refit of a representative's inertia on its
    /// matches' flights ([`Memory::refine`]); 0: no refit (memories built before it, 2026-12-23).
    #[serde(default)]
    pub refine_iterations: usize,
    /// Decide per recall whether the matches' median release corrections (δv, δω) are kept or
    /// set to 0, by whether they helped the matches' own recalls ([`Memory::release_gain`]);
    /// false: always kept (memories built before it, 2026-12-23).
    #[serde(default)]
    pub validate_release: bool,
    /// With `validate_release`: judge the position (CoM, δv) and the orientation (δω, inertia,
    /// axes) of a recall apart, each on its own outputs ([`Memory::part_gain`]), and recall
    /// one without the other where only one helped the matches; false: the whole recall on
    /// all outputs ([`Memory::recall_gain`]; memories built before it, 2026-12-23).
    #[serde(default)]
    pub validate_parts: bool,
}

impl RecallSettings {
    /// The prior's weight 1/σ per parameter (0: free), about 0.
    pub fn prior_weights(&self) -> [f64; PARAMS] {
        let mut w = [0.0; PARAMS];
        w[DV..DV + 3].fill(1.0 / self.velocity_prior_m_s);
        w[DW..DW + 3].fill(1.0 / self.angular_velocity_prior_rad_s);
        w[LOG_S..LOG_S + 3].fill(1.0 / self.inertia_prior);
        w
    }
}

impl Default for RecallSettings {
    fn default() -> Self {
        Self {
            neighbours: 32,
            gate: 0.0,
            width_std_m: 5e-4,
            iterations: 15,
            inertia_prior: 30.0,
            velocity_prior_m_s: 0.5,
            angular_velocity_prior_rad_s: 5.0,
            refine_iterations: 5,
            validate_release: true,
            validate_parts: true,
        }
    }
}

/// The quantile of the stored tosses' leave-one-out nearest d² a calibrated gate takes.
pub const GATE_QUANTILE: f64 = 0.99;

/// The most a calibrated gate may be: the 0.99 quantile of χ² with 5 degrees of freedom (the
/// key's), beyond which two keys are not one object in one grasp within the identification's
/// stated uncertainty. Where grasps scatter, the stored tosses' nearest d² to each other is
/// that of other grasps, and their quantile alone would let a toss match them (2026-12-23: 162
/// on a dataset of 1000 grasps per object; 6.8 on O_s's 16).
pub const GATE_MAX_D2: f64 = 15.086;

/// The most neighbours a recall averages (fixed so that recalling allocates nothing).
pub const MAX_NEIGHBOURS: usize = 32;

/// A label's fitted parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fit {
    /// θ* (gauge-normalized: unit axes quaternion with w ≥ 0, log s summing to 0).
    pub theta: [f64; PARAMS],
    /// Weighted root-mean-square residual of the valid waypoints' outputs (1 = one σ).
    pub rms: f64,
}

fn gauge(p: &mut [f64; PARAMS]) {
    let mean = (p[LOG_S] + p[LOG_S + 1] + p[LOG_S + 2]) / 3.0;
    for v in &mut p[LOG_S..LOG_S + 3] {
        *v -= mean;
    }
    let q = &mut p[AXES..AXES + 4];
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    let sign = if q[0] < 0.0 { -1.0 } else { 1.0 };
    for v in q.iter_mut() {
        *v *= sign / n;
    }
}

/// ½ Σ (w_k p_k)²: the prior's share of the cost.
fn penalty(p: &[f64; PARAMS], pw: &[f64; PARAMS]) -> f64 {
    0.5 * p.iter().zip(pw).map(|(v, w)| (v * w).powi(2)).sum::<f64>()
}

/// One toss's labelled flight as the inversion sees it: the targets `[tw·OUT]` (the decoder's
/// output space), which waypoints are valid, the output weights, and the decoder's context.
#[derive(Clone, Copy)]
pub struct Label<'a> {
    /// Targets `[tw·OUT]`.
    pub target: &'a [f32],
    /// Valid waypoints `[tw]`.
    pub valid: &'a [bool],
    /// Weight 1/σ per output.
    pub w: &'a [f64; OUT],
    /// The toss's decoder context.
    pub ctx: &'a TossContext,
    /// Waypoints and integration step.
    pub grid: &'a Grid,
}

impl Label<'_> {
    /// ½ the squared norm of the weighted residuals of `p` (`out`: a `[tw]` buffer).
    fn cost(&self, p: &[f64; PARAMS], out: &mut [[f64; OUT]]) -> f64 {
        residuals(p, self.ctx, self.grid, out);
        let mut c = 0.0;
        for (j, o) in out.iter().enumerate() {
            if self.valid[j] {
                let y = &self.target[j * OUT..(j + 1) * OUT];
                for ((v, t), w) in o.iter().zip(y).zip(self.w) {
                    let r = (v - *t as f64) * w;
                    c += r * r;
                }
            }
        }
        0.5 * c
    }

    /// The weighted root-mean-square residual of `p` over the valid outputs.
    fn rms(&self, p: &[f64; PARAMS], out: &mut [[f64; OUT]]) -> f64 {
        let rows = self.valid.iter().filter(|v| **v).count().max(1) * OUT;
        (2.0 * self.cost(p, out) / rows as f64).sqrt()
    }

    /// The weighted root-mean-square residual of `p` over the valid position outputs (first)
    /// and orientation outputs (second).
    fn rms_parts(&self, p: &[f64; PARAMS], out: &mut [[f64; OUT]]) -> [f64; 2] {
        residuals(p, self.ctx, self.grid, out);
        let mut c = [0.0; 2];
        for (j, o) in out.iter().enumerate() {
            if self.valid[j] {
                let y = &self.target[j * OUT..(j + 1) * OUT];
                for (k, ((v, t), w)) in o.iter().zip(y).zip(self.w).enumerate() {
                    c[k / 3] += ((v - *t as f64) * w).powi(2);
                }
            }
        }
        let rows = (self.valid.iter().filter(|v| **v).count().max(1) * OUT / 2) as f64;
        c.map(|c| (c / rows).sqrt())
    }

    /// [`Label::rms_parts`] if `parts`, else the rms over all outputs for both.
    fn score(&self, p: &[f64; PARAMS], parts: bool, out: &mut [[f64; OUT]]) -> [f64; 2] {
        if parts {
            self.rms_parts(p, out)
        } else {
            [self.rms(p, out); 2]
        }
    }
}

/// The parameters the position outputs depend on (the CoM and δv); the rest (δω, the inertia
/// and the axes) are the orientation's.
pub const POSITION_PARAMS: std::ops::Range<usize> = COM..DW;

/// Fit θ to one toss's labelled flight with prior weights `pw` (about 0,
/// [`RecallSettings::prior_weights`]), from `start` (its CoM is kept as the CoM start of every
/// start).
pub fn invert(label: &Label, pw: &[f64; PARAMS], start: &[f64; PARAMS], iterations: usize) -> Fit {
    let n = label.grid.t_s.len();
    assert_eq!(label.target.len(), n * OUT);
    assert_eq!(label.valid.len(), n);
    let mut vals = vec![[0.0; OUT]; n];
    let mut duals = vec![[Dual::<PARAMS>::c(0.0); OUT]; n];
    let mut starts = vec![*start];
    for k in 0..3 {
        for sign in [1.0, -1.0] {
            let mut s = *start;
            s[LOG_S..LOG_S + 3].fill(0.0);
            s[LOG_S + k] = sign;
            s[AXES..AXES + 4].copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
            starts.push(s);
        }
    }
    let mut best: Option<([f64; PARAMS], f64)> = None;
    for s in starts {
        // All parameters, this label alone.
        let (p, c) = block_fit::<PARAMS>(&[(*label, s)], 0, pw, iterations, &mut vals, &mut duals);
        if best.is_none_or(|(_, b)| c < b) {
            best = Some((p, c));
        }
    }
    let (theta, _) = best.expect("at least one start");
    Fit {
        theta,
        rms: label.rms(&theta, &mut vals),
    }
}

/// One inertia and axes (log s, axes quaternion) for all of `members` (each a label and its
/// own fitted θ, whose inertia block is replaced), by Levenberg–Marquardt on their summed
/// costs from the first member's inertia, with prior weights `pw` (0 outside the inertia).
/// Returns a full θ whose inertia block is the fit (the rest the first member's).
fn joint_inertia(
    members: &[(Label, [f64; PARAMS])],
    pw: &[f64; PARAMS],
    iterations: usize,
    vals: &mut [[f64; OUT]],
    duals: &mut [[Dual<PARAMS>; OUT]],
) -> [f64; PARAMS] {
    block_fit::<{ AXES + 4 - LOG_S }>(members, LOG_S, pw, iterations, vals, duals).0
}

/// The parameters `block..block + S`, shared by all of `members` (each a label and its own θ,
/// whose block is replaced), fitted by Levenberg–Marquardt on their summed costs from the
/// first member's, with prior weights `pw` (only the block's count). Returns a full θ whose
/// block is the fit (the rest the first member's), gauge-normalized, and its cost (½ the
/// squared weighted residuals and the prior's share).
fn block_fit<const S: usize>(
    members: &[(Label, [f64; PARAMS])],
    block: usize,
    pw: &[f64; PARAMS],
    iterations: usize,
    vals: &mut [[f64; OUT]],
    duals: &mut [[Dual<PARAMS>; OUT]],
) -> ([f64; PARAMS], f64) {
    let range = block..block + S;
    let mut pw_block = [0.0; PARAMS];
    pw_block[range.clone()].copy_from_slice(&pw[range.clone()]);
    let with = |p: &[f64; PARAMS], shape: &[f64; PARAMS]| {
        let mut q = *p;
        q[range.clone()].copy_from_slice(&shape[range.clone()]);
        q
    };
    let cost = |shape: &[f64; PARAMS], vals: &mut [[f64; OUT]]| {
        members
            .iter()
            .map(|(l, p)| l.cost(&with(p, shape), vals))
            .sum::<f64>()
            + penalty(shape, &pw_block)
    };
    let mut shape = members[0].1;
    gauge(&mut shape);
    let mut c = cost(&shape, vals);
    let mut lambda = 1e-3;
    for _ in 0..iterations {
        let mut h = SMatrix::<f64, S, S>::zeros();
        let mut g = SVector::<f64, S>::zeros();
        for (l, p) in members {
            let q = with(p, &shape);
            let d: [Dual<PARAMS>; PARAMS] = std::array::from_fn(|k| {
                if range.contains(&k) {
                    Dual::var(q[k], k)
                } else {
                    Dual::c(q[k])
                }
            });
            residuals(&d, l.ctx, l.grid, duals);
            for (j, o) in duals.iter().enumerate() {
                if !l.valid[j] {
                    continue;
                }
                let y = &l.target[j * OUT..(j + 1) * OUT];
                for ((ok, t), wk) in o.iter().zip(y).zip(l.w) {
                    let r = (ok.re - *t as f64) * wk;
                    let jac = SVector::<f64, S>::from_fn(|i, _| ok.eps[block + i] * wk);
                    h += jac * jac.transpose();
                    g += jac * r;
                }
            }
        }
        for i in 0..S {
            let w = pw_block[block + i];
            h[(i, i)] += w * w;
            g[i] += w * w * shape[block + i];
        }
        let mut improved = false;
        for _ in 0..8 {
            let mut a = h;
            for i in 0..S {
                a[(i, i)] += lambda * (h[(i, i)] + 1e-9);
            }
            let Some(chol) = a.cholesky() else {
                lambda *= 4.0;
                continue;
            };
            let step = chol.solve(&(-g));
            let mut q = shape;
            for i in 0..S {
                q[block + i] += step[i];
            }
            gauge(&mut q);
            let cq = cost(&q, vals);
            if cq.is_finite() && cq < c {
                let rel = (c - cq) / c.max(1e-300);
                shape = q;
                c = cq;
                lambda = (lambda / 3.0).max(1e-9);
                improved = rel > 1e-9;
                break;
            }
            lambda *= 4.0;
        }
        if !improved {
            break;
        }
    }
    (shape, c)
}

/// The memory key and its variances from a toss's identification features (the first 11
/// values of [`super::data::STATIC_DIM`]); `None` if the toss was not identified.
pub fn key_of(statics: &[f32], width_std_m: f64) -> Option<([f32; KEY], [f32; KEY])> {
    if statics[8] == 0.0 {
        return None;
    }
    let var = |ln_s: f32| (2.0 * ln_s).exp();
    let (w, wv) = if statics[10] != 0.0 {
        (statics[9], (width_std_m * width_std_m) as f32)
    } else {
        (0.0, 1.0)
    };
    Some((
        [statics[0], statics[1], statics[2], statics[3], w],
        [
            var(statics[4]),
            var(statics[5]),
            var(statics[6]),
            var(statics[7]),
            wv,
        ],
    ))
}

/// d² between two keys with variances.
fn d2(a: &[f32; KEY], va: &[f32; KEY], b: &[f32; KEY], vb: &[f32; KEY]) -> f32 {
    let mut s = 0.0f32;
    for i in 0..KEY {
        let d = a[i] - b[i];
        s += d * d / (va[i] + vb[i]);
    }
    s
}

/// What a recall found: the prior θ₀ and the nearest match's d².
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Recalled {
    /// The prior parameters.
    pub theta: [f32; PARAMS],
    /// d² of the nearest stored toss.
    pub d2: f32,
    /// Stored tosses averaged.
    pub matches: usize,
    /// The nearest stored toss (index into the memory's entries).
    pub nearest: usize,
    /// The stored toss whose inertia and axes the prior took.
    pub lender: usize,
    /// Whether the position's parameters (CoM, δv) are the recall's (else the identification's).
    pub position: bool,
    /// Whether the orientation's parameters (δω, inertia, axes) are the recall's.
    pub orientation: bool,
}

/// The training tosses' keys and fitted parameters (`RUN/memory.json`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Memory {
    /// How the memory was built and is recalled.
    pub settings: RecallSettings,
    /// Keys per stored toss.
    pub keys: Vec<[f32; KEY]>,
    /// The keys' variances.
    pub var: Vec<[f32; KEY]>,
    /// θ* per stored toss.
    pub theta: Vec<[f32; PARAMS]>,
    /// The fit's weighted rms per stored toss.
    pub rms: Vec<f32>,
    /// Which training toss (row of the training features) each entry is.
    pub row: Vec<u32>,
    /// How well each entry's inertia and axes carry over to the tosses it matches: the median
    /// weighted rms of its matches' flights with this entry's (log s, axes) in place of
    /// theirs. A single flight may hardly show some of the inertia (a spin near a principal
    /// axis); the recall takes the inertia of its match that carries over best. Empty: the
    /// nearest match's.
    #[serde(default)]
    pub transfer_rms: Vec<f32>,
    /// What each entry's own recall (leave one out) gained from the matches' median release
    /// corrections: its flight's weighted rms with δv (first) or δω (second) set to 0 minus
    /// that with the medians. A recall keeps a median only where the sum over its matches is
    /// ≥ 0. Why: the opening spins some grasps' tosses differently every time (the bottle's),
    /// and there the median release spin of other tosses is worse than none. Empty: always kept.
    #[serde(default)]
    pub release_gain: Vec<[f32; 2]>,
    /// What each entry's own recall (leave one out) gained from the matches' median CoM: its
    /// flight's weighted rms with its own identified CoM (its key's) in place of the median,
    /// minus that with the median. A recall takes the toss's identified CoM where the sum over
    /// its matches is negative. Why: where grasps scatter (a real robot's), the matches hold
    /// the object in other grasps, their CoMs lie about as far from this toss's as the
    /// identification's error or further, and their median is worse than the toss's own
    /// estimate; where a grasp repeats, it is far better. Empty: always the median (memories
    /// built before it, 2026-12-23).
    #[serde(default)]
    pub com_gain: Vec<f32>,
    /// What each entry's own recall (leave one out, with the CoM and release choices above)
    /// gained over the identification's prior: the weighted rms of its flight from
    /// [`identified_prior`] minus that from the recalled θ. A toss whose matches' sum is
    /// negative recalls nothing (the identification's prior, as an object the memory does not
    /// hold). Why: where grasps scatter, a few matches of other grasps lend a release the
    /// opening gave those grasps only (2026-12-23: the wood cylinder's recalled prior 29 mm
    /// against the identification's 1.5 mm). Empty: always recalled.
    #[serde(default)]
    pub recall_gain: Vec<f32>,
    /// [`Memory::recall_gain`] per part of the flight, with `settings.validate_parts`: what
    /// each entry's own recall gained over the identification's prior in the weighted rms of
    /// its position outputs (first; the position depends only on the CoM and δv) and of its
    /// orientation outputs (second; only on δω, the inertia and the axes), its release and CoM
    /// choices judged on the same part ([`Memory::release_gain`]: δv on the position, δω on
    /// the orientation; [`Memory::com_gain`] on the position). A recall keeps a part where the
    /// sum over its matches is ≥ 0 and takes the identification's for the other; neither: no
    /// recall. Why: where grasps scatter, the matches' spin and inertia can help (the object is
    /// the same) while their CoM and push do not (2026-12-23, 1000 grasps per object: the
    /// prior's position 2.90 mm against 3.96 mm with the whole recall validated). Empty: the
    /// whole recall ([`Memory::recall_gain`]).
    #[serde(default)]
    pub part_gain: Vec<[f32; 2]>,
}

impl Memory {
    /// Entries stored.
    pub fn len(&self) -> usize {
        self.keys.len()
    }
    /// Whether nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// Check the arrays' lengths and values (a corrupt `memory.json` names its field).
    pub fn validate(&self) -> Result<(), String> {
        let n = self.keys.len();
        for (name, len) in [
            ("var", self.var.len()),
            ("theta", self.theta.len()),
            ("rms", self.rms.len()),
            ("row", self.row.len()),
        ] {
            if len != n {
                return Err(format!("'{name}' has {len} entries, 'keys' {n}"));
            }
        }
        let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
        if !self.keys.iter().all(|k| finite(k)) {
            return Err("'keys' holds a non-finite value".into());
        }
        if !self
            .var
            .iter()
            .all(|k| finite(k) && k.iter().all(|v| *v > 0.0))
        {
            return Err("'var' holds a non-positive or non-finite value".into());
        }
        if !self.transfer_rms.is_empty() && self.transfer_rms.len() != n {
            return Err(format!(
                "'transfer_rms' has {} entries, 'keys' {n}",
                self.transfer_rms.len()
            ));
        }
        if self.transfer_rms.iter().any(|v| v.is_nan()) {
            return Err("'transfer_rms' holds NaN".into());
        }
        // The validation's gains: empty (a memory built before them) or one per entry.
        for (name, len, ok) in [
            (
                "release_gain",
                self.release_gain.len(),
                self.release_gain.iter().all(|g| finite(g)),
            ),
            (
                "part_gain",
                self.part_gain.len(),
                self.part_gain.iter().all(|g| finite(g)),
            ),
            ("com_gain", self.com_gain.len(), finite(&self.com_gain)),
            (
                "recall_gain",
                self.recall_gain.len(),
                finite(&self.recall_gain),
            ),
        ] {
            if len != 0 && len != n {
                return Err(format!("'{name}' has {len} entries, 'keys' {n}"));
            }
            if !ok {
                return Err(format!("'{name}' holds a non-finite value"));
            }
        }
        if !self.theta.iter().all(|k| finite(k)) {
            return Err("'theta' holds a non-finite value".into());
        }
        if self.settings.neighbours == 0 || self.settings.neighbours > MAX_NEIGHBOURS {
            return Err(format!(
                "'settings.neighbours' must be 1..={MAX_NEIGHBOURS}, is {}",
                self.settings.neighbours
            ));
        }
        Ok(())
    }

    /// The stored tosses within the gate of `key`, nearest first (at most `neighbours`; ties
    /// broken by index), skipping stored row `exclude`, and how many there are. Allocates
    /// nothing.
    pub fn matches(
        &self,
        key: &[f32; KEY],
        var: &[f32; KEY],
        exclude: Option<u32>,
    ) -> ([(f32, usize); MAX_NEIGHBOURS], usize) {
        let k_max = self.settings.neighbours.clamp(1, MAX_NEIGHBOURS);
        let gate = self.settings.gate as f32;
        // The k best (d², index), ascending; ties broken by index for determinism.
        let mut best = [(f32::INFINITY, usize::MAX); MAX_NEIGHBOURS];
        let mut found = 0usize;
        for (i, (k, v)) in self.keys.iter().zip(&self.var).enumerate() {
            if Some(self.row[i]) == exclude {
                continue;
            }
            let d2 = d2(key, var, k, v);
            if d2 > gate || (found == k_max && d2 >= best[k_max - 1].0) {
                continue;
            }
            let mut pos = found.min(k_max - 1);
            while pos > 0 && best[pos - 1].0 > d2 {
                best[pos] = best[pos - 1];
                pos -= 1;
            }
            best[pos] = (d2, i);
            found = (found + 1).min(k_max);
        }
        (best, found)
    }

    /// The prior of a toss with `key` and variances `var`, skipping stored row `exclude`
    /// (leave one out); `None` if no stored toss lies within the gate. Allocates nothing.
    pub fn recall(
        &self,
        key: &[f32; KEY],
        var: &[f32; KEY],
        exclude: Option<u32>,
    ) -> Option<Recalled> {
        let (best, found) = self.matches(key, var, exclude);
        if found == 0 {
            return None;
        }
        let best = &best[..found];
        let over_matches = |gain: &[f32]| best.iter().map(|(_, i)| gain[*i]).sum::<f32>();
        if !self.recall_gain.is_empty() && over_matches(&self.recall_gain) < 0.0 {
            return None;
        }
        let parts = if self.part_gain.is_empty() {
            [true; 2]
        } else {
            [0, 1].map(|k| best.iter().map(|(_, i)| self.part_gain[*i][k]).sum::<f32>() >= 0.0)
        };
        if parts == [false; 2] {
            return None;
        }
        let nearest = best[0].1;
        // The inertia: of the match whose inertia carries over best (the nearest on ties).
        let shape = if self.transfer_rms.is_empty() {
            nearest
        } else {
            best.iter()
                .map(|(_, i)| *i)
                .min_by(|a, b| self.transfer_rms[*a].total_cmp(&self.transfer_rms[*b]))
                .unwrap_or(nearest)
        };
        let mut theta = self.theta[shape];
        // Component-wise medians: a stored toss the opening dragged or spun must not move
        // the others' typical release.
        let mut v = [0.0f32; MAX_NEIGHBOURS];
        for idx in [COM, DV, DW] {
            for a in 0..3 {
                for (slot, (_, i)) in v.iter_mut().zip(best) {
                    *slot = self.theta[*i][idx + a];
                }
                let v = &mut v[..found];
                v.sort_unstable_by(|x, y| x.total_cmp(y));
                theta[idx + a] = if found % 2 == 1 {
                    v[found / 2]
                } else {
                    0.5 * (v[found / 2 - 1] + v[found / 2])
                };
            }
        }
        if !self.com_gain.is_empty() && over_matches(&self.com_gain) < 0.0 {
            theta[COM..COM + 3].copy_from_slice(&key[1..4]);
        }
        if !self.release_gain.is_empty() {
            for (part, idx) in [DV, DW].into_iter().enumerate() {
                let gain: f32 = best.iter().map(|(_, i)| self.release_gain[*i][part]).sum();
                if gain < 0.0 {
                    theta[idx..idx + 3].fill(0.0);
                }
            }
        }
        // A withdrawn part is the identification's (the decoder is separable: the position
        // depends on the CoM and δv only, the orientation on the rest).
        let id = identified_prior(&key[1..4]);
        if !parts[0] {
            theta[POSITION_PARAMS].copy_from_slice(&id[POSITION_PARAMS]);
        }
        if !parts[1] {
            theta[POSITION_PARAMS.end..].copy_from_slice(&id[POSITION_PARAMS.end..]);
        }
        Some(Recalled {
            theta,
            d2: best[0].0,
            matches: found,
            nearest,
            lender: shape,
            position: parts[0],
            orientation: parts[1],
        })
    }
}

/// θ₀ from the identification alone: the identified CoM `com`, no corrections, a sphere with
/// the mock frame's axes (constant spin).
pub fn identified_prior(com: &[f32]) -> [f32; PARAMS] {
    let mut p = [0.0f32; PARAMS];
    p[COM..COM + 3].copy_from_slice(&com[..3]);
    p[AXES] = 1.0;
    p
}

impl Memory {
    /// Invert every toss of `f` (targets in the decoder's output space, identification
    /// features set) whose identification succeeded, in parallel (the result does not depend
    /// on the thread count).
    pub fn build(
        f: &crate::data::features::Features,
        contexts: &[TossContext],
        grid: &Grid,
        settings: RecallSettings,
    ) -> Self {
        use rayon::prelude::*;
        let dim = super::data::STATIC_DIM;
        let w = output_weights(&f.target, &f.valid);
        let pw = settings.prior_weights();
        let label = labels(f, contexts, grid, &w);
        let rows: Vec<Option<Entry>> = (0..f.n)
            .into_par_iter()
            .map(|i| {
                let s = &f.statics[i * dim..(i + 1) * dim];
                let (key, var) = key_of(s, settings.width_std_m)?;
                let start = identified_prior(&s[1..4]).map(|v| v as f64);
                let fit = invert(&label(i), &pw, &start, settings.iterations);
                fit.rms
                    .is_finite()
                    .then(|| (key, var, fit.theta.map(|v| v as f32), fit.rms as f32))
            })
            .collect();
        let mut m = Memory {
            settings,
            ..Default::default()
        };
        for (i, r) in rows.into_iter().enumerate() {
            if let Some((k, v, t, rms)) = r {
                m.keys.push(k);
                m.var.push(v);
                m.theta.push(t);
                m.rms.push(rms);
                m.row.push(i as u32);
            }
        }
        if m.settings.gate <= 0.0 {
            m.settings.gate = m.calibrated_gate();
        }
        m.transfer_rms = m.transfers(&label, f.tw);
        m.refine(&label, f.tw);
        if m.settings.validate_release {
            m.set_gains(&label, f.tw);
        }
        m
    }

    /// [`Memory::release_gain`], [`Memory::com_gain`] and [`Memory::recall_gain`] computed on a
    /// memory built from features `f` (as [`Memory::build`]'s), and `settings.validate_release`
    /// set: a memory built before the validation gets it.
    pub fn validate_release(
        &mut self,
        f: &crate::data::features::Features,
        contexts: &[TossContext],
        grid: &Grid,
    ) {
        let w = output_weights(&f.target, &f.valid);
        let label = labels(f, contexts, grid, &w);
        self.settings.validate_release = true;
        self.set_gains(&label, f.tw);
    }

    /// Every entry's [`Memory::release_gain`] and [`Memory::com_gain`], then, with them,
    /// its [`Memory::recall_gain`].
    fn set_gains<'a>(&mut self, label: &(impl Fn(usize) -> Label<'a> + Sync), tw: usize) {
        use rayon::prelude::*;
        // Each pass recalls as the memory stands: first with every median kept.
        self.release_gain.clear();
        self.com_gain.clear();
        self.recall_gain.clear();
        self.part_gain.clear();
        (self.release_gain, self.com_gain) = self.release_gains(label, tw);
        // Then each entry's recall, with those choices, against the identification's prior:
        // per part, or on all outputs for both.
        let parts = self.settings.validate_parts;
        let gains: Vec<[f32; 2]> = (0..self.len())
            .into_par_iter()
            .map_init(
                || vec![[0.0; OUT]; tw],
                |buf, e| {
                    let Some(r) = self.recall(&self.keys[e], &self.var[e], Some(self.row[e]))
                    else {
                        return [0.0; 2];
                    };
                    let toss = label(self.row[e] as usize);
                    let mut score = |p: [f32; PARAMS]| toss.score(&p.map(|v| v as f64), parts, buf);
                    let (a, b) = (score(identified_prior(&self.keys[e][1..4])), score(r.theta));
                    [(a[0] - b[0]) as f32, (a[1] - b[1]) as f32]
                },
            )
            .collect();
        if parts {
            self.part_gain = gains;
        } else {
            self.recall_gain = gains.iter().map(|g| g[0]).collect();
        }
    }

    /// Each entry's [`Memory::release_gain`] and [`Memory::com_gain`]: its own recall without
    /// itself, as the memory's gains have it now (empty: every median kept), scored on its own
    /// flight.
    fn release_gains<'a>(
        &self,
        label: &(impl Fn(usize) -> Label<'a> + Sync),
        tw: usize,
    ) -> (Vec<[f32; 2]>, Vec<f32>) {
        use rayon::prelude::*;
        (0..self.len())
            .into_par_iter()
            .map_init(
                || vec![[0.0; OUT]; tw],
                |buf, e| {
                    let Some(r) = self.recall(&self.keys[e], &self.var[e], Some(self.row[e]))
                    else {
                        return ([0.0; 2], 0.0);
                    };
                    let toss = label(self.row[e] as usize);
                    // Per part (position, orientation), or all outputs for both.
                    let mut score =
                        |q: &[f64; PARAMS]| toss.score(q, self.settings.validate_parts, buf);
                    let p: [f64; PARAMS] = r.theta.map(|v| v as f64);
                    let with = score(&p);
                    let release = [DV, DW].map(|idx| {
                        let mut q = p;
                        q[idx..idx + 3].fill(0.0);
                        let part = usize::from(idx == DW);
                        (score(&q)[part] - with[part]) as f32
                    });
                    let mut q = p;
                    for (v, c) in q[COM..COM + 3].iter_mut().zip(&self.keys[e][1..4]) {
                        *v = *c as f64;
                    }
                    (release, (score(&q)[0] - with[0]) as f32)
                },
            )
            .unzip()
    }

    /// [`Memory::refine`] on a memory built from features `f` (as [`Memory::build`]'s) with
    /// `settings.refine_iterations` = `iterations`: a memory built before the refit gets it.
    pub fn refit(
        &mut self,
        f: &crate::data::features::Features,
        contexts: &[TossContext],
        grid: &Grid,
        iterations: usize,
    ) {
        let w = output_weights(&f.target, &f.valid);
        let label = labels(f, contexts, grid, &w);
        self.settings.refine_iterations = iterations;
        self.refine(&label, f.tw);
    }

    /// Each entry's transfer rms ([`Memory::transfer_rms`]), `label(row)` the training toss of
    /// stored row `row` (`tw` waypoints).
    fn transfers<'a>(&self, label: &(impl Fn(usize) -> Label<'a> + Sync), tw: usize) -> Vec<f32> {
        use rayon::prelude::*;
        (0..self.len())
            .into_par_iter()
            .map_init(
                || vec![[0.0; OUT]; tw],
                |buf, e| self.transfer_of(e, &self.theta[e], label, buf),
            )
            .collect()
    }

    /// The median weighted rms of entry `e`'s matches' flights with `shape`'s (log s, axes) in
    /// place of theirs (`f32::MAX` without matches).
    fn transfer_of<'a>(
        &self,
        e: usize,
        shape: &[f32; PARAMS],
        label: &impl Fn(usize) -> Label<'a>,
        buf: &mut [[f64; OUT]],
    ) -> f32 {
        let (best, found) = self.matches(&self.keys[e], &self.var[e], Some(self.row[e]));
        let mut r = [f32::INFINITY; MAX_NEIGHBOURS];
        for (slot, (_, j)) in r.iter_mut().zip(&best[..found]) {
            let mut p: [f64; PARAMS] = self.theta[*j].map(|v| v as f64);
            for (k, v) in p.iter_mut().enumerate().take(AXES + 4).skip(LOG_S) {
                *v = shape[k] as f64;
            }
            *slot = label(self.row[*j] as usize).rms(&p, buf) as f32;
        }
        let r = &mut r[..found];
        r.sort_unstable_by(|a, b| a.total_cmp(b));
        if found == 0 {
            f32::MAX
        } else {
            r[found / 2]
        }
    }

    /// Refit the inertia and axes of every representative — an entry whose inertia carries
    /// over better than any of its matches' does, the one a recall near it takes — jointly on
    /// its own and its matches' flights (each keeping its own CoM and release), by
    /// `settings.refine_iterations` of Levenberg–Marquardt from the entry's own fit, with the
    /// inversion's inertia prior. Kept only where it carries over better (lower transfer rms).
    ///
    /// Why: one flight often shows only part of the inertia (a spin near a principal axis); the
    /// flights of 32 tosses of the same grasp, spun differently by the opening, show more of
    /// it. With the true inertia in the memory the prior's orientation ADE on O_s is 0.0439 rad
    /// against 0.0471 with single-flight fits (docs/results/2026-12-23-keep-inertia-refit.md).
    /// A training toss among a representative's matches shares in its refit (as in its
    /// transfer rms): the training priors are slightly better than a test toss's.
    fn refine<'a>(&mut self, label: &(impl Fn(usize) -> Label<'a> + Sync), tw: usize) {
        use rayon::prelude::*;
        let iterations = self.settings.refine_iterations;
        if iterations == 0 || self.transfer_rms.len() != self.len() {
            return;
        }
        let reps: Vec<usize> = (0..self.len())
            .filter(|&e| {
                let (best, found) = self.matches(&self.keys[e], &self.var[e], Some(self.row[e]));
                found > 0
                    && best[..found]
                        .iter()
                        .all(|(_, j)| self.transfer_rms[e] <= self.transfer_rms[*j])
            })
            .collect();
        let mut pw = self.settings.prior_weights();
        for (k, w) in pw.iter_mut().enumerate() {
            if !(LOG_S..AXES + 4).contains(&k) {
                *w = 0.0;
            }
        }
        let refits: Vec<Option<([f32; PARAMS], f32)>> = reps
            .par_iter()
            .map_init(
                || {
                    (
                        vec![[0.0; OUT]; tw],
                        vec![[Dual::<PARAMS>::c(0.0); OUT]; tw],
                    )
                },
                |(vals, duals), &e| {
                    let (best, found) =
                        self.matches(&self.keys[e], &self.var[e], Some(self.row[e]));
                    let mut members: Vec<(Label, [f64; PARAMS])> =
                        vec![(label(self.row[e] as usize), self.theta[e].map(|v| v as f64))];
                    members.extend(best[..found].iter().map(|(_, j)| {
                        (
                            label(self.row[*j] as usize),
                            self.theta[*j].map(|v| v as f64),
                        )
                    }));
                    let shape = joint_inertia(&members, &pw, iterations, vals, duals);
                    let mut theta = self.theta[e];
                    for k in LOG_S..AXES + 4 {
                        theta[k] = shape[k] as f32;
                    }
                    let t = self.transfer_of(e, &theta, label, vals);
                    (t < self.transfer_rms[e]).then_some((theta, t))
                },
            )
            .collect();
        for (e, r) in reps.into_iter().zip(refits) {
            if let Some((theta, t)) = r {
                self.theta[e] = theta;
                self.transfer_rms[e] = t;
            }
        }
    }

    /// The [`GATE_QUANTILE`] quantile of every entry's nearest d² among the others, at most
    /// [`GATE_MAX_D2`] (which it is for fewer than two entries).
    pub fn calibrated_gate(&self) -> f64 {
        use rayon::prelude::*;
        let mut d: Vec<f32> = (0..self.len())
            .into_par_iter()
            .map(|i| {
                let (k, v) = (&self.keys[i], &self.var[i]);
                (0..self.len())
                    .filter(|&j| j != i)
                    .map(|j| d2(k, v, &self.keys[j], &self.var[j]))
                    .fold(f32::INFINITY, f32::min)
            })
            .collect();
        if d.len() < 2 {
            return GATE_MAX_D2;
        }
        d.sort_by(|a, b| a.total_cmp(b));
        (d[((d.len() - 1) as f64 * GATE_QUANTILE).round() as usize] as f64).min(GATE_MAX_D2)
    }
}

/// Toss `i` of features `f` as a [`Label`] (targets in the decoder's output space), with the
/// contexts, grid and output weights `w` the memory is built with.
fn labels<'a>(
    f: &'a crate::data::features::Features,
    contexts: &'a [TossContext],
    grid: &'a Grid,
    w: &'a [f64; OUT],
) -> impl Fn(usize) -> Label<'a> + Sync + 'a {
    let l = f.tw * OUT;
    move |i: usize| Label {
        target: &f.target[i * l..(i + 1) * l],
        valid: &f.valid[i * f.tw..(i + 1) * f.tw],
        w,
        ctx: &contexts[i],
        grid,
    }
}

/// One stored toss: key, variances, θ*, fit rms.
type Entry = ([f32; KEY], [f32; KEY], [f32; PARAMS], f32);

/// 1/σ of each output over the valid waypoints of `target` (`[n, tw, OUT]`).
pub fn output_weights(target: &[f32], valid: &[bool]) -> [f64; OUT] {
    let mut s = [0.0f64; OUT];
    let mut s2 = [0.0f64; OUT];
    let mut n = 0usize;
    for (row, ok) in target.chunks_exact(OUT).zip(valid) {
        if *ok {
            for k in 0..OUT {
                s[k] += row[k] as f64;
                s2[k] += (row[k] as f64).powi(2);
            }
            n += 1;
        }
    }
    std::array::from_fn(|k| {
        let m = s[k] / n.max(1) as f64;
        let var = (s2[k] / n.max(1) as f64 - m * m).max(1e-18);
        1.0 / var.sqrt()
    })
}

/// The priors θ₀ of tosses with identification features `statics` (`[n, STATIC_DIM]`), and
/// their recall features set in place (`statics[.., 11]` = 1 if recalled, `[.., 12]` = the
/// nearest d² over the gate; with the parts validated, `[.., 11]` = 1 if the orientation was
/// recalled, `[.., 12]` = 1 if the position was): recalled where `memory` holds a match, else
/// the identification's.
/// `own_rows`: `statics` are the memory's own training tosses (each recalls without itself).
/// `drop`: the fraction of tosses that keep the identification's prior whatever the memory
/// holds, chosen by a hash of the row and `seed` (training: so that the head also learns the
/// objects a memory does not hold).
pub fn priors(
    memory: Option<&Memory>,
    statics: &mut [f32],
    own_rows: bool,
    drop: f64,
    seed: u64,
) -> Vec<[f32; PARAMS]> {
    let dim = super::data::STATIC_DIM;
    statics
        .chunks_exact_mut(dim)
        .enumerate()
        .map(|(i, s)| {
            let m = memory.filter(|_| !dropped(i as u64, drop, seed));
            prior_of(m, s, own_rows.then_some(i as u32))
        })
        .collect()
}

/// Whether row `i` is among the `drop` fraction (splitmix64 of the row and the seed).
fn dropped(i: u64, drop: f64, seed: u64) -> bool {
    if drop <= 0.0 {
        return false;
    }
    let mut z = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(i.wrapping_add(1).wrapping_mul(0xBF58_476D_1CE4_E5B9));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    ((z >> 11) as f64) / ((1u64 << 53) as f64) < drop
}

/// [`priors`] for one toss's statics row, skipping stored row `exclude`. Allocates nothing.
pub fn prior_of(memory: Option<&Memory>, s: &mut [f32], exclude: Option<u32>) -> [f32; PARAMS] {
    let id = super::data::ID_DIM;
    s[id] = 0.0;
    s[id + 1] = 0.0;
    let found = memory.and_then(|m| {
        let (key, var) = key_of(s, m.settings.width_std_m)?;
        m.recall(&key, &var, exclude).map(|r| (r, m.settings))
    });
    match found {
        Some((r, settings)) if settings.validate_release && settings.validate_parts => {
            s[id] = f32::from(u8::from(r.orientation));
            s[id + 1] = f32::from(u8::from(r.position));
            r.theta
        }
        Some((r, settings)) => {
            s[id] = 1.0;
            s[id + 1] = r.d2 / settings.gate as f32;
            r.theta
        }
        None => identified_prior(&s[1..4]),
    }
}

#[cfg(test)]
mod tests {
    use super::super::flight::params_of;
    use super::*;
    use crate::data::features::{Reference, ResidualFrame};
    use nalgebra::{Matrix3, UnitQuaternion, Vector3};

    fn setup() -> (TossContext, Grid) {
        let r = Reference {
            position: Vector3::new(0.4, -0.1, 0.6),
            orientation: UnitQuaternion::from_euler_angles(0.3, -0.5, 1.1),
            velocity: Vector3::new(1.2, 0.4, 1.9),
            angular_velocity: Vector3::new(2.0, -3.5, 5.0),
        };
        let grid = Grid {
            t_s: (1..=60).map(|j| j as f64 * 0.01).collect(),
            dt_s: 2.5e-3,
            frame: ResidualFrame::Carried,
        };
        (TossContext::new(&r, 0.01), grid)
    }

    fn label(p: &[f64; PARAMS], ctx: &TossContext, grid: &Grid) -> Vec<f32> {
        let mut out = vec![[0.0; OUT]; grid.t_s.len()];
        residuals(p, ctx, grid, &mut out);
        out.iter().flatten().map(|&v| v as f32).collect()
    }

    /// A flight made by known parameters (an asymmetric body with tilted axes, an opening's
    /// push) is fitted back from a start 3 mm off with a sphere: the CoM and the release
    /// corrections to the f32 label's precision, the flight to far below the label's scale.
    #[test]
    fn inverting_a_label_recovers_the_parameters_that_made_it() {
        let (ctx, grid) = setup();
        let rot = *UnitQuaternion::from_euler_angles(0.4, 0.2, -0.7)
            .to_rotation_matrix()
            .matrix();
        let inertia =
            rot * Matrix3::from_diagonal(&Vector3::new(2.1e-3, 1.3e-3, 0.9e-3)) * rot.transpose();
        let mut truth = params_of(&Vector3::new(0.01, -0.02, 0.05), &inertia);
        truth[DV..DV + 3].copy_from_slice(&[0.004, -0.006, 0.002]);
        truth[DW..DW + 3].copy_from_slice(&[0.15, -0.08, 0.2]);
        let target = label(&truth, &ctx, &grid);
        let valid = vec![true; grid.t_s.len()];
        let w = [100.0, 100.0, 100.0, 10.0, 10.0, 10.0];
        let start = identified_prior(&[0.013, -0.02, 0.05]).map(|v| v as f64);
        let free = [0.0; PARAMS];
        let label = Label {
            target: &target,
            valid: &valid,
            w: &w,
            ctx: &ctx,
            grid: &grid,
        };
        let fit = invert(&label, &free, &start, 200);
        // f32 labels: 1e-7 relative of ~0.1 m residuals, weighted by 100 (9e-8 measured after
        // 200 iterations; 3.7e-4 after 30: the axes converge slowly from a sphere).
        assert!(fit.rms < 1e-6, "rms {}", fit.rms);
        for (k, (got, want)) in fit.theta.iter().zip(&truth).enumerate().take(DW + 3) {
            assert!((got - want).abs() < 1e-5, "θ[{k}] {got} vs {want}");
        }
        // The sphere alone cannot make this flight.
        let sphere = invert(&label, &free, &start, 0);
        assert!(sphere.rms > 1e3 * fit.rms, "{} vs {}", sphere.rms, fit.rms);
        // The fitted moments' ratios are the true ones.
        let ratio = |p: &[f64; PARAMS]| {
            let s = [p[LOG_S].exp(), p[LOG_S + 1].exp(), p[LOG_S + 2].exp()];
            let mut i = [s[1] + s[2], s[0] + s[2], s[0] + s[1]];
            i.sort_by(|a, b| a.total_cmp(b));
            [i[0] / i[2], i[1] / i[2]]
        };
        let (a, b) = (ratio(&fit.theta), ratio(&truth));
        assert!(
            (a[0] - b[0]).abs() < 1e-3 && (a[1] - b[1]).abs() < 1e-3,
            "{a:?} vs {b:?}"
        );
    }

    fn memory() -> Memory {
        let theta = |c: f32, dv: f32| {
            let mut p = identified_prior(&[c, 0.0, 0.0]);
            p[DV] = dv;
            p[LOG_S] = c;
            p
        };
        Memory {
            settings: RecallSettings {
                neighbours: 2,
                gate: 20.5,
                ..Default::default()
            },
            keys: vec![
                [0.2, 0.010, 0.0, 0.05, 0.04],
                [0.2, 0.011, 0.0, 0.05, 0.04],
                [0.5, 0.030, 0.0, 0.05, 0.06],
            ],
            var: vec![[1e-6, 1e-6, 1e-6, 1e-6, 2.5e-7]; 3],
            theta: vec![theta(0.010, 0.1), theta(0.011, 0.3), theta(0.030, 0.0)],
            rms: vec![0.1; 3],
            row: vec![0, 1, 2],
            transfer_rms: vec![],
            release_gain: vec![],
            com_gain: vec![],
            recall_gain: vec![],
            part_gain: vec![],
        }
    }

    /// d² over the summed variances picks the nearest, averages the CoM and release corrections
    /// of the matches within the gate, takes the nearest one's inertia, skips an excluded row,
    /// and finds nothing for an object it never saw.
    #[test]
    fn recall_matches_within_the_gate_and_leaves_one_out() {
        let m = memory();
        m.validate().unwrap();
        let var = [1e-6, 1e-6, 1e-6, 1e-6, 2.5e-7];
        let r = m
            .recall(&[0.2, 0.0102, 0.0, 0.05, 0.04], &var, None)
            .unwrap();
        assert_eq!((r.nearest, r.matches), (0, 2));
        // d² = 0.0002² / 2e-6
        assert!((r.d2 - 0.02).abs() < 1e-5, "{}", r.d2);
        assert!((r.theta[COM] - 0.0105).abs() < 1e-7);
        assert!((r.theta[DV] - 0.2).abs() < 1e-7);
        assert_eq!(r.theta[LOG_S], 0.010);
        let r = m
            .recall(&[0.2, 0.0102, 0.0, 0.05, 0.04], &var, Some(0))
            .unwrap();
        assert_eq!((r.nearest, r.matches), (1, 1));
        assert_eq!(r.theta[DV], 0.3);
        // The inertia of the match whose inertia carries over best.
        let mut t = m.clone();
        t.transfer_rms = vec![0.5, 0.1, 0.2];
        let r = t
            .recall(&[0.2, 0.0102, 0.0, 0.05, 0.04], &var, None)
            .unwrap();
        assert_eq!((r.nearest, r.theta[LOG_S]), (0, 0.011));
        // 0.35 kg: (0.15)²/2e-6 far outside the gate of either object.
        assert!(m
            .recall(&[0.35, 0.02, 0.0, 0.05, 0.05], &var, None)
            .is_none());

        // Unidentified tosses and tosses without a memory keep the identification's prior.
        let mut s = [0.0f32; super::super::data::STATIC_DIM];
        s[1] = 0.01;
        assert_eq!(
            prior_of(Some(&m), &mut s, None),
            identified_prior(&[0.01, 0.0, 0.0])
        );
        assert_eq!(&s[11..], &[0.0, 0.0]);
    }

    /// Three tosses of one body, one spun steadily about a principal axis (its flight shows
    /// nothing of the inertia), two tumbling: the joint refit of the inertia on all three
    /// flights, from the steady toss's own fit, recovers the body's moment ratios, while the
    /// steady toss's own fit does not carry over to the tumbling ones.
    #[test]
    fn the_joint_refit_recovers_an_inertia_one_flight_does_not_show() {
        let (_, grid) = setup();
        let tcp = UnitQuaternion::from_euler_angles(0.3, -0.5, 1.1);
        let rot = *UnitQuaternion::from_euler_angles(0.4, 0.2, -0.7)
            .to_rotation_matrix()
            .matrix();
        let inertia =
            rot * Matrix3::from_diagonal(&Vector3::new(2.1e-3, 1.3e-3, 0.9e-3)) * rot.transpose();
        let truth = params_of(&Vector3::new(0.01, -0.02, 0.05), &inertia);
        let spins = [
            5.0 * (tcp * rot.column(0).into_owned()),
            Vector3::new(2.0, -3.5, 5.0),
            Vector3::new(-4.0, 1.5, 3.0),
        ];
        let ctxs: Vec<TossContext> = spins
            .iter()
            .map(|w| {
                let r = Reference {
                    position: Vector3::new(0.4, -0.1, 0.6),
                    orientation: tcp,
                    velocity: Vector3::new(1.2, 0.4, 1.9),
                    angular_velocity: *w,
                };
                TossContext::new(&r, 0.01)
            })
            .collect();
        let targets: Vec<Vec<f32>> = ctxs.iter().map(|c| label(&truth, c, &grid)).collect();
        let valid = vec![true; grid.t_s.len()];
        let w = [100.0, 100.0, 100.0, 10.0, 10.0, 10.0];
        let labels: Vec<Label> = (0..3)
            .map(|k| Label {
                target: &targets[k],
                valid: &valid,
                w: &w,
                ctx: &ctxs[k],
                grid: &grid,
            })
            .collect();
        let pw = RecallSettings::default().prior_weights();
        let start = identified_prior(&[0.01, -0.02, 0.05]).map(|v| v as f64);
        let steady = invert(&labels[0], &pw, &start, 30);
        let mut vals = vec![[0.0; OUT]; grid.t_s.len()];
        let mut duals = vec![[Dual::<PARAMS>::c(0.0); OUT]; grid.t_s.len()];
        let with = |shape: &[f64; PARAMS]| {
            let mut p = truth;
            p[LOG_S..AXES + 4].copy_from_slice(&shape[LOG_S..AXES + 4]);
            p
        };
        // The steady spin is fitted whatever the moments; they do not make the tumbling flights.
        assert!(steady.rms < 1e-4, "steady fit rms {}", steady.rms);
        // Jointly (each member keeps its own CoM and release: the truth's here).
        let mut first = truth;
        first[LOG_S..AXES + 4].copy_from_slice(&steady.theta[LOG_S..AXES + 4]);
        let members: Vec<(Label, [f64; PARAMS])> = labels.iter().map(|l| (*l, first)).collect();
        let shape = joint_inertia(&members, &pw, 60, &mut vals, &mut duals);
        let mut joint = 0.0f64;
        for l in &labels {
            joint = joint.max(l.rms(&with(&shape), &mut vals));
        }
        let carried = labels[1].rms(&with(&steady.theta), &mut vals);
        eprintln!("joint fit rms ≤ {joint:.2e}; the steady toss's own fit on a tumbling one {carried:.2e}");
        assert!(joint < 1e-3, "joint fit rms {joint}");
        assert!(
            carried > 100.0 * joint,
            "the steady fit carries over: rms {carried}"
        );
        let ratio = |p: &[f64; PARAMS]| {
            let s = [p[LOG_S].exp(), p[LOG_S + 1].exp(), p[LOG_S + 2].exp()];
            let mut i = [s[1] + s[2], s[0] + s[2], s[0] + s[1]];
            i.sort_by(|a, b| a.total_cmp(b));
            [i[0] / i[2], i[1] / i[2]]
        };
        let (a, b) = (ratio(&shape), ratio(&truth));
        assert!(
            (a[0] - b[0]).abs() < 1e-3 && (a[1] - b[1]).abs() < 1e-3,
            "moment ratios {a:?} vs {b:?}"
        );
    }

    /// Flights made by known θs from one release context ([`setup`]), in the output space.
    struct Flights {
        ctx: TossContext,
        grid: Grid,
        targets: Vec<Vec<f32>>,
        valid: Vec<bool>,
        w: [f64; OUT],
    }

    impl Flights {
        fn of(thetas: &[[f32; PARAMS]]) -> Self {
            let (ctx, grid) = setup();
            let targets = thetas
                .iter()
                .map(|t| label(&t.map(|v| v as f64), &ctx, &grid))
                .collect();
            let valid = vec![true; grid.t_s.len()];
            Flights {
                ctx,
                grid,
                targets,
                valid,
                w: [100.0, 100.0, 100.0, 10.0, 10.0, 10.0],
            }
        }
        fn label(&self, i: usize) -> Label<'_> {
            Label {
                target: &self.targets[i],
                valid: &self.valid,
                w: &self.w,
                ctx: &self.ctx,
                grid: &self.grid,
            }
        }
    }

    /// Key variances: CoM and mass σ 1 mm / 1 g, width σ 0.5 mm.
    const KEY_VAR: [f32; KEY] = [1e-6, 1e-6, 1e-6, 1e-6, 2.5e-7];

    /// A memory of one stored toss per θ (row = index), keys as given, one match per recall.
    fn one_match_memory(keys: Vec<[f32; KEY]>, thetas: &[[f32; PARAMS]]) -> Memory {
        let n = keys.len();
        Memory {
            settings: RecallSettings {
                neighbours: 1,
                gate: 20.5,
                ..Default::default()
            },
            keys,
            var: vec![KEY_VAR; n],
            theta: thetas.to_vec(),
            rms: vec![0.0; n],
            row: (0..n as u32).collect(),
            ..Default::default()
        }
    }

    /// A recall keeps a median release correction only where it helped its matches' own
    /// recalls. Two grasps, two tosses each, every stored θ the one that made its flight: the
    /// opening spins grasp A's tosses in opposite senses (δω = ±0.4 rad/s), grasp B's the same
    /// way (+0.4); both push the same δv. A's entries recall each other's spin, worse than none
    /// (negative gain), B's the right one; δv helps everywhere. A new toss of A gets δω = 0,
    /// one of B the spin, both the push.
    #[test]
    fn release_medians_are_kept_only_where_they_helped_the_matches() {
        let dw = [0.25f32, -0.2, 0.23];
        let theta = |com_x: f32, sign: f32| {
            let mut p = identified_prior(&[com_x, 0.0, 0.05]);
            p[DV..DV + 3].copy_from_slice(&[0.01, -0.004, 0.006]);
            for (d, w) in p[DW..DW + 3].iter_mut().zip(dw) {
                *d = sign * w;
            }
            p
        };
        let thetas = vec![
            theta(0.010, 1.0),
            theta(0.010, -1.0),
            theta(0.030, 1.0),
            theta(0.030, 1.0),
        ];
        let f = Flights::of(&thetas);
        let lab = |i: usize| f.label(i);
        let var = KEY_VAR;
        let mut m = one_match_memory(
            vec![
                [0.2, 0.010, 0.0, 0.05, 0.04],
                [0.2, 0.0101, 0.0, 0.05, 0.04],
                [0.5, 0.030, 0.0, 0.05, 0.06],
                [0.5, 0.0301, 0.0, 0.05, 0.06],
            ],
            &thetas,
        );
        let (gains, _) = m.release_gains(&lab, f.grid.t_s.len());
        eprintln!("gains (δv, δω) {gains:?}");
        // (less for A's: a rms, and A's recalled spin error is most of it)
        assert!(gains.iter().all(|g| g[0] > 1e-3), "δv helps every toss");
        assert!(gains[2][0] > 0.1);
        assert!(
            gains[0][1] < -0.1 && gains[1][1] < -0.1,
            "A's spin medians hurt"
        );
        assert!(
            gains[2][1] > 0.1 && gains[3][1] > 0.1,
            "B's spin medians help"
        );
        // The gain of B's δω is what setting it to 0 costs the orientation outputs (the only
        // ones it moves): the recalled θ is B's own.
        let mut buf = vec![[0.0; OUT]; f.grid.t_s.len()];
        let mut zeroed = thetas[2].map(|v| v as f64);
        zeroed[DW..DW + 3].fill(0.0);
        let own = lab(2).rms_parts(&thetas[2].map(|v| v as f64), &mut buf);
        let cost = lab(2).rms_parts(&zeroed, &mut buf)[1] - own[1];
        assert!(own[1] < 1e-6, "B's own spin fits: {own:?}");
        assert!(
            (gains[2][1] as f64 - cost).abs() < 1e-5,
            "{} vs {cost}",
            gains[2][1]
        );
        m.release_gain = gains;
        m.validate().unwrap();
        let a = m
            .recall(&[0.2, 0.01005, 0.0, 0.05, 0.04], &var, None)
            .unwrap();
        let b = m
            .recall(&[0.5, 0.03005, 0.0, 0.05, 0.06], &var, None)
            .unwrap();
        assert_eq!(a.theta[DW..DW + 3], [0.0; 3]);
        assert_eq!(b.theta[DW..DW + 3], thetas[2][DW..DW + 3]);
        assert_eq!(a.theta[DV..DV + 3], thetas[0][DV..DV + 3]);
        assert_eq!(b.theta[DV..DV + 3], thetas[2][DV..DV + 3]);
        // The whole recall (the parts not apart) is validated against the identification's
        // prior: B's entries recall their own θ (rms ≈ 0), so they gain the identified prior's
        // whole rms.
        m.settings.validate_parts = false;
        m.set_gains(&lab, f.grid.t_s.len());
        let id = identified_prior(&m.keys[2][1..4]).map(|v| v as f64);
        let want = lab(2).rms(&id, &mut buf);
        assert!(
            (m.recall_gain[2] as f64 - want).abs() < 1e-4 && want > 0.1,
            "{} vs {want}",
            m.recall_gain[2]
        );
        assert!(
            m.recall_gain.iter().all(|g| *g > 0.0),
            "{:?}",
            m.recall_gain
        );
        // A neighbourhood whose recalls did worse than the identification recalls nothing.
        m.recall_gain = vec![-1.0, -1.0, 1.0, 1.0];
        m.validate().unwrap();
        assert!(m
            .recall(&[0.2, 0.01005, 0.0, 0.05, 0.04], &var, None)
            .is_none());
        assert!(m
            .recall(&[0.5, 0.03005, 0.0, 0.05, 0.06], &var, None)
            .is_some());
    }

    /// A recall takes the toss's own identified CoM where the matches' median was worse for
    /// the matches themselves. Grasp A repeats: both entries hold the CoM at the same place,
    /// their identified CoMs (keys) are 0.5 mm off either way, so each recalls the exact CoM
    /// (positive gain). Grasp B scatters: the entries' CoMs are 1.5 mm apart, identified
    /// exactly, so each recalls the other's (negative gain). A new toss near A gets A's CoM,
    /// one near B its own identified CoM.
    #[test]
    fn the_recalled_com_gives_way_to_the_identified_one_where_grasps_scatter() {
        let theta = |com_x: f32| identified_prior(&[com_x, 0.0, 0.05]);
        let thetas = vec![theta(0.010), theta(0.010), theta(0.030), theta(0.0315)];
        let f = Flights::of(&thetas);
        let lab = |i: usize| f.label(i);
        let var = KEY_VAR;
        let mut m = one_match_memory(
            vec![
                [0.2, 0.0105, 0.0, 0.05, 0.04],
                [0.2, 0.0095, 0.0, 0.05, 0.04],
                [0.5, 0.030, 0.0, 0.05, 0.06],
                [0.5, 0.0315, 0.0, 0.05, 0.06],
            ],
            &thetas,
        );
        let (_, com) = m.release_gains(&lab, f.grid.t_s.len());
        eprintln!("CoM gains {com:?}");
        assert!(com[0] > 0.0 && com[1] > 0.0, "A's median CoM helps");
        assert!(com[2] < 0.0 && com[3] < 0.0, "B's median CoM hurts");
        // The residual of a CoM offset is linear in it (the carry and the flight are affine in
        // the CoM): B's 1.5 mm cost three times A's 0.5 mm.
        assert!((com[2] / com[0] + 3.0).abs() < 0.01, "{com:?}");
        m.com_gain = com;
        m.validate().unwrap();
        let a = m
            .recall(&[0.2, 0.0102, 0.0, 0.05, 0.04], &var, None)
            .unwrap();
        let b = m
            .recall(&[0.5, 0.0307, 0.0, 0.05, 0.06], &var, None)
            .unwrap();
        assert_eq!(a.theta[COM..COM + 3], thetas[0][COM..COM + 3]);
        assert_eq!(b.theta[COM..COM + 3], [0.0307, 0.0, 0.05]);
    }

    /// Position and orientation are recalled apart. Grasp A scatters: the entries' CoMs are
    /// 1.5 mm apart and identified exactly, both spin the same way; grasp B repeats. Each
    /// part's gain is what the recall gained over the identification's prior on that part's
    /// outputs alone (the position's independent of the spin, the orientation's of the CoM);
    /// a neighbourhood whose positions did worse recalls the orientation with the
    /// identification's position, and the head sees which part it got.
    #[test]
    fn position_and_orientation_are_recalled_apart() {
        let theta = |com_x: f32| {
            let mut p = identified_prior(&[com_x, 0.0, 0.05]);
            p[DV..DV + 3].copy_from_slice(&[0.01, -0.004, 0.006]);
            p[DW..DW + 3].copy_from_slice(&[0.25, -0.2, 0.23]);
            p[LOG_S..LOG_S + 3].copy_from_slice(&[0.4, -0.1, -0.3]);
            p
        };
        let thetas = vec![theta(0.030), theta(0.0315), theta(0.010), theta(0.010)];
        let f = Flights::of(&thetas);
        let lab = |i: usize| f.label(i);
        let keys = vec![
            [0.5, 0.030, 0.0, 0.05, 0.06],
            [0.5, 0.0315, 0.0, 0.05, 0.06],
            [0.2, 0.0101, 0.0, 0.05, 0.04],
            [0.2, 0.0099, 0.0, 0.05, 0.04],
        ];
        let mut m = one_match_memory(keys.clone(), &thetas);
        m.set_gains(&lab, f.grid.t_s.len());
        m.validate().unwrap();
        assert!(m.recall_gain.is_empty(), "the parts replace the whole");
        // Each part's gain, independently: the recall's θ for entry 0 is entry 1's with
        // entry 0's own CoM (the median CoM hurt) and the shared δv, δω.
        let mut buf = vec![[0.0; OUT]; f.grid.t_s.len()];
        let r = m.recall(&keys[0], &KEY_VAR, Some(0)).unwrap();
        assert_eq!(r.theta[COM..COM + 3], keys[0][1..4]);
        let id = lab(0).rms_parts(
            &identified_prior(&keys[0][1..4]).map(|v| v as f64),
            &mut buf,
        );
        let rec = lab(0).rms_parts(&r.theta.map(|v| v as f64), &mut buf);
        for k in 0..2 {
            let want = id[k] - rec[k];
            assert!(
                (m.part_gain[0][k] as f64 - want).abs() < 1e-5 * want.abs().max(1.0),
                "part {k}: {} vs {want}",
                m.part_gain[0][k]
            );
        }
        assert!(
            m.part_gain.iter().all(|g| g[0] > 0.0 && g[1] > 0.0),
            "{:?}",
            m.part_gain
        );
        // The parts are separable: the spin moves no position output, the CoM no orientation.
        let mut spun = thetas[0].map(|v| v as f64);
        spun[DW] += 1.0;
        let mut moved = thetas[0].map(|v| v as f64);
        moved[COM] += 0.01;
        let base = lab(0).rms_parts(&thetas[0].map(|v| v as f64), &mut buf);
        let (a, b) = (
            lab(0).rms_parts(&spun, &mut buf),
            lab(0).rms_parts(&moved, &mut buf),
        );
        assert!(a[0] == base[0] && a[1] > 0.1, "{a:?}");
        assert!(b[1] == base[1] && b[0] > 0.1, "{b:?}");
        // A's positions did worse than the identification's, its orientations better.
        m.part_gain = vec![[-1.0, 1.0], [-1.0, 1.0], [1.0, 1.0], [1.0, 1.0]];
        let query = [0.5, 0.0307, 0.0, 0.05, 0.06];
        let a = m.recall(&query, &KEY_VAR, None).unwrap();
        assert!(!a.position && a.orientation);
        let idq = identified_prior(&query[1..4]);
        assert_eq!(a.theta[COM..DW], idq[COM..DW]);
        assert_eq!(a.theta[DW..], thetas[a.nearest][DW..]);
        // The head's recall features: 1 for the orientation, 0 for the position.
        let mut s = [0.0f32; super::super::data::STATIC_DIM];
        s[..4].copy_from_slice(&query[..4]);
        s[4..8].fill(-6.9); // ln σ = ln 1e-3
        s[8] = 1.0;
        s[9..11].copy_from_slice(&[0.06, 1.0]);
        let prior = prior_of(Some(&m), &mut s, None);
        assert_eq!(prior, a.theta);
        let id = super::super::data::ID_DIM;
        assert_eq!(s[id..id + 2], [1.0, 0.0]);
        assert!(
            super::super::data::recalled(&s),
            "the inertia is the recall's"
        );
        // Only the position: the head still keeps the prior's inertia (the identification's).
        let mut only_position = m.clone();
        only_position.part_gain = vec![[1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [1.0, 1.0]];
        let mut s1 = s;
        let p1 = prior_of(Some(&only_position), &mut s1, None);
        assert_eq!(s1[id..id + 2], [0.0, 1.0]);
        assert_eq!(p1[DW..], idq[DW..]);
        assert!(
            super::super::data::recalled(&s1),
            "a part recalled keeps the inertia"
        );
        // Neither part helped: no recall.
        m.part_gain[0] = [-1.0, -1.0];
        m.part_gain[1] = [-1.0, -1.0];
        assert!(m.recall(&query, &KEY_VAR, None).is_none());
        let mut s2 = s;
        assert_eq!(prior_of(Some(&m), &mut s2, None), idq);
        assert_eq!(s2[id..id + 2], [0.0, 0.0]);
    }

    /// The dropped rows are the asked fraction (binomial: 0.5 ± 3σ = 0.015 over 10 000), the
    /// same for the same seed, others for another.
    #[test]
    fn recall_dropout_keeps_the_asked_fraction() {
        let n = 10_000u64;
        let frac =
            |p: f64, seed: u64| (0..n).filter(|&i| dropped(i, p, seed)).count() as f64 / n as f64;
        assert_eq!(frac(0.0, 3), 0.0);
        assert!((frac(0.5, 3) - 0.5).abs() < 0.015, "{}", frac(0.5, 3));
        assert!((frac(0.2, 9) - 0.2).abs() < 0.012, "{}", frac(0.2, 9));
        let a: Vec<bool> = (0..64).map(|i| dropped(i, 0.5, 3)).collect();
        let b: Vec<bool> = (0..64).map(|i| dropped(i, 0.5, 4)).collect();
        assert_eq!(a, (0..64).map(|i| dropped(i, 0.5, 3)).collect::<Vec<_>>());
        assert_ne!(a, b);
    }

    #[test]
    fn a_corrupt_memory_is_refused_naming_its_field() {
        let mut m = memory();
        m.rms.pop();
        assert!(m.validate().unwrap_err().contains("'rms'"));
        let mut m = memory();
        m.theta[1][3] = f32::NAN;
        assert!(m.validate().unwrap_err().contains("'theta'"));
        let mut m = memory();
        m.var[0][2] = 0.0;
        assert!(m.validate().unwrap_err().contains("'var'"));
        let mut m = memory();
        m.settings.neighbours = 0;
        assert!(m.validate().unwrap_err().contains("neighbours"));
        let mut m = memory();
        m.release_gain = vec![[0.0; 2]; 2];
        assert!(m.validate().unwrap_err().contains("'release_gain'"));
        m.release_gain = vec![[0.0, f32::INFINITY]; 3];
        assert!(m.validate().unwrap_err().contains("'release_gain'"));
        let mut m = memory();
        m.com_gain = vec![0.0; 4];
        assert!(m.validate().unwrap_err().contains("'com_gain'"));
        let mut m = memory();
        m.recall_gain = vec![0.0, f32::NAN, 0.0];
        assert!(m.validate().unwrap_err().contains("'recall_gain'"));
        let mut m = memory();
        m.part_gain = vec![[0.0, f32::NAN]; 3];
        assert!(m.validate().unwrap_err().contains("'part_gain'"));
    }
}
