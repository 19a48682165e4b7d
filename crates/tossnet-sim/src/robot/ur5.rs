//! UR5 kinematics: forward kinematics, geometric Jacobian, analytic inverse
//! kinematics and joint-limit checks, all in the robot base frame, SI units.
//!
//! Convention: standard (distal) Denavit–Hartenberg,
//! `T_i = Rot_z(θ_i) · Trans_z(d_i) · Trans_x(a_i) · Rot_x(α_i)` with `θ_i = q_i`
//! (no joint offsets), so `q = 0` is the arm stretched out horizontally along −x.

use nalgebra::{Isometry3, Matrix6, Point3, Translation3, UnitQuaternion, Vector3, Vector6};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Smallest Jacobian singular value accepted by [`Ur5::joint_velocity`]; below it the joint rates blow up.
pub const SINGULAR_SIGMA_MIN: f64 = 1e-4;

/// Pose residual (m and rad) that [`Ur5::ik_near`] guarantees.
const IK_NEAR_TOL: f64 = 1e-10;

/// Slack for `acos`/`sqrt` arguments pushed just out of range by rounding at reach boundaries.
const BOUNDARY_SLACK: f64 = 1e-12;

/// One standard-DH row; θ is the joint variable.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DhRow {
    /// Link length a_i along x_i, metres.
    pub a_m: f64,
    /// Link offset d_i along z_{i-1}, metres.
    pub d_m: f64,
    /// Link twist α_i about x_i, radians.
    pub alpha_rad: f64,
}

/// UR5 arm model: DH table, tool centre point and joint limits.
#[derive(Clone, Debug)]
pub struct Ur5 {
    /// Standard DH table, joints 1..6 at indices 0..5.
    pub dh: [DhRow; 6],
    /// Tool centre point (between the gripper fingertips) in the flange (link-6) frame.
    pub tcp_in_flange: Isometry3<f64>,
    /// Symmetric joint position limit |q_i| ≤ this, radians.
    pub joint_limit_rad: f64,
    /// Symmetric joint speed limit |q̇_i| ≤ this, rad/s.
    pub joint_speed_limit_rad_s: f64,
}

/// Why a kinematic request failed; `joint` fields are 1-based joint numbers (1..=6).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    /// No IK solution exists (or none converged) for the requested pose.
    #[error("UR5 target pose unreachable: {reason}")]
    Unreachable {
        /// Why, in words.
        reason: String,
    },
    /// Jacobian too close to singular to invert; `sigma_min` is its smallest singular value.
    #[error("UR5 Jacobian near singular: smallest singular value {sigma_min:.3e} < {SINGULAR_SIGMA_MIN:.1e}")]
    Singular {
        /// Smallest singular value of the Jacobian.
        sigma_min: f64,
    },
    /// Joint `joint` (1-based) is beyond its position limit.
    #[error("UR5 joint {joint} position {value_rad:.6} rad outside limit ±{limit_rad:.6} rad")]
    JointLimit {
        /// Joint number, 1-based.
        joint: usize,
        /// Its position [rad].
        value_rad: f64,
        /// The limit [rad].
        limit_rad: f64,
    },
    /// Joint `joint` (1-based) is beyond its speed limit.
    #[error(
        "UR5 joint {joint} speed {value_rad_s:.6} rad/s outside limit ±{limit_rad_s:.6} rad/s"
    )]
    SpeedLimit {
        /// Joint number, 1-based.
        joint: usize,
        /// Its speed [rad/s].
        value_rad_s: f64,
        /// The limit [rad/s].
        limit_rad_s: f64,
    },
}

impl Default for Ur5 {
    /// UR5 CB3 with the TCP at the flange.
    fn default() -> Self {
        // UR5 CB3 standard DH parameters, Universal Robots.
        let row = |a_m, d_m, alpha_rad| DhRow {
            a_m,
            d_m,
            alpha_rad,
        };
        Self {
            dh: [
                row(0.0, 0.089159, FRAC_PI_2),
                row(-0.42500, 0.0, 0.0),
                row(-0.39225, 0.0, 0.0),
                row(0.0, 0.10915, FRAC_PI_2),
                row(0.0, 0.09465, -FRAC_PI_2),
                row(0.0, 0.08230, 0.0),
            ],
            tcp_in_flange: Isometry3::identity(),
            joint_limit_rad: TAU,
            joint_speed_limit_rad_s: PI,
        }
    }
}

/// Standard DH link transform; built from quaternions so no matrix→quaternion conversion is needed.
#[inline]
fn dh_link(row: &DhRow, theta: f64) -> Isometry3<f64> {
    let (s, c) = theta.sin_cos();
    let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), row.alpha_rad);
    Isometry3::from_parts(Translation3::new(row.a_m * c, row.a_m * s, row.d_m), rot)
}

/// Wrap an angle into (−π, π].
#[inline]
fn wrap_pi(x: f64) -> f64 {
    let y = x.rem_euclid(TAU);
    if y > PI {
        y - TAU
    } else {
        y
    }
}

/// Pose error [Δp; Δθ] (base frame) that takes `current` to `target`.
#[inline]
fn pose_error(target: &Isometry3<f64>, current: &Isometry3<f64>) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

impl Ur5 {
    /// UR5 CB3 with the given TCP offset in the flange frame.
    pub fn with_tcp(tcp_in_flange: Isometry3<f64>) -> Self {
        Self {
            tcp_in_flange,
            ..Self::default()
        }
    }

    /// Flange (link-6) pose in the robot base frame.
    pub fn flange_pose(&self, q: &[f64; 6]) -> Isometry3<f64> {
        self.dh
            .iter()
            .zip(q)
            .fold(Isometry3::identity(), |t, (row, &qi)| t * dh_link(row, qi))
    }

    /// Frames 0 (base, identity) through 6 (flange) in the base frame; frame i−1 carries joint i's axis as z.
    pub fn link_poses(&self, q: &[f64; 6]) -> [Isometry3<f64>; 7] {
        let mut out = [Isometry3::identity(); 7];
        for (i, (row, &qi)) in self.dh.iter().zip(q).enumerate() {
            out[i + 1] = out[i] * dh_link(row, qi);
        }
        out
    }

    /// TCP pose in the base frame (flange pose · tcp_in_flange).
    pub fn tcp_pose(&self, q: &[f64; 6]) -> Isometry3<f64> {
        self.flange_pose(q) * self.tcp_in_flange
    }

    /// Geometric Jacobian of the TCP: [v_world; ω_world] = J q̇ (v = linear velocity of the TCP point, base frame).
    pub fn jacobian(&self, q: &[f64; 6]) -> Matrix6<f64> {
        let frames = self.link_poses(q);
        let p_tcp = (frames[6] * self.tcp_in_flange).translation.vector;
        let mut j = Matrix6::zeros();
        for (i, frame) in frames.iter().take(6).enumerate() {
            // Revolute joint i+1 turns about z of frame i through that frame's origin.
            let z = frame.rotation * Vector3::z();
            let v = z.cross(&(p_tcp - frame.translation.vector));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
        j
    }

    /// TCP twist [v; ω] (base frame) for joint velocity qd.
    pub fn tcp_twist(&self, q: &[f64; 6], qd: &[f64; 6]) -> Vector6<f64> {
        self.jacobian(q) * Vector6::from_column_slice(qd)
    }

    /// Joint velocity that realises a TCP twist (solve J qd = twist); Err(Singular) if σ_min(J) < [`SINGULAR_SIGMA_MIN`].
    pub fn joint_velocity(
        &self,
        q: &[f64; 6],
        twist: &Vector6<f64>,
    ) -> Result<[f64; 6], KinematicsError> {
        solve_joint_velocity(&self.jacobian(q), twist)
    }

    /// All analytic IK solutions (up to 8) for a TCP pose, each wrapped into (−π, π].
    ///
    /// Coincident branches (reach boundaries, singularities) are returned once. At the wrist
    /// singularity (sin q5 = 0) q6 is free; it is set to the reachable value nearest 0 and
    /// q2..q4 absorb it. Empty if the pose is out of reach.
    pub fn ik_all(&self, tcp_target: &Isometry3<f64>) -> Vec<[f64; 6]> {
        let mut sols = [[0.0; 6]; 8];
        match self.ik_analytic(tcp_target, 0.0, &mut sols) {
            Ok(n) => sols[..n].to_vec(),
            Err(_) => Vec::new(),
        }
    }

    /// IK solution closest to `seed` (joint-space distance, taking each joint's 2π-equivalent nearest to the seed, within ±2π), refined by a few damped-least-squares Newton steps so FK matches the target to < 1e-10 m / rad; Err(Unreachable) if none.
    pub fn ik_near(
        &self,
        tcp_target: &Isometry3<f64>,
        seed: &[f64; 6],
    ) -> Result<[f64; 6], KinematicsError> {
        let mut sols = [[0.0; 6]; 8];
        // The seed's q6 resolves the free q6 at the wrist singularity.
        let n = self
            .ik_analytic(tcp_target, seed[5], &mut sols)
            .map_err(|reason| KinematicsError::Unreachable { reason })?;

        // Unwrap each joint to the 2π-equivalent closest to the seed that stays within limits.
        let lim = self.joint_limit_rad;
        let mut cands = [(0.0, [0.0; 6]); 8];
        for (cand, sol) in cands.iter_mut().zip(&sols[..n]) {
            for (k, (&s, &qs)) in sol.iter().zip(seed).enumerate() {
                let mut best = s;
                for shift in [-TAU, TAU] {
                    let v = s + shift;
                    if v.abs() <= lim && (v - qs).abs() < (best - qs).abs() {
                        best = v;
                    }
                }
                cand.1[k] = best;
            }
            cand.0 = cand.1.iter().zip(seed).map(|(a, b)| (a - b).powi(2)).sum();
        }
        let cands = &mut cands[..n];
        cands.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));

        let mut best_residual = f64::INFINITY;
        for (_, q0) in cands.iter() {
            let (q, res) = self.refine(tcp_target, q0);
            if res < IK_NEAR_TOL && q.iter().all(|v| v.abs() <= lim) {
                return Ok(q);
            }
            best_residual = best_residual.min(res);
        }
        Err(KinematicsError::Unreachable {
            reason: format!(
                "no IK branch converged within limits (best residual {best_residual:.3e})"
            ),
        })
    }

    /// Check position and speed limits; Err names the joint (1-based), the value and the limit.
    pub fn check_limits(&self, q: &[f64; 6], qd: &[f64; 6]) -> Result<(), KinematicsError> {
        for (i, &v) in q.iter().enumerate() {
            if v.is_nan() || v.abs() > self.joint_limit_rad {
                return Err(KinematicsError::JointLimit {
                    joint: i + 1,
                    value_rad: v,
                    limit_rad: self.joint_limit_rad,
                });
            }
        }
        for (i, &v) in qd.iter().enumerate() {
            if v.is_nan() || v.abs() > self.joint_speed_limit_rad_s {
                return Err(KinematicsError::SpeedLimit {
                    joint: i + 1,
                    value_rad_s: v,
                    limit_rad_s: self.joint_speed_limit_rad_s,
                });
            }
        }
        Ok(())
    }

    /// Damped-least-squares Newton polish; returns the best q seen and its max-abs pose residual.
    fn refine(&self, target: &Isometry3<f64>, q0: &[f64; 6]) -> ([f64; 6], f64) {
        // Tiny damping: the start is already an exact solution up to rounding, we only need
        // robustness where the analytic branch lost digits next to a singularity.
        const LAMBDA2: f64 = 1e-12;
        let mut q = *q0;
        let mut err = pose_error(target, &self.tcp_pose(&q));
        let mut res = err.amax();
        for _ in 0..8 {
            if res < 1e-14 {
                break;
            }
            let j = self.jacobian(&q);
            let a = j * j.transpose() + Matrix6::identity() * LAMBDA2;
            let Some(chol) = a.cholesky() else { break };
            let dq = j.transpose() * chol.solve(&err);
            let mut q_new = q;
            for (qi, d) in q_new.iter_mut().zip(dq.iter()) {
                *qi += d;
            }
            let err_new = pose_error(target, &self.tcp_pose(&q_new));
            let res_new = err_new.amax();
            if res_new.is_nan() || res_new >= res {
                break; // no longer improving (also catches NaN)
            }
            q = q_new;
            err = err_new;
            res = res_new;
        }
        // Rounding can nudge a joint sitting exactly on ±limit just past it.
        let lim = self.joint_limit_rad;
        for v in q.iter_mut() {
            if v.abs() > lim && v.abs() < lim + 1e-9 {
                *v = v.clamp(-lim, lim);
            }
        }
        (q, res)
    }

    /// q6 at the wrist singularity (s5 = 0), nearest to `hint` among values the elbow can reach.
    ///
    /// With s5 = 0 the axes of joints 2, 3, 4 and 6 are parallel, so q6 is free, but it swings the
    /// wrist point o4 = o5 + d5·y5 on a circle of radius d5 around o5 in the arm plane, with
    /// y5 = s6·x6 + c6·y6. The elbow needs |o4| ∈ [‖a2|−|a3‖, |a2|+|a3|] in frame 1, which reads
    /// cos(q6 − β) ∈ [lo, hi]; project the hint onto that set.
    fn singular_wrist_q6(&self, t06: &Isometry3<f64>, q1: f64, hint: f64) -> Option<f64> {
        let (a2, a3, d5, d6) = (
            self.dh[1].a_m.abs(),
            self.dh[2].a_m.abs(),
            self.dh[4].d_m,
            self.dh[5].d_m,
        );
        let (r_min, r_max) = ((a2 - a3).abs(), a2 + a3);
        let t10 = dh_link(&self.dh[0], q1).inverse();
        let r16 = t10.rotation * t06.rotation;
        let o5 =
            t10 * Point3::from(t06.translation.vector - t06.rotation * Vector3::new(0.0, 0.0, d6));
        let (x6, y6) = (r16 * Vector3::x(), r16 * Vector3::y());
        let rho = o5.x.hypot(o5.y);
        if rho < BOUNDARY_SLACK {
            // o5 on the shoulder axis: |o4| = d5 whatever q6 is.
            return (r_min <= d5 && d5 <= r_max).then_some(hint);
        }
        let wx = o5.x * x6.x + o5.y * x6.y;
        let wy = o5.x * y6.x + o5.y * y6.y;
        let beta = wx.atan2(wy);
        let k = 2.0 * d5 * rho;
        let base = rho * rho + d5 * d5;
        let lo = (r_min * r_min - base) / k;
        let hi = (r_max * r_max - base) / k;
        if hi < -1.0 - BOUNDARY_SLACK || lo > 1.0 + BOUNDARY_SLACK {
            return None;
        }
        let (d_in, d_out) = (hi.clamp(-1.0, 1.0).acos(), lo.clamp(-1.0, 1.0).acos());
        let dh = wrap_pi(hint - beta);
        let m = dh.abs().clamp(d_in, d_out);
        Some(beta + if dh < 0.0 { -m } else { m })
    }

    /// Closed-form IK for the UR DH structure (K. P. Hawkins, "Analytic Inverse Kinematics for the
    /// Universal Robots UR-5/UR-10 Arms", 2013); fills `out`, returns the count or why none exist.
    ///
    /// Assumes the UR pattern a1 = a4 = a5 = a6 = 0, d2 = d3 = 0, α = (π/2, 0, 0, π/2, −π/2, 0);
    /// the lengths d1, a2, a3, d4, d5, d6 are taken from `self.dh`.
    fn ik_analytic(
        &self,
        tcp_target: &Isometry3<f64>,
        q6_hint: f64,
        out: &mut [[f64; 6]; 8],
    ) -> Result<usize, String> {
        let t06 = tcp_target * self.tcp_in_flange.inverse();
        let r06 = t06.rotation.to_rotation_matrix();
        let r = r06.matrix();
        let p06 = t06.translation.vector;
        if !(p06.iter().all(|v| v.is_finite()) && r.iter().all(|v| v.is_finite())) {
            return Err("target pose is not finite".into());
        }
        let (a2, a3) = (self.dh[1].a_m, self.dh[2].a_m);
        let (d4, d6) = (self.dh[3].d_m, self.dh[5].d_m);
        let x6 = r.column(0).into_owned();
        let y6 = r.column(1).into_owned();
        let z6 = r.column(2).into_owned();

        // q1: o5 sits d4 off the vertical arm plane (the plane the a2/a3 links move in, normal
        // z1 = (s1, −c1, 0)), i.e. p05·z1 = d4.
        let p05 = p06 - z6 * d6;
        let rho2 = p05.x * p05.x + p05.y * p05.y;
        let disc1 = rho2 - d4 * d4;
        if disc1 < -BOUNDARY_SLACK {
            return Err(format!(
                "wrist centre {:.4} m from base axis, closer than shoulder offset d4 = {d4} m",
                rho2.sqrt()
            ));
        }
        let psi = p05.y.atan2(p05.x);
        let root1 = disc1.max(0.0).sqrt();

        let mut n = 0;
        let mut elbow_fail = None;
        let mut wrist_fail = false;
        for q1 in [psi + d4.atan2(root1), psi + d4.atan2(-root1)] {
            let (s1, c1) = q1.sin_cos();
            // z1 expressed in frame 6 is (s5 c6, −s5 s6, c5): gives q5 and q6 without acos,
            // which keeps full precision near q5 = 0, π.
            let xz = x6.x * s1 - x6.y * c1;
            let yz = y6.x * s1 - y6.y * c1;
            let c5 = z6.x * s1 - z6.y * c1;
            let s5_abs = xz.hypot(yz);
            for sign5 in [1.0, -1.0] {
                let s5 = sign5 * s5_abs;
                let q5 = s5.atan2(c5);
                let q6 = if s5_abs < BOUNDARY_SLACK {
                    match self.singular_wrist_q6(&t06, q1, q6_hint) {
                        Some(q6) => q6,
                        None => {
                            wrist_fail = true;
                            continue;
                        }
                    }
                } else {
                    (-yz / s5).atan2(xz / s5)
                };
                // Strip joints 1, 5, 6 to get the planar 3R chain T14 = T12 T23 T34.
                let t14 = dh_link(&self.dh[0], q1).inverse()
                    * t06
                    * dh_link(&self.dh[5], q6).inverse()
                    * dh_link(&self.dh[4], q5).inverse();
                let (px, py) = (t14.translation.vector.x, t14.translation.vector.y);
                let c3 = (px * px + py * py - a2 * a2 - a3 * a3) / (2.0 * a2 * a3);
                if c3.abs() > 1.0 + BOUNDARY_SLACK {
                    elbow_fail = Some((px * px + py * py).sqrt());
                    continue;
                }
                let c3 = c3.clamp(-1.0, 1.0);
                let s3_abs = (1.0 - c3 * c3).sqrt();
                let x4 = t14.rotation * Vector3::x();
                let q234 = x4.y.atan2(x4.x);
                for sign3 in [1.0, -1.0] {
                    let s3 = sign3 * s3_abs;
                    let q3 = s3.atan2(c3);
                    let q2 = py.atan2(px) - (a3 * s3).atan2(a2 + a3 * c3);
                    let q4 = q234 - q2 - q3;
                    let sol = [q1, q2, q3, q4, q5, q6].map(wrap_pi);
                    // Branches coincide on reach boundaries and at singularities; keep one copy.
                    let dup = out[..n].iter().any(|o| {
                        o.iter()
                            .zip(&sol)
                            .all(|(a, b)| wrap_pi(a - b).abs() < 1e-10)
                    });
                    if !dup {
                        out[n] = sol;
                        n += 1;
                    }
                }
            }
        }
        if n == 0 {
            let (r_min, r_max) = ((a2.abs() - a3.abs()).abs(), a2.abs() + a3.abs());
            return Err(match elbow_fail {
                Some(dist) => format!(
                    "shoulder-to-wrist distance {dist:.4} m outside elbow reach [{r_min:.4}, {r_max:.4}] m"
                ),
                None if wrist_fail => format!(
                    "wrist singular (sin q5 = 0) and no q6 brings the wrist within elbow reach [{r_min:.4}, {r_max:.4}] m"
                ),
                None => "no IK branch found".to_string(),
            });
        }
        Ok(n)
    }
}

/// Solve `J q̇ = twist` by SVD; Err(Singular) if σ_min(J) < [`SINGULAR_SIGMA_MIN`].
pub fn solve_joint_velocity(
    j: &Matrix6<f64>,
    twist: &Vector6<f64>,
) -> Result<[f64; 6], KinematicsError> {
    let svd = j.svd(true, true);
    let sigma_min = svd.singular_values.min();
    // NaN-safe: a NaN Jacobian is reported as singular rather than silently solved.
    if sigma_min.is_nan() || sigma_min < SINGULAR_SIGMA_MIN {
        return Err(KinematicsError::Singular { sigma_min });
    }
    let qd = svd
        .solve(twist, 0.0)
        .map_err(|_| KinematicsError::Singular { sigma_min })?;
    Ok([qd[0], qd[1], qd[2], qd[3], qd[4], qd[5]])
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix4;

    /// SplitMix64: deterministic, dependency-free randomness for reproducible tests.
    struct Rng(u64);
    impl Rng {
        fn next_f64(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64
        }
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next_f64()
        }
        fn q(&mut self) -> [f64; 6] {
            std::array::from_fn(|_| self.uniform(-PI, PI))
        }
    }

    fn pos_rot_err(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
        let e = pose_error(a, b);
        (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm())
    }

    fn tcp_offset() -> Isometry3<f64> {
        Isometry3::translation(0.0, 0.0, 0.17)
    }

    /// Textbook 4×4 DH product, independent of the quaternion implementation.
    fn fk_matrix(robot: &Ur5, q: &[f64; 6]) -> Matrix4<f64> {
        let mut t = Matrix4::identity();
        for (row, &th) in robot.dh.iter().zip(q) {
            let (st, ct) = th.sin_cos();
            let (sa, ca) = row.alpha_rad.sin_cos();
            #[rustfmt::skip]
            let a = Matrix4::new(
                ct, -st * ca, st * sa, row.a_m * ct,
                st, ct * ca, -ct * sa, row.a_m * st,
                0.0, sa, ca, row.d_m,
                0.0, 0.0, 0.0, 1.0,
            );
            t *= a;
        }
        t
    }

    fn is_near_singular(robot: &Ur5, q: &[f64; 6]) -> bool {
        robot.jacobian(q).svd(false, false).singular_values.min() < 1e-3
    }

    #[test]
    fn zero_pose_matches_closed_form() {
        let robot = Ur5::default();
        let t = robot.flange_pose(&[0.0; 6]);
        // x = a2 + a3, y = −(d4 + d6), z = d1 − d5; flange axes: x = X, y = Z, z = −Y.
        let p = t.translation.vector;
        assert!(
            (p - Vector3::new(-0.81725, -0.19145, -0.005491)).norm() < 1e-12,
            "{p}"
        );
        let m = t.rotation.to_rotation_matrix();
        #[rustfmt::skip]
        let expected = nalgebra::Matrix3::new(
            1.0, 0.0, 0.0,
            0.0, 0.0, -1.0,
            0.0, 1.0, 0.0,
        );
        assert!((m.matrix() - expected).amax() < 1e-12, "{m}");
        // link_poses agrees with flange_pose and starts at the base.
        let frames = robot.link_poses(&[0.0; 6]);
        assert_eq!(frames[0], Isometry3::identity());
        assert!((frames[6].to_homogeneous() - t.to_homogeneous()).amax() < 1e-15);
    }

    #[test]
    fn fk_matches_matrix_dh_product() {
        let robot = Ur5::with_tcp(tcp_offset());
        let mut rng = Rng(1);
        for _ in 0..200 {
            let q = rng.q();
            let a = robot.flange_pose(&q).to_homogeneous();
            let b = fk_matrix(&robot, &q);
            assert!((a - b).amax() < 1e-12, "q = {q:?}");
            let tcp = robot.tcp_pose(&q).to_homogeneous();
            assert!((tcp - b * tcp_offset().to_homogeneous()).amax() < 1e-12);
        }
    }

    fn round_trip(robot: &Ur5, seed: u64) {
        let mut rng = Rng(seed);
        for _ in 0..300 {
            let q = rng.q();
            let target = robot.tcp_pose(&q);
            let sols = robot.ik_all(&target);
            assert!(!sols.is_empty() && sols.len() <= 8, "q = {q:?}");
            for s in &sols {
                assert!(s.iter().all(|v| *v > -PI && *v <= PI), "{s:?}");
                let (ep, er) = pos_rot_err(&target, &robot.tcp_pose(s));
                assert!(
                    ep < 1e-9 && er < 1e-9,
                    "q = {q:?} sol = {s:?}: {ep:e} {er:e}"
                );
            }
            let found = sols
                .iter()
                .any(|s| s.iter().zip(&q).all(|(a, b)| wrap_pi(a - b).abs() < 1e-7));
            assert!(found, "original q = {q:?} not among {sols:?}");
            // Away from singularities the elbow-flipped twin of q's branch always exists
            // (other shoulder/wrist branches may be out of reach, so 8 is not guaranteed).
            if !is_near_singular(robot, &q) {
                assert!(sols.len() >= 2, "q = {q:?}: {sols:?}");
            }
        }
    }

    #[test]
    fn ik_all_round_trip_flange() {
        round_trip(&Ur5::default(), 2);
    }

    #[test]
    fn ik_all_round_trip_with_tcp_offset() {
        let tcp = Isometry3::from_parts(
            Translation3::new(0.01, -0.02, 0.17),
            UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
        );
        round_trip(&Ur5::with_tcp(tcp), 3);
        round_trip(&Ur5::with_tcp(tcp_offset()), 4);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let robot = Ur5::with_tcp(tcp_offset());
        let mut rng = Rng(5);
        let h = 1e-6;
        for _ in 0..100 {
            let q = rng.q();
            let j = robot.jacobian(&q);
            for i in 0..6 {
                let (mut qp, mut qm) = (q, q);
                qp[i] += h;
                qm[i] -= h;
                let (tp, tm) = (robot.tcp_pose(&qp), robot.tcp_pose(&qm));
                let v = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
                let w = (tp.rotation * tm.rotation.inverse()).scaled_axis() / (2.0 * h);
                let col = j.column(i);
                assert!((col.fixed_rows::<3>(0) - v).amax() < 1e-6, "q={q:?} i={i}");
                assert!((col.fixed_rows::<3>(3) - w).amax() < 1e-6, "q={q:?} i={i}");
            }
        }
    }

    #[test]
    fn joint_velocity_inverts_tcp_twist() {
        let robot = Ur5::with_tcp(tcp_offset());
        let mut rng = Rng(6);
        let mut checked = 0;
        for _ in 0..200 {
            let q = rng.q();
            let qd: [f64; 6] = std::array::from_fn(|_| rng.uniform(-PI, PI));
            let twist = robot.tcp_twist(&q, &qd);
            match robot.joint_velocity(&q, &twist) {
                Ok(back) => {
                    let scale = 1.0 / robot.jacobian(&q).svd(false, false).singular_values.min();
                    for (a, b) in back.iter().zip(&qd) {
                        assert!((a - b).abs() < 1e-12 * scale.max(1.0), "q={q:?}");
                    }
                    checked += 1;
                }
                Err(KinematicsError::Singular { sigma_min }) => {
                    assert!(sigma_min < SINGULAR_SIGMA_MIN)
                }
                Err(e) => panic!("{e}"),
            }
        }
        assert!(checked > 190);
    }

    #[test]
    fn joint_velocity_reports_singularity() {
        // q = 0: elbow fully stretched and wrist axes 4/6 aligned.
        let robot = Ur5::default();
        let err = robot
            .joint_velocity(&[0.0; 6], &Vector6::repeat(0.1))
            .unwrap_err();
        match err {
            KinematicsError::Singular { sigma_min } => assert!(sigma_min < 1e-9),
            e => panic!("{e}"),
        }
    }

    #[test]
    fn check_limits_names_joint() {
        let robot = Ur5::default();
        let zero = [0.0; 6];
        assert_eq!(robot.check_limits(&[TAU; 6], &[PI; 6]), Ok(()));
        let mut q = zero;
        q[2] = TAU + 0.01;
        assert_eq!(
            robot.check_limits(&q, &zero),
            Err(KinematicsError::JointLimit {
                joint: 3,
                value_rad: TAU + 0.01,
                limit_rad: TAU
            })
        );
        let mut q = zero;
        q[0] = -7.0;
        assert!(matches!(
            robot.check_limits(&q, &zero),
            Err(KinematicsError::JointLimit { joint: 1, .. })
        ));
        let mut qd = zero;
        qd[4] = -(PI + 0.1);
        let err = robot.check_limits(&zero, &qd).unwrap_err();
        assert_eq!(
            err,
            KinematicsError::SpeedLimit {
                joint: 5,
                value_rad_s: -(PI + 0.1),
                limit_rad_s: PI
            }
        );
        assert!(err.to_string().contains("joint 5"), "{err}");
        let mut qd = zero;
        qd[5] = f64::NAN;
        assert!(matches!(
            robot.check_limits(&zero, &qd),
            Err(KinematicsError::SpeedLimit { joint: 6, .. })
        ));
    }

    #[test]
    fn ik_near_unreachable_far_and_too_close() {
        let robot = Ur5::default();
        let far = Isometry3::translation(2.0, 0.0, 0.0);
        let err = robot.ik_near(&far, &[0.0; 6]).unwrap_err();
        assert!(matches!(err, KinematicsError::Unreachable { .. }), "{err}");
        assert!(robot.ik_all(&far).is_empty());
        // Flange pointing down with the wrist centre on the base axis: inside the d4 cylinder.
        let inside = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.3),
            UnitQuaternion::from_euler_angles(PI, 0.0, 0.0),
        );
        assert!(matches!(
            robot.ik_near(&inside, &[0.0; 6]),
            Err(KinematicsError::Unreachable { .. })
        ));
    }

    #[test]
    fn ik_near_picks_seed_branch_and_unwraps() {
        let robot = Ur5::with_tcp(tcp_offset());
        let mut rng = Rng(7);
        let mut checked = 0;
        for _ in 0..200 {
            // Values beyond ±π check that the seed-nearest 2π representative is chosen.
            let q: [f64; 6] = std::array::from_fn(|_| rng.uniform(-5.5, 5.5));
            let target = robot.tcp_pose(&q);
            // Only where every other branch is well separated from q, so "nearest" is unambiguous.
            let other_branch_dist = robot
                .ik_all(&target)
                .iter()
                .map(|s| {
                    s.iter()
                        .zip(&q)
                        .map(|(a, b)| wrap_pi(a - b).powi(2))
                        .sum::<f64>()
                        .sqrt()
                })
                .filter(|d| *d > 1e-6)
                .fold(f64::INFINITY, f64::min);
            if other_branch_dist < 0.3 {
                continue;
            }
            let seed: [f64; 6] = std::array::from_fn(|i| q[i] + rng.uniform(-0.05, 0.05));
            let sol = robot.ik_near(&target, &seed).unwrap();
            for (a, b) in sol.iter().zip(&q) {
                assert!((a - b).abs() < 1e-7, "q={q:?} sol={sol:?}");
            }
            let (ep, er) = pos_rot_err(&target, &robot.tcp_pose(&sol));
            assert!(ep < 1e-10 && er < 1e-10);
            checked += 1;
        }
        assert!(checked > 150, "{checked}");
    }

    #[test]
    fn ik_near_at_wrist_singularity_keeps_seed_q6() {
        let robot = Ur5::with_tcp(tcp_offset());
        let q = [0.3, -1.2, 1.0, -0.5, 0.0, 0.7];
        let target = robot.tcp_pose(&q);
        let sol = robot.ik_near(&target, &q).unwrap();
        let (ep, er) = pos_rot_err(&target, &robot.tcp_pose(&sol));
        assert!(ep < 1e-10 && er < 1e-10, "{ep:e} {er:e}");
        for (a, b) in sol.iter().zip(&q) {
            assert!((a - b).abs() < 1e-9, "sol={sol:?}");
        }
        // A different seed q6 is honoured, with q4 absorbing the difference.
        let mut seed = q;
        seed[5] = -1.0;
        let sol = robot.ik_near(&target, &seed).unwrap();
        assert!((sol[5] - -1.0).abs() < 1e-9, "sol={sol:?}");
        let (ep, er) = pos_rot_err(&target, &robot.tcp_pose(&sol));
        assert!(ep < 1e-10 && er < 1e-10, "{ep:e} {er:e}");
        // ik_all still reproduces the pose there.
        for s in robot.ik_all(&target) {
            let (ep, er) = pos_rot_err(&target, &robot.tcp_pose(&s));
            assert!(ep < 1e-9 && er < 1e-9, "{s:?}");
        }
    }

    #[test]
    fn singular_wrist_picks_reachable_q6() {
        // At q5 = 0 the free q6 swings the wrist point; for this pose part of the q6 circle is
        // out of the elbow's reach, so the seed's q6 must be projected, not just copied.
        let robot = Ur5::with_tcp(tcp_offset());
        let q = [
            -0.0469125548,
            0.6489410207,
            -0.6303203123,
            -1.6122233125,
            0.0,
            0.6086858827,
        ];
        let target = robot.tcp_pose(&q);
        let sol = robot.ik_near(&target, &q).unwrap();
        for (a, b) in sol.iter().zip(&q) {
            assert!((a - b).abs() < 1e-9, "sol={sol:?}");
        }
        let mut projected = 0;
        for k in 0..64 {
            let mut seed = q;
            seed[5] = -PI + TAU * (k as f64 + 0.5) / 64.0;
            let sol = robot.ik_near(&target, &seed).unwrap();
            let (ep, er) = pos_rot_err(&target, &robot.tcp_pose(&sol));
            assert!(ep < 1e-10 && er < 1e-10, "seed={seed:?}: {ep:e} {er:e}");
            if (sol[5] - seed[5]).abs() > 1e-6 {
                projected += 1;
            }
        }
        assert!(projected > 0 && projected < 64, "{projected}");
    }

    #[test]
    fn ik_handles_singular_configurations() {
        let robot = Ur5::with_tcp(tcp_offset());
        let mut rng = Rng(8);
        for k in 0..300 {
            let mut q = rng.q();
            match k % 6 {
                0 => q[4] = 0.0,
                1 => q[4] = PI,
                2 => q[4] = 1e-9,
                3 => q[2] = 0.0,
                4 => q[2] = PI,
                _ => (q[2], q[4]) = (1e-9, 0.0),
            }
            let target = robot.tcp_pose(&q);
            let sols = robot.ik_all(&target);
            assert!(!sols.is_empty(), "q={q:?}");
            for s in &sols {
                let (ep, er) = pos_rot_err(&target, &robot.tcp_pose(s));
                assert!(ep < 1e-9 && er < 1e-9, "q={q:?} sol={s:?}");
            }
            let seed: [f64; 6] = std::array::from_fn(|_| rng.uniform(-TAU, TAU));
            let sol = robot.ik_near(&target, &seed).unwrap();
            let (ep, er) = pos_rot_err(&target, &robot.tcp_pose(&sol));
            assert!(ep < 1e-10 && er < 1e-10, "q={q:?}");
            assert!(robot.check_limits(&sol, &[0.0; 6]).is_ok());
        }
    }

    #[test]
    fn refine_polishes_perturbed_solution() {
        let robot = Ur5::with_tcp(tcp_offset());
        let mut rng = Rng(9);
        for _ in 0..50 {
            let q = rng.q();
            if is_near_singular(&robot, &q) {
                continue;
            }
            let target = robot.tcp_pose(&q);
            let q0: [f64; 6] = std::array::from_fn(|i| q[i] + rng.uniform(-1e-4, 1e-4));
            let (sol, res) = robot.refine(&target, &q0);
            assert!(res < 1e-13, "{res:e}");
            let (ep, er) = pos_rot_err(&target, &robot.tcp_pose(&sol));
            assert!(ep < 1e-13 && er < 1e-13);
        }
        assert_eq!(wrap_pi(-PI), PI);
        assert!((wrap_pi(3.0 * PI + 0.1) - (-PI + 0.1)).abs() < 1e-12);
    }

    #[test]
    fn error_messages_are_one_line() {
        let errs = [
            KinematicsError::Unreachable { reason: "x".into() },
            KinematicsError::Singular { sigma_min: 1e-9 },
            KinematicsError::JointLimit {
                joint: 2,
                value_rad: 7.0,
                limit_rad: TAU,
            },
        ];
        for e in errs {
            let s = e.to_string();
            assert!(!s.contains('\n') && !s.is_empty());
        }
    }
}
