//! The live path against protocol-exact peers on 127.0.0.1 that replay a simulated toss: an
//! RTDE controller (TCP) and a Net F/T box (UDP). The live prediction equals `tossnet predict`
//! on the same toss; a dropped and a late UDP packet are repaired and counted; a closed
//! connection, a silent box and a port nobody listens on are errors within the timeout.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_model::nn::model::{TossNetConfig, Variant};
use tossnet_model::predict::realtime::{RealtimePredictor, Waypoint};
use tossnet_model::predict::record::StreamRecord;
use tossnet_model::predict::run::Run;
use tossnet_model::train::{train, OptimizerConfig, TrainConfig};
use tossnet_real::config::Clock;
use tossnet_real::formats::netft::RdtRecord;
use tossnet_real::formats::rtde::RobotState;
use tossnet_real::live::rdt::{RdtPeer, RdtPeerOptions};
use tossnet_real::live::rtde::{RtdePeer, RtdePeerOptions};
use tossnet_real::live::{predict_next_toss, replay_streams, FtStamp, LiveConfig};
use tossnet_sim::SimConfig;

/// The box's stamps come from its sample counter: a dataset without F/T stamp jitter.
fn sim() -> SimConfig {
    let mut s = SimConfig::default();
    s.sensor.ft_jitter_s = 0.0;
    s
}

fn data_and_run(dir: &Path) -> (PathBuf, PathBuf) {
    let data = dir.join("data");
    let o = GenerateOptions::new(Preset::Os, 40, data.clone())
        .with_seed(5)
        .with_sim(sim());
    generate(&o, &|| {}).unwrap();
    let run = dir.join("run");
    let cfg = TrainConfig::new(
        TossNetConfig::new(Variant::TossNet)
            .with_encoder_hidden(8)
            .with_embedding(8)
            .with_decoder_hidden(8),
    )
    .with_window_s(0.2)
    .with_optimizer(OptimizerConfig::new().with_batch_size(16).with_epochs(1));
    train(&data, &run, &cfg, &mut |_, _, _| {}, &mut |_| {}).unwrap();
    (data, run)
}

const T_RELEASE: f64 = 5321.25;

fn replay(rec: &StreamRecord) -> (Vec<RobotState>, Vec<RdtRecord>, Clock) {
    replay_streams(rec, T_RELEASE, 7_000_000, 0, sim().sensor.ft_rate_hz)
}

fn max_diff(a: &[Waypoint], b: &[Waypoint]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x.0 - y.0).norm().max((x.1 - y.1).norm()))
        .fold(0.0, f64::max)
}

fn config(clock: Clock) -> LiveConfig {
    LiveConfig {
        ft_stamp: FtStamp::Sequence,
        ft_clock: clock,
        timeout_s: 2.0,
        ..LiveConfig::default()
    }
}

#[test]
fn live_prediction_equals_the_recorded_one_and_faults_are_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let (data, run) = data_and_run(dir.path());
    let rec = StreamRecord::from_shard(&data.join("shard_00000.npz"), 3).unwrap();
    let loaded = Run::load(&run).unwrap();
    let mut p = RealtimePredictor::for_run(&loaded).unwrap();
    assert!(rec.replay(&mut p).is_empty());
    let reference = p.release().unwrap().to_vec();
    let (states, records, clock) = replay(&rec);
    let mut cfg = config(clock);
    cfg.grasp_width_m = rec.grasp_width_m.map(|w| w as f64);

    // Clean streams: the same prediction (to the box's count resolution of 1e-6 N).
    let robot = RtdePeer::spawn(states.clone(), RtdePeerOptions::default()).unwrap();
    let ft = RdtPeer::spawn(records.clone(), RdtPeerOptions::default()).unwrap();
    let live = predict_next_toss(
        &robot.addr.to_string(),
        &ft.addr.to_string(),
        &cfg,
        &sim(),
        &mut p,
    )
    .unwrap();
    assert!((live.release_t_s - T_RELEASE).abs() < 1e-12);
    assert_eq!((live.ft_filled, live.ft_late), (0, 0));
    let d = max_diff(&live.waypoints, &reference);
    assert!(d < 1e-4, "live vs recorded: {d}");
    assert!(live.latency_s < 1.0, "{}", live.latency_s);
    drop(robot);
    ft.join().unwrap();

    // A lost and a late packet in the window: filled and re-ordered, counted.
    let robot = RtdePeer::spawn(states.clone(), RtdePeerOptions::default()).unwrap();
    let o = RdtPeerOptions {
        drop: vec![700],
        late: vec![800],
        ..Default::default()
    };
    let ft = RdtPeer::spawn(records.clone(), o).unwrap();
    let live = predict_next_toss(
        &robot.addr.to_string(),
        &ft.addr.to_string(),
        &cfg,
        &sim(),
        &mut p,
    )
    .unwrap();
    assert_eq!((live.ft_filled, live.ft_late), (1, 1));
    let d = max_diff(&live.waypoints, &reference);
    assert!(
        d < 1e-2,
        "one interpolated F/T sample moved the prediction by {d}"
    );
}

#[test]
fn dead_closed_and_silent_peers_are_errors_within_the_timeout() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    generate(
        &GenerateOptions::new(Preset::Os, 10, data.clone()).with_sim(sim()),
        &|| {},
    )
    .unwrap();
    let rec = StreamRecord::from_shard(&data.join("shard_00000.npz"), 0).unwrap();
    let (states, records, clock) = replay(&rec);
    let cfg = LiveConfig {
        timeout_s: 0.5,
        ..config(clock)
    };
    let run = |robot: &str, ft: &str| {
        let mut p = RealtimePredictor::for_run(&tiny_run(dir.path())).unwrap();
        let t = Instant::now();
        let e = predict_next_toss(robot, ft, &cfg, &sim(), &mut p)
            .expect_err("a failing peer")
            .to_string();
        (e, t.elapsed())
    };
    // The controller hangs up before the release.
    let robot = RtdePeer::spawn(
        states.clone(),
        RtdePeerOptions {
            close_after: Some(100),
            ..Default::default()
        },
    )
    .unwrap();
    let ft = RdtPeer::spawn(records.clone(), RdtPeerOptions::default()).unwrap();
    let (e, t) = run(&robot.addr.to_string(), &ft.addr.to_string());
    assert!(e.contains("connection closed by the controller"), "{e}");
    assert!(t < Duration::from_secs(3), "{t:?}");
    // The box falls silent.
    let robot = RtdePeer::spawn(
        states.clone(),
        RtdePeerOptions {
            period: Duration::from_millis(2),
            ..Default::default()
        },
    )
    .unwrap();
    let ft = RdtPeer::spawn(
        records.clone(),
        RdtPeerOptions {
            silent_after: Some(10),
            ..Default::default()
        },
    )
    .unwrap();
    let (e, t) = run(&robot.addr.to_string(), &ft.addr.to_string());
    assert!(e.contains("no RDT record for 0.5 s"), "{e}");
    assert!(t < Duration::from_secs(3), "{t:?}");
    // Nobody listens on the controller's port.
    let free = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    let (e, t) = run(&free.to_string(), "127.0.0.1:9");
    assert!(e.contains(&format!("robot {free}: connect")), "{e}");
    assert!(t < Duration::from_secs(3), "{t:?}");
}

/// An untrained tiny run (the fault tests need a predictor, not a good one).
fn tiny_run(dir: &Path) -> Run {
    let run = dir.join("untrained");
    if !run.join("model.safetensors").exists() {
        let data = dir.join("data");
        let cfg = TrainConfig::new(
            TossNetConfig::new(Variant::TossNet)
                .with_encoder_hidden(4)
                .with_embedding(4)
                .with_decoder_hidden(4),
        )
        .with_window_s(0.1)
        .with_optimizer(OptimizerConfig::new().with_batch_size(1).with_epochs(1));
        train(&data, &run, &cfg, &mut |_, _, _| {}, &mut |_| {}).unwrap();
    }
    Run::load(&run).unwrap()
}
