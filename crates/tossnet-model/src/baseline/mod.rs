//! Physics guesses from proprioception alone, the floor every learned model must clear.
//!
//! `Ballistic`: the object is assumed to leave with the end-effector's state — the twist of the
//! last 16 ms of the robot stream fitted by a straight line and evaluated at release — and to
//! fly ballistically while turning at the end-effector's angular velocity. It ignores the grasp
//! offset, the CoM and slip.
//!
//! `Analytical` (paper Sec. IV-B): Newton–Euler flight (Eq. 5) of the object with its
//! ground-truth mass, CoM and inertia, from the initial state it would have if the nominal grasp
//! had held rigidly until release: object pose = TCP pose at release ∘ nominal grasp, CoM
//! velocity = v_tcp + ω_tcp × (CoM − p_tcp), angular velocity = ω_tcp. Slip is what it misses.
//!
//! `Identified-Analytical`: the same Newton–Euler flight, but of the object the robot sensed —
//! mass, CoM (and inertia where the toss excited it; else constant spin) identified from the
//! window's raw F/T and robot streams (`identify`) — from the release state the robot senses:
//! the TCP twist fitted by a straight line over the last 16 ms of the stream and evaluated at
//! t = 0 (holding the last sample misses the TCP's acceleration), the object rigidly carried.
//! It knows nothing about the object beyond what the robot sensed.
//!
//! The learned baselines of Sec. IV-B live beside them: `mlp` (MLP, e-MLP), `gpr` (e-GPR),
//! `s2s` (AttenS2S, ConvS2S), and `run` trains and loads them as run directories.

pub mod gpr;
pub mod mlp;
pub mod run;
pub mod s2s;

use crate::data::features::{quat_wxyz, to_trajectory, OUT_DIM};
use crate::metrics::{toss_errors, TossErrors};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use tossnet_data::loader::TossData;
use tossnet_sim::flight::{FlightInit, FlightIntegrator};
use tossnet_sim::object::MassProperties;
use tossnet_sim::trajectory::mock_frame_trajectory;

pub use crate::data::features::Trajectory;

/// The constant-velocity ballistic guess from the end-effector release state sensed by the
/// line fit ([`sensed_release`]): the output of a TossNet with a zero residual (see
/// `features`; runs saved before the line fit: over the last sample instead).
pub fn ballistic(
    robot_t_s: &[f32],
    robot_pose: &[f32],
    robot_twist: &[f32],
    traj_t_s: &[f32],
) -> Trajectory {
    let r = sensed_release(robot_t_s, robot_pose, robot_twist);
    to_trajectory(&vec![0.0; traj_t_s.len() * OUT_DIM], traj_t_s, &r)
}

/// True trajectory and valid mask of toss row `i` of `data`.
pub fn truth(data: &TossData, i: usize) -> (Trajectory, Vec<bool>) {
    let p = data.traj_pos().row(i);
    let o = data.traj_rotvec().row(i);
    let valid = data.traj_valid().row(i).iter().map(|&v| v > 0.5).collect();
    let v3 = |x: &[f32], j: usize| {
        Vector3::new(x[3 * j] as f64, x[3 * j + 1] as f64, x[3 * j + 2] as f64)
    };
    (
        (0..data.traj_t_s.len())
            .map(|j| (v3(p, j), v3(o, j)))
            .collect(),
        valid,
    )
}

/// Per-toss errors of `predictions` (one per toss of `data`) against the recorded flights.
pub fn score(data: &TossData, predictions: &[Trajectory]) -> Vec<TossErrors> {
    predictions
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let (t, valid) = truth(data, i);
            toss_errors(&t, p, &valid)
        })
        .collect()
}

/// The ballistic guess for toss row `i` of `data`.
pub fn ballistic_of(data: &TossData, i: usize) -> Trajectory {
    ballistic(
        data.robot_t_s().row(i),
        data.robot_pose().row(i),
        data.robot_twist().row(i),
        &data.traj_t_s,
    )
}

/// Errors of the ballistic baseline on every toss of `data`.
pub fn evaluate_ballistic(data: &TossData) -> Vec<TossErrors> {
    (0..data.len())
        .map(|i| {
            let pred = ballistic_of(data, i);
            let (t, valid) = truth(data, i);
            toss_errors(&t, &pred, &valid)
        })
        .collect()
}

fn v3(a: &[f32]) -> Vector3<f64> {
    Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64)
}

/// The object's ground-truth mass properties stored with toss row `i`.
pub fn mass_properties(data: &TossData, i: usize) -> MassProperties {
    let inertia = data.inertia_com_object_kg_m2().row(i);
    MassProperties::from_mass_com_inertia(
        data.mass_kg().row(i)[0] as f64,
        v3(data.com_in_object_m().row(i)),
        Matrix3::from_row_slice(&inertia.iter().map(|&x| x as f64).collect::<Vec<_>>()),
    )
}

/// The Analytical baseline's release state of row `i`: the nominal grasp carried rigidly by the
/// TCP. Also returns the TCP orientation at release (it defines the mock frame).
pub fn analytical_init(data: &TossData, i: usize) -> (FlightInit, UnitQuaternion<f64>) {
    rigid_grasp_init(data, i, data.grasp_object_in_gripper().row(i))
}

/// The release state of row `i` if the object sat rigidly at `grasp` (object pose in the
/// gripper frame, x y z qw qx qy qz) in the TCP frame at release.
pub fn rigid_grasp_init(
    data: &TossData,
    i: usize,
    grasp: &[f32],
) -> (FlightInit, UnitQuaternion<f64>) {
    let tcp = data.release_tcp_pose().row(i);
    let tw = data.release_tcp_twist().row(i);
    let (p_tcp, r_tcp) = (v3(&tcp[..3]), quat_wxyz(&tcp[3..7]));
    let (v, w) = (v3(&tw[..3]), v3(&tw[3..6]));
    (
        grasp_state(
            &p_tcp,
            &r_tcp,
            &v,
            &w,
            grasp,
            &v3(data.com_in_object_m().row(i)),
        ),
        r_tcp,
    )
}

/// The state of an object held rigidly at `grasp` (object pose in the gripper frame, x y z qw
/// qx qy qz), its CoM at `com_in_object_m`, by a TCP at `p_tcp`, `r_tcp` moving with `v`, `w`:
/// the CoM at p + R·(g + R_g·c), moving with v + ω × (CoM − p), turning with ω.
pub fn grasp_state(
    p_tcp: &Vector3<f64>,
    r_tcp: &UnitQuaternion<f64>,
    v: &Vector3<f64>,
    w: &Vector3<f64>,
    grasp: &[f32],
    com_in_object_m: &Vector3<f64>,
) -> FlightInit {
    let r_obj = r_tcp * quat_wxyz(&grasp[3..7]);
    let origin = p_tcp + r_tcp * v3(&grasp[..3]);
    let com = origin + r_obj * com_in_object_m;
    FlightInit {
        com_world: com,
        com_velocity_world: v + w.cross(&(com - p_tcp)),
        orientation_world: r_obj,
        angular_velocity_world: *w,
    }
}

/// The recorded (true) release state of row `i` and the TCP orientation.
pub fn true_init(data: &TossData, i: usize) -> (FlightInit, UnitQuaternion<f64>) {
    let tcp = data.release_tcp_pose().row(i);
    (
        FlightInit {
            com_world: v3(data.release_com_world().row(i)),
            com_velocity_world: v3(data.release_com_velocity_world().row(i)),
            orientation_world: quat_wxyz(data.release_object_quat_world().row(i)),
            angular_velocity_world: v3(data.release_angular_velocity_world().row(i)),
        },
        quat_wxyz(&tcp[3..7]),
    )
}

/// Newton–Euler flight (the simulator's integrator and flight settings, landing ignored: the
/// metrics only score pre-landing waypoints) from `init`, in the mock frame of `tcp_rotation`.
pub fn flight_from(
    data: &TossData,
    i: usize,
    init: &FlightInit,
    tcp_rotation: &UnitQuaternion<f64>,
) -> Trajectory {
    let mass = mass_properties(data, i);
    let cfg = &data.manifest.sim_config.flight;
    let flight = FlightIntegrator::new(&mass, cfg).run(init, |_| f64::INFINITY, 0.0);
    let mock = mock_frame_trajectory(&flight, &init.orientation_world, tcp_rotation);
    mock.position.into_iter().zip(mock.rotvec).collect()
}

/// The Analytical baseline's trajectory for row `i`.
pub fn analytical(data: &TossData, i: usize) -> Trajectory {
    let (init, r_tcp) = analytical_init(data, i);
    flight_from(data, i, &init, &r_tcp)
}

/// When the object leaves an opening hand after the command at t = 0, as the robot knows it:
/// its gripper's latency (`grasp.open_latency_s`); 0 for an instant release. The fingers start
/// to move on the tick after the latency, and no pad pushes the object in that step: the
/// simulator records the separation one step later (11 ms on O_s for every rigid grasp), from a
/// state that has already fallen freely for that step (its velocity is the carry's plus g·dt, 9.8
/// mm/s at the 1 ms step). Carrying to the recorded 11 ms instead misses that g·dt: 5.8 mm
/// at 0.6 s.
pub fn nominal_separation_s(data: &TossData) -> f64 {
    let g = &data.manifest.sim_config.grasp;
    match g.release {
        tossnet_sim::config::Release::Instant => 0.0,
        tossnet_sim::config::Release::Open => g.open_latency_s,
    }
}

/// The rigid-grasp state `init` at t = 0 carried to `t_s` by a hand that keeps the release
/// twist (`v` of the TCP at `p_tcp`, `w`): the simulator's and the plan's follow-through.
pub fn carried(
    init: &FlightInit,
    p_tcp: &Vector3<f64>,
    v: &Vector3<f64>,
    w: &Vector3<f64>,
    t_s: f64,
) -> FlightInit {
    let turn = UnitQuaternion::from_scaled_axis(w * t_s);
    let arm = turn * (init.com_world - p_tcp);
    FlightInit {
        com_world: p_tcp + v * t_s + arm,
        com_velocity_world: v + w.cross(&arm),
        orientation_world: turn * init.orientation_world,
        angular_velocity_world: *w,
    }
}

/// Newton–Euler flight of `mass` from the rigid-grasp state `init` at t = 0, the object carried
/// by the hand's follow-through until `t_sep_s` (waypoints before it ride with the hand).
#[allow(clippy::too_many_arguments)]
pub fn carried_flight(
    data: &TossData,
    mass: &MassProperties,
    init: &FlightInit,
    p_tcp: &Vector3<f64>,
    v: &Vector3<f64>,
    w: &Vector3<f64>,
    tcp_rotation: &UnitQuaternion<f64>,
    t_sep_s: f64,
) -> Trajectory {
    let cfg = &data.manifest.sim_config.flight;
    let held = |t: f64| carried(init, p_tcp, v, w, t);
    let flight = FlightIntegrator::new(mass, cfg).run_from(
        &held(t_sep_s),
        t_sep_s,
        held,
        |_| f64::INFINITY,
        0.0,
    );
    let mock = mock_frame_trajectory(&flight, &init.orientation_world, tcp_rotation);
    mock.position.into_iter().zip(mock.rotvec).collect()
}

/// The Analytical baseline carried through the gripper's latency from the release state the
/// robot senses ([`sensed_release`]) instead of the recorded one: the true object at the nominal
/// grasp, as [`analytical_carried`], on the TCP pose and twist every sensed predictor starts
/// from. What a robot that knew its object exactly, and only its own state from its stream,
/// would predict; its gap to [`analytical_carried`] is what the sensed release state costs.
pub fn analytical_sensed(data: &TossData, i: usize) -> Trajectory {
    let r = sensed_release_of(data, i);
    let grasp = data.grasp_object_in_gripper().row(i);
    let init = grasp_state(
        &r.position,
        &r.orientation,
        &r.velocity,
        &r.angular_velocity,
        grasp,
        &v3(data.com_in_object_m().row(i)),
    );
    carried_flight(
        data,
        &mass_properties(data, i),
        &init,
        &r.position,
        &r.velocity,
        &r.angular_velocity,
        &r.orientation,
        nominal_separation_s(data),
    )
}

/// Errors of [`analytical_sensed`] on every toss of `data`.
pub fn evaluate_analytical_sensed(data: &TossData) -> Vec<TossErrors> {
    let pred: Vec<Trajectory> = (0..data.len())
        .map(|i| analytical_sensed(data, i))
        .collect();
    score(data, &pred)
}

/// The Analytical baseline carried through the gripper's latency (see
/// [`nominal_separation_s`]): what a robot that knows its gripper would predict.
pub fn analytical_carried(data: &TossData, i: usize) -> Trajectory {
    let (init, r_tcp) = analytical_init(data, i);
    let tcp = data.release_tcp_pose().row(i);
    let tw = data.release_tcp_twist().row(i);
    carried_flight(
        data,
        &mass_properties(data, i),
        &init,
        &v3(&tcp[..3]),
        &v3(&tw[..3]),
        &v3(&tw[3..6]),
        &r_tcp,
        nominal_separation_s(data),
    )
}

/// Errors of the latency-carried Analytical baseline on every toss of `data`.
pub fn evaluate_analytical_carried(data: &TossData) -> Vec<TossErrors> {
    let pred: Vec<Trajectory> = (0..data.len())
        .map(|i| analytical_carried(data, i))
        .collect();
    score(data, &pred)
}

/// The end-effector state at t = 0 sensed from the robot stream: the twist fitted by a
/// straight line over the samples of the last 16 ms and evaluated at 0
/// ([`ReleaseEstimate::LineFit`](crate::data::features::ReleaseEstimate)).
pub fn sensed_release(
    robot_t_s: &[f32],
    robot_pose: &[f32],
    robot_twist: &[f32],
) -> crate::data::features::Reference {
    crate::data::features::release_reference_with(
        crate::data::features::ReleaseEstimate::LineFit,
        robot_t_s,
        robot_pose,
        robot_twist,
    )
}

/// [`sensed_release`] of toss row `i` of `data`.
pub fn sensed_release_of(data: &TossData, i: usize) -> crate::data::features::Reference {
    sensed_release(
        data.robot_t_s().row(i),
        data.robot_pose().row(i),
        data.robot_twist().row(i),
    )
}

/// The Identified-Analytical trajectory of row `i` (`id` is reset and run on the row's
/// streams), or why the object could not be identified; with `carry` the object rides the
/// follow-through until [`nominal_separation_s`].
pub fn identified(
    data: &TossData,
    i: usize,
    id: &mut crate::identify::PayloadIdentifier,
    carry: bool,
) -> Result<Trajectory, crate::identify::IdentifyError> {
    let est = crate::identify::dataset::identify_row(id, data, i)?;
    let r = sensed_release_of(data, i);
    // The object frame is taken as the TCP frame at release; without an observed inertia the
    // object spins at constant ω (an isotropic inertia).
    let c_tcp = Vector3::from(est.com_in_tcp_m);
    let inertia = if est.inertia_observed {
        Matrix3::from_fn(|a, b| est.inertia_com_tcp_kg_m2[a][b])
    } else {
        Matrix3::identity() * 1e-4
    };
    let mass = MassProperties::from_mass_com_inertia(est.mass_kg, c_tcp, inertia);
    let arm = r.orientation * c_tcp;
    let init = FlightInit {
        com_world: r.position + arm,
        com_velocity_world: r.velocity + r.angular_velocity.cross(&arm),
        orientation_world: r.orientation,
        angular_velocity_world: r.angular_velocity,
    };
    let t_sep = if carry {
        nominal_separation_s(data)
    } else {
        0.0
    };
    Ok(carried_flight(
        data,
        &mass,
        &init,
        &r.position,
        &r.velocity,
        &r.angular_velocity,
        &r.orientation,
        t_sep,
    ))
}

/// Errors of the Identified-Analytical baseline on every toss of `data` (default
/// identification settings; `carry`: through the gripper's latency); a toss whose object could
/// not be identified falls back to the ballistic guess. Also returns how many fell back.
pub fn evaluate_identified(data: &TossData, carry: bool) -> (Vec<TossErrors>, usize) {
    use rayon::prelude::*;
    let cfg = crate::identify::IdentifyConfig::default();
    let pred: Vec<(Trajectory, bool)> = (0..data.len())
        .into_par_iter()
        .map_init(
            || crate::identify::dataset::identifier(data, &cfg),
            |id, i| match identified(data, i, id, carry) {
                Ok(t) => (t, false),
                Err(_) => (ballistic_of(data, i), true),
            },
        )
        .collect();
    let fell_back = pred.iter().filter(|p| p.1).count();
    let traj: Vec<Trajectory> = pred.into_iter().map(|p| p.0).collect();
    (score(data, &traj), fell_back)
}

/// Errors of the Analytical baseline on every toss of `data`.
pub fn evaluate_analytical(data: &TossData) -> Vec<TossErrors> {
    let pred: Vec<Trajectory> = (0..data.len()).map(|i| analytical(data, i)).collect();
    score(data, &pred)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::features::release_reference;

    #[test]
    fn ballistic_extrapolates_the_last_sample_to_release_then_falls() {
        // Last robot sample 2 ms before release at p with velocity v and spin w about z (the
        // twist constant over the fitted samples).
        let (p, v, w) = (
            Vector3::new(0.4, 0.1, 0.5),
            Vector3::new(1.0, 0.0, 2.0),
            3.0,
        );
        let t = [-0.004_f32, -0.002];
        let pose = [
            0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, p.x as f32, p.y as f32, p.z as f32, 1.0, 0.0, 0.0,
            0.0,
        ];
        let one = [v.x as f32, v.y as f32, v.z as f32, 0.0, 0.0, w as f32];
        let tw = [one, one].concat();
        let traj_t: Vec<f32> = (1..=60).map(|j| 0.01 * j as f32).collect();
        let pred = ballistic(&t, &pose, &tw, &traj_t);
        for (j, (pos, rv)) in pred.iter().enumerate() {
            let s = traj_t[j] as f64;
            let expect = p + v * (s + 0.002) + Vector3::new(0.0, 0.0, -9.80665 * 0.5 * s * s);
            assert!((pos - expect).norm() < 1e-6, "waypoint {j}");
            // Rotation about z only, continuous: angle = w (s + 0.002), even past π.
            assert!(
                (rv - Vector3::new(0.0, 0.0, w * (s + 0.002))).norm() < 1e-5,
                "waypoint {j}: {rv:?}"
            );
        }
    }

    /// The follow-through carry: a CoM 0.1 m off the TCP on a hand turning at 2 rad/s about z
    /// while moving at v stays on its circle around the moving TCP, with v + ω × arm.
    #[test]
    fn carried_state_rides_the_follow_through() {
        let (p, v, w) = (
            Vector3::new(0.5, 0.0, 0.3),
            Vector3::new(1.0, 0.0, 2.0),
            Vector3::new(0.0, 0.0, 2.0),
        );
        let init = FlightInit {
            com_world: p + Vector3::new(0.1, 0.0, 0.0),
            com_velocity_world: Vector3::zeros(),
            orientation_world: UnitQuaternion::identity(),
            angular_velocity_world: w,
        };
        let t = 0.25;
        let c = carried(&init, &p, &v, &w, t);
        let arm = Vector3::new(0.1 * (2.0 * t).cos(), 0.1 * (2.0 * t).sin(), 0.0);
        assert!((c.com_world - (p + v * t + arm)).norm() < 1e-12);
        assert!((c.com_velocity_world - (v + w.cross(&arm))).norm() < 1e-12);
        assert!((c.orientation_world.angle() - 2.0 * t).abs() < 1e-12);
    }

    /// The sensed release state fits a straight line to the last 16 ms of the twist: on a
    /// constant-acceleration stream it gives the velocity at t = 0 exactly, which the last
    /// sample (2 ms earlier) misses by a·2 ms.
    #[test]
    fn sensed_release_extrapolates_an_accelerating_twist() {
        let a = Vector3::new(20.0, -5.0, 10.0);
        let v0 = Vector3::new(1.5, 0.2, 2.0);
        let t: Vec<f32> = (0..20).map(|k| -0.002 - 0.002 * (19 - k) as f32).collect();
        let mut pose = Vec::new();
        let mut tw = Vec::new();
        for &tk in &t {
            let tk = tk as f64;
            let p = v0 * tk + a * (0.5 * tk * tk);
            pose.extend([p.x as f32, p.y as f32, p.z as f32, 1.0, 0.0, 0.0, 0.0]);
            let v = v0 + a * tk;
            tw.extend([v.x as f32, v.y as f32, v.z as f32, 0.0, 0.0, 0.0]);
        }
        let r = sensed_release(&t, &pose, &tw);
        assert!((r.velocity - v0).norm() < 1e-4, "{}", r.velocity);
        assert!(r.position.norm() < 1e-6, "{}", r.position);
        let last = release_reference(&t, &pose, &tw);
        assert!(((last.velocity - v0).norm() - a.norm() * 0.002).abs() < 1e-4);
    }
}
