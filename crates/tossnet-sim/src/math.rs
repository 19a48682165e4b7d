//! Small geometry helpers shared by the simulator (f64, nalgebra).

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::{PI, TAU};

/// Standard gravity [m/s²], pointing along −z of the robot base frame.
pub const G_M_S2: f64 = 9.80665;

/// Gravity vector in the robot base (world) frame.
pub fn gravity_world() -> Vector3<f64> {
    Vector3::new(0.0, 0.0, -G_M_S2)
}

/// Skew-symmetric matrix [v]× such that [v]× w = v × w.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Rotation vector (angle·axis, angle in [0, π]) of a rotation.
pub fn rotvec(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    q.scaled_axis()
}

/// The rotation vector of `q` closest to `previous`, among all its 2π-equivalents.
///
/// A rotation by θ about a equals rotations by θ + 2πk about a for every integer k; choosing the
/// one nearest the previous sample makes a sampled trajectory continuous through ±π.
pub fn rotvec_continuous(q: &UnitQuaternion<f64>, previous: &Vector3<f64>) -> Vector3<f64> {
    let r = q.scaled_axis();
    let angle = r.norm();
    if angle < 1e-12 {
        // Identity: equivalents are 2πk·u for any axis u; take the one along `previous`.
        let p = previous.norm();
        if p < PI {
            return Vector3::zeros();
        }
        let k = (p / TAU).round();
        return previous * (k * TAU / p);
    }
    let axis = r / angle;
    // Minimise |axis(θ + 2πk) − previous| over k: project previous onto the axis.
    let along = axis.dot(previous);
    let k = ((along - angle) / TAU).round();
    axis * (angle + k * TAU)
}

/// Isometry from a position and a unit quaternion.
pub fn iso(position: Vector3<f64>, rotation: UnitQuaternion<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(position), rotation)
}

/// Pose as the 7-vector (x, y, z, qw, qx, qy, qz) used in dataset files.
pub fn pose7(p: &Isometry3<f64>) -> [f64; 7] {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    [t.x, t.y, t.z, q.w, q.i, q.j, q.k]
}

/// Quaternion sign chosen to be in the same hemisphere as `previous` (q and −q are one rotation).
pub fn quat_continuous(
    q: &UnitQuaternion<f64>,
    previous: &UnitQuaternion<f64>,
) -> UnitQuaternion<f64> {
    if q.quaternion().dot(previous.quaternion()) < 0.0 {
        UnitQuaternion::new_unchecked(-q.into_inner())
    } else {
        *q
    }
}

/// Geodesic angle [rad] between two rotations.
pub fn rotation_angle_between(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    a.angle_to(b)
}

/// Rotation taking unit vector `from` to `to` by the shortest arc (handles the antiparallel case).
pub fn rotation_between(from: &Vector3<f64>, to: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(from, to).unwrap_or_else(|| {
        let ortho = if from.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let axis = nalgebra::Unit::new_normalize(from.cross(&ortho));
        UnitQuaternion::from_axis_angle(&axis, PI)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn continuous_rotvec_tracks_spin_past_pi() {
        // Spin about a fixed axis through 5π: the continuous vector's angle must grow linearly.
        let axis = nalgebra::Unit::new_normalize(Vector3::new(0.3, -0.5, 0.8));
        let mut prev = Vector3::zeros();
        for i in 1..=500 {
            let theta = 5.0 * PI * i as f64 / 500.0;
            let q = UnitQuaternion::from_axis_angle(&axis, theta);
            let r = rotvec_continuous(&q, &prev);
            assert!((r - axis.into_inner() * theta).norm() < 1e-9, "step {i}");
            assert!((UnitQuaternion::from_scaled_axis(r).angle_to(&q)) < 1e-9);
            prev = r;
        }
    }

    #[test]
    fn skew_is_cross_product() {
        let a = Vector3::new(1.0, -2.0, 0.5);
        let b = Vector3::new(0.3, 0.7, -1.1);
        assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-15);
    }

    #[test]
    fn rotation_between_antiparallel() {
        let q = rotation_between(&Vector3::z(), &(-Vector3::z()));
        assert!((q * Vector3::z() + Vector3::z()).norm() < 1e-12);
    }
}
