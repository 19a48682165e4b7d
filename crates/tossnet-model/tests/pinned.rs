//! A seed's training, pinned: the loss curve and the test predictions of a tiny TossNet and a
//! tiny phys-TossNet on a tiny M_s, against `fixtures/training-curve.txt`, committed before the
//! model crate was reorganised by stage. On the machine that blessed it the match is exact; the
//! test allows a relative 1e-4 because burn's SIMD kernels are picked per CPU (AVX2 / AVX-512)
//! and may sum in another order on another machine.
//!
//! After an intended change of the model or the data, re-bless with
//! `TOSSNET_BLESS=1 cargo nextest run -p tossnet-model --test pinned` and say why in the commit.

mod common;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tossnet_data::loader::{Subset, TossData};
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_model::nn::model::{TossNetConfig, Variant};
use tossnet_model::phys::train::PhysRun;
use tossnet_model::predict::batched::TrainedRun;
use tossnet_model::train::{train, OptimizerConfig, TrainConfig};

const FIXTURE: &str = "tests/fixtures/training-curve.txt";
const REL_TOL: f64 = 1e-4;

fn config(variant: Variant) -> TrainConfig {
    // phys-TossNet identifies the object from its window: 0.3 s holds enough samples for it
    // (0.1 s, 50 robot samples, does not), so the pinned curve covers the identification too.
    let window_s = if variant == Variant::PhysTossNet {
        0.3
    } else {
        0.1
    };
    TrainConfig::new(
        TossNetConfig::new(variant)
            .with_encoder_hidden(8)
            .with_embedding(8)
            .with_decoder_hidden(8),
    )
    .with_window_s(window_s)
    .with_optimizer(
        OptimizerConfig::new()
            .with_batch_size(8)
            .with_epochs(3)
            .with_patience(3),
    )
}

/// Loss per epoch, then the first test toss's first and last predicted waypoints.
fn curve(variant: Variant, data: &Path, out: &mut String) {
    let run = common::tmp(variant.name());
    let state = train(data, &run, &config(variant), &mut |_, _, _| {}, &mut |_| {}).unwrap();
    for l in &state.log {
        writeln!(
            out,
            "{} epoch {} train {:e} val {:e}",
            variant.name(),
            l.epoch,
            l.train_loss,
            l.val_loss
        )
        .unwrap();
    }
    let test = TossData::load(data, Subset::Test).unwrap();
    let trajectories = if variant == Variant::PhysTossNet {
        PhysRun::load(&run).unwrap().predict(&test).unwrap()
    } else {
        TrainedRun::load(&run).unwrap().predict(&test).unwrap()
    };
    for (i, t) in trajectories.iter().enumerate().take(2) {
        for j in [0, t.len() - 1] {
            let (p, o) = t[j];
            writeln!(
                out,
                "{} toss {i} waypoint {j} pos {:e} {:e} {:e} rotvec {:e} {:e} {:e}",
                variant.name(),
                p[0],
                p[1],
                p[2],
                o[0],
                o[1],
                o[2]
            )
            .unwrap();
        }
    }
    let _ = std::fs::remove_dir_all(&run);
}

/// The numbers of a line, for comparison with a tolerance; the words must match exactly.
fn split(line: &str) -> (Vec<&str>, Vec<f64>) {
    let (mut words, mut nums) = (Vec::new(), Vec::new());
    for w in line.split_whitespace() {
        match w.parse::<f64>() {
            Ok(x) if w.contains('e') || w.contains('.') => nums.push(x),
            _ => words.push(w),
        }
    }
    (words, nums)
}

#[test]
fn a_seed_gives_the_pinned_training() {
    let data = common::tmp("data");
    let sim = common::sim3();
    let o = GenerateOptions::new(Preset::Ms, 40, data.clone())
        .with_seed(11)
        .with_shard_size(40)
        .with_sim(sim);
    generate(&o, &|| {}).unwrap();
    let mut got = String::new();
    for v in [Variant::TossNet, Variant::PhysTossNet] {
        curve(v, &data, &mut got);
    }
    let _ = std::fs::remove_dir_all(&data);
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join(FIXTURE);
    if let Some(to) = std::env::var_os("TOSSNET_BLESS") {
        let to = if to == "1" {
            fixture
        } else {
            PathBuf::from(to)
        };
        std::fs::write(&to, &got).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&fixture).unwrap();
    let (g, w): (Vec<_>, Vec<_>) = (got.lines().collect(), want.lines().collect());
    assert_eq!(
        g.len(),
        w.len(),
        "line count differs from {FIXTURE}:\n{got}"
    );
    for (g, w) in g.iter().zip(&w) {
        let ((gw, gn), (ww, wn)) = (split(g), split(w));
        let close = gn.len() == wn.len()
            && gn
                .iter()
                .zip(&wn)
                .all(|(a, b)| (a - b).abs() <= REL_TOL * b.abs().max(1e-6));
        assert!(
            gw == ww && close,
            "differs from {FIXTURE}:\n want {w}\n  got {g}"
        );
    }
}
