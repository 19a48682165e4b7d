//! phys-TossNet on tiny simulated datasets: its decoder is the simulator's flight, an untrained
//! network is the Identified-Analytical baseline, training lowers the loss, a saved run reloads
//! to identical predictions, and the streaming predictor equals the batched one without
//! allocating.

mod common;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use std::path::PathBuf;
use tossnet_data::loader::{Subset, TossData};
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_model::data::features::{to_trajectory_in, Reference, ResidualFrame};
use tossnet_model::metrics::summarize;
use tossnet_model::nn::model::{TossNetConfig, Variant};
use tossnet_model::phys::flight::{residuals, Grid, TossContext, AXES, COM, DV, DW, LOG_S, OUT};
use tossnet_model::phys::train::PhysRun;
use tossnet_model::predict::realtime::RealtimePredictor;
use tossnet_model::predict::run::Run;
use tossnet_model::train::{train, OptimizerConfig, TrainConfig};
use tossnet_sim::config::Release;

/// Counts this thread's heap allocations.
struct Counting;
thread_local! {
    static ALLOCS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}
unsafe impl std::alloc::GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: std::alloc::Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { std::alloc::System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: std::alloc::Layout, n: usize) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { std::alloc::System.realloc(p, l, n) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocs() -> usize {
    ALLOCS.with(|c| c.get())
}

/// Feed toss `i` to `p` as a robot delivers it: robot and F/T samples interleaved in time.
fn feed(p: &mut RealtimePredictor, data: &TossData, i: usize) {
    let (rt, pose, twist) = (
        data.robot_t_s().row(i),
        data.robot_pose().row(i),
        data.robot_twist().row(i),
    );
    let (ft_t, ft) = (data.ft_t_s().row(i), data.ft_wrench().row(i));
    if let Some(w) = data.gripper_width_m() {
        p.set_grasp_width(w.row(i)[0]).unwrap();
    }
    let (mut r, mut f) = (0, 0);
    while r < rt.len() || f < ft_t.len() {
        if f == ft_t.len() || (r < rt.len() && rt[r] <= ft_t[f]) {
            p.push_pose(rt[r], pose[7 * r..7 * r + 7].try_into().unwrap())
                .unwrap();
            p.push_twist(rt[r], twist[6 * r..6 * r + 6].try_into().unwrap())
                .unwrap();
            r += 1;
        } else {
            p.push_ft(ft_t[f], ft[6 * f..6 * f + 6].try_into().unwrap())
                .unwrap();
            f += 1;
        }
    }
}

/// The largest difference between the streaming predictor of `run`, fed each toss of `test`
/// sample by sample, and the batched predictions `batched`; asserts it allocates nothing.
fn streaming_vs_batched(
    run: &PhysRun,
    test: &TossData,
    batched: &[Vec<(Vector3<f64>, Vector3<f64>)>],
) -> f64 {
    let mut rt = RealtimePredictor::from_phys(run).unwrap();
    let mut worst = 0.0f64;
    for (i, want) in batched.iter().enumerate() {
        rt.reset();
        let before = allocs();
        feed(&mut rt, test, i);
        let got = rt.release().unwrap();
        assert_eq!(allocs(), before, "the phys predictor allocated");
        for (g, w) in got.iter().zip(want) {
            worst = worst.max((g.0 - w.0).amax().max((g.1 - w.1).amax()));
        }
    }
    worst
}

fn dataset(name: &str, n: usize, release: Release) -> PathBuf {
    let dir = common::tmp(name);
    let mut sim = common::sim3();
    sim.grasp.release = release;
    let o = GenerateOptions::new(Preset::Os, n, dir.clone())
        .with_seed(5)
        .with_shard_size(n)
        .with_sim(sim);
    generate(&o, &|| {}).unwrap();
    dir
}

fn v3(a: &[f32]) -> Vector3<f64> {
    Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64)
}

fn quat(a: &[f32]) -> UnitQuaternion<f64> {
    tossnet_model::data::features::quat_wxyz(a)
}

#[test]
fn decoder_with_the_true_release_state_reproduces_the_dataset_flight() {
    let dir = dataset("exact", 6, Release::Instant);
    let data = TossData::load(&dir, Subset::All).unwrap();
    let dt = data.manifest.sim_config.flight.integration_dt_s;
    for frame in [ResidualFrame::Carried, ResidualFrame::World] {
        let grid = Grid {
            t_s: data.traj_t_s.iter().map(|&t| t as f64).collect(),
            dt_s: dt,
            frame,
        };
        let mut worst = (0.0f64, 0.0f64);
        for i in 0..data.len() {
            let tcp = data.release_tcp_pose().row(i);
            let tw = data.release_tcp_twist().row(i);
            let r = Reference {
                position: v3(&tcp[..3]),
                orientation: quat(&tcp[3..7]),
                velocity: v3(&tw[..3]),
                angular_velocity: v3(&tw[3..6]),
            };
            let r0 = r.orientation.inverse();
            let com = v3(data.release_com_world().row(i));
            let v_com = v3(data.release_com_velocity_world().row(i));
            let w_obj = v3(data.release_angular_velocity_world().row(i));
            let q_obj = quat(data.release_object_quat_world().row(i));
            let arm = com - r.position;
            let m = tossnet_model::baseline::mass_properties(&data, i);
            // The object's inertia about its CoM in the gripper (= mock) frame at release.
            let rot = (r0 * q_obj).to_rotation_matrix();
            let i_g: Matrix3<f64> =
                rot.matrix() * m.inertia_com_object_kg_m2 * rot.matrix().transpose();
            let mut p = tossnet_model::phys::flight::params_of(&(r0 * arm), &i_g);
            let dv = r0 * (v_com - r.velocity - r.angular_velocity.cross(&arm));
            let dw = r0 * (w_obj - r.angular_velocity);
            p[DV..DV + 3].copy_from_slice(dv.as_slice());
            p[DW..DW + 3].copy_from_slice(dw.as_slice());
            let mut out = vec![[0.0; OUT]; grid.t_s.len()];
            residuals(&p, &TossContext::new(&r, 0.0), &grid, &mut out);
            let flat: Vec<f32> = out.iter().flatten().map(|&x| x as f32).collect();
            let traj = to_trajectory_in(&flat, &data.traj_t_s, &r, frame);
            let (tp, to) = (data.traj_pos().row(i), data.traj_rotvec().row(i));
            let valid = data.traj_valid().row(i);
            for (j, (pos, rv)) in traj.iter().enumerate() {
                if valid[j] < 0.5 {
                    continue;
                }
                let dp = (pos - v3(&tp[3 * j..])).norm();
                let dq = UnitQuaternion::from_scaled_axis(*rv)
                    .angle_to(&UnitQuaternion::from_scaled_axis(v3(&to[3 * j..])));
                worst = (worst.0.max(dp), worst.1.max(dq));
            }
        }
        eprintln!("{frame:?}: worst {:.2e} m, {:.2e} rad", worst.0, worst.1);
        assert!(worst.0 < 1e-6 && worst.1 < 1e-6, "{frame:?}: {worst:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn tiny(epochs: usize) -> TrainConfig {
    let mut net = TossNetConfig::new(Variant::PhysTossNet)
        .with_encoder_hidden(16)
        .with_embedding(16);
    net.phys.head_hidden = 16;
    TrainConfig::new(net).with_window_s(0.2).with_optimizer(
        OptimizerConfig::new()
            .with_batch_size(16)
            .with_epochs(epochs)
            .with_patience(epochs)
            .with_learning_rate(1e-2),
    )
}

#[test]
fn untrained_is_identified_analytical_training_lowers_the_loss_and_reloads() {
    let data_dir = dataset("train", 96, Release::Open);
    let test = TossData::load(&data_dir, Subset::Test).unwrap();

    // A zero head: the identified CoM carried through the gripper's latency, constant spin;
    // identified, as the encoders see the streams, from the run's 0.2 s window only.
    let all = TossData::load(&data_dir, Subset::All).unwrap();
    let untrained = PhysRun::untrained(&all, tiny(1), 1).unwrap();
    let pred = untrained.predict(&test).unwrap();
    let cfg = tossnet_model::identify::IdentifyConfig {
        from_s: Some(-0.2),
        ..Default::default()
    };
    let mut id = tossnet_model::identify::dataset::identifier(&test, &cfg);
    let mut worst = (0.0f64, 0.0f64);
    for (i, p) in pred.iter().enumerate() {
        let Ok(b) = tossnet_model::baseline::identified(&test, i, &mut id, true) else {
            continue;
        };
        for ((pp, po), (bp, bo)) in p.iter().zip(&b) {
            let dq = UnitQuaternion::from_scaled_axis(*po)
                .angle_to(&UnitQuaternion::from_scaled_axis(*bo));
            worst = (worst.0.max((pp - bp).norm()), worst.1.max(dq));
        }
    }
    eprintln!("untrained vs Identified-Analytical: {worst:?}");
    // f32 inputs and outputs, RK4 at 2.5 ms against 0.1 ms (1.6e-7 measured).
    assert!(worst.0 < 1e-6 && worst.1 < 1e-6, "{worst:?}");

    let run = common::tmp("run");
    let state = train(&data_dir, &run, &tiny(12), &mut |_, _, _| {}, &mut |_| {}).unwrap();
    let (first, last) = (
        state.log.first().unwrap().train_loss,
        state.log.last().unwrap().train_loss,
    );
    eprintln!("train loss {first:.4} → {last:.4}");
    assert!(last < 0.8 * first, "training did not lower the loss");

    // Loaded through the run interface, twice: identical predictions; scored like any model.
    let a = Run::load(&run).unwrap();
    assert_eq!(a.name(), "phys-tossnet");
    let b = PhysRun::load(&run).unwrap();
    let (pa, pb) = (a.predict(&test).unwrap(), b.predict(&test).unwrap());
    assert_eq!(pa, pb);
    // The recall memory: every training toss's label inverted and kept with the run.
    let memory = b.memory.as_ref().expect("a memory by default");
    assert_eq!(
        memory.len(),
        TossData::load(&data_dir, Subset::Train(None))
            .unwrap()
            .len()
    );
    assert!(memory.settings.gate > 0.0 && memory.transfer_rms.len() == memory.len());
    // A recalled toss keeps the recalled inertia and axes whatever the trained head says; its
    // CoM and release the head corrects.
    let theta = b.parameters(&test).unwrap();
    let mut statics = tossnet_model::phys::data::identification(&test, &b.setup);
    let dim = tossnet_model::phys::data::STATIC_DIM;
    let (mut kept, mut moved) = (0, 0);
    for (i, th) in theta.iter().enumerate() {
        let s = &mut statics[i * dim..(i + 1) * dim];
        let prior = tossnet_model::phys::recall::prior_of(Some(memory), s, None);
        let (inertia, release) = (LOG_S..AXES + 4, COM..DW + 3);
        if tossnet_model::phys::data::recalled(s) {
            assert_eq!(
                th[inertia.clone()],
                prior[inertia],
                "toss {i}: inertia moved"
            );
            kept += 1;
        }
        moved += (th[release.clone()] != prior[release]) as usize;
    }
    eprintln!(
        "{kept} of {} test tosses recalled; {moved} releases corrected",
        theta.len()
    );
    assert!(kept > 0, "no test toss recalled its training tosses");
    assert_eq!(moved, theta.len(), "the head corrects every release");

    // The streaming predictor: identification per sample, head and flight at release.
    let worst = streaming_vs_batched(&b, &test, &pb);
    eprintln!("streaming vs batched: {worst:.2e}");
    assert!(worst < 1e-5, "streaming differs by {worst:e}");
    let s = summarize(&a.evaluate(&data_dir, Subset::Test).unwrap());
    assert!(
        s.mean.ade_pos_m.is_finite() && s.mean.ade_pos_m < 0.05,
        "{s:?}"
    );
    // TossNet's loader refuses it with a pointer to the right one.
    let e = tossnet_model::predict::batched::TrainedRun::load(&run)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("phys-tossnet"), "{e}");
    let _ = std::fs::remove_dir_all(&run);
    let _ = std::fs::remove_dir_all(&data_dir);
}

/// The optional per-waypoint residual on top of the flight: zero at initialization (the
/// untrained run is still its prior's flight, exactly), trained with the rest, saved and
/// loaded with the run, and the streaming predictor adds it as the batched pass does.
#[test]
fn a_waypoint_residual_starts_at_zero_trains_and_streams() {
    let data_dir = dataset("residual", 96, Release::Open);
    let test = TossData::load(&data_dir, Subset::Test).unwrap();
    let all = TossData::load(&data_dir, Subset::All).unwrap();
    let with_residual = |epochs: usize| {
        let mut cfg = tiny(epochs);
        cfg.model.phys.waypoint_residual = true;
        cfg.model.phys.recall = false;
        cfg
    };
    let mut plain = tiny(1);
    plain.model.phys.recall = false;
    let a = PhysRun::untrained(&all, plain, 1).unwrap();
    let b = PhysRun::untrained(&all, with_residual(1), 1).unwrap();
    assert_eq!(a.predict(&test).unwrap(), b.predict(&test).unwrap());

    let run = common::tmp("run-residual");
    let state = train(
        &data_dir,
        &run,
        &with_residual(12),
        &mut |_, _, _| {},
        &mut |_| {},
    )
    .unwrap();
    let (first, last) = (
        state.log.first().unwrap().train_loss,
        state.log.last().unwrap().train_loss,
    );
    eprintln!("with the waypoint residual: train loss {first:.4} → {last:.4}");
    assert!(last < 0.8 * first, "training did not lower the loss");
    let r = PhysRun::load(&run).unwrap();
    assert!(r.config.model.phys.waypoint_residual);
    let pred = r.predict(&test).unwrap();
    assert_eq!(pred, PhysRun::load(&run).unwrap().predict(&test).unwrap());
    // The trained residual moved the prediction off the flight of the same θ.
    let mut flight_only = PhysRun::load(&run).unwrap();
    flight_only.model = flight_only.model.without_residual();
    let base = flight_only.predict(&test).unwrap();
    let moved = pred
        .iter()
        .zip(&base)
        .flat_map(|(p, q)| p.iter().zip(q))
        .map(|(p, q)| (p.0 - q.0).norm())
        .fold(0.0, f64::max);
    eprintln!("the residual moves waypoints by up to {moved:.2e} m");
    assert!(moved > 1e-6, "{moved}");

    let worst = streaming_vs_batched(&r, &test, &pred);
    eprintln!("streaming vs batched, with the residual: {worst:.2e}");
    assert!(worst < 1e-5, "streaming differs by {worst:e}");
    let _ = std::fs::remove_dir_all(&run);
    let _ = std::fs::remove_dir_all(&data_dir);
}
