//! The clocks of a recording session, estimated from the session itself.
//!
//! The robot controller's clock is the reference (the open commands and the robot states are
//! on it). Each other source's stamps relate to it by `t_source = (1 + drift)·t_robot +
//! offset` ([`Clock`]); `import.toml` gives a prior, and `tossnet import` estimates:
//!
//! - **F/T drift from the RDT sequence counter.** The box sends one record per sample at its
//!   configured rate (`sensor.ft_rate_hz`), on its own oscillator, which is taken to run at the
//!   robot's rate; the logging computer's receive stamps then grow as `(1 + drift)·seq/rate`.
//!   One slope is fitted to all records, with an intercept per run of consecutive sequence
//!   numbers (a log may hold only the windows around the tosses), twice, the second time
//!   without the records more than six robust deviations off (late packets).
//! - **F/T offset from each toss's reading against its motion.** The held object and gripper
//!   make a rigid payload whose wrench is linear in its inertial parameters (the
//!   identification's regressor, [`LagFit`]); the fit's residual is least where the reading is
//!   aligned with the motion that caused it. The lag found is the clock's offset plus the
//!   reading's own latency (`ft.latency_s`), which the data cannot tell apart: the import
//!   aligns the stored reading to lag the motion by that latency, as the simulator's does.
//! - **Motion-capture offset from the held object.** Before the open command the object rides
//!   the TCP rigidly, so its tracked pose in the TCP frame is constant only at the right
//!   offset: the spread of that pose over the throw is minimised. Motive's frame counter is its
//!   own clock, so its drift comes from the tosses' offsets over the session (a line).
//!
//! Each toss's own offset is one measurement; the session's clock is their robust mean (with
//! the drift), and a toss whose own offset departs from it by more than `max_residual_s` is
//! rejected: its streams disagree with the rest of the session.

use crate::config::{Clock, ClockFit};
use crate::formats::netft::RdtRecord;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use serde::Serialize;
use tossnet_model::identify::LagFit;

/// A one-dimensional minimum: a grid at `step` over [lo, hi], then golden-section search
/// around the best grid point to `tol`. None if no point is defined, or the best grid point
/// is at an end of the range (the minimum lies outside it).
pub fn minimize_1d(
    f: impl Fn(f64) -> Option<f64>,
    lo: f64,
    hi: f64,
    step: f64,
    tol: f64,
) -> Option<(f64, f64)> {
    let n = ((hi - lo) / step).ceil().max(2.0) as usize;
    let grid: Vec<(f64, f64)> = (0..=n)
        .filter_map(|i| {
            let x = lo + (hi - lo) * i as f64 / n as f64;
            f(x).filter(|v| v.is_finite()).map(|v| (x, v))
        })
        .collect();
    let (ib, _) = grid
        .iter()
        .enumerate()
        .min_by(|a, b| a.1 .1.total_cmp(&b.1 .1))?;
    if ib == 0 || ib + 1 == grid.len() {
        return None;
    }
    let (mut a, mut b) = (grid[ib - 1].0, grid[ib + 1].0);
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let g = |x: f64| f(x).filter(|v| v.is_finite()).unwrap_or(f64::INFINITY);
    let (mut c, mut d) = (b - r * (b - a), a + r * (b - a));
    let (mut fc, mut fd) = (g(c), g(d));
    while (b - a).abs() > tol {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - r * (b - a);
            fc = g(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + r * (b - a);
            fd = g(d);
        }
    }
    let x = 0.5 * (a + b);
    Some((x, g(x)))
}

/// The F/T log's drift from its sequence counter.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct SequenceFit {
    /// The logging clock's rate error against the box's sample clock.
    pub drift: f64,
    /// Records fitted (after the outliers were dropped).
    pub records: usize,
    /// Runs of consecutive sequence numbers (one intercept each).
    pub runs: usize,
    /// RMS of the stamps about the fit [s] (the receive jitter).
    pub residual_rms_s: f64,
    /// Standard deviation of the drift.
    pub drift_std: f64,
}

/// Fit `stamp = (1 + drift)·seq/rate + c_run` over healthy records (see the module docs);
/// None with fewer than 200 records or less than 0.5 s of sequence per run pooled.
pub fn drift_from_sequence(records: &[RdtRecord], rate_hz: f64) -> Option<SequenceFit> {
    // Runs: split where the counter does not advance, or jumps by more than a second.
    let ok: Vec<&RdtRecord> = records.iter().filter(|r| r.status == 0).collect();
    let mut runs: Vec<&[&RdtRecord]> = Vec::new();
    let mut start = 0;
    for i in 1..=ok.len() {
        let split = i == ok.len() || {
            let d = ok[i].rdt_sequence as i128 - ok[i - 1].rdt_sequence as i128;
            d <= 0 || d as f64 > rate_hz
        };
        if split {
            if i - start >= 10 {
                runs.push(&ok[start..i]);
            }
            start = i;
        }
    }
    let fit = |keep: &dyn Fn(&RdtRecord, f64) -> bool, prev: Option<(f64, Vec<f64>)>| {
        let (mut sxy, mut sxx, mut n) = (0.0, 0.0, 0usize);
        let mut means = Vec::with_capacity(runs.len());
        for (j, run) in runs.iter().enumerate() {
            let pick: Vec<(f64, f64)> = run
                .iter()
                .filter(|r| {
                    prev.as_ref()
                        .is_none_or(|(s, c)| keep(r, r.t_s - c[j] - s * r.rdt_sequence as f64))
                })
                .map(|r| (r.rdt_sequence as f64, r.t_s))
                .collect();
            let m = pick.len().max(1) as f64;
            let (xm, ym) = pick
                .iter()
                .fold((0.0, 0.0), |(a, b), (x, y)| (a + x / m, b + y / m));
            for (x, y) in &pick {
                sxy += (x - xm) * (y - ym);
                sxx += (x - xm) * (x - xm);
            }
            n += pick.len();
            means.push((xm, ym));
        }
        (sxy, sxx, n, means)
    };
    let all = |_: &RdtRecord, _: f64| true;
    let (sxy, sxx, n, means) = fit(&all, None);
    // At least 0.5 s of sequence pooled: Σ(x − x̄)² of a run of T seconds is ≈ (T·rate)³/12.
    if n < 200 || sxx < (0.5 * rate_hz).powi(3) / 12.0 {
        return None;
    }
    let slope = sxy / sxx;
    let icept: Vec<f64> = means.iter().map(|(x, y)| y - slope * x).collect();
    let res: Vec<f64> = runs
        .iter()
        .enumerate()
        .flat_map(|(j, run)| {
            let c = icept[j];
            run.iter()
                .map(move |r| r.t_s - c - slope * r.rdt_sequence as f64)
        })
        .collect();
    let mad = median(&res.iter().map(|r| r.abs()).collect::<Vec<_>>()).unwrap_or(0.0);
    let limit = (6.0 * 1.4826 * mad).max(1e-9);
    let keep = move |_: &RdtRecord, r: f64| r.abs() <= limit;
    let (sxy, sxx, n, means) = fit(&keep, Some((slope, icept)));
    let slope = sxy / sxx;
    let mut ss = 0.0;
    for (j, run) in runs.iter().enumerate() {
        let c = means[j].1 - slope * means[j].0;
        for r in run.iter() {
            let e = r.t_s - c - slope * r.rdt_sequence as f64;
            if e.abs() <= limit {
                ss += e * e;
            }
        }
    }
    let rms = (ss / n.max(1) as f64).sqrt();
    Some(SequenceFit {
        drift: slope * rate_hz - 1.0,
        records: n,
        runs: runs.len(),
        residual_rms_s: rms,
        drift_std: rate_hz * rms / sxx.sqrt(),
    })
}

/// Median of `x` (None if empty).
pub fn median(x: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// The lag [s] at which one toss's F/T reading fits its motion best, searched within
/// `latency_s ± search_s`; `rows` are robot times whose windows both streams cover at every
/// lag searched. None if the fit is undefined or the minimum lies at the search's edge.
pub fn ft_lag(fit: &LagFit, rows: &[f64], latency_s: f64, search_s: f64) -> Option<f64> {
    if rows.len() < 50 {
        return None;
    }
    let rows = fit.rows(rows)?;
    let rows = &rows[..];
    // The grid on every fourth row (the objective is smooth), the refinement on all.
    let coarse: Vec<_> = rows.iter().step_by(4).copied().collect();
    let (x, _) = minimize_1d(
        |lag| fit.residual(&coarse, lag),
        latency_s - search_s,
        latency_s + search_s,
        1e-3,
        1e-3,
    )?;
    minimize_1d(
        |lag| fit.residual(rows, lag),
        x - 2e-3,
        x + 2e-3,
        5e-4,
        1e-6,
    )
    .map(|(x, _)| x)
}

/// The TCP pose at `t` from `states` (time, pose) in time order, linearly between samples
/// (slerp); None outside them.
fn tcp_at(states: &[(f64, Isometry3<f64>)], t: f64) -> Option<Isometry3<f64>> {
    let m = states.partition_point(|s| s.0 < t);
    if m == 0 || m >= states.len() {
        return (m < states.len() && states[m].0 == t).then(|| states[m].1);
    }
    let ((ta, pa), (tb, pb)) = (states[m - 1], states[m]);
    let f = (t - ta) / (tb - ta);
    Some(Isometry3::from_parts(
        pa.translation.vector.lerp(&pb.translation.vector, f).into(),
        pa.rotation
            .try_slerp(&pb.rotation, f, 1e-12)
            .unwrap_or(pb.rotation),
    ))
}

/// Weight of the rotation spread against the translation's [m/rad].
const ROTATION_SCALE_M: f64 = 0.05;

/// The spread of the tracked object's pose in the TCP frame when the frames' times are moved
/// back by `shift_s`: Σ |p − p̄|² + (5 cm)²·Σ |r − r̄|² (r the rotation vector against the
/// first frame's).
fn held_spread(
    states: &[(f64, Isometry3<f64>)],
    frames: &[(f64, Isometry3<f64>)],
    shift_s: f64,
) -> Option<f64> {
    let mut p: Vec<Vector3<f64>> = Vec::with_capacity(frames.len());
    let mut r: Vec<Vector3<f64>> = Vec::with_capacity(frames.len());
    let mut first: Option<UnitQuaternion<f64>> = None;
    for (t, pose) in frames {
        let x = tcp_at(states, t - shift_s)?.inverse() * pose;
        let q0 = *first.get_or_insert(x.rotation);
        p.push(x.translation.vector);
        r.push((q0.inverse() * x.rotation).scaled_axis());
    }
    let n = p.len().max(1) as f64;
    let (pm, rm) = (
        p.iter().sum::<Vector3<f64>>() / n,
        r.iter().sum::<Vector3<f64>>() / n,
    );
    Some(
        p.iter().map(|v| (v - pm).norm_squared()).sum::<f64>()
            + ROTATION_SCALE_M.powi(2) * r.iter().map(|v| (v - rm).norm_squared()).sum::<f64>(),
    )
}

/// How much later than the prior says the motion-capture frames were taken [s]: the shift,
/// within ±`search_s`, at which the tracked object (frames: time on the robot clock by the
/// prior, pose in the base frame, object held) rides the TCP (`states`) most rigidly. None
/// with fewer than 20 frames or a minimum at the search's edge.
pub fn mocap_shift(
    states: &[(f64, Isometry3<f64>)],
    frames: &[(f64, Isometry3<f64>)],
    search_s: f64,
) -> Option<f64> {
    if frames.len() < 20 {
        return None;
    }
    let (x, _) = minimize_1d(
        |s| held_spread(states, frames, s),
        -search_s,
        search_s,
        1e-3,
        1e-3,
    )?;
    minimize_1d(
        |s| held_spread(states, frames, s),
        x - 2e-3,
        x + 2e-3,
        5e-4,
        1e-7,
    )
    .map(|(x, _)| x)
}

/// One source's clock as the import used it.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SourceClock {
    /// The prior (`import.toml`).
    pub prior: Clock,
    /// The clock used.
    pub used: Clock,
    /// Where the offset came from: "data" or "config" (not asked, or no toss gave one).
    pub offset_from: String,
    /// Where the drift came from: "rdt sequence", "tosses", or "config".
    pub drift_from: String,
    /// Tosses that gave an offset of their own.
    pub tosses_fitted: usize,
    /// Of them, those further than `max_residual_s` from the session's clock (rejected).
    pub tosses_off: usize,
    /// RMS of the other tosses' offsets about the session's clock [s].
    pub residual_rms_s: Option<f64>,
    /// The sequence fit, when the drift came from it.
    pub sequence: Option<SequenceFit>,
    /// The drift the tosses' offsets gave over the session, and its standard deviation (the
    /// F/T's, where it was combined with the sequence's).
    pub tosses_drift: Option<(f64, f64)>,
}

/// The drift the tosses' own offsets give over the session (a line through the inliers of a
/// fit with the drift free), with its standard deviation; None with fewer than three tosses
/// over 10 s.
pub fn drift_from_tosses(
    prior: Clock,
    fit: &ClockFit,
    measured: &[Option<(f64, f64)>],
) -> Option<(f64, f64)> {
    let free = ClockFit {
        drift: true,
        ..*fit
    };
    let (clock, res, from) = session_clock(prior, &free, None, measured);
    if from != "tosses" {
        return None;
    }
    let pts: Vec<((f64, f64), f64)> = measured
        .iter()
        .zip(&res)
        .filter_map(|(m, r)| m.zip(*r).filter(|(_, r)| r.abs() <= fit.max_residual_s))
        .collect();
    let n = pts.len() as f64;
    let tm = pts.iter().map(|p| p.0 .0).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 .0 - tm).powi(2)).sum();
    let rms = (pts.iter().map(|p| p.1 * p.1).sum::<f64>() / (n - 2.0).max(1.0)).sqrt();
    Some((clock.drift, rms / sxx.sqrt()))
}

/// The session's clock from the tosses' own offset measurements: `(robot time of the open
/// command, the source's time then)` per toss, a drift when it is already known (`Some`), or
/// a line fitted through them (at least three tosses over 10 s and `fit.drift`). Returns the
/// clock and each toss's residual [s] (None where a toss gave no measurement).
pub fn session_clock(
    prior: Clock,
    fit: &ClockFit,
    known_drift: Option<f64>,
    measured: &[Option<(f64, f64)>],
) -> (Clock, Vec<Option<f64>>, &'static str) {
    let pts: Vec<(f64, f64)> = measured.iter().flatten().copied().collect();
    let drift_from_tosses = known_drift.is_none()
        && fit.drift
        && pts.len() >= 3
        && pts.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max)
            - pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min)
            >= 10.0;
    let mut drift = known_drift.unwrap_or(prior.drift);
    let offset_of = |d: f64, p: &(f64, f64)| p.1 - (1.0 + d) * p.0;
    if drift_from_tosses {
        // Least squares, then again without the points beyond the residual limit.
        let line = |pts: &[(f64, f64)]| {
            let n = pts.len() as f64;
            let (xm, ym) = pts
                .iter()
                .fold((0.0, 0.0), |(a, b), p| (a + p.0 / n, b + p.1 / n));
            let sxy: f64 = pts.iter().map(|p| (p.0 - xm) * (p.1 - ym)).sum();
            let sxx: f64 = pts.iter().map(|p| (p.0 - xm) * (p.0 - xm)).sum();
            sxy / sxx - 1.0
        };
        drift = line(&pts);
        let off = median(&pts.iter().map(|p| offset_of(drift, p)).collect::<Vec<_>>())
            .unwrap_or(prior.offset_s);
        let inliers: Vec<(f64, f64)> = pts
            .iter()
            .copied()
            .filter(|p| (offset_of(drift, p) - off).abs() <= fit.max_residual_s)
            .collect();
        if inliers.len() >= 3 {
            drift = line(&inliers);
        }
    }
    let offs: Vec<f64> = pts.iter().map(|p| offset_of(drift, p)).collect();
    let offset = match median(&offs) {
        Some(m) => {
            let inl: Vec<f64> = offs
                .iter()
                .copied()
                .filter(|o| (o - m).abs() <= fit.max_residual_s)
                .collect();
            // (Two tosses further apart than twice the limit leave none near their median.)
            if inl.is_empty() {
                m
            } else {
                inl.iter().sum::<f64>() / inl.len() as f64
            }
        }
        None => prior.offset_s,
    };
    let residuals = measured
        .iter()
        .map(|m| m.map(|p| offset_of(drift, &p) - offset))
        .collect();
    let clock = Clock {
        offset_s: offset,
        drift,
    };
    (
        clock,
        residuals,
        if drift_from_tosses { "tosses" } else { "" },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn golden_section_finds_a_parabola_minimum_and_refuses_one_outside() {
        let f = |x: f64| Some((x - 0.0123).powi(2) + 1.0);
        let (x, v) = minimize_1d(f, -0.05, 0.05, 1e-3, 1e-9).unwrap();
        // A flat minimum: f resolves x only to about √ε.
        assert!((x - 0.0123).abs() < 1e-7 && (v - 1.0).abs() < 1e-12, "{x}");
        assert!(minimize_1d(f, -0.05, 0.01, 1e-3, 1e-9).is_none());
    }

    /// Stamps of a logging clock 30 ppm fast, with ±0.1 ms receive jitter and a late packet,
    /// over three 5 s runs of the counter (a log holding only windows): the drift to 1e-6
    /// (3σ of the fit).
    #[test]
    fn drift_from_the_sequence_counter() {
        let mut rng = tossnet_sim::rng::Rng::derive(3, 1);
        let (drift, rate) = (3e-5, 1000.0);
        let mut recs = Vec::new();
        for run in 0..3u64 {
            for k in 0..5000u64 {
                let seq = 5000 + run * 20_000 + k;
                let mut t = 77.0 + (1.0 + drift) * seq as f64 / rate + rng.range(-1e-4, 1e-4);
                if k == 500 {
                    t += 0.004;
                }
                recs.push(RdtRecord {
                    line: 0,
                    status: 0,
                    rdt_sequence: seq,
                    ft_sequence: seq,
                    counts: [0; 6],
                    t_s: t,
                });
            }
        }
        let f = drift_from_sequence(&recs, rate).unwrap();
        assert_eq!((f.runs, f.records), (3, 14_997));
        assert!((f.drift - drift).abs() < 1e-6, "{}", f.drift);
        assert!(f.residual_rms_s < 7e-5, "{}", f.residual_rms_s);
        assert!(drift_from_sequence(&recs[..150], rate).is_none());
    }

    /// Offsets measured at four tosses of a clock (offset 2.5 s, 20 ppm), one of them 3 ms
    /// off: the line through the others, and that toss's residual.
    #[test]
    fn session_clock_from_toss_offsets() {
        let truth = Clock {
            offset_s: 2.5,
            drift: 2e-5,
        };
        let mut m: Vec<Option<(f64, f64)>> = [10.0, 20.0, 30.0, 40.0, 50.0]
            .iter()
            .map(|&t| Some((t, truth.from_robot(t))))
            .collect();
        m[2] = m[2].map(|(t, s)| (t, s + 0.003));
        m.push(None);
        let fit = ClockFit::default();
        let (c, res, from) = session_clock(Clock::default(), &fit, None, &m);
        assert_eq!(from, "tosses");
        assert!(
            (c.offset_s - 2.5).abs() < 1e-9 && (c.drift - 2e-5).abs() < 1e-12,
            "{c:?}"
        );
        assert!((res[2].unwrap() - 0.003).abs() < 1e-9 && res[5].is_none());
        // With the drift known, only the offset is fitted.
        let (c, _, from) = session_clock(Clock::default(), &fit, Some(2e-5), &m);
        assert_eq!(from, "");
        assert!((c.offset_s - 2.5).abs() < 1e-9);
        // Two tosses 3 ms apart: the clock between them, each 1.5 ms off it.
        let two = [Some((10.0, 12.5)), Some((20.0, 22.503))];
        let (c, res, _) = session_clock(Clock::default(), &fit, Some(0.0), &two);
        assert!((c.offset_s - 2.5015).abs() < 1e-9, "{c:?}");
        assert!((res[0].unwrap() + 0.0015).abs() < 1e-9);
    }
}
