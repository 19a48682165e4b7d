//! Exact free flight after release (the ground truth of every dataset).
//!
//! Translation of the CoM is closed-form ballistic motion (RK4 on a = g − k|v|v when quadratic
//! drag is enabled). Rotation integrates Euler's equations in the principal frame, gyroscopic
//! term included, with classical RK4 on (quaternion, body angular velocity). Rapier's integrator
//! is not used here: it carries a ½·g·t·dt position bias of millimetres.

use crate::config::FlightConfig;
use crate::math::gravity_world;
use crate::object::MassProperties;
use nalgebra::{Isometry3, Quaternion, UnitQuaternion, Vector3};
use serde::Serialize;

/// Object state at release, world (robot base) frame.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct FlightInit {
    /// CoM position.
    pub com_world: Vector3<f64>,
    /// CoM velocity.
    pub com_velocity_world: Vector3<f64>,
    /// Object frame orientation.
    pub orientation_world: UnitQuaternion<f64>,
    /// Angular velocity.
    pub angular_velocity_world: Vector3<f64>,
}

/// Where and when the object first touched the landing plane.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Landing {
    /// Time after release [s].
    pub t_s: f64,
    /// CoM at touchdown.
    pub com_world: Vector3<f64>,
    /// Object frame orientation at touchdown.
    pub orientation_world: UnitQuaternion<f64>,
}

/// Sampled flight: waypoints j = 1..n at t_j = j·T after release.
#[derive(Clone, Debug, Serialize)]
pub struct Flight {
    /// Waypoint times [s].
    pub t_s: Vec<f64>,
    /// CoM positions.
    pub com_world: Vec<Vector3<f64>>,
    /// Object frame orientations.
    pub orientation_world: Vec<UnitQuaternion<f64>>,
    /// CoM velocities.
    pub com_velocity_world: Vec<Vector3<f64>>,
    /// Angular velocities.
    pub angular_velocity_world: Vec<Vector3<f64>>,
    /// False for waypoints after landing (they repeat the touchdown state).
    pub valid: Vec<bool>,
    /// Touchdown, if it happened within the horizon.
    pub landing: Option<Landing>,
}

/// Inertial data the integrator needs, in the principal frame.
#[derive(Clone, Copy, Debug)]
struct Principal {
    moments: Vector3<f64>,
    /// Principal frame orientation in the object frame.
    axes_in_object: UnitQuaternion<f64>,
}

/// Integrator state: principal frame orientation in the world and body-frame angular velocity.
#[derive(Clone, Copy, Debug)]
struct RotState {
    q: Quaternion<f64>,
    w_body: Vector3<f64>,
}

fn rot_deriv(s: &RotState, i: &Vector3<f64>) -> RotState {
    let w = s.w_body;
    // Euler's equations, torque-free: I ω̇ = (I ω) × ω.
    let wdot = Vector3::new(
        (i.y - i.z) / i.x * w.y * w.z,
        (i.z - i.x) / i.y * w.z * w.x,
        (i.x - i.y) / i.z * w.x * w.y,
    );
    // q̇ = ½ q ⊗ (0, ω_body).
    let qdot = s.q * Quaternion::from_parts(0.0, w) * 0.5;
    RotState {
        q: qdot,
        w_body: wdot,
    }
}

fn rot_axpy(s: &RotState, d: &RotState, h: f64) -> RotState {
    RotState {
        q: s.q + d.q * h,
        w_body: s.w_body + d.w_body * h,
    }
}

fn rk4_rot(s: &RotState, i: &Vector3<f64>, h: f64) -> RotState {
    let k1 = rot_deriv(s, i);
    let k2 = rot_deriv(&rot_axpy(s, &k1, 0.5 * h), i);
    let k3 = rot_deriv(&rot_axpy(s, &k2, 0.5 * h), i);
    let k4 = rot_deriv(&rot_axpy(s, &k3, h), i);
    let q = s.q + (k1.q + k2.q * 2.0 + k3.q * 2.0 + k4.q) * (h / 6.0);
    let w = s.w_body + (k1.w_body + k2.w_body * 2.0 + k3.w_body * 2.0 + k4.w_body) * (h / 6.0);
    RotState {
        q: q.normalize(),
        w_body: w,
    }
}

/// Translational state (CoM position, velocity).
#[derive(Clone, Copy, Debug)]
struct TransState {
    p: Vector3<f64>,
    v: Vector3<f64>,
}

fn trans_step(s: &TransState, drag_per_m: f64, h: f64) -> TransState {
    let g = gravity_world();
    if drag_per_m == 0.0 {
        // Closed form, exact for any step.
        return TransState {
            p: s.p + s.v * h + 0.5 * g * h * h,
            v: s.v + g * h,
        };
    }
    let acc = |v: &Vector3<f64>| g - drag_per_m * v.norm() * v;
    let k1v = acc(&s.v);
    let k1p = s.v;
    let v2 = s.v + k1v * (0.5 * h);
    let k2v = acc(&v2);
    let k2p = v2;
    let v3 = s.v + k2v * (0.5 * h);
    let k3v = acc(&v3);
    let k3p = v3;
    let v4 = s.v + k3v * h;
    let k4v = acc(&v4);
    let k4p = v4;
    TransState {
        p: s.p + (k1p + 2.0 * k2p + 2.0 * k3p + k4p) * (h / 6.0),
        v: s.v + (k1v + 2.0 * k2v + 2.0 * k3v + k4v) * (h / 6.0),
    }
}

/// Full flight state.
#[derive(Clone, Copy, Debug)]
struct State {
    t: f64,
    tr: TransState,
    rot: RotState,
}

/// Free-flight integrator for one rigid body.
pub struct FlightIntegrator<'a> {
    mass: &'a MassProperties,
    principal: Principal,
    cfg: &'a FlightConfig,
}

impl<'a> FlightIntegrator<'a> {
    /// Integrator for a body with mass properties `mass`.
    pub fn new(mass: &'a MassProperties, cfg: &'a FlightConfig) -> Self {
        let axes = nalgebra::Rotation3::from_matrix_unchecked(mass.principal_axes_in_object);
        Self {
            mass,
            principal: Principal {
                moments: mass.principal_moments_kg_m2,
                axes_in_object: UnitQuaternion::from_rotation_matrix(&axes),
            },
            cfg,
        }
    }

    fn init_state(&self, init: &FlightInit) -> State {
        let q_pw = init.orientation_world * self.principal.axes_in_object;
        State {
            t: 0.0,
            tr: TransState {
                p: init.com_world,
                v: init.com_velocity_world,
            },
            rot: RotState {
                q: *q_pw.quaternion(),
                w_body: q_pw.inverse() * init.angular_velocity_world,
            },
        }
    }

    fn step(&self, s: &State, h: f64) -> State {
        State {
            t: s.t + h,
            tr: trans_step(&s.tr, self.cfg.drag_per_m, h),
            rot: rk4_rot(&s.rot, &self.principal.moments, h),
        }
    }

    fn orientation(&self, s: &State) -> UnitQuaternion<f64> {
        UnitQuaternion::new_unchecked(s.rot.q) * self.principal.axes_in_object.inverse()
    }

    fn object_pose(&self, s: &State) -> Isometry3<f64> {
        let r = self.orientation(s);
        let origin = s.tr.p - r * self.mass.com_in_object_m;
        crate::math::iso(origin, r)
    }

    fn angular_velocity_world(&self, s: &State) -> Vector3<f64> {
        UnitQuaternion::new_unchecked(s.rot.q) * s.rot.w_body
    }

    /// Integrate from `init`; `min_z` gives the lowest surface point for an object pose and
    /// `bounding_radius_m` bounds the surface's distance from the CoM (skips needless checks).
    pub fn run(
        &self,
        init: &FlightInit,
        min_z: impl Fn(&Isometry3<f64>) -> f64,
        bounding_radius_m: f64,
    ) -> Flight {
        self.run_from(
            init,
            0.0,
            |_| unreachable!("no waypoint before 0"),
            min_z,
            bounding_radius_m,
        )
    }

    /// Integrate from `init` at time `t_start_s` after release (the object left the hand
    /// then); the waypoints j·T at or before it take the held object's state from `held(t)`.
    pub fn run_from(
        &self,
        init: &FlightInit,
        t_start_s: f64,
        held: impl Fn(f64) -> FlightInit,
        min_z: impl Fn(&Isometry3<f64>) -> f64,
        bounding_radius_m: f64,
    ) -> Flight {
        let cfg = self.cfg;
        let n = (cfg.horizon_s * cfg.waypoint_rate_hz).round() as usize;
        let period = 1.0 / cfg.waypoint_rate_hz;
        let sub = (period / cfg.integration_dt_s).ceil().max(1.0) as usize;
        let h = period / sub as f64;
        let plane = cfg.landing_plane_z_m;
        let above = |st: &State| -> f64 {
            if st.tr.p.z - bounding_radius_m > plane {
                f64::INFINITY
            } else {
                min_z(&self.object_pose(st)) - plane
            }
        };
        let mut out = Flight {
            t_s: Vec::with_capacity(n),
            com_world: Vec::with_capacity(n),
            orientation_world: Vec::with_capacity(n),
            com_velocity_world: Vec::with_capacity(n),
            angular_velocity_world: Vec::with_capacity(n),
            valid: Vec::with_capacity(n),
            landing: None,
        };
        let mut s = self.init_state(init);
        s.t = t_start_s;
        for j in 1..=n {
            let t = j as f64 * period;
            if t <= t_start_s {
                let h = held(t);
                out.t_s.push(t);
                out.com_world.push(h.com_world);
                out.orientation_world.push(h.orientation_world);
                out.com_velocity_world.push(h.com_velocity_world);
                out.angular_velocity_world.push(h.angular_velocity_world);
                out.valid.push(true);
                continue;
            }
            // A whole waypoint interval, or the part of one after the object left the hand.
            let (sub, h) = if t_start_s == 0.0 || s.t != t_start_s {
                (sub, h)
            } else {
                let span = t - s.t;
                let k = (span / cfg.integration_dt_s).ceil().max(1.0) as usize;
                (k, span / k as f64)
            };
            if out.landing.is_none() {
                for _ in 0..sub {
                    let next = self.step(&s, h);
                    if above(&next) <= 0.0 {
                        // Bisect the touchdown time inside this step.
                        let (mut lo, mut hi) = (0.0, h);
                        for _ in 0..50 {
                            let mid = 0.5 * (lo + hi);
                            if above(&self.step(&s, mid)) > 0.0 {
                                lo = mid;
                            } else {
                                hi = mid;
                            }
                        }
                        s = self.step(&s, hi);
                        out.landing = Some(Landing {
                            t_s: s.t,
                            com_world: s.tr.p,
                            orientation_world: self.orientation(&s),
                        });
                        break;
                    }
                    s = next;
                }
            }
            out.t_s.push(t);
            out.com_world.push(s.tr.p);
            out.orientation_world.push(self.orientation(&s));
            out.com_velocity_world.push(s.tr.v);
            out.angular_velocity_world
                .push(self.angular_velocity_world(&s));
            out.valid.push(out.landing.is_none());
            if out.landing.is_none() {
                // Re-anchor on the waypoint clock so rounding of h·sub never accumulates.
                s.t = t;
            }
        }
        out
    }
}

/// Angular momentum about the CoM (world) and rotational kinetic energy for a state.
pub fn rotational_invariants(
    mass: &MassProperties,
    orientation_world: &UnitQuaternion<f64>,
    angular_velocity_world: &Vector3<f64>,
) -> (Vector3<f64>, f64) {
    let r = orientation_world.to_rotation_matrix();
    let i_world = r.matrix() * mass.inertia_com_object_kg_m2 * r.matrix().transpose();
    let l = i_world * angular_velocity_world;
    (l, 0.5 * angular_velocity_world.dot(&l))
}

#[cfg(test)]
mod tests;
