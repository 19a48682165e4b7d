//! The command line: bad input gives one clear error line and a non-zero exit, no partial output.

use std::process::Command;

fn tossnet(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tossnet"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).to_string(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("tossnet-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn assert_one_line_error(stderr: &str, needle: &str) {
    let lines: Vec<_> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "expected one error line, got: {stderr}");
    assert!(lines[0].contains(needle), "'{needle}' not in: {stderr}");
}

#[test]
fn unknown_preset() {
    let out = tmp("preset");
    let (code, _, err) = tossnet(&[
        "simulate",
        "--preset",
        "X_s",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert_one_line_error(&err, "invalid value 'X_s' for '--preset <PRESET>'");
    assert!(!out.exists());
}

#[test]
fn unknown_object_lists_the_available_ones() {
    let (code, _, err) = tossnet(&["objects", "show", "no_such_thing"]);
    assert_ne!(code, 0);
    assert_one_line_error(&err, "no_such_thing");
    assert!(err.contains("cuboid"), "{err}");
}

#[test]
fn missing_and_bad_object_files_name_the_file() {
    let (code, _, err) = tossnet(&["--objects", "/nonexistent/objs.toml", "objects", "list"]);
    assert_ne!(code, 0);
    assert_one_line_error(&err, "/nonexistent/objs.toml");
    let d = tmp("badobj");
    std::fs::create_dir_all(&d).unwrap();
    let f = d.join("objs.toml");
    std::fs::write(
        &f,
        "[[objects]]\nname = \"x\"\nset = \"seen\"\ndescription = \"\"\n[[objects.parts]]\nshape = \"sphere\"\nradius_m = -0.02\nmaterial = \"wood\"\n",
    )
    .unwrap();
    let (code, _, err) = tossnet(&["--objects", f.to_str().unwrap(), "objects", "list"]);
    assert_ne!(code, 0);
    assert_one_line_error(&err, "radius_m");
    assert!(err.contains("objs.toml"), "{err}");
}

#[test]
fn bad_config_names_the_field() {
    let d = tmp("badcfg");
    std::fs::create_dir_all(&d).unwrap();
    let f = d.join("sim.toml");
    let out = d.join("out");
    let (o, c) = (out.to_str().unwrap(), f.to_str().unwrap());
    let simulate = |extra: &[&str]| {
        let mut args = vec!["simulate", "--preset", "M_s", "--n", "2", "--out", o];
        args.extend_from_slice(extra);
        tossnet(&args)
    };
    for (text, field) in [
        ("[flight]\nhorizon_s = -1.0\n", "flight.horizon_s"),
        ("[flight]\nhorizon = 1.0\n", "horizon"),
    ] {
        std::fs::write(&f, text).unwrap();
        let (code, _, err) = simulate(&["--config", c]);
        assert_ne!(code, 0);
        assert_one_line_error(&err, field);
        assert!(!out.exists(), "no partial output");
    }
    let (code, _, err) = simulate(&["--threads", "0"]);
    assert_ne!(code, 0);
    assert_one_line_error(&err, "--threads");
}

#[test]
fn corrupt_dataset_is_reported_with_its_file() {
    let d = tmp("corrupt");
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("manifest.json"), "{ not json").unwrap();
    let (code, _, err) = tossnet(&["summary", "--data", d.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert_one_line_error(&err, "manifest.json");
}

#[test]
fn folds_eval_predict_and_report_end_to_end() {
    use tossnet_model::nn::model::{TossNetConfig, Variant};
    use tossnet_model::train::{OptimizerConfig, TrainConfig};
    let root = tmp("e2e");
    let (data, runs) = (root.join("M_s"), root.join("runs"));
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let (code, _, err) = tossnet(&[
        "simulate",
        "--preset",
        "M_s",
        "--n",
        "40",
        "--out",
        &s(&data),
        "--shard-size",
        "20",
    ]);
    assert_eq!(code, 0, "{err}");
    let cfg = root.join("tiny.json");
    let tiny = TrainConfig::new(
        TossNetConfig::new(Variant::TossNet)
            .with_encoder_hidden(8)
            .with_embedding(8)
            .with_decoder_hidden(8),
    )
    .with_window_s(0.1)
    .with_optimizer(OptimizerConfig::new().with_batch_size(8));
    std::fs::write(&cfg, serde_json::to_string(&tiny).unwrap()).unwrap();
    let run = runs.join("M_s-tossnet");
    let (code, _, err) = tossnet(&[
        "train",
        "--data",
        &s(&data),
        "--out",
        &s(&run),
        "--config",
        &s(&cfg),
        "--epochs",
        "1",
        "--folds",
        "2",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        run.join("fold-0/model.safetensors").exists()
            && run.join("fold-1/model.safetensors").exists()
    );
    let (code, out, err) = tossnet(&["eval", "--data", &s(&data), "--run", &s(&run)]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("2 folds"), "{out}");
    // The identification and the baseline built on it.
    let (code, out, err) = tossnet(&["identify", "--data", &s(&data), "--split", "all"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("| all (M_s) |"), "{out}");
    let (code, out, err) = tossnet(&[
        "eval",
        "--data",
        &s(&data),
        "--baseline",
        "identified-latency",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("identified-latency baseline"), "{out}");
    let bad = data.join("bad-identify.toml");
    std::fs::write(&bad, "half_window = 0.02\n").unwrap();
    let (code, _, err) = tossnet(&["identify", "--data", &s(&data), "--config", &s(&bad)]);
    assert_ne!(code, 0);
    assert_one_line_error(&err, "unknown field `half_window`");
    let (code, _, err) = tossnet(&["eval", "--data", &s(&data), "--baseline", "oracle"]);
    assert_ne!(code, 0);
    assert_one_line_error(&err, "invalid value 'oracle' for '--baseline");

    // predict from a shard entry, then from the same toss saved as JSON: the same trajectory.
    let fold = run.join("fold-0");
    let shard = data.join("shard_00001.npz");
    let (a, rec, b) = (
        root.join("a.json"),
        root.join("rec.json"),
        root.join("b.json"),
    );
    let (code, out, err) = tossnet(&[
        "predict",
        "--run",
        &s(&fold),
        "--input",
        &s(&shard),
        "--entry",
        "3",
        "--out",
        &s(&a),
        "--save-input",
        &s(&rec),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("vs the recorded flight"), "{out}");
    let (code, _, err) = tossnet(&[
        "predict",
        "--run",
        &s(&fold),
        "--input",
        &s(&rec),
        "--out",
        &s(&b),
    ]);
    assert_eq!(code, 0, "{err}");
    let read = |p: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let (ja, jb) = (read(&a), read(&b));
    assert_eq!(ja["com_position_world_m"].as_array().unwrap().len(), 60);
    assert_eq!(ja["com_position_world_m"], jb["com_position_world_m"]);
    // A truncated record is one error line naming the file; no output is written.
    let text = std::fs::read_to_string(&rec).unwrap();
    std::fs::write(&rec, &text[..text.len() / 2]).unwrap();
    let c = root.join("c.json");
    let (code, _, err) = tossnet(&[
        "predict",
        "--run",
        &s(&fold),
        "--input",
        &s(&rec),
        "--out",
        &s(&c),
    ]);
    assert_ne!(code, 0);
    assert_one_line_error(&err, "rec.json");
    assert!(!c.exists());

    // phys-TossNet through the same commands: train, eval, predict from a shard entry and from
    // the record saved from it (which keeps the grasp width): the same trajectory.
    let phys = runs.join("M_s-phys-tossnet");
    let (code, _, err) = tossnet(&[
        "train",
        "--data",
        &s(&data),
        "--model",
        "phys-tossnet",
        "--out",
        &s(&phys),
        "--config",
        &s(&cfg),
        "--epochs",
        "1",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(phys.join("identification.json").exists());
    let (ep, eb, eall) = (
        root.join("e-phys.json"),
        root.join("e-ball.json"),
        root.join("e-all.json"),
    );
    let (code, out, err) = tossnet(&[
        "eval",
        "--data",
        &s(&data),
        "--run",
        &s(&phys),
        "--json",
        &s(&ep),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("phys-tossnet"), "{out}");
    // Two predictors on the same tosses, paired; another split is refused.
    let (code, _, err) = tossnet(&["eval", "--data", &s(&data), "--json", &s(&eb)]);
    assert_eq!(code, 0, "{err}");
    let (code, out, err) = tossnet(&["compare", &s(&ep), &s(&eb), "--by-object"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("| position ADE [m] |") && out.contains("| cuboid |"),
        "{out}"
    );
    let (code, _, err) = tossnet(&[
        "eval",
        "--data",
        &s(&data),
        "--split",
        "all",
        "--json",
        &s(&eall),
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = tossnet(&["compare", &s(&ep), &s(&eall)]);
    assert_ne!(code, 0);
    assert_one_line_error(&err, "scores the all split");
    let (pa, prec, pb) = (
        root.join("pa.json"),
        root.join("prec.json"),
        root.join("pb.json"),
    );
    let (code, out, err) = tossnet(&[
        "predict",
        "--run",
        &s(&phys),
        "--input",
        &s(&shard),
        "--entry",
        "3",
        "--out",
        &s(&pa),
        "--save-input",
        &s(&prec),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("phys-tossnet") && out.contains("vs the recorded flight"),
        "{out}"
    );
    assert!(read(&prec)["grasp_width_m"]
        .as_f64()
        .is_some_and(|w| w > 0.0));
    let (code, _, err) = tossnet(&[
        "predict",
        "--run",
        &s(&phys),
        "--input",
        &s(&prec),
        "--out",
        &s(&pb),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        read(&pa)["com_position_world_m"],
        read(&pb)["com_position_world_m"]
    );

    // Baselines: e-MLP on each fold's TossNet embedding, Analytical (a run directory only);
    // e-GPR without an embedding run and predict on a baseline run are one-line errors.
    let emlp = runs.join("M_s-e-mlp");
    let (code, _, err) = tossnet(&[
        "train",
        "--data",
        &s(&data),
        "--model",
        "e-mlp",
        "--embedding-run",
        &s(&run),
        "--out",
        &s(&emlp),
        "--epochs",
        "1",
        "--folds",
        "2",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(emlp.join("fold-1/model.safetensors").exists());
    let (code, out, err) = tossnet(&["eval", "--data", &s(&data), "--run", &s(&emlp)]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("2 folds"), "{out}");
    let (code, _, err) = tossnet(&[
        "train",
        "--data",
        &s(&data),
        "--model",
        "e-gpr",
        "--out",
        &s(&runs.join("M_s-e-gpr")),
    ]);
    assert_ne!(code, 0);
    assert_one_line_error(&err, "--embedding-run");
    let (code, _, err) = tossnet(&[
        "predict",
        "--run",
        &s(&emlp.join("fold-0")),
        "--input",
        &s(&shard),
    ]);
    assert_ne!(code, 0);
    assert_one_line_error(&err, "e-mlp baseline");

    // The report fills what ran and lists what did not.
    let md = root.join("report.md");
    let (code, out, err) = tossnet(&[
        "report",
        "--runs",
        &s(&runs),
        "--data-root",
        &s(&root),
        "--out",
        &s(&md),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("| TossNet (2 folds) |") && out.contains("Table IX"),
        "{out}"
    );
    assert!(
        out.contains("M_s-syn-tossnet"),
        "missing runs listed: {out}"
    );
    assert!(
        out.contains("Tables I and II") && out.contains("| e-MLP (2 folds) |"),
        "{out}"
    );
    assert!(
        out.contains("M_s-atten-s2s"),
        "missing baselines listed: {out}"
    );
    assert_eq!(std::fs::read_to_string(&md).unwrap(), out);
    // The runs table gives each fold's training time and median epoch from its state.json.
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("fold-1/state.json")).unwrap())
            .unwrap();
    let epoch_s = state["log"][0]["seconds"].as_f64().unwrap();
    let row = format!("| M_s-tossnet/fold-1 | 1 | 1 | yes | {epoch_s:.0} | {epoch_s:.1} |");
    assert!(out.contains(&row), "{row} not in {out}");

    // Figures: PNG and SVG of Fig. 14 (fold mean ± std) and Fig. 13.
    let figs = root.join("figs");
    let (code, _, err) = tossnet(&[
        "figures",
        "--runs",
        &s(&runs),
        "--data",
        &s(&data),
        "--set",
        "M_s",
        "--out",
        &s(&figs),
    ]);
    assert_eq!(code, 0, "{err}");
    for name in ["fig14_learning_curves", "fig13_trajectory"] {
        let png = std::fs::read(figs.join(format!("{name}.png"))).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{name}.png");
        let svg = std::fs::read_to_string(figs.join(format!("{name}.svg"))).unwrap();
        assert!(
            svg.contains("<svg") && svg.contains("TossNet"),
            "{name}.svg"
        );
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn bad_shard_ranges_and_merges_are_one_line_errors_without_output() {
    let out = tmp("shards");
    let o = out.to_str().unwrap();
    for (range, needle) in [("3", "expected A..B"), ("0..x", "'x' is not a shard index")] {
        let (code, _, err) = tossnet(&[
            "simulate", "--preset", "unseen", "--shards", range, "--out", o,
        ]);
        assert_ne!(code, 0);
        assert_one_line_error(&err, needle);
    }
    // 400 unseen tosses are one shard of 500: 1..2 lies outside it.
    let (code, _, err) = tossnet(&[
        "simulate", "--preset", "unseen", "--shards", "1..2", "--out", o,
    ]);
    assert_ne!(code, 0);
    assert_one_line_error(&err, "0..1");
    assert!(!out.exists(), "a refused simulate left {}", out.display());
    // Merging a directory that holds no dataset names its manifest.
    let empty = tmp("merge-empty");
    std::fs::create_dir_all(&empty).unwrap();
    let merged = tmp("merged");
    let (code, _, err) = tossnet(&[
        "merge",
        "--out",
        merged.to_str().unwrap(),
        empty.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert_one_line_error(&err, "manifest.json");
    assert!(!merged.exists());
    let _ = std::fs::remove_dir_all(&empty);
}

#[test]
fn recording_round_trip_and_a_broken_log_through_the_command_line() {
    let d = tmp("recording");
    let (data, session, imported) = (d.join("data"), d.join("session"), d.join("imported"));
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let (code, _, err) = tossnet(&[
        "simulate",
        "--preset",
        "unseen",
        "--n",
        "3",
        "--out",
        &s(&data),
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, out, err) = tossnet(&[
        "export-recording",
        "--data",
        &s(&data),
        "--out",
        &s(&session),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("3 tosses"), "{out}");
    let f = |n: &str| s(&session.join(n));
    let args = |out: &std::path::Path| {
        vec![
            "import".to_string(),
            "--robot".into(),
            f("robot.csv"),
            "--ft".into(),
            f("ft.csv"),
            "--mocap".into(),
            f("mocap.csv"),
            "--gripper".into(),
            f("gripper.csv"),
            "--config".into(),
            f("import.toml"),
            "--out".into(),
            s(out),
        ]
    };
    let run = |a: Vec<String>| tossnet(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let (code, out, err) = run(args(&imported));
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("3 tosses written"), "{out}");
    let (code, out, err) = tossnet(&["eval", "--data", &s(&imported), "--split", "all"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("position"), "{out}");
    // Motive's header without its length unit: one line naming the file and the line.
    let mocap = std::fs::read_to_string(session.join("mocap.csv")).unwrap();
    std::fs::write(
        session.join("mocap.csv"),
        mocap.replace(",Length Units,Millimeters", ""),
    )
    .unwrap();
    let again = d.join("again");
    let (code, _, err) = run(args(&again));
    assert_ne!(code, 0);
    assert_one_line_error(
        &err,
        "mocap.csv:1: 'Length Units' missing from the header line",
    );
    assert!(!again.exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn simulate_on_a_urdf_arm_and_a_bad_urdf() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let irb = root.join("robots/abb_irb1100_4_058.urdf");
    let cfg = root.join("experiments/irb1100.toml");
    let out = tmp("irb1100");
    let (code, _, err) = tossnet(&[
        "simulate",
        "--preset",
        "O_s",
        "--n",
        "3",
        "--robot",
        irb.to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    // The dataset says which arm made it.
    let manifest = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    assert!(
        manifest.contains("abb_irb1100_4_058"),
        "arm not in the manifest"
    );
    assert!(manifest.contains("joint_6"));
    let _ = std::fs::remove_dir_all(&out);
    // A URDF with a prismatic joint: one line naming the file and the joint, nothing written.
    let bad = tmp("bad-urdf");
    std::fs::create_dir_all(&bad).unwrap();
    let urdf = bad.join("slider.urdf");
    let text = std::fs::read_to_string(&irb).unwrap().replacen(
        "type=\"revolute\"",
        "type=\"prismatic\"",
        3,
    );
    std::fs::write(&urdf, text).unwrap();
    let out = bad.join("out");
    let (code, _, err) = tossnet(&[
        "simulate",
        "--preset",
        "O_s",
        "--n",
        "3",
        "--robot",
        urdf.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert_one_line_error(&err, "slider.urdf: joint joint_1: type Prismatic");
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&bad);
}

#[test]
fn calibrate_tool_through_the_command_line() {
    let d = tmp("calibrate");
    let session = d.join("session");
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let (code, _, err) = tossnet(&[
        "export-excitation",
        "--duration",
        "12",
        "--out",
        &s(&session),
    ]);
    assert_eq!(code, 0, "{err}");
    let out = d.join("cal");
    let args = |ft: &str| {
        vec![
            "calibrate-tool".to_string(),
            "--robot".into(),
            s(&session.join("robot.csv")),
            "--ft".into(),
            ft.to_string(),
            "--config".into(),
            s(&session.join("import.toml")),
            "--out".into(),
            s(&out),
        ]
    };
    let run = |a: Vec<String>| {
        let refs: Vec<&str> = a.iter().map(|x| x.as_str()).collect();
        tossnet(&refs)
    };
    let (code, stdout, err) = run(args(&s(&session.join("ft.csv"))));
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("gripper mass"), "{stdout}");
    let cal: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("calibration.json")).unwrap())
            .unwrap();
    let m = cal["tool"]["mass_kg"].as_f64().unwrap();
    assert!((m - 0.9).abs() < 2e-3, "mass {m}");
    // A truncated F/T log: one line naming the file, nothing written.
    let ft = std::fs::read_to_string(session.join("ft.csv")).unwrap();
    let broken = d.join("broken.csv");
    std::fs::write(&broken, &ft[..ft.len() / 2 + 7]).unwrap();
    let out2 = d.join("cal2");
    let mut a = args(&s(&broken));
    *a.last_mut().unwrap() = s(&out2);
    let (code, _, err) = run(a);
    assert_ne!(code, 0);
    assert_one_line_error(&err, "broken.csv");
    assert!(!out2.exists());
    let _ = std::fs::remove_dir_all(&d);
}
