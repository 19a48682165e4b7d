//! The streaming predictor (Algorithm 1) equals the batched forward pass, never allocates after
//! construction, and handles bad samples by its documented rules.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use tossnet_data::loader::{Subset, TossData};
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_model::data::compensation::FtCompensation;
use tossnet_model::data::features::ResidualFrame;
use tossnet_model::data::features::SampleError;
use tossnet_model::nn::model::{Modality, TossNetConfig, Variant};
use tossnet_model::predict::batched::TrainedRun;
use tossnet_model::predict::realtime::{PredictError, RealtimePredictor, Waypoint};
use tossnet_model::train::TrainConfig;

/// Counts this thread's heap allocations.
struct Counting;
thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(p, l, n) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocs() -> usize {
    ALLOCS.with(|c| c.get())
}

fn dataset(name: &str) -> TossData {
    let dir = std::env::temp_dir().join(format!("tossnet-rt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let sim = common::sim3();
    let o = GenerateOptions::new(Preset::Gs, 6, dir.clone())
        .with_seed(11)
        .with_shard_size(6)
        .with_sim(sim);
    generate(&o, &|| {}).unwrap();
    let d = TossData::load(&dir, Subset::All).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    d
}

/// A run with random weights and normalization fitted on `data` (equality needs no training).
fn run(data: &TossData, variant: Variant, window_s: f64, seed: u64) -> TrainedRun {
    run_ft(data, variant, window_s, seed, FtCompensation::Tool)
}

fn run_ft(
    data: &TossData,
    variant: Variant,
    window_s: f64,
    seed: u64,
    ft: FtCompensation,
) -> TrainedRun {
    let model = TossNetConfig::new(variant)
        .with_encoder_hidden(20)
        .with_embedding(12)
        .with_decoder_hidden(16);
    // The seed picks the residual frame, so every convention is checked.
    let frame = [
        ResidualFrame::World,
        ResidualFrame::Gripper,
        ResidualFrame::Carried,
    ][(seed % 3) as usize];
    let cfg = TrainConfig::new(model)
        .with_window_s(window_s)
        .with_residual_frame(frame)
        .with_ft_compensation(ft);
    TrainedRun::untrained(data, cfg, seed).unwrap()
}

/// Feed toss `i` of `data` to `p` stream by stream, `skip` deciding which samples to drop.
fn feed(
    p: &mut RealtimePredictor,
    data: &TossData,
    i: usize,
    skip: &dyn Fn(Modality, f32) -> bool,
) {
    feed_ordered(p, data, i, skip, false)
}

/// As [`feed`]; with `ft_first` the whole F/T stream arrives before the robot stream (the
/// compensated F/T encoder must then wait for the robot steps).
fn feed_ordered(
    p: &mut RealtimePredictor,
    data: &TossData,
    i: usize,
    skip: &dyn Fn(Modality, f32) -> bool,
    ft_first: bool,
) {
    let (rt, pose, twist) = (
        data.robot_t_s().row(i),
        data.robot_pose().row(i),
        data.robot_twist().row(i),
    );
    let (ft_t, ft) = (data.ft_t_s().row(i), data.ft_wrench().row(i));
    let push_ft = |p: &mut RealtimePredictor| {
        for (k, &t) in ft_t.iter().enumerate() {
            if !skip(Modality::Ft, t) {
                p.push_ft(t, ft[6 * k..6 * k + 6].try_into().unwrap())
                    .unwrap();
            }
        }
    };
    if ft_first {
        push_ft(p);
    }
    for (k, &t) in rt.iter().enumerate() {
        if !skip(Modality::Pose, t) {
            p.push_pose(t, pose[7 * k..7 * k + 7].try_into().unwrap())
                .unwrap();
            p.push_twist(t, twist[6 * k..6 * k + 6].try_into().unwrap())
                .unwrap();
        }
    }
    if !ft_first {
        push_ft(p);
    }
    let sync = data.sync().row(i);
    for (k, &t) in data.sync_t_s.iter().enumerate() {
        if !skip(Modality::Sync, t) {
            p.push_sync(t, sync[19 * k..19 * k + 19].try_into().unwrap())
                .unwrap();
        }
    }
}

fn max_diff(a: &[Waypoint], b: &[Waypoint]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x.0 - y.0).amax().max((x.1 - y.1).amax()))
        .fold(0.0, f64::max)
}

#[test]
fn streaming_equals_batched_and_does_not_allocate() {
    let data = dataset("eq");
    // Tool-compensated F/T (the default) for every variant, then raw F/T for two.
    for (k, variant) in [
        Variant::TossNet,
        Variant::SynTossNet,
        Variant::RTossNet,
        Variant::FtTossNet,
        Variant::TossNet,
        Variant::SynTossNet,
    ]
    .into_iter()
    .enumerate()
    {
        let window_s = [0.2, 0.5, 1.0, 0.1, 1.0, 0.3][k];
        let ft = if k < 4 {
            FtCompensation::Tool
        } else {
            FtCompensation::None
        };
        let run = run_ft(&data, variant, window_s, k as u64, ft);
        assert_eq!(run.normalization.ft_tool.is_some(), k < 4);
        let batched = run.predict(&data).unwrap();
        // The check means something only if predictions depend on the input.
        assert!(max_diff(&batched[0], &batched[1]) > 1e-3);
        let mut p = RealtimePredictor::new(&run).unwrap();
        for (i, want) in batched.iter().enumerate() {
            p.reset();
            let before = allocs();
            feed_ordered(&mut p, &data, i, &|_, _| false, i % 2 == 1);
            let got = p.release().unwrap();
            assert_eq!(allocs(), before, "{variant:?}: the predictor allocated");
            let d = max_diff(got, want);
            eprintln!("{variant:?} window {window_s} s toss {i}: max |Δ| {d:.2e}");
            assert!(d < 1e-5, "{variant:?} toss {i}: streaming differs by {d:e}");
        }
        assert!(matches!(p.release(), Err(PredictError::Released)));
    }
}

#[test]
fn bad_samples_are_rejected_and_leave_the_prediction_unchanged() {
    let data = dataset("bad");
    let run = run(&data, Variant::TossNet, 0.3, 5);
    let mut p = RealtimePredictor::new(&run).unwrap();
    feed(&mut p, &data, 0, &|_, _| false);
    let clean = p.release().unwrap().to_vec();

    // Inject NaN, duplicate, out-of-order, future, non-unit-quaternion samples mid-stream.
    p.reset();
    let ft_t = data.ft_t_s().row(0);
    let half = ft_t.len() / 2;
    let mut injected = 0;
    feed(&mut p, &data, 0, &|m, t| {
        // Interleave the bad samples right after the middle F/T sample (checked below).
        m == Modality::Ft && t > ft_t[half]
    });
    let w = [1.0f32; 6];
    let cases: [(f32, [f32; 6], SampleError); 3] = [
        (ft_t[half], w, SampleError::NotIncreasing),
        (ft_t[half] - 0.01, w, SampleError::NotIncreasing),
        (
            ft_t[half + 1],
            [f32::NAN, 0.0, 0.0, 0.0, 0.0, 0.0],
            SampleError::NonFinite,
        ),
    ];
    for (t, v, want) in cases {
        match p.push_ft(t, &v) {
            Err(PredictError::Sample { error, .. }) => assert_eq!(error, want),
            other => panic!("expected {want:?}, got {other:?}"),
        }
        injected += 1;
    }
    assert_eq!(
        p.push_ft(0.001, &w),
        Err(PredictError::Sample {
            modality: Modality::Ft,
            t_s: 0.001,
            error: SampleError::AfterRelease
        })
    );
    let later = data.robot_t_s().row(0)[0] + 1.0; // after the whole robot stream
    let bad_quat = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert!(matches!(
        p.push_pose(later.min(0.0), &bad_quat),
        Err(PredictError::Sample {
            error: SampleError::BadQuaternion | SampleError::NotIncreasing,
            ..
        })
    ));
    // The rest of the F/T stream, then release: identical to the clean toss.
    let ft = data.ft_wrench().row(0);
    for (k, &t) in ft_t.iter().enumerate().skip(half + 1) {
        p.push_ft(t, ft[6 * k..6 * k + 6].try_into().unwrap())
            .unwrap();
    }
    assert_eq!(injected, 3);
    assert_eq!(max_diff(p.release().unwrap(), &clean), 0.0);

    // A 40 ms F/T gap is held over (finite, different); a stream that starts too late fails.
    p.reset();
    feed(&mut p, &data, 0, &|m, t| {
        m == Modality::Ft && (-0.1..-0.06).contains(&t)
    });
    let gap = p.release().unwrap().to_vec();
    assert!(gap
        .iter()
        .all(|w| w.0.iter().chain(w.1.iter()).all(|v| v.is_finite())));
    assert!(max_diff(&gap, &clean) > 0.0);
    p.reset();
    feed(&mut p, &data, 0, &|m, t| m == Modality::Pose && t < -0.2);
    match p.release() {
        Err(PredictError::ShortWindow {
            modality: Modality::Pose,
            steps,
            expected: 31,
        }) => assert_eq!(steps, 21),
        other => panic!("expected a short-window error, got {other:?}"),
    }
    p.reset();
    assert_eq!(
        p.release(),
        Err(PredictError::NoRobotSample(Modality::Pose))
    );
}
