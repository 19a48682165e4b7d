//! The identification over a dataset's tosses, scored against the truth the simulator stored.
//!
//! The truth is the object at release: mass, the CoM in the TCP frame (the grasp at release,
//! `object_in_gripper_release`, so in-hand slip during the window is part of the error) and
//! the principal moments about the CoM.

use super::bound::{mixture_abs_quantile, InformationBound, MassBound};
use super::kinematics::Smoother;
use super::{IdentifyConfig, IdentifyError, PayloadEstimate, PayloadIdentifier};
use crate::data::compensation::ToolModel;
use crate::data::features::quat_wxyz;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use serde::Serialize;
use tossnet_data::loader::TossData;
use tossnet_data::Manifest;

/// How much the F/T reading of datasets of physics revision 3 and before lags their robot
/// stream [s], calibrated: a grid over 0.3–0.9 ms on ideal-sensor O_s tosses
/// (docs/results/2026-12-16-identification.md) put the CoM error's minimum at 0.6 ms, and the
/// mass's at 0.9–1.0 ms. Those revisions' true reading rotated a force of half a step earlier
/// into the sensor frame of the step's end, which no one latency fits (revision 4 fixed it;
/// docs/results/2026-12-24-ft-reading-timing.md).
pub const SIM_FT_DELAY_S: f64 = 0.0006;

/// How much a simulated dataset's F/T reading lags its robot stream [s], where the simulator
/// knows it: from physics revision 4 the sensor's discrete low-pass alone, run at the physics
/// step ([`super::lowpass_delay_s`]; 0.40 ms for 200 Hz at 1 ms). None before revision 4 and
/// for data the simulator did not make.
pub fn sim_ft_latency_s(manifest: &Manifest) -> Option<f64> {
    let sim = &manifest.sim_config;
    manifest
        .physics_revision()
        .filter(|r| *r >= 4)
        .map(|_| super::lowpass_delay_s(sim.sensor.ft_lowpass_hz, Some(sim.grasp.dt_s)))
}

/// The F/T delay the identification of `data` uses [s]: [`sim_ft_latency_s`], else
/// [`SIM_FT_DELAY_S`] (as for data the simulator did not make, whose latency a real set-up
/// calibrates: `IdentifyConfig::delay_s`).
pub fn sim_ft_delay_s(data: &TossData) -> f64 {
    sim_ft_latency_s(&data.manifest).unwrap_or(SIM_FT_DELAY_S)
}

/// The identifier of a dataset's tool and sensor.
pub fn identifier(data: &TossData, cfg: &IdentifyConfig) -> PayloadIdentifier {
    let sim = &data.manifest.sim_config;
    PayloadIdentifier::new(
        *cfg,
        &ToolModel::from_robot(&sim.robot),
        &sim.sensor,
        sim_ft_delay_s(data),
        0.0,
    )
}

/// Run `id` (reset first) over the raw streams of toss row `i`, in time order.
pub fn identify_row(
    id: &mut PayloadIdentifier,
    data: &TossData,
    i: usize,
) -> Result<PayloadEstimate, IdentifyError> {
    id.reset();
    let (rt, rp, rw) = (
        data.robot_t_s().row(i),
        data.robot_pose().row(i),
        data.robot_twist().row(i),
    );
    let (ft, fw) = (data.ft_t_s().row(i), data.ft_wrench().row(i));
    let (mut r, mut f) = (0, 0);
    while r < rt.len() || f < ft.len() {
        if f == ft.len() || (r < rt.len() && rt[r] <= ft[f]) {
            let pose = std::array::from_fn(|k| rp[7 * r + k] as f64);
            let twist = std::array::from_fn(|k| rw[6 * r + k] as f64);
            id.push_robot(rt[r] as f64, &pose, &twist)?;
            r += 1;
        } else {
            let w = std::array::from_fn(|k| fw[6 * f + k] as f64);
            id.push_ft(ft[f] as f64, &w)?;
            f += 1;
        }
    }
    if id.config().after_release {
        let r = crate::baseline::sensed_release_of(data, i);
        let sim = &data.manifest.sim_config;
        let tool = ToolModel::from_robot(&sim.robot);
        let lag = super::release::lowpass_time_constant_s(sim.sensor.ft_lowpass_hz);
        // The delay the window's rows use (the config's, else the dataset's).
        let delay = id.config().delay_s.unwrap_or_else(|| sim_ft_delay_s(data));
        for (motion, reading) in super::release::unloaded_samples(data, i, &r, &tool, lag, delay) {
            id.push_unloaded(&motion, &reading);
        }
    }
    id.finish()
}

/// The Cramér–Rao bound of toss row `i` ([`super::bound`]) for the samples `cfg` has the
/// identifier use: every F/T sample of the window (after `from_s`, not saturated) whose
/// robot-side motion the smoother covers, and with `after_release` the unloaded samples
/// after the release. None for a sensor without noise.
pub fn bound_row(data: &TossData, i: usize, cfg: &IdentifyConfig) -> Option<MassBound> {
    let sim = &data.manifest.sim_config;
    let mut bound = InformationBound::new(&sim.sensor)?;
    let tool = ToolModel::from_robot(&sim.robot);
    let delay = cfg.delay_s.unwrap_or_else(|| sim_ft_delay_s(data));
    let (rt, rp, rw) = (
        data.robot_t_s().row(i),
        data.robot_pose().row(i),
        data.robot_twist().row(i),
    );
    let (ft, fw) = (data.ft_t_s().row(i), data.ft_wrench().row(i));
    let mut smoother = Smoother::new(
        cfg.half_window_s,
        delay,
        cfg.acceleration_lag_s.unwrap_or(0.0),
        sim.sensor.robot_rate_hz,
        sim.sensor.ft_rate_hz,
        Vector3::from(tool.sensor_in_tcp_m),
    );
    smoother.reserve(rt.len(), 0);
    let kept = |t: f64| cfg.from_s.is_none_or(|from| t >= from);
    for (r, &t) in rt.iter().enumerate() {
        if !kept(t as f64) {
            continue;
        }
        let p = &rp[7 * r..7 * r + 7];
        let q = quat_wxyz(&p[3..7]);
        let w = &rw[6 * r..6 * r + 6];
        let v3 = |a: &[f32]| Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64);
        smoother.push_robot(t as f64, &q, &v3(&w[..3]), &v3(&w[3..]));
    }
    let range = super::ft_range(&sim.sensor);
    for (k, &t) in ft.iter().enumerate() {
        let t = t as f64;
        let wrench: [f64; 6] = std::array::from_fn(|c| fw[6 * k + c] as f64);
        if !kept(t) || super::saturated(&range, &wrench) {
            continue;
        }
        if let Some(m) = smoother.motion_at(t - delay) {
            bound.push(&m);
        }
    }
    if cfg.after_release {
        let r = crate::baseline::sensed_release_of(data, i);
        let lag = super::release::lowpass_time_constant_s(sim.sensor.ft_lowpass_hz);
        for _ in super::release::unloaded_samples(data, i, &r, &tool, lag, delay) {
            bound.push_unloaded();
        }
    }
    bound.mass()
}

/// What the simulator knows about toss row `i`'s object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PayloadTruth {
    /// Mass [kg].
    pub mass_kg: f64,
    /// CoM in the TCP frame at release [m].
    pub com_in_tcp_m: Vector3<f64>,
    /// Principal moments about the CoM, ascending [kg·m²].
    pub principal_moments_kg_m2: Vector3<f64>,
}

/// The truth of toss row `i`.
pub fn truth_row(data: &TossData, i: usize) -> PayloadTruth {
    let g = data.object_in_gripper_release().row(i);
    let c = data.com_in_object_m().row(i);
    let v3 = |a: &[f32]| Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64);
    let com = v3(&g[..3]) + quat_wxyz(&g[3..7]) * v3(c);
    let inertia = Matrix3::from_row_slice(
        &data
            .inertia_com_object_kg_m2()
            .row(i)
            .iter()
            .map(|&x| x as f64)
            .collect::<Vec<_>>(),
    );
    let mut j: Vec<f64> = SymmetricEigen::new(inertia)
        .eigenvalues
        .iter()
        .copied()
        .collect();
    j.sort_by(f64::total_cmp);
    PayloadTruth {
        mass_kg: data.mass_kg().row(i)[0] as f64,
        com_in_tcp_m: com,
        principal_moments_kg_m2: Vector3::new(j[0], j[1], j[2]),
    }
}

/// Errors of one toss's estimate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TossIdError {
    /// |m̂ − m| / m.
    pub mass_rel: f64,
    /// |ĉ − c| [m].
    pub com_m: f64,
    /// Largest |Ĵ_k − J_k| / J_k over the sorted principal moments.
    pub moments_rel: f64,
    /// Whether the estimate called its inertia observed.
    pub inertia_observed: bool,
}

/// The errors of `est` against `truth`.
pub fn errors(est: &PayloadEstimate, truth: &PayloadTruth) -> TossIdError {
    let c = Vector3::from(est.com_in_tcp_m);
    let j = Vector3::from(est.principal_moments_kg_m2);
    let t = truth.principal_moments_kg_m2;
    TossIdError {
        mass_rel: (est.mass_kg - truth.mass_kg).abs() / truth.mass_kg,
        com_m: (c - truth.com_in_tcp_m).norm(),
        moments_rel: (0..3)
            .map(|k| (j[k] - t[k]).abs() / t[k])
            .fold(0.0, f64::max),
        inertia_observed: est.inertia_observed,
    }
}

/// Median and 90th percentile.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Quantiles {
    /// Median.
    pub median: f64,
    /// 90th percentile.
    pub p90: f64,
}

fn quantiles(mut x: Vec<f64>) -> Quantiles {
    if x.is_empty() {
        return Quantiles {
            median: f64::NAN,
            p90: f64::NAN,
        };
    }
    x.sort_by(f64::total_cmp);
    let q = |p: f64| x[((x.len() - 1) as f64 * p).round() as usize];
    Quantiles {
        median: q(0.5),
        p90: q(0.9),
    }
}

/// Scores of one object (or of every toss).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ObjectScore {
    /// Object name (the dataset's preset for the row of every toss).
    pub object: String,
    /// Tosses.
    pub tosses: usize,
    /// Tosses without an estimate (unobserved).
    pub failed: usize,
    /// Relative mass error.
    pub mass_rel: Quantiles,
    /// CoM error [m].
    pub com_m: Quantiles,
    /// Fraction of tosses whose inertia was observed.
    pub inertia_observed: f64,
    /// Largest relative principal-moment error, over tosses with an observed inertia.
    pub moments_rel_observed: Quantiles,
    /// The relative mass error an estimator at the Cramér–Rao bound would score (the pooled
    /// quantiles of |N(0, σ_i/m_i)| over the tosses with an estimate; NaN for a noiseless
    /// sensor).
    pub mass_rel_bound: Quantiles,
}

fn score(object: String, errs: &[Option<TossIdError>], bounds: &[Option<f64>]) -> ObjectScore {
    let ok: Vec<&TossIdError> = errs.iter().flatten().collect();
    let sig: Vec<f64> = errs
        .iter()
        .zip(bounds)
        .filter_map(|(e, b)| e.and(*b))
        .collect();
    let pooled = |q: f64| {
        if sig.len() == ok.len() {
            mixture_abs_quantile(&sig, q)
        } else {
            f64::NAN
        }
    };
    ObjectScore {
        mass_rel_bound: Quantiles {
            median: pooled(0.5),
            p90: pooled(0.9),
        },
        object,
        tosses: errs.len(),
        failed: errs.len() - ok.len(),
        mass_rel: quantiles(ok.iter().map(|e| e.mass_rel).collect()),
        com_m: quantiles(ok.iter().map(|e| e.com_m).collect()),
        inertia_observed: ok.iter().filter(|e| e.inertia_observed).count() as f64
            / ok.len().max(1) as f64,
        moments_rel_observed: quantiles(
            ok.iter()
                .filter(|e| e.inertia_observed)
                .map(|e| e.moments_rel)
                .collect(),
        ),
    }
}

/// Identification scores per object and over every toss (last row).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IdentifyReport {
    /// The settings used.
    #[serde(skip)]
    pub config: IdentifyConfig,
    /// One row per object, by name, then every toss.
    pub rows: Vec<ObjectScore>,
    /// Per toss (row order of the data).
    pub tosses: Vec<TossResult>,
}

/// One toss's estimate and its errors against the truth.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TossResult {
    /// Global toss index.
    pub toss: usize,
    /// The estimate (None: unobserved or bad input, see `why_none`).
    pub estimate: Option<PayloadEstimate>,
    /// Why there is no estimate.
    pub why_none: Option<String>,
    /// Its errors (None without an estimate).
    pub errors: Option<TossIdError>,
    /// The Cramér–Rao bound of its samples ([`bound_row`]; None for a noiseless sensor).
    pub bound: Option<MassBound>,
}

/// Identify every toss of `data` (in parallel; the result does not depend on the threads)
/// and score the estimates per object. A toss with no estimate counts as failed.
pub fn evaluate(data: &TossData, cfg: &IdentifyConfig) -> IdentifyReport {
    use rayon::prelude::*;
    let results: Vec<TossResult> = (0..data.len())
        .into_par_iter()
        .map_init(
            || identifier(data, cfg),
            |id, i| {
                let (estimate, why_none) = match identify_row(id, data, i) {
                    Ok(e) => (Some(e), None),
                    Err(e) => (None, Some(e.to_string())),
                };
                let truth = truth_row(data, i);
                let errors = estimate.as_ref().map(|e| errors(e, &truth));
                TossResult {
                    toss: data.indices[i],
                    estimate,
                    why_none,
                    errors,
                    bound: bound_row(data, i, cfg),
                }
            },
        )
        .collect();
    let errs: Vec<Option<TossIdError>> = results.iter().map(|r| r.errors).collect();
    // The bound relative to the true mass, as the errors are.
    let bounds: Vec<Option<f64>> = results
        .iter()
        .enumerate()
        .map(|(i, r)| r.bound.map(|b| b.mass_std_kg / truth_row(data, i).mass_kg))
        .collect();
    let names = data.manifest.object_names();
    let ids = data.object_id();
    type Rows = (Vec<Option<TossIdError>>, Vec<Option<f64>>);
    let mut by: std::collections::BTreeMap<String, Rows> = Default::default();
    for (i, e) in errs.iter().enumerate() {
        let id = ids.row(i)[0] as usize;
        let name = names
            .get(id)
            .cloned()
            .unwrap_or_else(|| format!("object {id}"));
        let entry = by.entry(name).or_default();
        entry.0.push(*e);
        entry.1.push(bounds[i]);
    }
    let mut rows: Vec<ObjectScore> = by.into_iter().map(|(n, (e, b))| score(n, &e, &b)).collect();
    rows.push(score(
        format!("all ({})", data.manifest.preset.name()),
        &errs,
        &bounds,
    ));
    IdentifyReport {
        config: *cfg,
        rows,
        tosses: results,
    }
}

impl IdentifyReport {
    /// A Markdown table: per object, mass error [%], CoM error [mm], inertia.
    pub fn markdown(&self) -> String {
        let mut s = String::from(
            "| object | tosses | failed | mass err median / p90 [%] | at the bound [%] | CoM err median / p90 [mm] | inertia observed | moment err median / p90 (observed) [%] |\n|---|---|---|---|---|---|---|---|\n",
        );
        let q = |x: &Quantiles, scale: f64, digits: usize| {
            if x.median.is_nan() {
                "–".to_string()
            } else {
                format!(
                    "{:.*} / {:.*}",
                    digits,
                    scale * x.median,
                    digits,
                    scale * x.p90
                )
            }
        };
        for r in &self.rows {
            s += &format!(
                "| {} | {} | {} | {} | {} | {} | {:.0} % | {} |\n",
                r.object,
                r.tosses,
                r.failed,
                q(&r.mass_rel, 100.0, 2),
                q(&r.mass_rel_bound, 100.0, 2),
                q(&r.com_m, 1e3, 2),
                100.0 * r.inertia_observed,
                q(&r.moments_rel_observed, 100.0, 0),
            );
        }
        s
    }
}
