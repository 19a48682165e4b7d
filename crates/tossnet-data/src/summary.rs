//! Dataset summary: counts, slip statistics and flight lengths, read back from the files.

use crate::dataset::{DataError, Manifest};
use crate::npz::{read_npz, NpyArray};
use crate::schema::{array, ArraySpec};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3, Vector6};
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

/// Aggregate statistics of a dataset directory.
#[derive(Clone, Debug, Default)]
pub struct DatasetSummary {
    /// Preset name.
    pub preset: String,
    /// Tosses read.
    pub tosses: usize,
    /// Tosses per object name.
    pub per_object: BTreeMap<String, usize>,
    /// Slip translation [m] of every toss.
    pub slip_translation_m: Vec<f64>,
    /// Slip rotation [rad] of every toss.
    pub slip_rotation_rad: Vec<f64>,
    /// Recorded flight length [s] (to landing or the horizon).
    pub flight_s: Vec<f64>,
    /// Release CoM speed [m/s].
    pub release_speed_m_s: Vec<f64>,
    /// Toss actions sampled per accepted toss.
    pub attempts: Vec<f64>,
    /// Tosses that landed within the horizon.
    pub landed: usize,
    /// Per toss: its object's name.
    pub toss_object: Vec<String>,
    /// Per toss: largest F/T force jump [N] and torque jump [N·m] between consecutive samples
    /// of the recorded window (all before release).
    pub ft_jumps: Vec<(f64, f64)>,
    /// Release CoM velocity minus the rigid carry (TCP twist carried to the CoM) [m/s].
    pub release_dv_m_s: Vec<f64>,
    /// Release angular velocity minus the TCP's [rad/s].
    pub release_dw_rad_s: Vec<f64>,
    /// Per toss, when the object left the opening hand (schema 2): time after the command
    /// [s], |Δv| [m/s] and |Δω| [rad/s] of its state then against the rigid carry by the hand
    /// following through, and whether a pad touched it again. Empty for schema-1 datasets.
    pub separation: Vec<(f64, f64, f64, bool)>,
}

use tossnet_sim::grasp::quality::{largest_ft_jumps, release_defect, CHATTER_FORCE_JUMP_N};
use tossnet_sim::toss::follow_through;

/// Seven floats (x, y, z, qw, qx, qy, qz) as a pose.
fn pose7(p: &[f64]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::new_normalize(Quaternion::new(p[3], p[4], p[5], p[6])),
    )
}

/// Array `spec` of a shard, present and of the contract's dtype.
fn get<'a>(
    arrays: &'a BTreeMap<String, NpyArray>,
    file: &Path,
    spec: &ArraySpec,
) -> Result<&'a NpyArray, DataError> {
    let name = spec.name;
    let a = arrays
        .get(name)
        .ok_or_else(|| DataError::Invalid(format!("{}: missing array '{name}'", file.display())))?;
    if a.dtype_name() != spec.dtype.name() {
        return Err(DataError::Invalid(format!(
            "{}: array '{name}' is {}, expected {}",
            file.display(),
            a.dtype_name(),
            spec.dtype.name()
        )));
    }
    Ok(a)
}

/// A float64 array of the contract.
fn f64s<'a>(
    arrays: &'a BTreeMap<String, NpyArray>,
    file: &Path,
    spec: &ArraySpec,
) -> Result<&'a [f64], DataError> {
    Ok(get(arrays, file, spec)?.as_f64().unwrap_or_default())
}

/// Read every shard of `dir` and summarise it.
pub fn summarize(dir: &Path) -> Result<DatasetSummary, DataError> {
    let m = Manifest::load(dir)?;
    let names = m.object_names();
    let horizon = m.sim_config.flight.horizon_s;
    let mut s = DatasetSummary {
        preset: m.preset.name().to_string(),
        ..Default::default()
    };
    for shard in &m.shards {
        let path = dir.join(&shard.file);
        let a = read_npz(&path)?;
        let ids = get(&a, &path, &array::object_id)?
            .as_i32()
            .unwrap_or_default();
        if ids.len() != shard.count {
            return Err(DataError::Invalid(format!(
                "{}: holds {} tosses, manifest says {}",
                path.display(),
                ids.len(),
                shard.count
            )));
        }
        let wrench = get(&a, &path, &array::ft_wrench)?
            .as_f32()
            .unwrap_or_default();
        let per_toss = wrench.len() / ids.len().max(1);
        for (k, &id) in ids.iter().enumerate() {
            let name = names.get(id as usize).ok_or_else(|| {
                DataError::Invalid(format!(
                    "{}: object_id {id} not in the manifest",
                    path.display()
                ))
            })?;
            *s.per_object.entry(name.clone()).or_default() += 1;
            let window = wrench[k * per_toss..(k + 1) * per_toss].chunks_exact(6);
            let (df, dt) = largest_ft_jumps(window.map(|w| std::array::from_fn(|i| w[i] as f64)));
            s.ft_jumps.push((df, dt));
            s.toss_object.push(name.clone());
        }
        let col = |spec: &ArraySpec| f64s(&a, &path, spec);
        let (pose, twist, com) = (
            col(&array::release_tcp_pose)?,
            col(&array::release_tcp_twist)?,
            col(&array::release_com_world)?,
        );
        let (vel, omega) = (
            col(&array::release_com_velocity_world)?,
            col(&array::release_angular_velocity_world)?,
        );
        // Schema 2 and later have them.
        let has = |spec: &ArraySpec| a.contains_key(spec.name);
        let separation = match has(&array::separation_t_s) && has(&array::recontact) {
            true => Some((
                col(&array::separation_t_s)?,
                col(&array::separation_com_world)?,
                col(&array::separation_com_velocity_world)?,
                col(&array::separation_angular_velocity_world)?,
                get(&a, &path, &array::recontact)?
                    .as_bool()
                    .unwrap_or_default(),
            )),
            false => None,
        };
        for k in 0..ids.len() {
            let v3 = |a: &[f64]| Vector3::new(a[3 * k], a[3 * k + 1], a[3 * k + 2]);
            let tcp = pose7(&pose[7 * k..7 * k + 7]);
            let tcp_twist = Vector6::from_column_slice(&twist[6 * k..6 * k + 6]);
            if let Some((t, c, v, w, r)) = &separation {
                let hand = follow_through(&tcp, &tcp_twist, t[k]);
                let (dv, dw) = release_defect(&hand, &tcp_twist, &v3(c), &v3(v), &v3(w));
                s.separation.push((t[k], dv, dw, r[k]));
            }
            let (dv, dw) = release_defect(&tcp, &tcp_twist, &v3(com), &v3(vel), &v3(omega));
            s.release_dv_m_s.push(dv);
            s.release_dw_rad_s.push(dw);
        }
        s.slip_translation_m
            .extend_from_slice(f64s(&a, &path, &array::slip_translation_m)?);
        s.slip_rotation_rad
            .extend_from_slice(f64s(&a, &path, &array::slip_rotation_rad)?);
        // A recording has no touchdown time or attempt count (manifest `absent`).
        if has(&array::landing_t_s) {
            let landing = f64s(&a, &path, &array::landing_t_s)?;
            s.landed += landing.iter().filter(|t| **t >= 0.0).count();
            s.flight_s
                .extend(landing.iter().map(|&t| if t >= 0.0 { t } else { horizon }));
        }
        let v = f64s(&a, &path, &array::release_com_velocity_world)?;
        s.release_speed_m_s.extend(
            v.chunks_exact(3)
                .map(|c| (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt()),
        );
        if has(&array::attempts) {
            if let Some(att) = get(&a, &path, &array::attempts)?.as_i32() {
                s.attempts.extend(att.iter().map(|&x| x as f64));
            }
        }
        s.tosses += ids.len();
    }
    Ok(s)
}

/// Mean, median, 90th percentile and maximum of a sample (NaN when empty).
pub fn stats(v: &[f64]) -> (f64, f64, f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN, f64::NAN);
    }
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let mean = s.iter().sum::<f64>() / s.len() as f64;
    let p90 = s[((s.len() - 1) as f64 * 0.9).round() as usize];
    (mean, s[s.len() / 2], p90, s[s.len() - 1])
}

impl DatasetSummary {
    /// Human-readable report.
    pub fn report(&self) -> String {
        let mut o = String::new();
        let _ = writeln!(
            o,
            "dataset {}: {} tosses, {} objects",
            self.preset,
            self.tosses,
            self.per_object.len()
        );
        let _ = writeln!(
            o,
            "  {:<32} {:>6} {:>9} {:>13} {:>11} {:>10}",
            "object", "tosses", "chatter %", "|Δv| mm/s", "|Δω| rad/s", "slip mm"
        );
        for (name, c) in &self.per_object {
            let of = |v: &[f64]| -> Vec<f64> {
                v.iter()
                    .zip(&self.toss_object)
                    .filter(|(_, n)| *n == name)
                    .map(|(x, _)| *x)
                    .collect()
            };
            let jumps: Vec<f64> = self.ft_jumps.iter().map(|j| j.0).collect();
            let chatter = of(&jumps)
                .iter()
                .filter(|j| **j > CHATTER_FORCE_JUMP_N)
                .count();
            let _ = writeln!(
                o,
                "  {name:<32} {c:>6} {:>9.1} {:>13.3} {:>11.4} {:>10.3}",
                100.0 * chatter as f64 / (*c).max(1) as f64,
                1e3 * stats(&of(&self.release_dv_m_s)).1,
                stats(&of(&self.release_dw_rad_s)).1,
                1e3 * stats(&of(&self.slip_translation_m)).1,
            );
        }
        let _ = writeln!(o, "  (medians; chatter: a force jump > {CHATTER_FORCE_JUMP_N} N between consecutive F/T samples)");
        let row = |o: &mut String, label: &str, v: &[f64], scale: f64, unit: &str| {
            let (mean, med, p90, max) = stats(v);
            let _ = writeln!(
                o,
                "  {label:<26} mean {:>8.3}  median {:>8.3}  p90 {:>8.3}  max {:>8.3}  {unit}",
                mean * scale,
                med * scale,
                p90 * scale,
                max * scale
            );
        };
        let _ = writeln!(o, "in-hand slip (motion start → release):");
        row(&mut o, "translation", &self.slip_translation_m, 1e3, "mm");
        row(
            &mut o,
            "rotation",
            &self.slip_rotation_rad,
            180.0 / std::f64::consts::PI,
            "deg",
        );
        let slipped = self
            .slip_translation_m
            .iter()
            .filter(|s| **s > 1e-3)
            .count();
        let _ = writeln!(
            o,
            "  tosses slipping > 1 mm: {slipped} ({:.1} %)",
            100.0 * slipped as f64 / self.tosses.max(1) as f64
        );
        let chatter = self
            .ft_jumps
            .iter()
            .filter(|j| j.0 > CHATTER_FORCE_JUMP_N)
            .count();
        let _ = writeln!(
            o,
            "F/T chatter (force jump > {CHATTER_FORCE_JUMP_N} N between consecutive samples): {} ({:.1} %)",
            chatter,
            100.0 * chatter as f64 / self.tosses.max(1) as f64
        );
        let jumps_n: Vec<f64> = self.ft_jumps.iter().map(|j| j.0).collect();
        let jumps_nm: Vec<f64> = self.ft_jumps.iter().map(|j| j.1).collect();
        row(&mut o, "largest force jump", &jumps_n, 1.0, "N");
        row(&mut o, "largest torque jump", &jumps_nm, 1.0, "N·m");
        let _ = writeln!(o, "release state minus the rigid carry of the TCP twist:");
        row(&mut o, "|Δv| of the CoM", &self.release_dv_m_s, 1e3, "mm/s");
        row(&mut o, "|Δω|", &self.release_dw_rad_s, 1.0, "rad/s");
        if !self.separation.is_empty() {
            let _ = writeln!(
                o,
                "opening release: leaving the hand after the command, and its state then against the hand's rigid carry:"
            );
            let _ = writeln!(
                o,
                "  {:<32} {:>9} {:>13} {:>11} {:>10}",
                "object", "t ms", "|Δv| mm/s", "|Δω| rad/s", "recontact"
            );
            let mut names: Vec<&String> = self.per_object.keys().collect();
            names.push(&self.preset); // the last row: every toss
            for name in names {
                let all = name == &self.preset;
                let rows: Vec<&(f64, f64, f64, bool)> = self
                    .separation
                    .iter()
                    .zip(&self.toss_object)
                    .filter(|(_, n)| all || *n == name)
                    .map(|(r, _)| r)
                    .collect();
                let med = |f: fn(&(f64, f64, f64, bool)) -> f64| {
                    stats(&rows.iter().map(|r| f(r)).collect::<Vec<_>>()).1
                };
                let _ = writeln!(
                    o,
                    "  {:<32} {:>9.1} {:>13.2} {:>11.4} {:>10}",
                    if all { "all" } else { name.as_str() },
                    1e3 * med(|r| r.0),
                    1e3 * med(|r| r.1),
                    med(|r| r.2),
                    rows.iter().filter(|r| r.3).count()
                );
            }
            let _ = writeln!(o, "  (medians)");
        }
        let _ = writeln!(o, "flight:");
        row(&mut o, "recorded length", &self.flight_s, 1.0, "s");
        row(
            &mut o,
            "release CoM speed",
            &self.release_speed_m_s,
            1.0,
            "m/s",
        );
        let _ = writeln!(o, "  landed within the horizon: {}", self.landed);
        row(
            &mut o,
            "toss actions sampled/toss",
            &self.attempts,
            1.0,
            "  ",
        );
        o
    }
}
