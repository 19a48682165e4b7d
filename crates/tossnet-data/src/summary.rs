//! Dataset summary: counts, slip statistics and flight lengths, read back from the files.

use crate::dataset::{DataError, Manifest};
use crate::npz::{read_npz, NpyArray};
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

/// Aggregate statistics of a dataset directory.
#[derive(Clone, Debug, Default)]
pub struct Summary {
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
}

fn get<'a>(
    arrays: &'a BTreeMap<String, NpyArray>,
    file: &Path,
    name: &str,
) -> Result<&'a NpyArray, DataError> {
    arrays
        .get(name)
        .ok_or_else(|| DataError::Invalid(format!("{}: missing array '{name}'", file.display())))
}

fn f64s<'a>(a: &'a NpyArray, file: &Path, name: &str) -> Result<&'a [f64], DataError> {
    a.as_f64().ok_or_else(|| {
        DataError::Invalid(format!(
            "{}: array '{name}' is {}, expected float64",
            file.display(),
            a.dtype_name()
        ))
    })
}

/// Read every shard of `dir` and summarise it.
pub fn summarize(dir: &Path) -> Result<Summary, DataError> {
    let m = Manifest::load(dir)?;
    let names: Vec<String> = m
        .objects
        .as_array()
        .map(|a| {
            a.iter()
                .map(|o| o["name"].as_str().unwrap_or("?").to_string())
                .collect()
        })
        .unwrap_or_default();
    let horizon = m.sim_config.flight.horizon_s;
    let mut s = Summary {
        preset: m.preset.name().to_string(),
        ..Default::default()
    };
    for shard in &m.shards {
        let path = dir.join(&shard.file);
        let a = read_npz(&path)?;
        let ids = get(&a, &path, "object_id")?.as_i32().ok_or_else(|| {
            DataError::Invalid(format!("{}: object_id must be int32", path.display()))
        })?;
        if ids.len() != shard.count {
            return Err(DataError::Invalid(format!(
                "{}: holds {} tosses, manifest says {}",
                path.display(),
                ids.len(),
                shard.count
            )));
        }
        for &id in ids {
            let name = names.get(id as usize).ok_or_else(|| {
                DataError::Invalid(format!(
                    "{}: object_id {id} not in the manifest",
                    path.display()
                ))
            })?;
            *s.per_object.entry(name.clone()).or_default() += 1;
        }
        s.slip_translation_m.extend_from_slice(f64s(
            get(&a, &path, "slip_translation_m")?,
            &path,
            "slip_translation_m",
        )?);
        s.slip_rotation_rad.extend_from_slice(f64s(
            get(&a, &path, "slip_rotation_rad")?,
            &path,
            "slip_rotation_rad",
        )?);
        let landing = f64s(get(&a, &path, "landing_t_s")?, &path, "landing_t_s")?;
        s.landed += landing.iter().filter(|t| **t >= 0.0).count();
        s.flight_s
            .extend(landing.iter().map(|&t| if t >= 0.0 { t } else { horizon }));
        let v = f64s(
            get(&a, &path, "release_com_velocity_world")?,
            &path,
            "release_com_velocity_world",
        )?;
        s.release_speed_m_s.extend(
            v.chunks_exact(3)
                .map(|c| (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt()),
        );
        if let Some(att) = get(&a, &path, "attempts")?.as_i32() {
            s.attempts.extend(att.iter().map(|&x| x as f64));
        }
        s.tosses += ids.len();
    }
    Ok(s)
}

/// Mean, median, minimum and maximum of a sample.
pub fn stats(v: &[f64]) -> (f64, f64, f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN, f64::NAN);
    }
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let mean = s.iter().sum::<f64>() / s.len() as f64;
    (mean, s[s.len() / 2], s[0], s[s.len() - 1])
}

impl Summary {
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
        for (name, c) in &self.per_object {
            let _ = writeln!(o, "  {name:<32} {c:>6}");
        }
        let row = |o: &mut String, label: &str, v: &[f64], scale: f64, unit: &str| {
            let (mean, med, min, max) = stats(v);
            let _ = writeln!(
                o,
                "  {label:<26} mean {:>8.3}  median {:>8.3}  min {:>8.3}  max {:>8.3}  {unit}",
                mean * scale,
                med * scale,
                min * scale,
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
