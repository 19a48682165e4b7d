//! How faithful one simulated grasp was: the measures of the in-hand phase's ground truth.
//!
//! - **F/T chatter**: the largest change of the force (and torque) reading between consecutive
//!   samples of the recorded window. A grasp through compliant pads read at 1 kHz changes by
//!   little more than the sensor's noise (σ 0.06 N per axis, so ~0.3 N at most); a rigid
//!   contact solve that makes and breaks contact points jumps by several N
//!   ([`CHATTER_FORCE_JUMP_N`]).
//! - **Release defect**: the object's state at release against the rigid carry of the hand,
//!   Δv = v_c − (v + ω × (c − p)) and Δω = ω_o − ω, with the TCP at p moving with the twist
//!   [v; ω]. Zero for an object held rigidly; slip, rolling and an unconverged contact solve
//!   make it non-zero.

use nalgebra::{Isometry3, Vector3, Vector6};

/// A force jump above this between consecutive F/T samples counts as contact chatter [N].
pub const CHATTER_FORCE_JUMP_N: f64 = 5.0;

/// Largest |Δforce| [N] and |Δtorque| [N·m] between consecutive readings
/// (Fx, Fy, Fz, Tx, Ty, Tz).
pub fn largest_ft_jumps<I>(readings: I) -> (f64, f64)
where
    I: IntoIterator<Item = [f64; 6]>,
{
    let mut prev: Option<[f64; 6]> = None;
    let mut jumps = (0.0f64, 0.0f64);
    for r in readings {
        if let Some(p) = prev {
            let d = |a: usize| Vector3::new(r[a] - p[a], r[a + 1] - p[a + 1], r[a + 2] - p[a + 2]);
            jumps = (jumps.0.max(d(0).norm()), jumps.1.max(d(3).norm()));
        }
        prev = Some(r);
    }
    jumps
}

/// (|Δv| [m/s], |Δω| [rad/s]) of the object's CoM velocity `com_velocity` and angular velocity
/// `angular_velocity` (at the CoM `com`) against the rigid carry by the TCP at `tcp_pose`
/// moving with `tcp_twist` = [v; ω], all in the world frame.
pub fn release_defect(
    tcp_pose: &Isometry3<f64>,
    tcp_twist: &Vector6<f64>,
    com: &Vector3<f64>,
    com_velocity: &Vector3<f64>,
    angular_velocity: &Vector3<f64>,
) -> (f64, f64) {
    let v = tcp_twist.fixed_rows::<3>(0).into_owned();
    let w = tcp_twist.fixed_rows::<3>(3).into_owned();
    let carry = v + w.cross(&(com - tcp_pose.translation.vector));
    ((com_velocity - carry).norm(), (angular_velocity - w).norm())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jumps_are_the_largest_consecutive_differences() {
        let r = [
            [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            [3.0, 4.0, 1.0, 0.0, 0.1, 0.0],
            [3.0, 4.0, 2.0, 0.0, 0.1, 0.0],
        ];
        let (f, t) = largest_ft_jumps(r);
        assert!((f - 5.0).abs() < 1e-12 && (t - 0.1).abs() < 1e-12);
        assert_eq!(largest_ft_jumps([[1.0; 6]]), (0.0, 0.0));
    }

    #[test]
    fn a_rigidly_carried_point_has_no_release_defect() {
        // TCP at p spinning at ω about z while translating at v: a CoM 10 cm along x moves at
        // v + ω × r = v + (0, ω·0.1, 0).
        let p = Isometry3::translation(0.3, -0.2, 0.5);
        let twist = Vector6::new(1.0, 0.0, 0.5, 0.0, 0.0, 2.0);
        let com = Vector3::new(0.4, -0.2, 0.5);
        let v = Vector3::new(1.0, 0.2, 0.5);
        let w = Vector3::new(0.0, 0.0, 2.0);
        let (dv, dw) = release_defect(&p, &twist, &com, &v, &w);
        assert!(dv < 1e-12 && dw < 1e-12);
        let (dv, dw) = release_defect(&p, &twist, &com, &(v + Vector3::x() * 0.01), &w);
        assert!((dv - 0.01).abs() < 1e-12 && dw < 1e-12);
    }
}
