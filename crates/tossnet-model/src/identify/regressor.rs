//! The linear Newton–Euler model of a rigid body on the sensor (Atkeson, An & Hollerbach 1986).
//!
//! For a body rigidly attached to the sensor, with everything in the sensor frame s and the
//! torque about the sensor origin, the wrench the sensor applies to the body is linear in its
//! ten inertial parameters φ = [m, m·c_x, m·c_y, m·c_z, I_xx, I_xy, I_xz, I_yy, I_yz, I_zz]
//! (c the CoM and I the inertia about the sensor origin, both in s):
//!
//! ```text
//! f = m·(a − g) + α × (m·c) + ω × (ω × (m·c))
//! τ = I·α + ω × (I·ω) + (m·c) × (a − g)
//! [f; τ] = A(a − g, ω, α) · φ
//! ```
//!
//! where a is the acceleration of the sensor origin, ω and α the angular velocity and
//! acceleration (all in s), and
//!
//! ```text
//!     | a−g   [α]× + [ω]×[ω]×   0                 |
//! A = |  0    −[a−g]×            L(α) + [ω]×·L(ω)  |,    I·x = L(x)·[I_xx I_xy I_xz I_yy I_yz I_zz]
//! ```
//!
//! — the same matrix as Pinocchio's `bodyRegressor` (re-derived here, not copied). The
//! sensor *reads* the reaction, so a tool of parameters φ reads −A·φ (plus bias and noise); the
//! gripper and the held object add, since A is linear in φ.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// Number of inertial parameters of one rigid body.
pub const N_PARAMS: usize = 10;

/// The 6×10 regressor of one instant.
pub type Regressor = SMatrix<f64, 6, N_PARAMS>;

/// Inertial parameters φ (see the module docs), about the sensor origin, sensor axes.
pub type Params = SVector<f64, N_PARAMS>;

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// L(x): the 3×6 matrix with I·x = L(x)·[I_xx I_xy I_xz I_yy I_yz I_zz].
fn inertia_map(x: &Vector3<f64>) -> SMatrix<f64, 3, 6> {
    SMatrix::<f64, 3, 6>::from_row_slice(&[
        x.x, x.y, x.z, 0.0, 0.0, 0.0, //
        0.0, x.x, 0.0, x.y, x.z, 0.0, //
        0.0, 0.0, x.x, 0.0, x.y, x.z,
    ])
}

/// The regressor for the sensor-origin acceleration minus gravity `a_minus_g`, angular
/// velocity `w` and angular acceleration `alpha`, all in the sensor frame.
pub fn regressor(a_minus_g: &Vector3<f64>, w: &Vector3<f64>, alpha: &Vector3<f64>) -> Regressor {
    regressor_from_outer(a_minus_g, alpha, &(w * w.transpose()))
}

/// The regressor with ω entering only through its outer product `w_outer` = ω ωᵀ: every
/// entry of A is linear in a − g, α and the products ω_i ω_j, so a smoothed A is this
/// function of the smoothed inputs (see `kinematics`).
pub fn regressor_from_outer(
    a_minus_g: &Vector3<f64>,
    alpha: &Vector3<f64>,
    w_outer: &Matrix3<f64>,
) -> Regressor {
    let o = |i: usize, j: usize| w_outer[(i - 1, j - 1)];
    let mut a = Regressor::zeros();
    a.fixed_view_mut::<3, 1>(0, 0).copy_from(a_minus_g);
    // [ω]×[ω]× = ω ωᵀ − |ω|² I.
    let ww = w_outer - Matrix3::identity() * w_outer.trace();
    a.fixed_view_mut::<3, 3>(0, 1)
        .copy_from(&(skew(alpha) + ww));
    a.fixed_view_mut::<3, 3>(3, 1)
        .copy_from(&(-skew(a_minus_g)));
    // [ω]×·L(ω), entry by entry in the products ω_i ω_j.
    let wl = SMatrix::<f64, 3, 6>::from_row_slice(&[
        0.0,
        -o(1, 3),
        o(1, 2),
        -o(2, 3),
        o(2, 2) - o(3, 3),
        o(2, 3), //
        o(1, 3),
        o(2, 3),
        o(3, 3) - o(1, 1),
        0.0,
        -o(1, 2),
        -o(1, 3), //
        -o(1, 2),
        o(1, 1) - o(2, 2),
        -o(2, 3),
        o(1, 2),
        o(1, 3),
        0.0,
    ]);
    a.fixed_view_mut::<3, 6>(3, 4)
        .copy_from(&(inertia_map(alpha) + wl));
    a
}

/// φ of a body of mass `mass_kg` with its CoM at `com_m` and inertia `inertia_com` about the
/// CoM, all in the sensor frame (parallel-axis theorem to the sensor origin).
pub fn params(mass_kg: f64, com_m: &Vector3<f64>, inertia_com: &Matrix3<f64>) -> Params {
    let io = inertia_com
        + mass_kg * (Matrix3::identity() * com_m.norm_squared() - com_m * com_m.transpose());
    let mc = com_m * mass_kg;
    Params::from_column_slice(&[
        mass_kg,
        mc.x,
        mc.y,
        mc.z,
        io[(0, 0)],
        io[(0, 1)],
        io[(0, 2)],
        io[(1, 1)],
        io[(1, 2)],
        io[(2, 2)],
    ])
}

/// The inertia about the sensor origin held in φ (symmetric 3×3).
pub fn origin_inertia(phi: &Params) -> Matrix3<f64> {
    Matrix3::new(
        phi[4], phi[5], phi[6], //
        phi[5], phi[7], phi[8], //
        phi[6], phi[8], phi[9],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion};
    use tossnet_sim::math::gravity_world;
    use tossnet_sim::sensor::ft::{true_reading, BodyMotion};

    /// The regressor reproduces the simulator's Newton–Euler reading of a body in general
    /// motion (rotated sensor, offset CoM, full inertia) to 1e-9.
    #[test]
    fn regressor_matches_the_simulators_newton_euler_reading() {
        let sensor = Isometry3::from_parts(
            Translation3::new(0.3, -0.2, 0.6),
            UnitQuaternion::from_euler_angles(0.4, -1.1, 2.3),
        );
        let r = sensor.rotation.to_rotation_matrix();
        // Body: CoM 3 cm off the sensor, a tilted full inertia.
        let (m, com_s) = (0.37, Vector3::new(0.012, -0.021, 0.174));
        let rb = Rotation3::from_euler_angles(0.3, 0.2, -0.7);
        let ic_s = rb * Matrix3::from_diagonal(&Vector3::new(4e-4, 7e-4, 9e-4)) * rb.transpose();
        // Sensor-origin motion in the world.
        let a_s = Vector3::new(3.0, -12.0, 20.0);
        let w = Vector3::new(2.5, -4.0, 6.0);
        let alpha = Vector3::new(-30.0, 15.0, 45.0);
        // The same motion of the body's CoM (rigid with the sensor).
        let rc = r * com_s;
        let body = BodyMotion {
            com: sensor.translation.vector + rc,
            acceleration: a_s + alpha.cross(&rc) + w.cross(&w.cross(&rc)),
            angular_velocity: w,
            angular_acceleration: alpha,
            inertia_world: r.matrix() * ic_s * r.matrix().transpose(),
            mass_kg: m,
        };
        let reading = true_reading(&sensor, &body, None);
        let rt = r.inverse();
        let a = regressor(&(rt * (a_s - gravity_world())), &(rt * w), &(rt * alpha));
        let predicted = -(a * params(m, &com_s, &ic_s));
        assert!(
            (predicted - reading).abs().max() < 1e-9,
            "{predicted} vs {reading}"
        );
    }

    #[test]
    fn params_hold_mass_first_moment_and_parallel_axis_inertia() {
        let phi = params(
            2.0,
            &Vector3::new(0.0, 0.0, 0.1),
            &(Matrix3::identity() * 1e-3),
        );
        assert_eq!(phi[0], 2.0);
        assert!((phi[3] - 0.2).abs() < 1e-15);
        let io = origin_inertia(&phi);
        // I_xx = I_c + m·d² = 1e-3 + 2·0.01; I_zz unchanged (axis through the CoM).
        assert!((io[(0, 0)] - 0.021).abs() < 1e-15);
        assert!((io[(2, 2)] - 1e-3).abs() < 1e-15);
    }
}
