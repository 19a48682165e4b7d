//! Trajectory errors of Sec. IV-A: rooted ADE and FDE, for position [m] and orientation [rad].
//!
//! Per toss, over its valid waypoints (those before landing):
//! ADE = sqrt(mean_j ‖y_j − ŷ_j‖²) (the paper's "rooted" mean square error) and
//! FDE = ‖y_last − ŷ_last‖ at the last valid waypoint. Orientation is scored both as the paper
//! does (L2 norm of the rotation-vector difference) and as the geodesic angle between the
//! predicted and true rotations. Tables report mean (std) over tosses.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Per-toss errors.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TossErrors {
    /// Position ADE [m].
    pub ade_pos_m: f64,
    /// Position FDE [m].
    pub fde_pos_m: f64,
    /// Orientation ADE, L2 of rotation-vector difference [rad].
    pub ade_rotvec_rad: f64,
    /// Orientation FDE, L2 of rotation-vector difference [rad].
    pub fde_rotvec_rad: f64,
    /// Orientation ADE, geodesic angle [rad].
    pub ade_geodesic_rad: f64,
    /// Orientation FDE, geodesic angle [rad].
    pub fde_geodesic_rad: f64,
}

/// Errors of one toss. `truth`/`pred` are per waypoint (position, rotation vector); `valid`
/// marks waypoints before landing (at least the first must be valid).
pub fn toss_errors(
    truth: &[(Vector3<f64>, Vector3<f64>)],
    pred: &[(Vector3<f64>, Vector3<f64>)],
    valid: &[bool],
) -> TossErrors {
    assert_eq!(truth.len(), pred.len());
    assert_eq!(truth.len(), valid.len());
    let idx: Vec<usize> = (0..truth.len()).filter(|&j| valid[j]).collect();
    let n = idx.len().max(1) as f64;
    let geo = |a: &Vector3<f64>, b: &Vector3<f64>| {
        UnitQuaternion::from_scaled_axis(*a).angle_to(&UnitQuaternion::from_scaled_axis(*b))
    };
    let (mut sp, mut so, mut sg) = (0.0, 0.0, 0.0);
    for &j in &idx {
        sp += (truth[j].0 - pred[j].0).norm_squared();
        so += (truth[j].1 - pred[j].1).norm_squared();
        sg += geo(&truth[j].1, &pred[j].1).powi(2);
    }
    let last = *idx.last().unwrap_or(&0);
    TossErrors {
        ade_pos_m: (sp / n).sqrt(),
        fde_pos_m: (truth[last].0 - pred[last].0).norm(),
        ade_rotvec_rad: (so / n).sqrt(),
        fde_rotvec_rad: (truth[last].1 - pred[last].1).norm(),
        ade_geodesic_rad: (sg / n).sqrt(),
        fde_geodesic_rad: geo(&truth[last].1, &pred[last].1),
    }
}

/// Mean and (population) standard deviation.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64;
    (m, var.sqrt())
}

/// Mean (std) of every error over a set of tosses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorSummary {
    /// Tosses.
    pub n: usize,
    /// Means.
    pub mean: TossErrors,
    /// Standard deviations.
    pub std: TossErrors,
}

/// Summarise per-toss errors.
pub fn summarize(errors: &[TossErrors]) -> ErrorSummary {
    let f = |g: fn(&TossErrors) -> f64| mean_std(&errors.iter().map(g).collect::<Vec<_>>());
    let fields: [fn(&TossErrors) -> f64; 6] = [
        |e| e.ade_pos_m,
        |e| e.fde_pos_m,
        |e| e.ade_rotvec_rad,
        |e| e.fde_rotvec_rad,
        |e| e.ade_geodesic_rad,
        |e| e.fde_geodesic_rad,
    ];
    let ms: Vec<(f64, f64)> = fields.iter().map(|g| f(*g)).collect();
    let pack = |k: usize| TossErrors {
        ade_pos_m: if k == 0 { ms[0].0 } else { ms[0].1 },
        fde_pos_m: if k == 0 { ms[1].0 } else { ms[1].1 },
        ade_rotvec_rad: if k == 0 { ms[2].0 } else { ms[2].1 },
        fde_rotvec_rad: if k == 0 { ms[3].0 } else { ms[3].1 },
        ade_geodesic_rad: if k == 0 { ms[4].0 } else { ms[4].1 },
        fde_geodesic_rad: if k == 0 { ms[5].0 } else { ms[5].1 },
    };
    ErrorSummary {
        n: errors.len(),
        mean: pack(0),
        std: pack(1),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_case() {
        // Constant 3-4-5 offset on all waypoints: ADE = FDE = 5 mm; a growing offset
        // j·1 mm over j = 1..4 has ADE = sqrt((1+4+9+16)/4) mm and FDE = 4 mm.
        let truth: Vec<_> = (0..4)
            .map(|j| (Vector3::new(j as f64, 0.0, 0.0), Vector3::zeros()))
            .collect();
        let shifted: Vec<_> = truth
            .iter()
            .map(|(p, o)| (p + Vector3::new(0.003, 0.004, 0.0), *o))
            .collect();
        let e = toss_errors(&truth, &shifted, &[true; 4]);
        assert!((e.ade_pos_m - 0.005).abs() < 1e-15 && (e.fde_pos_m - 0.005).abs() < 1e-15);
        let growing: Vec<_> = truth
            .iter()
            .enumerate()
            .map(|(j, (p, _))| (*p, Vector3::new(0.0, 0.0, 1e-3 * (j + 1) as f64)))
            .collect();
        let e = toss_errors(&truth, &growing, &[true; 4]);
        assert!((e.ade_rotvec_rad - (30e-6_f64 / 4.0).sqrt()).abs() < 1e-15);
        assert!((e.fde_rotvec_rad - 4e-3).abs() < 1e-15);
        // Geodesic = rotvec distance for rotations about one axis from identity.
        assert!((e.ade_geodesic_rad - e.ade_rotvec_rad).abs() < 1e-12);
        // Invalid (landed) waypoints are ignored: FDE taken at the last valid one.
        let e = toss_errors(&truth, &growing, &[true, true, false, false]);
        assert!((e.fde_rotvec_rad - 2e-3).abs() < 1e-15);
    }

    #[test]
    fn geodesic_sees_through_2pi_equivalents() {
        // Rotation vectors differing by 2π along one axis are the same rotation.
        let a = Vector3::new(0.0, 0.0, 3.0);
        let b = Vector3::new(0.0, 0.0, 3.0 - std::f64::consts::TAU);
        let e = toss_errors(&[(Vector3::zeros(), a)], &[(Vector3::zeros(), b)], &[true]);
        assert!(
            e.fde_geodesic_rad < 1e-9 && (e.fde_rotvec_rad - std::f64::consts::TAU).abs() < 1e-12
        );
    }

    #[test]
    fn summary_mean_std() {
        let e = |x: f64| TossErrors {
            ade_pos_m: x,
            ..Default::default()
        };
        let s = summarize(&[e(1.0), e(3.0)]);
        assert_eq!((s.mean.ade_pos_m, s.std.ade_pos_m, s.n), (2.0, 1.0, 2));
    }
}
