//! TossNet end to end on a tiny dataset and a tiny model: training lowers the loss, the trained
//! model beats the ballistic guess on held-out tosses, runs reload to identical predictions, and
//! broken runs give clear errors.

mod common;

use std::path::PathBuf;
use tossnet_data::loader::{Subset, TossData};
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_model::baseline::{ballistic_of, evaluate_ballistic};
use tossnet_model::data::features::ResidualFrame;
use tossnet_model::metrics::summarize;
use tossnet_model::nn::model::{TossNetConfig, Variant};
use tossnet_model::predict::batched::TrainedRun;
use tossnet_model::train::{train, OptimizerConfig, TrainConfig};

fn tiny(variant: Variant, epochs: usize) -> TrainConfig {
    TrainConfig::new(
        TossNetConfig::new(variant)
            .with_encoder_hidden(24)
            .with_embedding(24)
            .with_decoder_hidden(24),
    )
    .with_window_s(0.2)
    .with_optimizer(
        OptimizerConfig::new()
            .with_batch_size(16)
            .with_epochs(epochs)
            .with_patience(epochs)
            .with_learning_rate(5e-3),
    )
}

#[test]
fn train_beats_ballistic_and_reloads_identically() {
    let data = common::tmp("data");
    let sim = common::sim3();
    let o = GenerateOptions::new(Preset::Ms, 160, data.clone())
        .with_seed(3)
        .with_shard_size(80)
        .with_sim(sim);
    generate(&o, &|| {}).unwrap();
    let run = common::tmp("run");
    let cfg = tiny(Variant::TossNet, 40);
    let state = train(&data, &run, &cfg, &mut |_, _, _| {}, &mut |_| {}).unwrap();
    let first = state.log.first().unwrap().train_loss;
    let best = state.best_val.unwrap();
    eprintln!(
        "train loss {first:.4} → {:.4}; best val {best:.4}",
        state.log.last().unwrap().train_loss
    );
    assert!(
        state.log.last().unwrap().train_loss < 0.5 * first,
        "training did not lower the loss"
    );

    let trained = TrainedRun::load(&run).unwrap();
    let errs = summarize(&trained.evaluate(&data, Subset::Test).unwrap());
    let test = TossData::load(&data, Subset::Test).unwrap();
    let ball = summarize(&evaluate_ballistic(&test));
    eprintln!(
        "test ADE: model {:.4} m / {:.4} rad, ballistic {:.4} m / {:.4} rad",
        errs.mean.ade_pos_m,
        errs.mean.ade_geodesic_rad,
        ball.mean.ade_pos_m,
        ball.mean.ade_geodesic_rad
    );
    assert!(
        errs.mean.ade_pos_m < ball.mean.ade_pos_m,
        "model does not beat the ballistic guess"
    );

    // Residuals in the world frame (the default is the carried gripper frame): recorded with the run,
    // decoded with it, also learnable.
    assert_eq!(trained.normalization.residual_frame, ResidualFrame::Carried);
    let grip = common::tmp("run-world");
    let gcfg = tiny(Variant::TossNet, 40).with_residual_frame(ResidualFrame::World);
    train(&data, &grip, &gcfg, &mut |_, _, _| {}, &mut |_| {}).unwrap();
    let g = TrainedRun::load(&grip).unwrap();
    assert_eq!(g.normalization.residual_frame, ResidualFrame::World);
    let gerr = summarize(&g.evaluate(&data, Subset::Test).unwrap());
    eprintln!(
        "world-frame residuals: test ADE {:.4} m",
        gerr.mean.ade_pos_m
    );
    assert!(gerr.mean.ade_pos_m < ball.mean.ade_pos_m);
    let _ = std::fs::remove_dir_all(&grip);

    // Weight decay pulls the weights, and with them the predicted residual over the ballistic
    // guess, towards a constant: its spread across tosses collapses (world-frame runs, where a
    // constant residual is the same world displacement for every toss).
    let spread = |r: &TrainedRun| {
        let pred = r.predict(&test).unwrap();
        let d: Vec<_> = (0..test.len())
            .map(|i| {
                let b = ballistic_of(&test, i);
                pred[i].last().unwrap().0 - b.last().unwrap().0
            })
            .collect();
        let mean = d.iter().sum::<nalgebra::Vector3<f64>>() / d.len() as f64;
        d.iter().map(|x| (x - mean).norm_squared()).sum::<f64>() / d.len() as f64
    };
    let decayed = common::tmp("run-wd");
    train(
        &data,
        &decayed,
        &{
            let mut c = tiny(Variant::TossNet, 40).with_residual_frame(ResidualFrame::World);
            c.optimizer.weight_decay = 1.0;
            c
        },
        &mut |_, _, _| {},
        &mut |_| {},
    )
    .unwrap();
    let (s0, s1) = (spread(&g), spread(&TrainedRun::load(&decayed).unwrap()));
    eprintln!("residual spread: no decay {s0:.3e} m², weight decay 1.0 {s1:.3e} m²");
    assert!(
        s1 < 0.25 * s0,
        "weight decay did not shrink the residual: {s1} vs {s0}"
    );
    let _ = std::fs::remove_dir_all(&decayed);

    // Dropout on the encoder finals: the same seed gives the same bytes, the masks change the
    // weights, and evaluation (no masks) still beats the ballistic guess.
    let dropped = |name: &str| {
        let d = common::tmp(name);
        let mut c = tiny(Variant::TossNet, 40);
        c.model.dropout = 0.3;
        train(&data, &d, &c, &mut |_, _, _| {}, &mut |_| {}).unwrap();
        d
    };
    let (d1, d2) = (dropped("run-drop1"), dropped("run-drop2"));
    let weights = |d: &PathBuf| std::fs::read(d.join("model.safetensors")).unwrap();
    // Byte-identical files (the safetensors header is written with sorted keys).
    assert!(
        weights(&d1) == weights(&d2),
        "dropout run is not deterministic"
    );
    assert!(weights(&d1) != weights(&run), "dropout changed nothing");
    let derr = summarize(
        &TrainedRun::load(&d1)
            .unwrap()
            .evaluate(&data, Subset::Test)
            .unwrap(),
    );
    eprintln!("dropout 0.3: test ADE {:.4} m", derr.mean.ade_pos_m);
    assert!(derr.mean.ade_pos_m < ball.mean.ade_pos_m);
    for d in [d1, d2] {
        let _ = std::fs::remove_dir_all(&d);
    }

    // Save → load gives identical predictions.
    let again = TrainedRun::load(&run).unwrap();
    assert_eq!(
        trained.predict(&test).unwrap(),
        again.predict(&test).unwrap()
    );

    // A finished run resumes as finished; another config into the same run is refused.
    let e = train(
        &data,
        &run,
        &tiny(Variant::RTossNet, 40),
        &mut |_, _, _| {},
        &mut |_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("config.json"), "{e}");

    // Corrupt checkpoint and mismatched config give clear errors naming the file.
    let ck = run.join("model.safetensors");
    let bytes = std::fs::read(&ck).unwrap();
    std::fs::write(&ck, &bytes[..bytes.len() / 3]).unwrap();
    let e = TrainedRun::load(&run).err().unwrap().to_string();
    assert!(e.contains("model.safetensors"), "{e}");
    std::fs::write(&ck, &bytes).unwrap();
    let cfg_path = run.join("config.json");
    let text = std::fs::read_to_string(&cfg_path).unwrap();
    std::fs::write(
        &cfg_path,
        text.replace("\"encoder_hidden\": 24", "\"encoder_hidden\": 32"),
    )
    .unwrap();
    let e = TrainedRun::load(&run).err().unwrap().to_string();
    assert!(e.contains("model.safetensors"), "{e}");
    let _ = std::fs::remove_dir_all(&data);
    let _ = std::fs::remove_dir_all(&run);
}

fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

/// A run killed after an epoch and resumed ends with the same bytes as an uninterrupted one:
/// the checkpoint carries Adam's moments and step counts. Without them (a run saved before
/// they were checkpointed) the resumed weights differ — the state is what makes the match.
#[test]
fn resumed_training_ends_with_the_uninterrupted_weights() {
    let data = common::tmp("resume-data");
    let sim = common::sim3();
    let o = GenerateOptions::new(Preset::Ms, 48, data.clone())
        .with_seed(8)
        .with_shard_size(48)
        .with_sim(sim);
    generate(&o, &|| {}).unwrap();
    let cfg = TrainConfig::new(
        TossNetConfig::new(Variant::TossNet)
            .with_encoder_hidden(8)
            .with_embedding(8)
            .with_decoder_hidden(8),
    )
    .with_window_s(0.1)
    .with_optimizer(
        OptimizerConfig::new()
            .with_batch_size(8)
            .with_epochs(3)
            .with_patience(3),
    );
    let full = common::tmp("resume-full");
    train(&data, &full, &cfg, &mut |_, _, _| {}, &mut |_| {}).unwrap();
    // The same run, its directory copied as it stood when epoch 2 ended (its files then hold
    // epoch 1: what a kill during epoch 2 leaves).
    let (killed, other) = (common::tmp("resume-killed"), common::tmp("resume-other"));
    train(&data, &other, &cfg, &mut |_, _, _| {}, &mut |log| {
        if log.epoch == 2 {
            copy_dir(&other, &killed);
        }
    })
    .unwrap();
    let stale = common::tmp("resume-no-optim");
    copy_dir(&killed, &stale);
    std::fs::remove_file(stale.join("last.optim.bpk")).unwrap();
    for dir in [&killed, &stale] {
        let s = train(&data, dir, &cfg, &mut |_, _, _| {}, &mut |_| {}).unwrap();
        assert_eq!(s.epochs_done, 3);
    }
    let bytes = |d: &std::path::Path| std::fs::read(d.join("last.safetensors")).unwrap();
    assert_eq!(bytes(&full), bytes(&other), "training is not deterministic");
    assert_eq!(
        bytes(&full),
        bytes(&killed),
        "the resumed run ends elsewhere"
    );
    assert_ne!(
        bytes(&full),
        bytes(&stale),
        "Adam's state made no difference"
    );
    for d in [data, full, killed, other, stale] {
        let _ = std::fs::remove_dir_all(d);
    }
}
