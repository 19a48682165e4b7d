//! The learned baselines of Sec. IV-B on a tiny dataset: each trains with the shared loop and
//! beats predicting the mean trajectory (the training mean of the targets at every waypoint),
//! reloads to the same predictions, and bad runs give one-line errors.

mod common;

use std::path::Path;
use tossnet_data::loader::{Subset, TossData};
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_model::baseline::gpr::GpConfig;
use tossnet_model::baseline::mlp::MlpConfig;
use tossnet_model::baseline::run::{train_baseline, BaselineConfig, BaselineKind};
use tossnet_model::baseline::s2s::{AttenS2SConfig, ConvS2SConfig};
use tossnet_model::baseline::{evaluate_analytical, truth};
use tossnet_model::data::features::{build, to_trajectory, InputWindow, OUT_DIM};
use tossnet_model::metrics::{summarize, toss_errors};
use tossnet_model::nn::model::{TossNetConfig, Variant};
use tossnet_model::predict::run::Run;
use tossnet_model::train::{train, OptimizerConfig, TrainConfig};

const WINDOW_S: f64 = 0.2;

/// Position ADE on the test split of the per-waypoint training-mean target.
fn mean_trajectory_ade(data: &Path) -> f64 {
    let win = InputWindow::new(WINDOW_S);
    let tr = build(&TossData::load(data, Subset::Train(None)).unwrap(), win).unwrap();
    let l = tr.tw * OUT_DIM;
    let mut mean = vec![0.0f64; l];
    for r in 0..tr.n {
        for (m, v) in mean.iter_mut().zip(&tr.target[r * l..(r + 1) * l]) {
            *m += *v as f64 / tr.n as f64;
        }
    }
    let mean: Vec<f32> = mean.iter().map(|&v| v as f32).collect();
    let test = TossData::load(data, Subset::Test).unwrap();
    let f = build(&test, win).unwrap();
    let errs: Vec<_> = (0..test.len())
        .map(|i| {
            let (t, valid) = truth(&test, i);
            toss_errors(
                &t,
                &to_trajectory(&mean, &test.traj_t_s, &f.reference[i]),
                &valid,
            )
        })
        .collect();
    summarize(&errs).mean.ade_pos_m
}

fn base(kind: BaselineKind, epochs: usize) -> BaselineConfig {
    BaselineConfig::new(kind)
        .with_window_s(WINDOW_S)
        .with_optimizer(
            OptimizerConfig::new()
                .with_lr_final_fraction(1.0)
                .with_epochs(epochs)
                .with_patience(epochs)
                .with_batch_size(16)
                .with_learning_rate(3e-3),
        )
        .with_mlp(MlpConfig::new().with_hidden(32).with_layers(2))
        .with_atten(
            AttenS2SConfig::new()
                .with_d_model(16)
                .with_heads(2)
                .with_encoder_layers(1)
                .with_decoder_layers(1)
                .with_d_ff(32),
        )
        .with_conv(
            ConvS2SConfig::new()
                .with_channels(16)
                .with_encoder_layers(5)
                .with_embedding(16)
                .with_decoder_layers(2),
        )
        .with_gp(GpConfig::new().with_subset(200))
}

fn test_ade(run: &Path, data: &Path) -> (f64, tossnet_model::data::features::Trajectory) {
    let r = Run::load(run).unwrap();
    let s = summarize(&r.evaluate(data, Subset::Test).unwrap());
    let first = r
        .predict(&TossData::load(data, Subset::Test).unwrap())
        .unwrap()[0]
        .clone();
    (s.mean.ade_pos_m, first)
}

#[test]
fn every_learned_baseline_beats_the_mean_trajectory() {
    let data = common::tmp("data");
    let sim = common::sim3();
    generate(
        &GenerateOptions::new(Preset::Gs, 160, data.clone())
            .with_seed(8)
            .with_shard_size(80)
            .with_sim(sim),
        &|| {},
    )
    .unwrap();
    let mean_ade = mean_trajectory_ade(&data);
    let tossnet = |variant| {
        TrainConfig::new(
            TossNetConfig::new(variant)
                .with_encoder_hidden(16)
                .with_embedding(16)
                .with_decoder_hidden(16),
        )
        .with_window_s(WINDOW_S)
        .with_optimizer(
            OptimizerConfig::new()
                .with_batch_size(16)
                .with_epochs(25)
                .with_patience(25)
                .with_learning_rate(5e-3),
        )
    };
    let emb = common::tmp("run-tossnet");
    train(
        &data,
        &emb,
        &tossnet(Variant::TossNet),
        &mut |_, _, _| {},
        &mut |_| {},
    )
    .unwrap();
    let mut scores = vec![("tossnet".to_string(), test_ade(&emb, &data).0)];
    let analy = common::tmp("run-analy");
    train(
        &data,
        &analy,
        &tossnet(Variant::AnalyTossNet),
        &mut |_, _, _| {},
        &mut |_| {},
    )
    .unwrap();
    scores.push(("analy-tossnet".into(), test_ade(&analy, &data).0));
    for (kind, epochs) in [
        (BaselineKind::Mlp, 40),
        (BaselineKind::EMlp, 40),
        (BaselineKind::EGpr, 1),
        (BaselineKind::AttenS2S, 25),
        (BaselineKind::ConvS2S, 25),
    ] {
        let run = common::tmp(&format!("run-{}", kind.name()));
        let mut cfg = base(kind, epochs);
        if kind == BaselineKind::ConvS2S {
            cfg.optimizer.learning_rate = 1e-3;
        }
        if kind.needs_embedding() {
            cfg.embedding_run = Some(emb.display().to_string());
        }
        let state = train_baseline(&data, &run, &cfg, &mut |_, _, _| {}, &mut |_| {}).unwrap();
        assert!(state.finished && state.best_val.unwrap().is_finite());
        let (ade, first) = test_ade(&run, &data);
        // Reloading gives the same predictions.
        assert_eq!(test_ade(&run, &data).1, first, "{} reload", kind.name());
        scores.push((kind.name().into(), ade));
    }
    eprintln!("test position ADE, mean trajectory {mean_ade:.4e} m:");
    for (name, ade) in &scores {
        eprintln!("  {name:>14}: {ade:.4e} m");
    }
    for (name, ade) in &scores {
        assert!(
            *ade < mean_ade,
            "{name}: {ade:e} ≥ mean trajectory {mean_ade:e}"
        );
    }

    // Analytical: `train` only writes the run directory; `eval` is the physics baseline.
    let run = common::tmp("run-analytical");
    let st = train_baseline(
        &data,
        &run,
        &BaselineConfig::new(BaselineKind::Analytical),
        &mut |_, _, _| {},
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(st.epochs_done, 0);
    let direct = summarize(&evaluate_analytical(
        &TossData::load(&data, Subset::Test).unwrap(),
    ));
    assert_eq!(test_ade(&run, &data).0, direct.mean.ade_pos_m);

    // e-MLP needs an embedding run trained on the same split.
    let e = train_baseline(
        &data,
        &common::tmp("run-no-embedding"),
        &base(BaselineKind::EMlp, 1),
        &mut |_, _, _| {},
        &mut |_| {},
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("embedding run"), "{e}");
    let mut other = base(BaselineKind::EGpr, 1).with_fold(Some(1));
    other.embedding_run = Some(emb.display().to_string());
    let e = train_baseline(
        &data,
        &common::tmp("run-fold"),
        &other,
        &mut |_, _, _| {},
        &mut |_| {},
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("fold"), "{e}");
    // A corrupt GP file is a one-line error naming it.
    let gp = std::env::temp_dir()
        .join(format!(
            "tossnet-baselines-{}-run-e-gpr",
            std::process::id()
        ))
        .join("gp.json");
    let text = std::fs::read_to_string(&gp).unwrap();
    std::fs::write(&gp, &text[..text.len() / 2]).unwrap();
    let e = Run::load(gp.parent().unwrap()).err().unwrap().to_string();
    assert!(e.contains("gp.json") && !e.contains('\n'), "{e}");
    for d in [data, emb, analy] {
        let _ = std::fs::remove_dir_all(d);
    }
}
