//! Physics of the in-hand phase and the wrist F/T sensor, against closed forms.
#![allow(clippy::needless_range_loop)] // parallel arrays indexed by physics tick

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3, Vector6};
use tossnet_sim::grasp::in_hand::{inertia_world, Grasp, InHandSim};
use tossnet_sim::math::{gravity_world, rotation_between};
use tossnet_sim::object::{ObjectLibrary, ObjectSpec};
use tossnet_sim::rng::Rng;
use tossnet_sim::robot::arm::Arm;
use tossnet_sim::robot::toss_plan::TossPlan;
use tossnet_sim::robot::tracking::{realize, RealizedMotion};
use tossnet_sim::robot::ToolStack;
use tossnet_sim::sensor::ft::{true_reading, BodyMotion};
use tossnet_sim::toss::{run_in_hand, true_ft_series};
use tossnet_sim::SimConfig;

/// A one-part test object: `part` is the part's TOML (shape, sizes, density, friction).
fn one_part(name: &str, part: &str) -> ObjectSpec {
    let toml = format!(
        "[[objects]]\nname = \"{name}\"\nset = \"seen\"\ndescription = \"test {name}\"\n\
         [[objects.parts]]\n{part}"
    );
    ObjectLibrary::from_toml_str(&toml, "test.toml")
        .expect("test object")
        .objects
        .remove(0)
}

/// A 40 × 60 × 100 mm block of 1000 kg/m³ (0.24 kg) with Coulomb μ = `mu` against the pads.
fn block(mu: f64) -> ObjectSpec {
    one_part(
        "block",
        &format!(
            "shape = \"box\"\nhalf_extents_m = [0.02, 0.03, 0.05]\ndensity_kg_m3 = 1000.0\n\
             friction = {mu}\n"
        ),
    )
}

/// Grasp across the block's x faces (width 40 mm), centred on its CoM, approach along object z.
fn centred_grasp() -> Grasp {
    Grasp::across_object_x(0.04)
}

/// A motion that holds the gripper still at `pose` for `n` ticks.
fn hold(pose: Isometry3<f64>, n: usize, dt: f64) -> RealizedMotion {
    RealizedMotion {
        dt_s: dt,
        t0_s: -((n - 1) as f64) * dt,
        q: vec![[0.0; 6]; n],
        qd: vec![[0.0; 6]; n],
        tcp_pose: vec![pose; n],
        tcp_twist: vec![Vector6::zeros(); n],
        tcp_acceleration: vec![Vector3::zeros(); n],
        tcp_angular_acceleration: vec![Vector3::zeros(); n],
    }
}

/// The hand of [`approach_down`] moving at the constant velocity `v` for `n` ticks.
fn carried_at(v: Vector3<f64>, n: usize, dt: f64) -> RealizedMotion {
    let mut motion = hold(approach_down(), n, dt);
    for k in 0..n {
        let t = k as f64 * dt;
        motion.tcp_pose[k] = Isometry3::from_parts(
            Translation3::from(approach_down().translation.vector + v * t),
            approach_down().rotation,
        );
        motion.tcp_twist[k] = Vector6::new(v.x, v.y, v.z, 0.0, 0.0, 0.0);
    }
    motion
}

/// The arm motion of the first toss the default sampler draws with `seed` that the arm can
/// track.
fn sampled_toss_motion(cfg: &SimConfig, seed: u64) -> RealizedMotion {
    let arm = Arm::from_config(&cfg.robot);
    let mut rng = Rng::new(seed);
    loop {
        let plan = TossPlan::sample(&cfg.toss, &arm, &mut rng);
        if let Ok(m) = realize(&plan, &arm, &cfg.robot, cfg.grasp.dt_s, cfg.grasp.settle_s) {
            return m;
        }
    }
}

/// The defaults (the stick fast path carries a held object while its load is well inside the
/// pads' friction) and the same with rapier solving every step: a physics test holds for both.
fn both_paths() -> [(&'static str, SimConfig); 2] {
    let mut every_step = SimConfig::default();
    every_step.grasp.stick_margin = 0.0;
    [
        ("stick fast path", SimConfig::default()),
        ("rapier every step", every_step),
    ]
}

/// Gripper pose with its approach axis (z) pointing straight down.
fn approach_down() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.4, 0.1, 0.5),
        rotation_between(&Vector3::z(), &(-Vector3::z())),
    )
}

#[test]
fn object_held_still_reads_its_weight() {
    for (path, cfg) in both_paths() {
        eprintln!("{path}:");
        object_held_still_reads_its_weight_with(&cfg);
    }
}

fn object_held_still_reads_its_weight_with(cfg: &SimConfig) {
    let cfg = cfg.clone();
    let tool = ToolStack::from_config(&cfg.robot);
    let obj = block(0.8);
    // A tilted hold so that force and torque have components on every sensor axis.
    let tilt = UnitQuaternion::from_euler_angles(0.4, -0.3, 0.8);
    let pose = Isometry3::from_parts(
        Translation3::new(0.4, 0.1, 0.5),
        tilt * approach_down().rotation,
    );
    let run = run_in_hand(
        &cfg,
        &obj,
        &centred_grasp(),
        50.0,
        hold(pose, 400, cfg.grasp.dt_s),
    );
    let ft = true_ft_series(&tool, &obj, &run);
    let mean: Vector6<f64> = ft[200..].iter().sum::<Vector6<f64>>() / (ft.len() - 200) as f64;
    // Closed form: the tool (gripper + object) weighs on the sensor; torque of each weight about it.
    let sensor = pose * tool.sensor_in_tcp();
    let s = sensor.translation.vector;
    let g = gravity_world();
    let (mg, mo) = (tool.gripper_mass_kg, obj.mass.mass_kg);
    let c_g = pose * nalgebra::Point3::from(tool.gripper_com_in_tcp_m);
    let c_o = run.object.last().unwrap().com_world;
    let f_world = (mg + mo) * g;
    let t_world = (c_g.coords - s).cross(&(mg * g)) + (c_o - s).cross(&(mo * g));
    let f = sensor.rotation.inverse() * f_world;
    let t = sensor.rotation.inverse() * t_world;
    let weight = (mg + mo) * 9.80665;
    eprintln!(
        "static: mean {:.4?} expected F {:.4?} T {:.5?}",
        mean.as_slice(),
        f.as_slice(),
        t.as_slice()
    );
    for i in 0..3 {
        assert!(
            (mean[i] - f[i]).abs() < 1e-3 * weight,
            "F{i}: {} vs {}",
            mean[i],
            f[i]
        );
        assert!(
            (mean[3 + i] - t[i]).abs() < 1e-4,
            "T{i}: {} vs {}",
            mean[3 + i],
            t[i]
        );
    }
    assert!((f.norm() - weight).abs() < 1e-12);
}

#[test]
fn slip_starts_when_required_friction_exceeds_mu_times_grip() {
    for (path, cfg) in both_paths() {
        eprintln!("{path}:");
        slip_starts_when_required_friction_exceeds_mu_times_grip_with(&cfg);
    }
}

fn slip_starts_when_required_friction_exceeds_mu_times_grip_with(cfg: &SimConfig) {
    // Hanging from the pads (approach down): friction on two pads must carry the weight m·g.
    // Coulomb capacity is 2·μ·F_grip. Below it the object slides out; above it holds.
    let cfg = cfg.clone();
    let mu = 0.5;
    let obj = block(mu);
    let weight = obj.mass.mass_kg * 9.80665;
    let slide = |capacity_over_weight: f64| {
        let grip = capacity_over_weight * weight / (2.0 * mu);
        let run = run_in_hand(
            &cfg,
            &obj,
            &centred_grasp(),
            grip,
            hold(approach_down(), 301, cfg.grasp.dt_s),
        );
        let start = run.object[0].com_world;
        (run.object.last().unwrap().com_world - start).norm()
    };
    let held_well = slide(2.0);
    let held = slide(1.25);
    let slipped = slide(0.8);
    let dropped = slide(0.3);
    eprintln!("slip: 2x {held_well:.2e} 1.25x {held:.2e} 0.8x {slipped:.3} 0.3x {dropped:.3} m");
    assert!(held_well < 2e-4, "2× capacity moved {held_well} m");
    assert!(held < 5e-4, "1.25× capacity moved {held} m");
    // Net downward acceleration g·(1 − capacity/weight): 0.2·g over 0.3 s ≈ 9 cm.
    assert!(slipped > 0.03, "0.8× capacity moved only {slipped} m");
    assert!(dropped > 0.2, "0.3× capacity moved only {dropped} m");
}

#[test]
fn rigid_grasp_ft_equals_newton_euler_of_gripper_plus_object() {
    for (path, cfg) in both_paths() {
        eprintln!("{path}:");
        rigid_grasp_ft_equals_newton_euler_of_gripper_plus_object_with(&cfg);
    }
}

fn rigid_grasp_ft_equals_newton_euler_of_gripper_plus_object_with(cfg: &SimConfig) {
    // With a grip that cannot slip, the simulated F/T must equal the Newton–Euler wrench of the
    // gripper and the object moving rigidly with the hand, computed here from the arm motion only.
    let cfg = cfg.clone();
    let tool = ToolStack::from_config(&cfg.robot);
    let obj = block(3.0);
    let motion = sampled_toss_motion(&cfg, 5);
    let run = run_in_hand(&cfg, &obj, &centred_grasp(), 200.0, motion);
    let ft = true_ft_series(&tool, &obj, &run);
    let m = &run.motion;
    let k0 = (cfg.grasp.settle_s / m.dt_s) as usize;
    // Object pose in the hand once settled: from then on it is rigidly attached.
    let in_hand = m.tcp_pose[k0].inverse() * run.object[k0].pose_world;
    let com_in_tcp = in_hand * nalgebra::Point3::from(obj.mass.com_in_object_m);
    let mut max_slip: f64 = 0.0;
    let mut sim = Vec::new();
    let mut model = Vec::new();
    for k in k0 + 1..m.len() {
        // Entry k of the series is the wrench at the step's midpoint (`true_ft_series`).
        let (p0, p1) = (&m.tcp_pose[k - 1], &m.tcp_pose[k]);
        let tcp = &Isometry3::from_parts(
            (0.5 * (p0.translation.vector + p1.translation.vector)).into(),
            p0.rotation.slerp(&p1.rotation, 0.5),
        );
        let w = 0.5 * (m.tcp_twist[k - 1].fixed_rows::<3>(3) + m.tcp_twist[k].fixed_rows::<3>(3));
        let (a, alpha) = (m.tcp_acceleration[k], m.tcp_angular_acceleration[k]);
        let body = |r: Vector3<f64>, mass: f64, inertia: Matrix3<f64>| BodyMotion {
            com: tcp.translation.vector + r,
            acceleration: a + alpha.cross(&r) + w.cross(&w.cross(&r)),
            angular_velocity: w,
            angular_acceleration: alpha,
            inertia_world: inertia,
            mass_kg: mass,
        };
        let rot = tcp.rotation.to_rotation_matrix().into_inner();
        let gripper = body(
            tcp.rotation * tool.gripper_com_in_tcp_m,
            tool.gripper_mass_kg,
            rot * tool.gripper_inertia_tcp_kg_m2 * rot.transpose(),
        );
        let o = body(
            tcp.rotation * com_in_tcp.coords,
            obj.mass.mass_kg,
            inertia_world(&obj, &(tcp.rotation * in_hand.rotation)),
        );
        let (fo, to) = o.required_wrench();
        let expect = true_reading(
            &(tcp * tool.sensor_in_tcp()),
            &gripper,
            Some((fo, to, o.com)),
        );
        sim.push(ft[k]);
        model.push(expect);
        let rel = m.tcp_pose[k].inverse() * run.object[k].pose_world;
        max_slip = max_slip.max((rel.translation.vector - in_hand.translation.vector).norm());
    }
    // Compare 10 ms means: the contact solver adds kHz chatter (the object rattles by microns
    // in the pads), which a real sensor's bandwidth and our optional filter remove.
    let (mut err_f, mut sig_f, mut err_t, mut sig_t) = (0.0, 0.0, 0.0, 0.0);
    let blocks: Vec<(Vector6<f64>, Vector6<f64>)> = sim
        .chunks_exact(10)
        .zip(model.chunks_exact(10))
        .map(|(a, b)| {
            (
                a.iter().sum::<Vector6<f64>>() / 10.0,
                b.iter().sum::<Vector6<f64>>() / 10.0,
            )
        })
        .collect();
    for (a, b) in &blocks {
        let d = a - b;
        err_f += d.fixed_rows::<3>(0).norm_squared();
        err_t += d.fixed_rows::<3>(3).norm_squared();
        sig_f += b.fixed_rows::<3>(0).norm_squared();
        sig_t += b.fixed_rows::<3>(3).norm_squared();
    }
    let n = blocks.len() as f64;
    let (rms_f, rms_t) = ((err_f / n).sqrt(), (err_t / n).sqrt());
    let (sf, st) = ((sig_f / n).sqrt(), (sig_t / n).sqrt());
    eprintln!("rigid grasp: force RMS err {rms_f:.4} N of {sf:.3} N, torque {rms_t:.5} of {st:.4} N·m, slip {max_slip:.2e} m");
    assert!(max_slip < 2e-4, "grasp slipped {max_slip} m");
    assert!(
        rms_f < 0.01 * sf,
        "force RMS error {rms_f} N vs signal {sf} N"
    );
    assert!(
        rms_t < 0.01 * st,
        "torque RMS error {rms_t} N·m vs signal {st} N·m"
    );
}

/// A solid sphere of radius 35 mm and 1100 kg/m³ (0.198 kg) with Coulomb μ = 0.8 on the pads.
fn ball() -> ObjectSpec {
    one_part(
        "ball",
        "shape = \"sphere\"\nradius_m = 0.035\ndensity_kg_m3 = 1100.0\nfriction = 0.8\n",
    )
}

#[test]
fn torsional_pad_friction_sticks_below_its_bound_and_slides_at_it() {
    // The gripper spins up about its own closing axis at α = 100 rad/s² around a ball centred
    // between the pads. Two point contacts on that axis exert no torque about it, so without
    // patch friction the ball does not turn. With patches of radius a the pads resist spin with
    // up to τ_max = 2·(2/3)·μ·F·a: the ball follows the gripper while I·α < τ_max, and slides
    // otherwise, accelerating at exactly τ_max / I (Coulomb sliding).
    let obj = ball();
    let inertia = obj.mass.inertia_com_object_kg_m2[(1, 1)];
    let (mu, grip, alpha) = (0.8, 20.0, 100.0);
    let base = approach_down();
    let axis = base.rotation * Vector3::y();
    for (path, base_cfg) in both_paths() {
        let spin_rate = |a_m: f64| {
            let mut cfg = base_cfg.clone();
            cfg.grasp.pad_patch_radius_m = a_m;
            let dt = cfg.grasp.dt_s;
            let mut motion = hold(base, 201, dt);
            for k in 0..motion.tcp_pose.len() {
                let t = k as f64 * dt;
                let turn = UnitQuaternion::from_axis_angle(
                    &nalgebra::Unit::new_normalize(axis),
                    0.5 * alpha * t * t,
                );
                motion.tcp_pose[k] = Isometry3::from_parts(base.translation, turn * base.rotation);
                let w = axis * alpha * t;
                motion.tcp_twist[k] = Vector6::new(0.0, 0.0, 0.0, w.x, w.y, w.z);
                motion.tcp_angular_acceleration[k] = axis * alpha;
            }
            let grasp = Grasp {
                object_in_gripper: Isometry3::identity(),
                width_m: 0.07,
            };
            let run = run_in_hand(&cfg, &obj, &grasp, grip, motion);
            // Least-squares slope of the ball's spin over the last 150 ms.
            let pts: Vec<(f64, f64)> = (50..run.object.len())
                .map(|k| {
                    (
                        k as f64 * dt,
                        run.object[k].angular_velocity_world.dot(&axis),
                    )
                })
                .collect();
            let n = pts.len() as f64;
            let (mt, mw) = pts
                .iter()
                .fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
            let num: f64 = pts.iter().map(|p| (p.0 - mt) * (p.1 - mw)).sum();
            let den: f64 = pts.iter().map(|p| (p.0 - mt).powi(2)).sum();
            let held = (run.object.last().unwrap().com_world - run.object[0].com_world).norm();
            (num / den, held)
        };
        let bound = |a_m: f64| 2.0 * (2.0 / 3.0) * mu * grip * a_m / inertia;
        let (off, _) = spin_rate(0.0);
        let (stick, held) = spin_rate(0.003);
        let sliding_a = 0.0003;
        let (slide, _) = spin_rate(sliding_a);
        eprintln!(
        "{path}: spin-up of the ball [rad/s²]: no patch {off:.2}, a = 3 mm {stick:.2} (gripper {alpha}), \
         a = 0.3 mm {slide:.2} (τ_max/I = {:.2}); CoM moved {held:.1e} m",
        bound(sliding_a)
    );
        assert!(bound(0.003) > alpha && bound(sliding_a) < 0.8 * alpha);
        assert!(
            off.abs() < 0.02 * alpha,
            "point contacts turned the ball at {off}"
        );
        assert!(
            (stick - alpha).abs() < 0.01 * alpha,
            "sticking ball spun up at {stick}"
        );
        assert!(
            (slide - bound(sliding_a)).abs() < 0.03 * bound(sliding_a),
            "sliding ball spun up at {slide}, Coulomb bound {}",
            bound(sliding_a)
        );
        assert!(held < 5e-4, "the ball's CoM moved {held} m");
    }
}

#[test]
fn each_pad_presses_with_the_grip_force_at_rest() {
    // Statics with the closing axis horizontal: friction carries the weight, and each pad's
    // normal force, read back from the contact impulses, is the grip force. rapier solves
    // every step (the fast path would leave the impulses of the step before it).
    let [_, (_, cfg)] = both_paths();
    for grip in [25.0, 80.0] {
        let mut sim = InHandSim::new(
            &block(0.8),
            &centred_grasp(),
            grip,
            &cfg.grasp,
            &approach_down(),
        );
        for _ in 0..200 {
            sim.step(&approach_down());
        }
        let [a, b] = sim.pad_normal_forces_n();
        eprintln!("grip {grip} N: pad normal forces {a:.3} / {b:.3} N");
        for f in [a, b] {
            assert!(
                (f - grip).abs() < 0.01 * grip,
                "pad force {f} N, grip {grip} N"
            );
        }
    }
}

/// A gripper starting from `base` at rest, then accelerating at `a` [m/s²] while turning
/// about world z at α [rad/s²], both from `start_tick` on; exact twist and accelerations.
fn constant_acceleration(
    base: Isometry3<f64>,
    a: Vector3<f64>,
    alpha_z: f64,
    start_tick: usize,
    n: usize,
    dt: f64,
) -> RealizedMotion {
    let mut m = hold(base, n, dt);
    for k in start_tick..n {
        let t = (k - start_tick) as f64 * dt;
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5 * alpha_z * t * t);
        m.tcp_pose[k] = Isometry3::from_parts(
            Translation3::from(base.translation.vector + 0.5 * a * t * t),
            turn * base.rotation,
        );
        let v = a * t;
        m.tcp_twist[k] = Vector6::new(v.x, v.y, v.z, 0.0, 0.0, alpha_z * t);
        m.tcp_acceleration[k] = a;
        m.tcp_angular_acceleration[k] = Vector3::new(0.0, 0.0, alpha_z);
    }
    m
}

/// A wooden cylinder (r 30 mm, half-height 50 mm, 0.20 kg, μ 0.6): held across its curved side
/// it chattered with rigid pads (95 % of the `cylinder_wood` tosses had F/T jumps above 5 N).
fn wood_cylinder() -> ObjectSpec {
    one_part(
        "cylinder",
        "shape = \"cylinder\"\nradius_m = 0.03\nhalf_height_m = 0.05\ndensity_kg_m3 = 700.0\n\
         friction = 0.6\n",
    )
}

fn cylinder_grasp() -> Grasp {
    Grasp {
        width_m: 0.06,
        ..centred_grasp()
    }
}

#[test]
fn a_rigidly_held_object_leaves_with_the_hands_analytic_twist() {
    for (path, cfg) in both_paths() {
        eprintln!("{path}:");
        a_rigidly_held_object_leaves_with_the_hands_analytic_twist_with(&cfg);
    }
}

fn a_rigidly_held_object_leaves_with_the_hands_analytic_twist_with(cfg: &SimConfig) {
    // rapier moves the kinematic hand at each step's mean twist, v(t − dt/2); the object must
    // still leave with the hand's exact twist carried to its CoM: v + ω × (c − p), ω.
    let cfg = cfg.clone();
    let dt = cfg.grasp.dt_s;
    let a = Vector3::new(12.0, -5.0, 20.0);
    let alpha = 25.0;
    for obj in [block(3.0), wood_cylinder()] {
        let grasp = if obj.name == "block" {
            centred_grasp()
        } else {
            cylinder_grasp()
        };
        // 150 ms of acceleration: the hand reaches 3.9 m/s and 3.8 rad/s, a fast toss.
        let motion = constant_acceleration(approach_down(), a, alpha, 50, 201, dt);
        let run = run_in_hand(&cfg, &obj, &grasp, 200.0, motion);
        let m = &run.motion;
        let k = m.len() - 1;
        let s = &run.object[k];
        let v = m.tcp_twist[k].fixed_rows::<3>(0).into_owned();
        let w = m.tcp_twist[k].fixed_rows::<3>(3).into_owned();
        let carry = v + w.cross(&(s.com_world - m.tcp_pose[k].translation.vector));
        let dv = (s.com_velocity_world - carry).norm();
        let dw = (s.angular_velocity_world - w).norm();
        // Without the correction the lag is |a + α × r|·dt/2 ≈ 12 mm/s and α·dt/2 = 12 mrad/s.
        eprintln!(
            "{}: release |Δv| {:.3} mm/s, |Δω| {:.4} rad/s",
            obj.name,
            dv * 1e3,
            dw
        );
        assert!(
            dv < 5e-4,
            "{}: CoM velocity {dv} m/s off the analytic carry",
            obj.name
        );
        assert!(
            dw < 5e-3,
            "{}: angular velocity {dw} rad/s off the hand's",
            obj.name
        );
    }
}

#[test]
fn a_held_cylinder_gives_a_smooth_ft_reading_under_a_constant_acceleration_carry() {
    for (path, cfg) in both_paths() {
        eprintln!("{path}:");
        a_held_cylinder_gives_a_smooth_ft_reading_under_a_constant_acceleration_carry_with(&cfg);
    }
}

fn a_held_cylinder_gives_a_smooth_ft_reading_under_a_constant_acceleration_carry_with(
    cfg: &SimConfig,
) {
    // A constant-acceleration carry: once the start's transient has died out the true wrench
    // is constant, so consecutive 1 kHz readings may differ by no more than a sensor's noise
    // (σ 0.06 N); near-rigid 10 kHz contacts made jumps of ~110 N on this cylinder.
    let cfg = cfg.clone();
    let tool = ToolStack::from_config(&cfg.robot);
    let obj = wood_cylinder();
    let a = Vector3::new(12.0, -5.0, 20.0);
    let motion = constant_acceleration(approach_down(), a, 0.0, 50, 351, cfg.grasp.dt_s);
    let run = run_in_hand(&cfg, &obj, &cylinder_grasp(), 60.0, motion);
    let ft = true_ft_series(&tool, &obj, &run);
    let after = 150; // 100 ms after the acceleration started
    let jump = ft[after..]
        .windows(2)
        .map(|w| (w[1] - w[0]).fixed_rows::<3>(0).norm())
        .fold(0.0, f64::max);
    // And the mean is the Newton–Euler force of the tool and object, m (a − g), in the sensor.
    let mean: Vector6<f64> = ft[after..].iter().sum::<Vector6<f64>>() / (ft.len() - after) as f64;
    let sensor = run.motion.tcp_pose[after] * tool.sensor_in_tcp();
    let f = sensor.rotation.inverse()
        * ((tool.gripper_mass_kg + obj.mass.mass_kg) * (gravity_world() - a));
    let err = (mean.fixed_rows::<3>(0) - f).norm();
    eprintln!(
        "constant-acceleration carry: largest force jump {jump:.4} N, mean force off by {err:.4} N"
    );
    assert!(jump < 0.1, "force jumped by {jump} N between samples");
    assert!(err < 0.01 * f.norm(), "mean force {err} N off m(a − g)");
}

#[test]
fn opening_fingers_move_at_the_set_speed() {
    // After `open`, the moving finger retracts along the closing axis at the opening speed and
    // the fixed pad steps back by the same distance: 30 steps at 0.1 m/s are 3.0 mm each.
    let cfg = SimConfig::default();
    let pose = approach_down();
    let mut sim = InHandSim::new(&block(0.8), &centred_grasp(), 40.0, &cfg.grasp, &pose);
    for _ in 0..100 {
        sim.step(&pose);
    }
    let y0 = sim.finger_in_gripper().translation.y;
    sim.open(0.1);
    for _ in 0..30 {
        sim.step(&pose);
    }
    let moved = sim.finger_in_gripper().translation.y - y0;
    eprintln!(
        "finger moved {moved:.5} m, fixed pad {:.5} m in 30 ms at 0.1 m/s",
        sim.opened_m()
    );
    assert!((sim.opened_m() - 0.003).abs() < 1e-6);
    assert!(
        (moved - 0.003).abs() < 0.02 * 0.003,
        "finger moved {moved} m"
    );
    assert!(!sim.in_contact(), "the open pads still touch the block");
}

#[test]
fn an_opening_hand_lets_go_after_its_latency_with_the_object_carried_until_then() {
    // The hand moves at a constant 1.5 m/s; the open command at t = 0 is followed by the
    // latency (10 ms), then the fingers part at 0.15 m/s. The block, pressed by 40 N until the
    // fingers move, stays carried through the latency and leaves within a tick or two of the
    // fingers starting, with the hand's velocity (gravity has at most those ticks to act).
    let cfg = SimConfig::default();
    let g = &cfg.grasp;
    let v = Vector3::new(1.2, 0.3, 0.85);
    let motion = carried_at(v, 101, g.dt_s);
    let run = run_in_hand(&cfg, &block(0.8), &centred_grasp(), 40.0, motion);
    let sep = &run.separation;
    eprintln!(
        "separation at {:.4} s, |v − v_hand| {:.2} mm/s, recontact {}",
        sep.t_s,
        (sep.state.com_velocity_world - v).norm() * 1e3,
        sep.recontact
    );
    assert!(sep.t_s > g.open_latency_s && sep.t_s <= g.open_latency_s + 2.5 * g.dt_s);
    // Held through the latency: every held state moves with the hand.
    for h in &sep.held[..(g.open_latency_s / g.dt_s) as usize - 1] {
        assert!((h.com_velocity_world - v).norm() < 1e-3);
    }
    assert!((sep.state.com_velocity_world - v).norm() < 9.80665 * 2.5 * g.dt_s);
    assert!(!sep.recontact);
}

#[test]
fn the_finger_gap_is_the_held_objects_width_then_opens_with_both_fingers() {
    // Held: the pads' inner faces are the grasp width apart, less the contacts' ~0.1 mm
    // penetration per side. Opening 30 ms at 0.1 m/s: each finger 3 mm, the gap 6 mm more.
    let cfg = SimConfig::default();
    let pose = approach_down();
    let grasp = centred_grasp();
    let mut sim = InHandSim::new(&block(0.8), &grasp, 40.0, &cfg.grasp, &pose);
    for _ in 0..100 {
        sim.step(&pose);
    }
    let held = sim.finger_gap_m();
    eprintln!("finger gap {held:.6} m, grasp width {:.6} m", grasp.width_m);
    assert!(
        held <= grasp.width_m + 1e-6 && held > grasp.width_m - 5e-4,
        "{held}"
    );
    sim.open(0.1);
    for _ in 0..30 {
        sim.step(&pose);
    }
    let open = sim.finger_gap_m();
    assert!(
        (open - held - 0.006).abs() < 0.02 * 0.006,
        "opened by {}",
        open - held
    );
}

#[test]
fn the_reading_after_the_command_carries_the_object_until_it_leaves_then_the_gripper_alone() {
    // The hand of the test above (1.5 m/s, no rotation) follows through unaccelerated: the
    // sensor carries (m_gripper + m_block)·g while a pad holds the block, m_gripper·g once it
    // has left — a drop of the block's weight at the separation tick.
    let cfg = SimConfig::default();
    let g = &cfg.grasp;
    let v = Vector3::new(1.2, 0.3, 0.85);
    let motion = carried_at(v, 101, g.dt_s);
    let object = block(0.8);
    let run = run_in_hand(&cfg, &object, &centred_grasp(), 40.0, motion);
    let tool = ToolStack::from_config(&cfg.robot);
    let after = tossnet_sim::toss::true_ft_after(&tool, &object, &run, &cfg);
    let sep_tick = (run.separation.t_s / g.dt_s).round() as usize;
    assert_eq!(
        after.len(),
        (cfg.sensor.ft_after_s / g.dt_s).ceil() as usize + 2
    );
    // The sensor frame's rotation is the hand's (sensor axes = TCP axes).
    let r_inv = approach_down().rotation.inverse();
    let weight = |m: f64| r_inv * (m * gravity_world());
    let (mg, mo) = (cfg.robot.gripper_mass_kg, object.mass.mass_kg);
    for (i, w) in after.iter().enumerate() {
        let k = i + 1;
        let f = Vector3::new(w[0], w[1], w[2]);
        if k >= sep_tick {
            assert!((f - weight(mg)).norm() < 1e-9, "tick {k}: {f:?}");
        } else if k + 1 < sep_tick {
            // Held (the block's velocity within 1 mm/s of the hand's per tick: ±0.25 N).
            assert!(
                (f - weight(mg + mo)).norm() < 0.05 * mo * 9.80665 + 0.25,
                "tick {k}: {f:?}"
            );
        }
    }
}

#[test]
fn a_held_object_moves_with_the_hand_to_within_what_the_identification_resolves() {
    for (path, cfg) in both_paths() {
        eprintln!("{path}:");
        a_held_object_moves_with_the_hand_to_within_what_the_identification_resolves_with(&cfg);
    }
}

fn a_held_object_moves_with_the_hand_to_within_what_the_identification_resolves_with(
    cfg: &SimConfig,
) {
    // The payload identification (tossnet-model's identify/) models the held object as rigidly
    // attached to the hand. The object's Newton–Euler wrench about the sensor, from its
    // simulated motion, against that of the same object rigidly carried by the hand, in
    // 41-tick (41 ms, the identification's ±20 ms smoothing) means, through a whole sampled
    // toss: what is left is the contact solver's rattle, not averaged out at 41 ms (measured
    // 2026-12-24: at most 0.35 mN·m and 2 mN on this 0.24 kg block, mostly 0.02–0.2 mN·m,
    // with no trend through the throw), against ~3 mN·m per mm of CoM under the throw's
    // 10–15 m/s². A softer grasp, or a solver that lets the object turn in the hand, fails.
    let cfg = cfg.clone();
    let tool = ToolStack::from_config(&cfg.robot);
    let obj = block(0.8);
    let motion = sampled_toss_motion(&cfg, 5);
    let run = run_in_hand(&cfg, &obj, &centred_grasp(), 50.0, motion);
    let m = &run.motion;
    let dt = m.dt_s;
    let k0 = (cfg.grasp.settle_s / dt) as usize;
    let in_hand = m.tcp_pose[k0].inverse() * run.object[k0].pose_world;
    let com_in_tcp = in_hand * nalgebra::Point3::from(obj.mass.com_in_object_m);
    // The rigid CoM's velocity at tick j (its acceleration over a step is the velocity change,
    // as rapier's is for the simulated object).
    let rigid_com = |j: usize| m.tcp_pose[j] * com_in_tcp;
    let rigid_velocity = |j: usize| {
        let w = m.tcp_twist[j].fixed_rows::<3>(3).into_owned();
        m.tcp_twist[j].fixed_rows::<3>(0).into_owned()
            + w.cross(&(rigid_com(j).coords - m.tcp_pose[j].translation.vector))
    };
    let mut diff = Vec::new();
    let mut max_turn: f64 = 0.0;
    for k in k0 + 1..m.len() {
        let (o, o0) = (&run.object[k], &run.object[k - 1]);
        let w = m.tcp_twist[k].fixed_rows::<3>(3).into_owned();
        let w0 = m.tcp_twist[k - 1].fixed_rows::<3>(3).into_owned();
        let rigid = BodyMotion {
            com: rigid_com(k).coords,
            acceleration: (rigid_velocity(k) - rigid_velocity(k - 1)) / dt,
            angular_velocity: w,
            angular_acceleration: (w - w0) / dt,
            inertia_world: inertia_world(&obj, &(m.tcp_pose[k].rotation * in_hand.rotation)),
            mass_kg: obj.mass.mass_kg,
        };
        let simulated = BodyMotion {
            com: o.com_world,
            acceleration: (o.com_velocity_world - o0.com_velocity_world) / dt,
            angular_velocity: o.angular_velocity_world,
            angular_acceleration: (o.angular_velocity_world - o0.angular_velocity_world) / dt,
            inertia_world: inertia_world(&obj, &o.pose_world.rotation),
            mass_kg: obj.mass.mass_kg,
        };
        let s = (m.tcp_pose[k] * tool.sensor_in_tcp()).translation.vector;
        let about_sensor = |b: &BodyMotion| {
            let (f, t) = b.required_wrench();
            let t = t + (b.com - s).cross(&f);
            Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z)
        };
        diff.push(about_sensor(&simulated) - about_sensor(&rigid));
        let rel = (m.tcp_pose[k] * in_hand).inverse() * o.pose_world;
        max_turn = max_turn.max(rel.rotation.angle());
    }
    let (mut worst_f, mut worst_t): (f64, f64) = (0.0, 0.0);
    for w in diff.windows(41) {
        let mean = w.iter().sum::<Vector6<f64>>() / 41.0;
        worst_f = worst_f.max(mean.fixed_rows::<3>(0).norm());
        worst_t = worst_t.max(mean.fixed_rows::<3>(3).norm());
    }
    eprintln!(
        "held vs rigid, 41 ms means: force {worst_f:.2e} N, torque {:.3} mN·m; turn in the hand {:.3} mrad",
        1e3 * worst_t,
        1e3 * max_turn
    );
    assert!(worst_t < 5e-4, "torque {worst_t} N·m off a rigid carry");
    assert!(worst_f < 5e-3, "force {worst_f} N off a rigid carry");
    assert!(max_turn < 2e-3, "turned {max_turn} rad in the hand");
}

#[test]
fn a_free_object_integrated_in_the_moving_hand_frame_stays_an_inertial_free_fall() {
    // With the pads gone, the hand frame's inertial forces alone move the object: it must
    // follow the world's free fall (at rest at the start: no turn, c0 + ½·g·t²) while the hand
    // accelerates and turns through a whole sampled toss, first order in the step.
    let mut cfg = SimConfig::default();
    cfg.grasp.frame = tossnet_sim::config::InHandFrame::Hand;
    let obj = block(0.8);
    let motion = sampled_toss_motion(&cfg, 5);
    let n = motion.len().min(400);
    let errors = |steps_per_tick: usize| {
        let mut c = cfg.clone();
        c.grasp.dt_s = motion.dt_s / steps_per_tick as f64;
        let mut sim = InHandSim::new(&obj, &centred_grasp(), 50.0, &c.grasp, &motion.tcp_pose[0]);
        let start = sim.object_state();
        sim.release();
        for k in 1..n {
            // Sub-ticks on the motion's straight-line / slerp interpolation and linear twist.
            for j in 1..=steps_per_tick {
                let s = j as f64 / steps_per_tick as f64;
                let (p0, p1) = (&motion.tcp_pose[k - 1], &motion.tcp_pose[k]);
                let pose = Isometry3::from_parts(
                    (p0.translation.vector.lerp(&p1.translation.vector, s)).into(),
                    p0.rotation.slerp(&p1.rotation, s),
                );
                let twist = motion.tcp_twist[k - 1].lerp(&motion.tcp_twist[k], s);
                sim.step_with_twist(&pose, &twist);
            }
        }
        let end = sim.object_state();
        let t = (n - 1) as f64 * motion.dt_s;
        let com = start.com_world + 0.5 * gravity_world() * t * t;
        (
            (end.com_world - com).norm(),
            (end.com_velocity_world - gravity_world() * t).norm(),
            end.angular_velocity_world.norm(),
            end.pose_world.rotation.angle_to(&start.pose_world.rotation),
        )
    };
    let (e1, e2) = (errors(1), errors(2));
    eprintln!("1 ms: {e1:?}; 0.5 ms: {e2:?}");
    // The hand moved far and turned: the object left it by much more than the errors.
    let travel =
        (motion.tcp_pose[n - 1].translation.vector - motion.tcp_pose[0].translation.vector).norm();
    assert!(travel > 0.05, "hand moved only {travel} m");
    // Measured 2026-12-24: 0.29 mm, 1.8 mm/s, 0.5 mrad/s, 0.07 mrad at 1 ms; half the
    // position and velocity error at 0.5 ms; the spin stays at rapier's f32 floor (~1 mrad/s)
    // while the object turns relative to the hand at the hand's rate.
    for e in [e1, e2] {
        assert!(
            e.0 < 1e-3 && e.1 < 5e-3 && e.2 < 5e-3 && e.3 < 1e-3,
            "free fall off: {e:?}"
        );
    }
    assert!(
        e2.0 < 0.6 * e1.0 && e2.1 < 0.6 * e1.1,
        "not first order: {e1:?} then {e2:?}"
    );
}

#[test]
fn the_hand_frames_inertial_loads_turn_rapiers_equations_into_the_inertial_newton_euler_ones() {
    // An independent check of `hand_frame_loads`: a body under a contact force F and torque τ
    // obeys m c̈ = F + m g and d/dt(I ω) = τ in the world. Seen from a frame that accelerates and
    // turns (origin o(t), rotation R(t), both smooth and arbitrary), its CoM c' = Rᵀ(c − o) and
    // relative spin w = Rᵀ(ω − Ω) change, by central differences of the world motion, exactly
    // as rapier's equations in the frame say with the loads added:
    // m c̈' = Rᵀ F + force and I' ẇ + w × I' w = Rᵀ τ + torque.
    use tossnet_sim::grasp::in_hand::hand_frame_loads;
    let m = 0.37;
    let i_body = Matrix3::new(
        2.1e-3, 0.3e-3, -0.2e-3, 0.3e-3, 1.4e-3, 0.1e-3, -0.2e-3, 0.1e-3, 0.9e-3,
    );
    let q0 = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.7, 0.4));
    let (c0, v0) = (
        Vector3::new(0.41, -0.12, 0.55),
        Vector3::new(1.3, 0.4, -0.8),
    );
    let w0 = Vector3::new(2.0, -5.0, 3.0);
    let (f, tau) = (
        Vector3::new(3.0, -1.0, 7.0),
        Vector3::new(0.02, 0.05, -0.03),
    );
    // The frame: origin on a curve, rotation a product of two turns at different rates (its
    // angular velocity and acceleration are not parallel).
    let origin = |t: f64| {
        Vector3::new(
            0.4 + 1.5 * t + 4.0 * t * t,
            0.1 - 2.0 * t * t * t,
            0.5 + 0.7 * t,
        )
    };
    let rot = |t: f64| {
        UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, 0.2 + 3.0 * t + 10.0 * t * t))
            * UnitQuaternion::from_scaled_axis(Vector3::new(0.5 + 4.0 * t, 0.0, 0.0))
    };
    let h = 1e-4;
    let d = |g: &dyn Fn(f64) -> Vector3<f64>| (g(h) - g(-h)) / (2.0 * h);
    let dd = |g: &dyn Fn(f64) -> Vector3<f64>| (g(h) - 2.0 * g(0.0) + g(-h)) / (h * h);
    // The frame's twist from its motion: Ω from Ṙ Rᵀ, α from Ω's change.
    let omega_at = |t: f64| {
        let e = 1e-6;
        (rot(t + e) * rot(t - e).inverse()).scaled_axis() / (2.0 * e)
    };
    let (a, om, al) = (dd(&origin), omega_at(0.0), d(&omega_at));
    // The world motion to second order about t = 0.
    let i_w = |q: &UnitQuaternion<f64>| {
        q.to_rotation_matrix().matrix() * i_body * q.to_rotation_matrix().matrix().transpose()
    };
    let w_dot = i_w(&q0).try_inverse().unwrap() * (tau - w0.cross(&(i_w(&q0) * w0)));
    let c_acc = f / m + gravity_world();
    let c = |t: f64| c0 + v0 * t + 0.5 * c_acc * t * t;
    let omega_world = |t: f64| w0 + w_dot * t;
    // In the frame.
    let c_rel = |t: f64| rot(t).inverse() * (c(t) - origin(t));
    let w_rel = |t: f64| rot(t).inverse() * (omega_world(t) - omega_at(t));
    let r0 = rot(0.0).inverse();
    let i_rel =
        r0.to_rotation_matrix().matrix() * i_w(&q0) * r0.to_rotation_matrix().matrix().transpose();
    let (force, torque) = hand_frame_loads(
        m,
        &i_rel,
        &c_rel(0.0),
        &d(&c_rel),
        &w_rel(0.0),
        &(r0 * gravity_world()),
        &(r0 * a),
        &(r0 * om),
        &(r0 * al),
    );
    let lin = m * dd(&c_rel) - (r0 * f + force);
    let w = w_rel(0.0);
    let ang = i_rel * d(&w_rel) + w.cross(&(i_rel * w)) - (r0 * tau + torque);
    eprintln!(
        "residual force {:.2e} N, torque {:.2e} N·m",
        lin.norm(),
        ang.norm()
    );
    assert!(lin.norm() < 1e-5 * (m * 9.81), "force residual {lin:?}");
    assert!(ang.norm() < 1e-5 * tau.norm(), "torque residual {ang:?}");
    // And a wrong sign of any term fails: e.g. without the Coriolis force.
    let (wrong, _) = hand_frame_loads(
        m,
        &i_rel,
        &c_rel(0.0),
        &Vector3::zeros(),
        &w,
        &(r0 * gravity_world()),
        &(r0 * a),
        &(r0 * om),
        &(r0 * al),
    );
    assert!((m * dd(&c_rel) - (r0 * f + wrong)).norm() > 1e-2);
}

#[test]
fn the_stick_fast_path_carries_a_firm_grasp_as_rapier_does_and_hands_a_slip_to_rapier() {
    // A firmly held block on a sampled toss: the fast path carries nearly every step, and the
    // object's states and F/T match rapier solving every step (which holds it rigidly too).
    let [(_, fast), (_, every)] = both_paths();
    let tool = ToolStack::from_config(&fast.robot);
    let obj = block(1.0);
    let motion = sampled_toss_motion(&fast, 5);
    let a = run_in_hand(&fast, &obj, &centred_grasp(), 80.0, motion.clone());
    let b = run_in_hand(&every, &obj, &centred_grasp(), 80.0, motion);
    let share = a.steps.stuck as f64 / (a.steps.stuck + a.steps.rapier) as f64;
    assert_eq!(b.steps.stuck, 0);
    let (mut dv, mut dw, mut dp): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for (s, r) in a.object.iter().zip(&b.object) {
        dv = dv.max((s.com_velocity_world - r.com_velocity_world).norm());
        dw = dw.max((s.angular_velocity_world - r.angular_velocity_world).norm());
        dp = dp.max((s.com_world - r.com_world).norm());
    }
    let (fa, fb) = (
        true_ft_series(&tool, &obj, &a),
        true_ft_series(&tool, &obj, &b),
    );
    let df = fa
        .iter()
        .zip(&fb)
        .skip(1)
        .map(|(x, y)| (x - y).fixed_rows::<3>(0).norm())
        .fold(0.0, f64::max);
    eprintln!(
        "fast path: {:.1} % of steps carried; largest differences to rapier: CoM {:.2e} m, \
         v {:.2e} m/s, ω {:.2e} rad/s, force {df:.3} N",
        100.0 * share,
        dp,
        dv,
        dw
    );
    assert!(share > 0.9, "carried only {share} of the steps");
    assert!(dp < 1e-5 && dv < 1e-4 && dw < 1e-3, "{dp} {dv} {dw}");
    assert!(df < 0.05, "F/T differs by {df} N");
    // Hanging from the pads with 0.8× the friction it needs, the block slides: rapier solves
    // those steps (the fast path's bound is not met), as the slip test above measures.
    let weight = obj.mass.mass_kg * 9.80665;
    let grip = 0.8 * weight / 2.0;
    let run = run_in_hand(
        &fast,
        &obj,
        &centred_grasp(),
        grip,
        hold(approach_down(), 301, fast.grasp.dt_s),
    );
    assert_eq!(run.steps.stuck, 0, "{:?}", run.steps);
}
