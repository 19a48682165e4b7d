//! Physical consistency of an identified inertia.
//!
//! A rigid body's inertia about its CoM has principal moments J₁, J₂, J₃ > 0 obeying the
//! triangle inequalities J_i ≤ J_j + J_k (each is ∫ of a sum of two squared coordinates, so
//! any one is at most the sum of the other two). A least-squares estimate from a short,
//! weakly rotating toss often violates them; it is projected onto the set by keeping the
//! principal axes and moving the moments: each is raised to at least `floor`, then the
//! largest lowered to the sum of the other two if it exceeds it (the nearest point in the
//! moment space along that coordinate). Whether a projection was needed is reported.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// The projected inertia, its principal moments (ascending) and whether the raw one was
/// unphysical.
pub fn project_inertia(raw: &Matrix3<f64>, floor: f64) -> (Matrix3<f64>, Vector3<f64>, bool) {
    let sym = (raw + raw.transpose()) * 0.5;
    let eig = SymmetricEigen::new(sym);
    let mut j = eig.eigenvalues;
    let mut changed = false;
    for v in j.iter_mut() {
        if v.is_nan() || *v < floor {
            *v = floor;
            changed = true;
        }
    }
    let (imax, _) = j.argmax();
    let others = j.sum() - j[imax];
    if j[imax] > others {
        j[imax] = others;
        changed = true;
    }
    let q = eig.eigenvectors;
    let inertia = q * Matrix3::from_diagonal(&j) * q.transpose();
    let mut sorted = [j.x, j.y, j.z];
    sorted.sort_by(f64::total_cmp);
    (inertia, Vector3::from(sorted), changed)
}

/// Whether principal moments (any order) are physical: positive and triangle-consistent.
pub fn is_physical(moments: &Vector3<f64>) -> bool {
    let s = moments.sum();
    moments.iter().all(|&m| m > 0.0 && m <= s - m + 1e-15 * s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn a_physical_inertia_is_kept() {
        let r = Rotation3::from_euler_angles(0.3, -0.4, 1.0);
        let i = r * Matrix3::from_diagonal(&Vector3::new(1e-3, 2e-3, 2.5e-3)) * r.transpose();
        let (p, j, changed) = project_inertia(&i, 1e-9);
        assert!(!changed);
        assert!((p - i).abs().max() < 1e-15);
        assert!((j - Vector3::new(1e-3, 2e-3, 2.5e-3)).abs().max() < 1e-15);
    }

    #[test]
    fn negative_and_triangle_violating_moments_are_projected() {
        let (_, j, changed) = project_inertia(
            &Matrix3::from_diagonal(&Vector3::new(-1e-3, 1e-3, 5e-3)),
            1e-6,
        );
        assert!(changed);
        assert!(is_physical(&j), "{j}");
        assert!(
            (j - Vector3::new(1e-6, 1e-3, 1e-3 + 1e-6)).norm() < 1e-15,
            "{j}"
        );
    }
}
