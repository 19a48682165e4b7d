//! The physical decoder: a toss's release parameters → the flight's residuals over the
//! ballistic guess, exactly as the simulator flies it.
//!
//! Frames: G₀ is the gripper (TCP) frame at the release command t = 0, which is also the mock
//! frame b′ at t = 0 (Sec. III-B, R^g_b′ = I). The reference (R₀, p₀, v, ω) is the end-effector
//! state sensed at t = 0; ω_g = R₀ᵀω and g_g = R₀ᵀg are the angular velocity and gravity in G₀.
//!
//! The hand keeps its release twist while the fingers open; the object rides with it until it
//! separates at t_s, then flies free:
//!
//! - held, t ≤ t_s: Q(t) = exp(t[ω_g]×), the CoM at p₀ + v t + R₀ Q(t) c;
//! - at t_s: CoM velocity v + R₀(ω_g × E c + δv), angular velocity R₀(ω_g + E δω), E = Q(t_s);
//! - free, t > t_s: the CoM ballistic, p(t) = p(t_s) + v(t_s)τ + ½gτ², τ = t − t_s; the
//!   principal frame q (= Q·q_pm) torque-free by Euler's equations, I ω̇ = (I ω) × ω, and
//!   q̇ = ½ q ⊗ (0, ω_body), classical RK4 with the simulator's step scheme (the first interval
//!   from t_s to the next waypoint in ⌈τ/dt⌉ equal steps, each later waypoint interval in
//!   ⌈T/dt⌉), q normalized after every step.
//!
//! The parameters ([`PARAMS`] of them): c (CoM in G₀ [m]), δv [m/s], δω [rad/s] (corrections of
//! the rigid-grasp release, in the gripper frame), log s (3) with the principal moments
//! I = (s₂+s₃, s₁+s₃, s₁+s₂) — any s > 0 is a physical inertia (positive moments obeying the
//! triangle inequalities: s_i are the mass distribution's second moments along the principal
//! axes) and only the moments' ratios matter to a torque-free body — and the principal axes in
//! the mock frame as an unnormalized quaternion (4, normalized here).
//!
//! Outputs per waypoint t_j: the target of [`crate::data::features`] in the run's residual frame:
//! position residual d = R₀ᵀ(p − p_ball) (`Gripper`), (I + t[ω_g]×)⁻¹ d (`Carried`) or R₀ d
//! (`World`), and the rotation vector of R_ballᵀR (`Gripper`, `Carried`) or R R_ballᵀ (`World`),
//! with R_ball = R₀ exp(t[ω_g]×).

use super::dual::Scalar;
use crate::data::features::{Reference, ResidualFrame};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Decoder parameters per toss.
pub const PARAMS: usize = 16;
/// First index of the CoM in G₀ [m].
pub const COM: usize = 0;
/// First index of the CoM velocity correction [m/s].
pub const DV: usize = 3;
/// First index of the angular velocity correction [rad/s].
pub const DW: usize = 6;
/// First index of log s (principal second moments; only ratios matter).
pub const LOG_S: usize = 9;
/// First index of the principal axes quaternion (w x y z, unnormalized).
pub const AXES: usize = 12;
/// Outputs per waypoint (3 position + 3 rotation residuals).
pub const OUT: usize = 6;

/// What one toss's flight depends on besides the parameters: the sensed reference, in G₀.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TossContext {
    /// ω_g = R₀ᵀω [rad/s].
    pub w_g: Vector3<f64>,
    /// g_g = R₀ᵀg [m/s²].
    pub g_g: Vector3<f64>,
    /// R₀: the gripper's orientation at t = 0 (G₀ → robot frame).
    pub r0: UnitQuaternion<f64>,
    /// Separation time t_s after the release command [s].
    pub t_sep_s: f64,
}

/// Values per toss a context packs into (ω_g, g_g, R₀ as w x y z, t_s).
pub const CONTEXT: usize = 11;

impl TossContext {
    /// The context of a sensed release reference, the object leaving at `t_sep_s`.
    pub fn new(r: &Reference, t_sep_s: f64) -> Self {
        let inv = r.orientation.inverse();
        Self {
            w_g: inv * r.angular_velocity,
            g_g: inv * tossnet_sim::math::gravity_world(),
            r0: r.orientation,
            t_sep_s,
        }
    }
    /// As [`CONTEXT`] f32 values (what the batched decoder takes).
    pub fn pack(&self) -> [f32; CONTEXT] {
        let q = self.r0.quaternion();
        let (w, g) = (self.w_g, self.g_g);
        [
            w.x as f32,
            w.y as f32,
            w.z as f32,
            g.x as f32,
            g.y as f32,
            g.z as f32,
            q.w as f32,
            q.i as f32,
            q.j as f32,
            q.k as f32,
            self.t_sep_s as f32,
        ]
    }
    /// The inverse of [`pack`](Self::pack).
    pub fn unpack(v: &[f32]) -> Self {
        let f = |k: usize| v[k] as f64;
        Self {
            w_g: Vector3::new(f(0), f(1), f(2)),
            g_g: Vector3::new(f(3), f(4), f(5)),
            r0: UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(f(6), f(7), f(8), f(9))),
            t_sep_s: f(10),
        }
    }
}

/// The waypoints and the integration settings (the same for every toss of a run).
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    /// Waypoint times after the release command [s], ascending, > 0.
    pub t_s: Vec<f64>,
    /// Largest RK4 step [s].
    pub dt_s: f64,
    /// The frame of the residuals.
    pub frame: ResidualFrame,
}

type V3<T> = [T; 3];
type Q4<T> = [T; 4];

fn cst<T: Scalar>(v: &Vector3<f64>) -> V3<T> {
    [T::c(v.x), T::c(v.y), T::c(v.z)]
}

fn cross<T: Scalar>(a: &V3<T>, b: &V3<T>) -> V3<T> {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn mat_vec<T: Scalar>(m: &Matrix3<f64>, v: &V3<T>) -> V3<T> {
    let row = |r: usize| v[0].scale(m[(r, 0)]) + v[1].scale(m[(r, 1)]) + v[2].scale(m[(r, 2)]);
    [row(0), row(1), row(2)]
}

/// Hamilton product a ⊗ b (w x y z).
fn qmul<T: Scalar>(a: &Q4<T>, b: &Q4<T>) -> Q4<T> {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

fn qconst<T: Scalar>(q: &UnitQuaternion<f64>) -> Q4<T> {
    let q = q.quaternion();
    [T::c(q.w), T::c(q.i), T::c(q.j), T::c(q.k)]
}

fn conj<T: Scalar>(q: &Q4<T>) -> Q4<T> {
    [q[0], -q[1], -q[2], -q[3]]
}

fn normalize<T: Scalar>(q: &Q4<T>) -> Q4<T> {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
}

/// v rotated by the unit quaternion q (q ⊗ (0, v) ⊗ q*).
fn rotate<T: Scalar>(q: &Q4<T>, v: &V3<T>) -> V3<T> {
    let p = qmul(&qmul(q, &[T::c(0.0), v[0], v[1], v[2]]), &conj(q));
    [p[1], p[2], p[3]]
}

/// The rotation vector of a unit quaternion, smooth in every input: 2·atan2(|u|, w)·u/|u| with
/// w ≥ 0 (the same rotation), and its series in |u|² where |u| is tiny, so that a residual of
/// exactly zero still has finite derivatives.
fn log<T: Scalar>(q: &Q4<T>) -> V3<T> {
    let q = if q[0].re() < 0.0 {
        [-q[0], -q[1], -q[2], -q[3]]
    } else {
        *q
    };
    let n2 = q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
    let f = if n2.re() < 1e-10 * q[0].re() * q[0].re() {
        // 2 atan(n/w)/n = (2/w)(1 − x/3 + x²/5), x = n²/w²: error below 1e-30.
        let x = n2 / (q[0] * q[0]);
        (T::c(1.0) - x.scale(1.0 / 3.0) + x * x.scale(0.2)).scale(2.0) / q[0]
    } else {
        let n = n2.sqrt();
        n.atan2(q[0]).scale(2.0) / n
    };
    [q[1] * f, q[2] * f, q[3] * f]
}

/// Torque-free rigid-body state: principal frame orientation in G₀ and body angular velocity.
#[derive(Clone, Copy)]
struct Spin<T> {
    q: Q4<T>,
    w: V3<T>,
}

/// (q̇, ω̇) of Euler's equations with κ = ((I₂−I₃)/I₁, (I₃−I₁)/I₂, (I₁−I₂)/I₃).
fn deriv<T: Scalar>(s: &Spin<T>, k: &V3<T>) -> Spin<T> {
    let w = &s.w;
    let half = |x: T| x.scale(0.5);
    let q = &s.q;
    Spin {
        q: [
            half(-(q[1] * w[0]) - q[2] * w[1] - q[3] * w[2]),
            half(q[0] * w[0] + q[2] * w[2] - q[3] * w[1]),
            half(q[0] * w[1] - q[1] * w[2] + q[3] * w[0]),
            half(q[0] * w[2] + q[1] * w[1] - q[2] * w[0]),
        ],
        w: [k[0] * w[1] * w[2], k[1] * w[2] * w[0], k[2] * w[0] * w[1]],
    }
}

fn axpy<T: Scalar>(s: &Spin<T>, d: &Spin<T>, h: f64) -> Spin<T> {
    let mut o = *s;
    for i in 0..4 {
        o.q[i] = s.q[i] + d.q[i].scale(h);
    }
    for i in 0..3 {
        o.w[i] = s.w[i] + d.w[i].scale(h);
    }
    o
}

/// One classical RK4 step, q normalized after it (as the simulator's integrator).
fn rk4<T: Scalar>(s: &Spin<T>, k: &V3<T>, h: f64) -> Spin<T> {
    let k1 = deriv(s, k);
    let k2 = deriv(&axpy(s, &k1, 0.5 * h), k);
    let k3 = deriv(&axpy(s, &k2, 0.5 * h), k);
    let k4 = deriv(&axpy(s, &k3, h), k);
    let mut o = *s;
    let comb = |a: T, b: T, c: T, d: T| (a + (b + c).scale(2.0) + d).scale(h / 6.0);
    for i in 0..4 {
        o.q[i] = s.q[i] + comb(k1.q[i], k2.q[i], k3.q[i], k4.q[i]);
    }
    for i in 0..3 {
        o.w[i] = s.w[i] + comb(k1.w[i], k2.w[i], k3.w[i], k4.w[i]);
    }
    o.q = normalize(&o.q);
    o
}

/// The residuals `[t_s.len()][OUT]` of one toss with parameters `p`.
pub fn residuals<T: Scalar>(p: &[T; PARAMS], ctx: &TossContext, grid: &Grid, out: &mut [[T; OUT]]) {
    assert_eq!(out.len(), grid.t_s.len());
    let ts = ctx.t_sep_s;
    let w_g = ctx.w_g;
    let turn = |t: f64| UnitQuaternion::from_scaled_axis(w_g * t);
    let e = turn(ts);
    let e_m = *e.to_rotation_matrix().matrix();
    let c: V3<T> = [p[COM], p[COM + 1], p[COM + 2]];
    let dv: V3<T> = [p[DV], p[DV + 1], p[DV + 2]];
    let dw: V3<T> = [p[DW], p[DW + 1], p[DW + 2]];
    // Principal moments from the positive second moments s_i.
    let s: V3<T> = [p[LOG_S].exp(), p[LOG_S + 1].exp(), p[LOG_S + 2].exp()];
    let i_p = [s[1] + s[2], s[0] + s[2], s[0] + s[1]];
    let kappa = [
        (i_p[1] - i_p[2]) / i_p[0],
        (i_p[2] - i_p[0]) / i_p[1],
        (i_p[0] - i_p[1]) / i_p[2],
    ];
    let q_pm = normalize(&[p[AXES], p[AXES + 1], p[AXES + 2], p[AXES + 3]]);
    // Separation state in G₀.
    let ec = mat_vec(&e_m, &c);
    let w_obj = {
        let r = mat_vec(&e_m, &dw);
        let wg = cst::<T>(&w_g);
        [wg[0] + r[0], wg[1] + r[1], wg[2] + r[2]]
    };
    let q0 = qmul(&qconst(&e), &q_pm);
    let mut spin = Spin {
        w: rotate(&conj(&q0), &w_obj),
        q: q0,
    };
    let v_sep = {
        let a = cross(&cst::<T>(&w_g), &ec);
        [a[0] + dv[0], a[1] + dv[1], a[2] + dv[2]]
    };
    let r0_m = *ctx.r0.to_rotation_matrix().matrix();
    let mut t_now = ts;
    let mut prev_t = 0.0;
    for (o, &t) in out.iter_mut().zip(&grid.t_s) {
        let (d, rot): (V3<T>, V3<T>) = if t <= ts {
            // Held: exp(t[ω_g]×) c − ½ g_g t², no rotation residual.
            let held = mat_vec(turn(t).to_rotation_matrix().matrix(), &c);
            let g = ctx.g_g * (0.5 * t * t);
            (
                [
                    held[0] - T::c(g.x),
                    held[1] - T::c(g.y),
                    held[2] - T::c(g.z),
                ],
                [T::c(0.0); 3],
            )
        } else {
            let span = t - if t_now == ts { ts } else { prev_t };
            let k = (span / grid.dt_s).ceil().max(1.0) as usize;
            let h = span / k as f64;
            for _ in 0..k {
                spin = rk4(&spin, &kappa, h);
            }
            t_now = t;
            let tau = t - ts;
            let g = ctx.g_g * (0.5 * ts * (2.0 * t - ts));
            let d = [
                ec[0] + v_sep[0].scale(tau) - T::c(g.x),
                ec[1] + v_sep[1].scale(tau) - T::c(g.y),
                ec[2] + v_sep[2].scale(tau) - T::c(g.z),
            ];
            // The mock frame Q = q ⊗ q_pm*, against the ballistic guess exp(t[ω_g]×).
            let q_mock = qmul(&spin.q, &conj(&q_pm));
            let back = qconst::<T>(&turn(-t));
            let rot = match grid.frame {
                ResidualFrame::World => {
                    let r = log(&qmul(&q_mock, &back));
                    mat_vec(&r0_m, &r)
                }
                _ => log(&qmul(&back, &q_mock)),
            };
            (d, rot)
        };
        prev_t = t;
        let pos = match grid.frame {
            ResidualFrame::Gripper => d,
            ResidualFrame::World => mat_vec(&r0_m, &d),
            ResidualFrame::Carried => {
                let l = Matrix3::identity() + (w_g * t).cross_matrix();
                let inv = l.try_inverse().expect("det(I + [a]×) = 1 + |a|² > 0");
                mat_vec(&inv, &d)
            }
        };
        *o = [pos[0], pos[1], pos[2], rot[0], rot[1], rot[2]];
    }
}

/// The parameters of a known object: CoM `com_in_tcp_m` and inertia `inertia_tcp_kg_m2` (about
/// the CoM, in the gripper frame at release), no release corrections — what a rigid grasp with
/// exactly sensed release gives.
pub fn params_of(com_in_tcp_m: &Vector3<f64>, inertia_tcp_kg_m2: &Matrix3<f64>) -> [f64; PARAMS] {
    let eig = inertia_tcp_kg_m2.symmetric_eigen();
    let mut axes = eig.eigenvectors;
    if axes.determinant() < 0.0 {
        axes.set_column(2, &(-axes.column(2)));
    }
    let m = eig.eigenvalues;
    // I_i = s_j + s_k ⇒ s_i = (I_j + I_k − I_i)/2.
    let s = [
        0.5 * (m[1] + m[2] - m[0]),
        0.5 * (m[0] + m[2] - m[1]),
        0.5 * (m[0] + m[1] - m[2]),
    ];
    let q = UnitQuaternion::from_matrix(&axes);
    let q = q.quaternion();
    let mut p = [0.0; PARAMS];
    p[COM..COM + 3].copy_from_slice(com_in_tcp_m.as_slice());
    for k in 0..3 {
        // A degenerate body (a rod: s_i = 0) is kept just physical.
        p[LOG_S + k] = s[k].max(1e-12 * m.max()).ln();
    }
    p[AXES..AXES + 4].copy_from_slice(&[q.w, q.i, q.j, q.k]);
    p
}

#[cfg(test)]
mod tests {
    use super::super::dual::Dual;
    use super::*;
    use tossnet_sim::config::FlightConfig;
    use tossnet_sim::flight::{FlightInit, FlightIntegrator};
    use tossnet_sim::object::MassProperties;

    fn reference() -> Reference {
        Reference {
            position: Vector3::new(0.4, -0.1, 0.6),
            orientation: UnitQuaternion::from_euler_angles(0.3, -0.5, 1.1),
            velocity: Vector3::new(1.2, 0.4, 1.9),
            angular_velocity: Vector3::new(2.0, -3.5, 5.0),
        }
    }

    fn body() -> MassProperties {
        let r = UnitQuaternion::from_euler_angles(0.4, 0.2, -0.7);
        let r = *r.to_rotation_matrix().matrix();
        let i = r * Matrix3::from_diagonal(&Vector3::new(2.1e-3, 1.3e-3, 0.9e-3)) * r.transpose();
        MassProperties::from_mass_com_inertia(0.3, Vector3::new(0.01, -0.02, 0.05), i)
    }

    /// The simulator's flight of `mass` (object frame = TCP frame at release, so the object's
    /// CoM offset is the CoM in the gripper), carried until `ts`, as (position, orientation).
    fn simulated(
        r: &Reference,
        mass: &MassProperties,
        ts: f64,
        dt: f64,
    ) -> Vec<(Vector3<f64>, UnitQuaternion<f64>)> {
        let cfg = FlightConfig {
            integration_dt_s: dt,
            ..FlightConfig::default()
        };
        let held = |t: f64| {
            let turn = UnitQuaternion::from_scaled_axis(r.angular_velocity * t);
            let arm = turn * (r.orientation * mass.com_in_object_m);
            FlightInit {
                com_world: r.position + r.velocity * t + arm,
                com_velocity_world: r.velocity + r.angular_velocity.cross(&arm),
                orientation_world: turn * r.orientation,
                angular_velocity_world: r.angular_velocity,
            }
        };
        let f =
            FlightIntegrator::new(mass, &cfg).run_from(&held(ts), ts, held, |_| f64::INFINITY, 0.0);
        f.com_world.into_iter().zip(f.orientation_world).collect()
    }

    fn grid(frame: ResidualFrame, dt: f64) -> Grid {
        Grid {
            t_s: (1..=60).map(|j| j as f64 * 0.01).collect(),
            dt_s: dt,
            frame,
        }
    }

    #[test]
    fn decoder_is_the_simulators_flight_in_every_frame() {
        let (r, mass) = (reference(), body());
        for ts in [0.0, 0.011] {
            let want = simulated(&r, &mass, ts, 1e-3);
            let ctx = TossContext::new(&r, ts);
            let p = params_of(&mass.com_in_object_m, &mass.inertia_com_object_kg_m2);
            for frame in [
                ResidualFrame::World,
                ResidualFrame::Gripper,
                ResidualFrame::Carried,
            ] {
                let g = grid(frame, 1e-3);
                let mut out = vec![[0.0; OUT]; g.t_s.len()];
                residuals(&p, &ctx, &g, &mut out);
                let flat: Vec<f32> = out.iter().flatten().map(|&x| x as f32).collect();
                let t32: Vec<f32> = g.t_s.iter().map(|&t| t as f32).collect();
                // f32 residuals back to the trajectory, as a prediction is.
                let traj = crate::data::features::to_trajectory_in(&flat, &t32, &r, frame);
                let (mut dp, mut dq) = (0.0f64, 0.0f64);
                for ((p, o), (wp, wq)) in traj.iter().zip(&want) {
                    dp = dp.max((p - wp).norm());
                    dq = dq.max(UnitQuaternion::from_scaled_axis(*o).angle_to(wq));
                }
                assert!(
                    dp < 1e-6 && dq < 1e-6,
                    "{frame:?}, t_s {ts}: {dp:e} m, {dq:e} rad"
                );
            }
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let r = reference();
        let ctx = TossContext::new(&r, 0.011);
        let g = grid(ResidualFrame::Carried, 5e-3);
        let mass = body();
        let mut p = params_of(&mass.com_in_object_m, &mass.inertia_com_object_kg_m2);
        p[DV] = 0.02;
        p[DW + 1] = -0.3;
        p[AXES + 2] += 0.1;
        let n = g.t_s.len();
        let duals: [Dual<PARAMS>; PARAMS] = std::array::from_fn(|k| Dual::var(p[k], k));
        let mut jd = vec![[Dual::<PARAMS>::c(0.0); OUT]; n];
        residuals(&duals, &ctx, &g, &mut jd);
        let eval = |p: &[f64; PARAMS]| {
            let mut o = vec![[0.0; OUT]; n];
            residuals(p, &ctx, &g, &mut o);
            o
        };
        let base = eval(&p);
        let mut worst = 0.0f64;
        for k in 0..PARAMS {
            let h = 1e-6;
            let (mut a, mut b) = (p, p);
            a[k] += h;
            b[k] -= h;
            let (fa, fb) = (eval(&a), eval(&b));
            for j in 0..n {
                for c in 0..OUT {
                    assert!((jd[j][c].re - base[j][c]).abs() < 1e-14);
                    let fd = (fa[j][c] - fb[j][c]) / (2.0 * h);
                    let err = (jd[j][c].eps[k] - fd).abs() / (1.0 + fd.abs());
                    worst = worst.max(err);
                }
            }
        }
        assert!(worst < 1e-6, "Jacobian vs central differences: {worst:e}");
    }

    #[test]
    fn an_isotropic_body_spins_at_constant_rate_and_zero_residual_has_derivatives() {
        // Equal second moments: a sphere; no correction: the ballistic guess's rotation exactly.
        let r = reference();
        let ctx = TossContext::new(&r, 0.011);
        let g = grid(ResidualFrame::Gripper, 5e-3);
        let mut p = [0.0; PARAMS];
        p[AXES] = 1.0;
        let duals: [Dual<PARAMS>; PARAMS] = std::array::from_fn(|k| Dual::var(p[k], k));
        let mut out = vec![[Dual::<PARAMS>::c(0.0); OUT]; g.t_s.len()];
        residuals(&duals, &ctx, &g, &mut out);
        // Up to RK4's error of a constant spin at 5 ms steps.
        for o in &out {
            for x in &o[3..] {
                assert!(x.re.abs() < 1e-6 && x.eps.iter().all(|e| e.is_finite()));
            }
        }
        // Without a reference spin, a correction δω turns the mock frame by δω·(t − t_s).
        let ctx = TossContext {
            w_g: Vector3::zeros(),
            ..ctx
        };
        residuals(&duals, &ctx, &g, &mut out);
        // No spin: the residual is exactly zero, its derivatives still finite.
        assert!(out.iter().all(|o| o[3..]
            .iter()
            .all(|x| x.re == 0.0 && x.eps.iter().all(|e| e.is_finite()))));
        let last = out.last().unwrap();
        for a in 0..3 {
            let d = last[3 + a].eps[DW + a];
            assert!((d - (0.6 - 0.011)).abs() < 1e-9, "∂rot/∂δω = {d}");
        }
    }
}
