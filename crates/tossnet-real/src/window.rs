//! The last window of proprioception before an open command, from a robot log or stream and
//! an F/T log or stream: the same selection, repairs and checks for `tossnet import` and
//! `tossnet live`, so that a live prediction sees what an imported toss holds.

use crate::formats::netft::{Calibration, RdtRecord};
use crate::formats::rtde::RobotState;
use nalgebra::UnitQuaternion;
use tossnet_sim::config::SensorConfig;
use tossnet_sim::math::quat_continuous;

/// Stamps within this of the open command count as before it.
pub const AT_RELEASE_S: f64 = 1e-9;

/// Samples a stream of `rate_hz` holds over `window_s` (the simulator's count).
pub fn samples(window_s: f64, rate_hz: f64) -> usize {
    (window_s * rate_hz).round() as usize + 1
}

/// The robot's window, times relative to the open command.
#[derive(Clone, Debug, Default)]
pub struct RobotWindow {
    /// Stamps [s] (≤ 0).
    pub t_s: Vec<f32>,
    /// Poses (x, y, z, qw, qx, qy, qz), the first quaternion with w ≥ 0, then sign-continuous.
    pub pose: Vec<[f32; 7]>,
    /// Twists (v, ω).
    pub twist: Vec<[f32; 6]>,
}

/// The last `window_s·robot_rate_hz + 1` of `states` (in time order) at or before `t0`; a gap
/// above 2.5 periods is an error (the reason, for a quality report).
pub fn robot_window(
    states: &[RobotState],
    t0: f64,
    sc: &SensorConfig,
) -> Result<RobotWindow, String> {
    let m1 = samples(sc.window_s, sc.robot_rate_hz);
    let end = states.partition_point(|st| st.t_s - t0 <= AT_RELEASE_S);
    if end < m1 {
        return Err(format!(
            "robot: {end} states before the open command, the window needs {m1}"
        ));
    }
    let win = &states[end - m1..end];
    let period = 1.0 / sc.robot_rate_hz;
    if let Some(w) = win.windows(2).find(|w| w[1].t_s - w[0].t_s > 2.5 * period) {
        return Err(format!(
            "robot: a {:.1} ms gap at t = {:.4} s in the window (rate {} Hz)",
            1e3 * (w[1].t_s - w[0].t_s),
            w[0].t_s,
            sc.robot_rate_hz
        ));
    }
    let mut out = RobotWindow::default();
    let mut prev = UnitQuaternion::identity();
    for (i, st) in win.iter().enumerate() {
        let mut r = st.orientation;
        if i > 0 {
            r = quat_continuous(&r, &prev);
        } else if r.w < 0.0 {
            r = UnitQuaternion::new_unchecked(-r.into_inner());
        }
        prev = r;
        let p = st.position_m;
        let q = r.quaternion();
        out.t_s.push((st.t_s - t0) as f32);
        out.pose
            .push([p.x, p.y, p.z, q.w, q.i, q.j, q.k].map(|x| x as f32));
        out.twist.push(st.twist.map(|x| x as f32));
    }
    Ok(out)
}

/// The F/T window, times relative to the open command.
#[derive(Clone, Debug, Default)]
pub struct FtWindow {
    /// Stamps [s] on the robot's clock (≤ 0).
    pub t_s: Vec<f32>,
    /// Readings (N, N·m), sensor frame.
    pub wrench: Vec<[f32; 6]>,
    /// Positions in the window of samples filled across dropped records.
    pub filled_at: Vec<usize>,
}

/// The F/T window from `records` in sequence order, each with its stamp relative to the open
/// command (`rel`): a non-zero status or a reading beyond the sensor's range is an error (a
/// flagged value is never used), dropped records (gaps in the RDT sequence) are filled by
/// linear interpolation up to `max_run` in a row, then the last `window_s·ft_rate_hz + 1`
/// samples at or before the command, with the sensor's zero offset `bias` (N, N·m; from
/// `tossnet calibrate-tool`) subtracted — the range is the raw reading's. `what(r)` names a
/// record in messages ("line 12").
pub fn ft_window(
    records: &[RdtRecord],
    rel: impl Fn(&RdtRecord) -> f64,
    what: impl Fn(&RdtRecord) -> String,
    cal: &Calibration,
    sc: &SensorConfig,
    max_run: usize,
    bias: &[f64; 6],
) -> Result<FtWindow, String> {
    let m3 = samples(sc.window_s, sc.ft_rate_hz);
    let end = records.partition_point(|r| rel(r) <= AT_RELEASE_S);
    let earliest = -sc.window_s - 10.0 / sc.ft_rate_hz;
    let start = records[..end].partition_point(|r| rel(r) < earliest);
    let (t, w, filled) = ft_span(&records[start..end], &rel, &what, cal, sc, max_run, bias)?;
    if t.len() < m3 {
        return Err(format!(
            "F/T: {} samples in the window before the open command, {m3} needed",
            t.len()
        ));
    }
    let keep = t.len() - m3..t.len();
    Ok(FtWindow::from_span(t, w, filled, keep))
}

/// Samples of the F/T stream kept after the open command: `ft_after_s·ft_rate_hz` less
/// [`AFTER_MARGIN_SAMPLES`].
pub fn after_samples(sc: &SensorConfig) -> usize {
    ((sc.ft_after_s * sc.ft_rate_hz).round() as usize).saturating_sub(AFTER_MARGIN_SAMPLES)
}

/// Samples fewer than the description's `ft_after_s` holds that the import keeps after the
/// command, so that a recording of exactly that length (the simulator's) still gives them
/// when the estimated clock or the stamps' jitter moves its first sample before the command.
pub const AFTER_MARGIN_SAMPLES: usize = 2;

/// The F/T stream after the open command (its first [`after_samples`] samples), with the
/// same checks and repairs as [`ft_window`]; `records` and `rel` as there.
pub fn ft_after(
    records: &[RdtRecord],
    rel: impl Fn(&RdtRecord) -> f64,
    what: impl Fn(&RdtRecord) -> String,
    cal: &Calibration,
    sc: &SensorConfig,
    max_run: usize,
    bias: &[f64; 6],
) -> Result<FtWindow, String> {
    let m4 = after_samples(sc);
    if m4 == 0 {
        return Ok(FtWindow::default());
    }
    let start = records.partition_point(|r| rel(r) <= AT_RELEASE_S);
    let latest = sc.ft_after_s + 10.0 / sc.ft_rate_hz;
    let end = start + records[start..].partition_point(|r| rel(r) <= latest);
    let (t, w, filled) = ft_span(&records[start..end], &rel, &what, cal, sc, max_run, bias)?;
    if t.len() < m4 {
        return Err(format!(
            "F/T: {} samples after the open command, {m4} needed (sensor.ft_after_s = {} s)",
            t.len(),
            sc.ft_after_s
        ));
    }
    Ok(FtWindow::from_span(t, w, filled, 0..m4))
}

impl FtWindow {
    fn from_span(
        t: Vec<f64>,
        w: Vec<[f64; 6]>,
        filled: Vec<usize>,
        keep: std::ops::Range<usize>,
    ) -> Self {
        Self {
            t_s: t[keep.clone()].iter().map(|&x| x as f32).collect(),
            wrench: w[keep.clone()]
                .iter()
                .map(|x| x.map(|v| v as f32))
                .collect(),
            filled_at: filled
                .into_iter()
                .filter(|i| keep.contains(i))
                .map(|i| i - keep.start)
                .collect(),
        }
    }
}

/// The records `picked` (in sequence order) as SI samples less the zero offset, checked
/// (status, range) and with dropped records filled; the positions filled.
#[allow(clippy::type_complexity)]
fn ft_span(
    picked: &[RdtRecord],
    rel: &impl Fn(&RdtRecord) -> f64,
    what: &impl Fn(&RdtRecord) -> String,
    cal: &Calibration,
    sc: &SensorConfig,
    max_run: usize,
    bias: &[f64; 6],
) -> Result<(Vec<f64>, Vec<[f64; 6]>, Vec<usize>), String> {
    let range = ft_range(sc);
    const AXES: [&str; 6] = ["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"];
    let mut t: Vec<f64> = Vec::with_capacity(picked.len() + 8);
    let mut w: Vec<[f64; 6]> = Vec::with_capacity(picked.len() + 8);
    let mut filled: Vec<usize> = Vec::new();
    for (k, r) in picked.iter().enumerate() {
        if r.status != 0 {
            return Err(format!(
                "F/T: status 0x{:08X} (a sensor error) at {}",
                r.status,
                what(r)
            ));
        }
        let x = cal.to_si(&r.counts);
        if let Some(a) = (0..6).find(|&a| x[a].abs() > range[a]) {
            return Err(format!(
                "F/T: {} = {} beyond the sensor's ±{} range at {} (flagged, not used)",
                AXES[a],
                x[a],
                range[a],
                what(r)
            ));
        }
        let xb: [f64; 6] = std::array::from_fn(|a| x[a] - bias[a]);
        if k > 0 {
            let missing = (r.rdt_sequence - picked[k - 1].rdt_sequence - 1) as usize;
            if missing > max_run {
                return Err(format!(
                    "F/T: {missing} records dropped before {} (at most {max_run} are filled)",
                    what(r)
                ));
            }
            let (ta, tb) = (t[t.len() - 1], rel(r));
            let wa = w[w.len() - 1];
            for m in 1..=missing {
                let f = m as f64 / (missing + 1) as f64;
                filled.push(t.len());
                t.push(ta + f * (tb - ta));
                w.push(std::array::from_fn(|a| wa[a] + f * (xb[a] - wa[a])));
            }
        }
        t.push(rel(r));
        w.push(xb);
    }
    Ok((t, w, filled))
}

/// The sensor's range per axis (Fx Fy Fz [N], Tx Ty Tz [N·m]): a reading beyond it is flagged.
pub fn ft_range(sc: &tossnet_sim::config::SensorConfig) -> [f64; 6] {
    [
        sc.ft_range_fxy_n,
        sc.ft_range_fxy_n,
        sc.ft_range_fz_n,
        sc.ft_range_torque_nm,
        sc.ft_range_torque_nm,
        sc.ft_range_torque_nm,
    ]
}
