//! One complete toss: plan → arm tracking → in-hand contact (rapier) → sensors → release →
//! exact flight → mock-frame trajectory.

use crate::config::{Release, SimConfig};
use crate::flight::{Flight, FlightInit, FlightIntegrator};
use crate::grasp::in_hand::{inertia_world, BodyState, Grasp, InHandSim};
use crate::grasp::StepCounts;
use crate::math::gravity_world;
use crate::object::ObjectSpec;
use crate::rng::Rng;
use crate::robot::arm::Arm;
use crate::robot::toss_plan::TossPlan;
use crate::robot::tracking::{realize, RealizedMotion};
use crate::robot::ToolStack;
use crate::sensor::ft::{true_reading, BodyMotion, FtSensor};
use crate::sensor::streams::{robot_stream, sample_times, sync_times, synchronize, RobotStream};
use crate::trajectory::{mock_frame_trajectory, MockTrajectory};
use nalgebra::{Isometry3, UnitQuaternion, Vector3, Vector6};

/// Everything recorded about one toss.
#[derive(Clone, Debug)]
pub struct TossRecord {
    /// The executed toss action.
    pub plan: TossPlan,
    /// Toss actions sampled before this one was feasible (rejected ones included).
    pub attempts: usize,
    /// Grip force [N].
    pub grip_force_n: f64,
    /// The nominal grasp (object pose in the gripper frame when grasped).
    pub grasp: Grasp,
    /// Object pose in the gripper frame when the toss motion starts (after the static hold).
    pub object_in_gripper_start: Isometry3<f64>,
    /// Object pose in the gripper frame at release.
    pub object_in_gripper_release: Isometry3<f64>,
    /// In-hand slip between motion start and release: translation [m].
    pub slip_translation_m: f64,
    /// In-hand slip between motion start and release: rotation angle [rad].
    pub slip_rotation_rad: f64,
    /// Realised TCP pose at release.
    pub tcp_pose_release: Isometry3<f64>,
    /// Realised TCP twist at release [v; ω].
    pub tcp_twist_release: Vector6<f64>,
    /// Object state at release, the open command at t = 0 (the start of the flight with the
    /// instant release).
    pub release: FlightInit,
    /// When the object left the hand after the command [s] (0 with the instant release).
    pub separation_t_s: f64,
    /// Object state then: the start of the flight.
    pub separation: FlightInit,
    /// Whether an opening pad touched the object again after it had first let go.
    pub recontact: bool,
    /// The finger opening the gripper reports at the open command [m]: the pads' distance,
    /// quantized to `sensor.gripper_position_resolution_m` (the 2F-85's 8-bit register).
    pub gripper_width_m: f64,
    /// Robot state stream.
    pub robot: RobotStream,
    /// F/T stream time stamps [s].
    pub ft_t_s: Vec<f64>,
    /// F/T stream readings (sensor frame) [N, N·m].
    pub ft: Vec<[f64; 6]>,
    /// Residual F/T bias of this toss.
    pub ft_bias: Vector6<f64>,
    /// F/T stamps after the open command (> 0), `sensor.ft_after_s` of them at the stream's
    /// rate, on the window's sample grid [s].
    pub ft_after_t_s: Vec<f64>,
    /// F/T readings then: the hand following through, the object until it left [N, N·m].
    pub ft_after: Vec<[f64; 6]>,
    /// Synchronized stream time stamps.
    pub sync_t_s: Vec<f64>,
    /// Synchronized stream: pose 7 + twist 6 + wrench 6.
    pub sync: Vec<[f64; 19]>,
    /// Ground-truth flight (absolute CoM and object orientation).
    pub flight: Flight,
    /// Flight in the mock-frame parameterization.
    pub mock: MockTrajectory,
}

/// Why a toss could not be simulated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TossError {
    /// No feasible toss action found.
    #[error("no feasible toss after {attempts} attempts; last rejection: {last_reason}")]
    Unreachable {
        /// Attempts made.
        attempts: usize,
        /// The last reason.
        last_reason: String,
    },
    /// The grasp dropped the object in several feasible toss motions.
    #[error("the grasp dropped the object in {drops} toss motions")]
    Dropped {
        /// Drops.
        drops: usize,
    },
}

/// Toss motions a grasp may drop the object in before it is given up.
pub const MAX_DROPS: usize = 3;

/// Distance the object may move in the hand before it counts as dropped [m].
pub const DROP_DISTANCE_M: f64 = 0.03;

/// The arm motion and in-hand simulation of one accepted toss, before sensing.
pub struct InHandRun {
    /// Realised arm motion at the physics rate.
    pub motion: RealizedMotion,
    /// Object state at every physics tick.
    pub object: Vec<BodyState>,
    /// How the object left the hand.
    pub separation: Separation,
    /// The pads' inner-face distance at the open command [m] (the object's width across the
    /// grasp, as the gripper's finger position shows it).
    pub finger_gap_m: f64,
    /// Physics steps (motion and opening) rapier solved and the stick fast path carried.
    pub steps: StepCounts,
}

/// The object leaving the hand: at the command (instant release) or when the opening
/// fingers' last contact ended.
#[derive(Clone, Debug)]
pub struct Separation {
    /// Time the last pad contact ended, after the open command at t = 0 [s] (0: instant).
    pub t_s: f64,
    /// Object state then: the start of the flight.
    pub state: BodyState,
    /// Object states at the ticks k·dt (k ≥ 1) from the command to separation, held or dragged.
    pub held: Vec<BodyState>,
    /// Whether a pad touched the object again after a first loss of contact while opening.
    pub recontact: bool,
}

/// The hand after the open command: it follows through at its release twist [v; ω] (a screw
/// motion at constant world twist) while the fingers open.
pub fn follow_through(release: &Isometry3<f64>, twist: &Vector6<f64>, t_s: f64) -> Isometry3<f64> {
    let v = twist.fixed_rows::<3>(0).into_owned();
    let w = twist.fixed_rows::<3>(3).into_owned();
    let turn = UnitQuaternion::from_scaled_axis(w * t_s);
    Isometry3::from_parts(
        (release.translation.vector + v * t_s).into(),
        turn * release.rotation,
    )
}

/// Longest the opening may take before the object counts as still held [s].
pub const MAX_OPENING_S: f64 = 0.2;

/// Simulate one toss of `object` held by `grasp` with `grip_force_n`.
pub fn simulate_toss(
    cfg: &SimConfig,
    object: &ObjectSpec,
    grasp: &Grasp,
    grip_force_n: f64,
    rng: &mut Rng,
) -> Result<TossRecord, TossError> {
    let tool = ToolStack::from_config(&cfg.robot);
    let arm = Arm::from_config(&cfg.robot);
    let dt = cfg.grasp.dt_s;
    let mut last_reason = String::new();
    let mut found = None;
    let mut attempts = 0;
    let mut drops = 0;
    while attempts < cfg.toss.max_attempts {
        attempts += 1;
        let mut plan = TossPlan::sample(&cfg.toss, &arm, rng);
        plan.duration_s = (plan.duration_s / dt).round() * dt;
        let motion = match realize(&plan, &arm, &cfg.robot, dt, cfg.grasp.settle_s) {
            Ok(m) => m,
            Err(r) => {
                last_reason = r.reason;
                continue;
            }
        };
        let Some(run) = run_in_hand_until_drop(cfg, object, grasp, grip_force_n, motion) else {
            // The object left the fingers: dropped, not tossed. A grasp that drops repeatedly
            // is too weak for tossing; the caller picks another grasp or grip force.
            drops += 1;
            last_reason = "object dropped from the grasp during the toss".into();
            if drops >= MAX_DROPS {
                return Err(TossError::Dropped { drops });
            }
            continue;
        };
        found = Some((plan, run));
        break;
    }
    let Some((plan, run)) = found else {
        return Err(TossError::Unreachable {
            attempts,
            last_reason,
        });
    };
    Ok(record(
        cfg,
        &tool,
        object,
        grasp,
        grip_force_n,
        plan,
        attempts,
        run,
        rng,
    ))
}

/// Simulate one toss along a given plan (the applications' aimed tosses): nothing is
/// resampled, so a plan the arm cannot track, or a toss that drops the object, is an error.
/// With the same plan and `rng` state it is the toss [`simulate_toss`] would record.
pub fn simulate_planned_toss(
    cfg: &SimConfig,
    object: &ObjectSpec,
    grasp: &Grasp,
    grip_force_n: f64,
    mut plan: TossPlan,
    rng: &mut Rng,
) -> Result<TossRecord, TossError> {
    let tool = ToolStack::from_config(&cfg.robot);
    let arm = Arm::from_config(&cfg.robot);
    let dt = cfg.grasp.dt_s;
    plan.duration_s = (plan.duration_s / dt).round() * dt;
    let motion = realize(&plan, &arm, &cfg.robot, dt, cfg.grasp.settle_s).map_err(|r| {
        TossError::Unreachable {
            attempts: 1,
            last_reason: r.reason,
        }
    })?;
    let run = run_in_hand_until_drop(cfg, object, grasp, grip_force_n, motion)
        .ok_or(TossError::Dropped { drops: 1 })?;
    Ok(record(
        cfg,
        &tool,
        object,
        grasp,
        grip_force_n,
        plan,
        1,
        run,
        rng,
    ))
}

/// Run rapier along the realised arm motion; the object state is read at every tick. Panics
/// only if an opening hand still touches the object [`MAX_OPENING_S`] after the command (use
/// [`run_in_hand_until_drop`] where that must be an outcome, as `simulate_toss` does).
pub fn run_in_hand(
    cfg: &SimConfig,
    object: &ObjectSpec,
    grasp: &Grasp,
    grip_force_n: f64,
    motion: RealizedMotion,
) -> InHandRun {
    simulate_in_hand(cfg, object, grasp, grip_force_n, motion, f64::INFINITY).expect(
        "with no drop limit only an opening hand still touching the object after MAX_OPENING_S fails",
    )
}

/// Like [`run_in_hand`], but None as soon as the object has moved [`DROP_DISTANCE_M`] in the hand.
pub fn run_in_hand_until_drop(
    cfg: &SimConfig,
    object: &ObjectSpec,
    grasp: &Grasp,
    grip_force_n: f64,
    motion: RealizedMotion,
) -> Option<InHandRun> {
    simulate_in_hand(cfg, object, grasp, grip_force_n, motion, DROP_DISTANCE_M)
}

fn simulate_in_hand(
    cfg: &SimConfig,
    object: &ObjectSpec,
    grasp: &Grasp,
    grip_force_n: f64,
    motion: RealizedMotion,
    drop_m: f64,
) -> Option<InHandRun> {
    let mut sim = InHandSim::new(object, grasp, grip_force_n, &cfg.grasp, &motion.tcp_pose[0]);
    let mut states = Vec::with_capacity(motion.len());
    states.push(sim.object_state());
    let nominal = grasp.object_in_gripper.translation.vector;
    for (k, pose) in motion.tcp_pose.iter().enumerate().skip(1) {
        sim.step_with_twist(pose, &motion.tcp_twist[k]);
        let s = sim.object_state();
        if k % 50 == 0 || k + 1 == motion.len() {
            let rel = pose.inverse() * s.pose_world;
            if (rel.translation.vector - nominal).norm() > drop_m {
                return None;
            }
        }
        states.push(s);
    }
    let finger_gap_m = sim.finger_gap_m();
    let separation = match cfg.grasp.release {
        Release::Instant => {
            sim.release();
            Separation {
                t_s: 0.0,
                state: *states.last().expect("at least one tick"),
                held: Vec::new(),
                recontact: false,
            }
        }
        Release::Open => open_hand(cfg, &mut sim, &motion)?,
    };
    Some(InHandRun {
        motion,
        object: states,
        separation,
        finger_gap_m,
        steps: sim.step_counts(),
    })
}

/// The open release: the hand follows through at its release twist; after the latency both
/// fingers move away; the flight starts at the first tick after the last pad contact, once the
/// pads have cleared the object by [`OPEN_CLEARANCE_M`]. None if it is still touched after
/// [`MAX_OPENING_S`].
fn open_hand(cfg: &SimConfig, sim: &mut InHandSim, motion: &RealizedMotion) -> Option<Separation> {
    let g = &cfg.grasp;
    let dt = motion.dt_s;
    let n = motion.len();
    let (release, twist) = (motion.tcp_pose[n - 1], motion.tcp_twist[n - 1]);
    let latency_ticks = (g.open_latency_s / dt).round() as usize;
    let mut held = Vec::new();
    let (mut last_contact, mut lost, mut recontact) = (0usize, false, false);
    for k in 1..=((MAX_OPENING_S / dt).round() as usize) {
        if k == latency_ticks + 1 {
            sim.open(g.open_speed_m_s);
        }
        sim.step_with_twist(&follow_through(&release, &twist, k as f64 * dt), &twist);
        let state = sim.object_state();
        held.push(state);
        if sim.in_contact() {
            recontact |= lost;
            last_contact = k;
        } else if k > latency_ticks {
            lost = true;
            if sim.opened_m() > OPEN_CLEARANCE_M {
                let t = last_contact + 1;
                held.truncate(t);
                return Some(Separation {
                    t_s: t as f64 * dt,
                    state: held.pop().expect("the tick after the last contact"),
                    held,
                    recontact,
                });
            }
        }
    }
    None
}

/// How far the fingers open before the object is taken to have left the hand [m]: a pad that
/// has not touched it by then would need the object to move toward it faster than it opens.
pub const OPEN_CLEARANCE_M: f64 = 0.003;

/// `x` rounded to a multiple of `step` (unchanged for `step` ≤ 0).
fn quantize(x: f64, step: f64) -> f64 {
    if step > 0.0 {
        (x / step).round() * step
    } else {
        x
    }
}

/// True F/T reading of every physics step: gripper inertial wrench + the object's Newton–Euler
/// wrench from its simulated motion (so slip shows up), in the sensor frame.
///
/// Entry k (k ≥ 1) is the wrench at the midpoint t_k − dt/2 of the step ending at tick k, every
/// part of it at that one instant: rapier's velocity change over the step is the object's
/// acceleration at the midpoint (to O(dt²)), so the hand's pose, the lever arms, the angular
/// velocities and the rotation into the sensor frame are taken there too (the TCP's
/// accelerations are its own velocity changes over the step). Entry 0 is the grasp at rest
/// holding the object's weight. The series' times are therefore t0 − dt/2 + k·dt
/// ([`FT_SERIES_OFFSET_STEPS`]). Why: a reading that rotates a force of t − dt/2 into the sensor
/// frame of t is no instant's wrench; a linear identification of the held object cannot fit it
/// with any latency (revision 3: ideal sensors gave a median CoM error of 0.66 mm on the unseen
/// objects, 0.11 mm once consistent, 2026-12-24).
pub fn true_ft_series(tool: &ToolStack, object: &ObjectSpec, run: &InHandRun) -> Vec<Vector6<f64>> {
    let m = &run.motion;
    let dt = m.dt_s;
    let n = m.len();
    let sensor_in_tcp = tool.sensor_in_tcp();
    let mut out = Vec::with_capacity(n);
    // At rest before the first step: the grasp holds the object's weight.
    let gripper = tool.gripper_motion(
        &m.tcp_pose[0],
        &m.tcp_twist[0].fixed_rows::<3>(3).into_owned(),
        &m.tcp_acceleration[0],
        &m.tcp_angular_acceleration[0],
    );
    let held = (
        -object.mass.mass_kg * gravity_world(),
        Vector3::zeros(),
        run.object[0].com_world,
    );
    out.push(true_reading(
        &(m.tcp_pose[0] * sensor_in_tcp),
        &gripper,
        Some(held),
    ));
    for k in 1..n {
        let (p0, p1) = (&m.tcp_pose[k - 1], &m.tcp_pose[k]);
        let tcp = midpoint_pose(p0, p1);
        let w = 0.5 * (m.tcp_twist[k - 1].fixed_rows::<3>(3) + m.tcp_twist[k].fixed_rows::<3>(3));
        let gripper = tool.gripper_motion(
            &tcp,
            &w,
            &m.tcp_acceleration[k],
            &m.tcp_angular_acceleration[k],
        );
        let obj = midpoint_motion(object, &run.object[k - 1], &run.object[k], dt);
        let (fo, to) = obj.required_wrench();
        out.push(true_reading(
            &(tcp * sensor_in_tcp),
            &gripper,
            Some((fo, to, obj.com)),
        ));
    }
    out
}

/// Where the true F/T series of [`true_ft_series`] stands on the physics ticks: entry k is the
/// wrench at t0 + (k + this)·dt.
pub const FT_SERIES_OFFSET_STEPS: f64 = -0.5;

/// The pose halfway between two ticks' poses (translation averaged, rotation slerped).
fn midpoint_pose(p0: &Isometry3<f64>, p1: &Isometry3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        (0.5 * (p0.translation.vector + p1.translation.vector)).into(),
        p0.rotation.slerp(&p1.rotation, 0.5),
    )
}

/// The object's motion at the midpoint of the step from state `s0` to `s1`: its accelerations
/// the velocity changes over the step, its CoM, angular velocity and orientation halfway.
fn midpoint_motion(object: &ObjectSpec, s0: &BodyState, s1: &BodyState, dt: f64) -> BodyMotion {
    BodyMotion {
        com: 0.5 * (s0.com_world + s1.com_world),
        acceleration: (s1.com_velocity_world - s0.com_velocity_world) / dt,
        angular_velocity: 0.5 * (s0.angular_velocity_world + s1.angular_velocity_world),
        angular_acceleration: (s1.angular_velocity_world - s0.angular_velocity_world) / dt,
        inertia_world: inertia_world(
            object,
            &s0.pose_world.rotation.slerp(&s1.pose_world.rotation, 0.5),
        ),
        mass_kg: object.mass.mass_kg,
    }
}

/// The F/T sample times after the open command: the window's sample grid continued (its
/// phase from the window's stamps, the jitter averaging out), with fresh jitter.
fn ft_after_times(window_t: &[f64], sc: &crate::config::SensorConfig, rng: &mut Rng) -> Vec<f64> {
    let n_after = (sc.ft_after_s * sc.ft_rate_hz).round() as usize;
    let period = 1.0 / sc.ft_rate_hz;
    let n = window_t.len();
    let last = window_t
        .iter()
        .enumerate()
        .map(|(k, t)| t + (n - 1 - k) as f64 * period)
        .sum::<f64>()
        / n.max(1) as f64;
    (1..=n_after)
        .map(|j| (last + j as f64 * period + rng.range(-sc.ft_jitter_s, sc.ft_jitter_s)).max(1e-9))
        .collect()
}

/// The true F/T reading of the physics steps after the open command, each at its midpoint
/// (k − ½)·dt for k = 1 … until `sensor.ft_after_s` (and a step beyond, for the
/// interpolation), continuing [`true_ft_series`]: the gripper on the hand's
/// follow-through (a constant twist: the TCP origin unaccelerated, the gripper's CoM
/// centripetally), and the object's Newton–Euler wrench while a pad still held it — from its
/// states in the opening hand — then nothing. The fingers' own motion as they open is not in
/// the gripper's rigid model (a real 2F-85's fingers add a transient).
pub fn true_ft_after(
    tool: &ToolStack,
    object: &ObjectSpec,
    run: &InHandRun,
    cfg: &SimConfig,
) -> Vec<Vector6<f64>> {
    let m = &run.motion;
    let dt = m.dt_s;
    let n = m.len();
    let ticks = (cfg.sensor.ft_after_s / dt).ceil() as usize + 2;
    let (release, twist) = (m.tcp_pose[n - 1], m.tcp_twist[n - 1]);
    let w = twist.fixed_rows::<3>(3).into_owned();
    let sensor_in_tcp = tool.sensor_in_tcp();
    let sep = &run.separation;
    let sep_tick = (sep.t_s / dt).round() as usize;
    let state = |k: usize| -> &BodyState {
        if k == 0 {
            &run.object[n - 1]
        } else {
            &sep.held[k - 1]
        }
    };
    (1..=ticks)
        .map(|k| {
            // The step's midpoint, as in the window's series.
            let tcp = follow_through(&release, &twist, (k as f64 - 0.5) * dt);
            let gripper = tool.gripper_motion(&tcp, &w, &Vector3::zeros(), &Vector3::zeros());
            let held = (k < sep_tick).then(|| {
                let obj = midpoint_motion(object, state(k - 1), state(k), dt);
                let (fo, to) = obj.required_wrench();
                (fo, to, obj.com)
            });
            true_reading(&(tcp * sensor_in_tcp), &gripper, held)
        })
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn record(
    cfg: &SimConfig,
    tool: &ToolStack,
    object: &ObjectSpec,
    grasp: &Grasp,
    grip_force_n: f64,
    plan: TossPlan,
    attempts: usize,
    run: InHandRun,
    rng: &mut Rng,
) -> TossRecord {
    let arm = Arm::from_config(&cfg.robot);
    let m = &run.motion;
    let n = m.len();
    let sc = &cfg.sensor;
    let settle_ticks = ((cfg.grasp.settle_s / m.dt_s).round() as usize).min(n - 1);

    // Sensors.
    let robot_t = sample_times(sc.window_s, sc.robot_rate_hz, sc.robot_jitter_s, rng);
    let robot = robot_stream(
        m,
        &arm,
        &robot_t,
        sc.joint_position_noise_rad,
        sc.joint_velocity_noise_rad_s,
        rng,
    );
    let truth = true_ft_series(tool, object, &run);
    let sensor = FtSensor::new(sc, rng);
    let ft_t = sample_times(sc.window_s, sc.ft_rate_hz, sc.ft_jitter_s, rng);
    let tare_ticks = 1..settle_ticks.max(2);
    // The series' entries stand half a step before the ticks (see `true_ft_series`).
    let series_t0 = m.t0_s + FT_SERIES_OFFSET_STEPS * m.dt_s;
    let ft = sensor.measure(&truth, series_t0, m.dt_s, &ft_t, tare_ticks.clone(), rng);
    // The stream after the command, from its own generator (forked without advancing `rng`,
    // so every other draw of the toss is what it was before the stream was recorded on).
    let (ft_after_t_s, ft_after) = {
        let mut fork = rng.clone();
        let mut after_rng = Rng::derive(fork.next_u64(), 0xaf7e_12ff);
        let after_truth = true_ft_after(tool, object, &run, cfg);
        let mut all = truth.clone();
        all.extend(after_truth);
        let t = ft_after_times(&ft_t, sc, &mut after_rng);
        let w = sensor.measure(&all, series_t0, m.dt_s, &t, tare_ticks, &mut after_rng);
        (t, w)
    };
    let sync_t = sync_times(sc.window_s, sc.sync_rate_hz);
    let sync = synchronize(&robot, &ft_t, &ft, &sync_t);

    // Release and slip.
    let tcp_release = m.tcp_pose[n - 1];
    let obj_release = run.object[n - 1];
    let start_rel = m.tcp_pose[settle_ticks].inverse() * run.object[settle_ticks].pose_world;
    let release_rel = tcp_release.inverse() * obj_release.pose_world;
    let slip_t = (release_rel.translation.vector - start_rel.translation.vector).norm();
    let slip_r = release_rel.rotation.angle_to(&start_rel.rotation);
    let init = |b: &BodyState| FlightInit {
        com_world: b.com_world,
        com_velocity_world: b.com_velocity_world,
        orientation_world: b.pose_world.rotation,
        angular_velocity_world: b.angular_velocity_world,
    };
    let release = init(&obj_release);

    // Flight from the separation (the command itself with the instant release); the waypoints
    // before it are the object in the opening hand.
    let sep = &run.separation;
    let sep_tick = (sep.t_s / m.dt_s).round() as usize;
    let flight = FlightIntegrator::new(&object.mass, &cfg.flight).run_from(
        &init(&sep.state),
        sep.t_s,
        |t| {
            let k = (t / m.dt_s).round() as usize;
            init(if k >= sep_tick {
                &sep.state
            } else {
                &sep.held[k - 1]
            })
        },
        |p| object.min_z_world(p),
        object.bounding_radius_m(),
    );
    let mock = mock_frame_trajectory(&flight, &release.orientation_world, &tcp_release.rotation);
    TossRecord {
        plan,
        attempts,
        grip_force_n,
        grasp: grasp.clone(),
        object_in_gripper_start: start_rel,
        object_in_gripper_release: release_rel,
        slip_translation_m: slip_t,
        slip_rotation_rad: slip_r,
        tcp_pose_release: tcp_release,
        tcp_twist_release: m.tcp_twist[n - 1],
        release,
        separation_t_s: sep.t_s,
        separation: init(&sep.state),
        recontact: sep.recontact,
        gripper_width_m: quantize(run.finger_gap_m, sc.gripper_position_resolution_m),
        robot,
        ft_t_s: ft_t,
        ft,
        ft_bias: sensor.bias(),
        ft_after_t_s,
        ft_after,
        sync_t_s: sync_t,
        sync,
        flight,
        mock,
    }
}
