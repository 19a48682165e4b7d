//! `tossnet`: simulate robot tosses, build the paper's datasets, and (later) train and evaluate
//! TossNet. Run `tossnet --help`.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Instant;
use tossnet_data::summary::summarize;
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_sim::object::ObjectLibrary;
use tossnet_sim::SimConfig;

mod bench_sim;
mod figures;
mod predict;
mod report;

#[derive(Parser)]
#[command(
    name = "tossnet",
    version,
    about = "Predict where a robot-tossed object will fly, from proprioception (TossNet)"
)]
struct Cli {
    /// Object library file (TOML, see docs/objects.md) instead of the built-in library.
    #[arg(long, global = true)]
    objects: Option<PathBuf>,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Simulate a small dataset (M_s by default), train a small TossNet on it and score it against the
    /// ballistic baseline (the main job on defaults).
    Demo {
        /// Output directory.
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
        /// Tosses.
        #[arg(long, default_value_t = 300)]
        n: usize,
        /// Preset to simulate: M_s (one cuboid, one grasp: learnable from a few hundred tosses),
        /// G_s, O_s or unseen.
        #[arg(long, default_value = "M_s")]
        preset: String,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Generate a dataset: M_s, G_s, O_s or unseen (paper Sec. IV-A).
    Simulate {
        /// Preset: M_s, G_s, O_s or unseen.
        #[arg(long)]
        preset: String,
        /// Tosses (default: the paper's count for the preset).
        #[arg(long)]
        n: Option<usize>,
        /// Seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output directory (re-running the same command resumes an interrupted run).
        #[arg(long)]
        out: PathBuf,
        /// Worker threads (default: all cores). Results do not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// Simulator configuration (TOML; missing fields take defaults).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Tosses per shard file.
        #[arg(long, default_value_t = 500)]
        shard_size: usize,
        /// Only shards A..B (A included, B not), for one task of a job array; the files are
        /// the same bytes as in a full run. Join the parts with `tossnet merge`.
        #[arg(long)]
        shards: Option<String>,
    },
    /// Join the parts of a dataset made with `simulate --shards` into one dataset: checks that
    /// they share one manifest and that every shard is there, complete and identical.
    Merge {
        /// Output directory (may be one of the parts).
        #[arg(long)]
        out: PathBuf,
        /// The parts' directories.
        #[arg(required = true)]
        parts: Vec<PathBuf>,
    },
    /// Print counts, slip and flight statistics of a dataset.
    Summary {
        /// Dataset directory.
        #[arg(long)]
        data: PathBuf,
    },
    /// The object library.
    Objects {
        #[command(subcommand)]
        cmd: ObjectsCmd,
    },
    /// Benchmarks printing medians.
    Bench {
        #[command(subcommand)]
        cmd: BenchCmd,
    },
    /// Print the default simulator configuration as TOML (a starting point for --config).
    Config,
    /// Train a model (TossNet, its variants or a baseline of Sec. IV-B) on a dataset; resumes
    /// an interrupted run.
    Train {
        /// Dataset directory.
        #[arg(long)]
        data: PathBuf,
        /// tossnet, syn-tossnet, r-tossnet, ft-tossnet, analy-tossnet, phys-tossnet, or a baseline:
        /// analytical, mlp, e-mlp, e-gpr, atten-s2s, conv-s2s.
        #[arg(long, default_value = "tossnet")]
        model: String,
        /// The trained TossNet run whose embedding e feeds e-mlp and e-gpr (with --folds:
        /// the directory holding its fold-k runs).
        #[arg(long)]
        embedding_run: Option<PathBuf>,
        /// Run directory (config, normalization, checkpoints, log).
        #[arg(long)]
        out: PathBuf,
        /// Training configuration (JSON as written to RUN/config.json); flags override it.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Maximum epochs.
        #[arg(long)]
        epochs: Option<usize>,
        /// Input window before release [s].
        #[arg(long)]
        window: Option<f64>,
        /// Cross-validation fold 0..4 (default: the 70/20/10 split).
        #[arg(long, conflicts_with = "folds")]
        fold: Option<usize>,
        /// TossNet variants' F/T input: `tool` (default: the reading minus the gripper's
        /// predicted wrench) or `none` (the raw reading).
        #[arg(long, value_parser = ["none", "tool"])]
        ft_compensation: Option<String>,
        /// K-fold cross-validation: train folds 0..K−1 into RUN/fold-k (K ≤ 5); `eval --run RUN`
        /// then reports mean (std) across folds.
        #[arg(long)]
        folds: Option<usize>,
        /// Use burn tensor ops for the LSTMs instead of the fused CPU operations (comparison).
        #[arg(long)]
        no_fused: bool,
    },
    /// Regenerate the paper's Tables V–IX (Markdown) from trained runs named by convention
    /// (see experiments/ablations.sh).
    Report {
        /// Directory of run directories ({M_s,G_s,O_s}-{variant}, O_s-tossnet-w0.1, …).
        #[arg(long)]
        runs: PathBuf,
        /// Directory holding the datasets M_s, G_s, O_s and unseen.
        #[arg(long)]
        data_root: PathBuf,
        /// Also write the Markdown here.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Draw Fig. 14 (learning curves of the variants) and Fig. 13 (predicted vs true trajectory
    /// of one test toss) as PNG and SVG.
    Figures {
        /// Directory of run directories (as for `report`).
        #[arg(long)]
        runs: PathBuf,
        /// The dataset the runs were trained on.
        #[arg(long)]
        data: PathBuf,
        /// Dataset name in the run names ({set}-tossnet, …).
        #[arg(long, default_value = "O_s")]
        set: String,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Test-split toss (row) for Fig. 13.
        #[arg(long, default_value_t = 0)]
        toss: usize,
    },
    /// Predict one recorded toss with the real-time predictor (Algorithm 1).
    Predict {
        /// Trained run directory.
        #[arg(long)]
        run: PathBuf,
        /// A dataset shard (.npz, with --entry) or a toss record (.json, format in docs/model.md).
        #[arg(long)]
        input: PathBuf,
        /// Row of the shard to predict.
        #[arg(long, default_value_t = 0)]
        entry: usize,
        /// Write the trajectory here (.json or .csv).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write the input streams as a JSON toss record here (an example of the format).
        #[arg(long)]
        save_input: Option<PathBuf>,
    },
    /// Identify each held object's mass, CoM and inertia from the raw F/T and robot streams
    /// and score them against the dataset's truth, per object.
    Identify {
        /// Dataset directory.
        #[arg(long)]
        data: PathBuf,
        /// Split of the default 70/20/10 split.
        #[arg(long, value_enum, default_value = "test")]
        split: SplitArg,
        /// Identification settings (TOML, the fields of `IdentifyConfig`; missing fields take
        /// defaults).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Also write the scores as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Score a trained run or a physics baseline on a dataset split: rooted ADE and FDE.
    Eval {
        /// Dataset directory.
        #[arg(long)]
        data: PathBuf,
        /// Split of the default 70/20/10 split.
        #[arg(long, value_enum, default_value = "test")]
        split: SplitArg,
        /// Trained run directory (from `tossnet train`).
        #[arg(long)]
        run: Option<PathBuf>,
        /// Physics baseline to score when no --run is given (the -latency variants let the
        /// object ride the hand's follow-through until the gripper has opened).
        #[arg(long, value_enum, default_value = "ballistic")]
        baseline: BaselineArg,
        /// Also write the per-toss errors and the summary as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Also write the per-toss errors as CSV here.
        #[arg(long)]
        csv: Option<PathBuf>,
    },
}

/// A split of the default 70/20/10 split.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum SplitArg {
    Test,
    Val,
    Train,
    All,
}

impl SplitArg {
    fn subset(self) -> tossnet_data::loader::Subset {
        use tossnet_data::loader::Subset;
        match self {
            SplitArg::Test => Subset::Test,
            SplitArg::Val => Subset::Val(None),
            SplitArg::Train => Subset::Train(None),
            SplitArg::All => Subset::All,
        }
    }
    fn name(self) -> &'static str {
        match self {
            SplitArg::Test => "test",
            SplitArg::Val => "val",
            SplitArg::Train => "train",
            SplitArg::All => "all",
        }
    }
}

/// A physics baseline of `eval`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum BaselineArg {
    /// The end-effector state extrapolated to release, flying ballistically.
    Ballistic,
    /// Newton–Euler flight from the nominal grasp with the true mass properties (Sec. IV-B).
    Analytical,
    /// Analytical, the object carried through the gripper's opening latency first.
    AnalyticalLatency,
    /// The flight of the object identified from the F/T window, from the sensed release state.
    Identified,
    /// Identified, carried through the gripper's opening latency first.
    IdentifiedLatency,
}

#[derive(Subcommand)]
enum ObjectsCmd {
    /// List objects with their mass properties.
    List,
    /// Show one object's parts and mass properties.
    Show {
        /// Object name.
        name: String,
    },
}

#[derive(Subcommand)]
enum BenchCmd {
    /// Toss simulation throughput on O_s (tosses per second).
    Sim {
        /// Tosses per repetition.
        #[arg(long, default_value_t = 200)]
        n: usize,
        /// Repetitions (the median is reported).
        #[arg(long, default_value_t = 3)]
        reps: usize,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Real-time predictor timing (per-sample update, release) beside burn's batched forward
    /// pass and the PyTorch peer in bench/ (when torch is importable).
    Infer {
        /// Dataset directory (its test split is replayed).
        #[arg(long)]
        data: PathBuf,
        /// Trained run (default: the paper-size TossNet with random weights).
        #[arg(long)]
        run: Option<PathBuf>,
        /// Input window [s] of the untrained default model.
        #[arg(long, default_value_t = 1.0)]
        window: f64,
        /// Tosses to replay.
        #[arg(long, default_value_t = 40)]
        tosses: usize,
        /// The untrained default model when no --run is given: tossnet or phys-tossnet.
        #[arg(long, default_value = "tossnet")]
        model: String,
    },
    /// Training step time (batch 64, paper-size TossNet) beside the PyTorch peer in bench/.
    Train {
        /// Dataset directory (its test split supplies the batches).
        #[arg(long)]
        data: PathBuf,
        /// Timed steps (the median is reported).
        #[arg(long, default_value_t = 10)]
        steps: usize,
        /// Input window [s].
        #[arg(long, default_value_t = 1.0)]
        window: f64,
        /// Model variant.
        #[arg(long, default_value = "tossnet")]
        model: String,
    },
}

fn library(path: &Option<PathBuf>) -> Result<ObjectLibrary> {
    Ok(match path {
        Some(p) => ObjectLibrary::from_file(p)?,
        None => ObjectLibrary::builtin(),
    })
}

fn sim_config(path: &Option<PathBuf>) -> Result<SimConfig> {
    let Some(p) = path else {
        return Ok(SimConfig::default());
    };
    let text =
        std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?;
    let cfg: SimConfig =
        toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {}", p.display(), e.message()))?;
    cfg.validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
    Ok(cfg)
}

fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        if t == 0 {
            bail!("--threads: must be at least 1");
        }
        b = b.num_threads(t);
    }
    Ok(b.build()?)
}

/// "A..B" → A..B (the `--shards` flag).
fn parse_shard_range(s: &str) -> Result<std::ops::Range<usize>> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| anyhow::anyhow!("--shards '{s}': expected A..B, e.g. 0..4"))?;
    let num = |x: &str| {
        x.trim()
            .parse::<usize>()
            .map_err(|_| anyhow::anyhow!("--shards '{s}': '{x}' is not a shard index"))
    };
    Ok(num(a)?..num(b)?)
}

fn run_generate(opts: &GenerateOptions, threads: Option<usize>, quiet: bool) -> Result<f64> {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(opts.tosses_to_make() as u64)
    };
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} tosses {per_sec} eta {eta}")?
            .progress_chars("=> "),
    );
    bar.set_message(format!("{} → {}", opts.preset.name(), opts.out.display()));
    let t0 = Instant::now();
    pool(threads)?.install(|| generate(opts, &|| bar.inc(1)))?;
    bar.finish_and_clear();
    Ok(t0.elapsed().as_secs_f64())
}

fn print_objects(lib: &ObjectLibrary) {
    println!(
        "{:<18} {:<7} {:>5} {:>8}  {:>22}  {:>26}  material",
        "name", "set", "parts", "mass g", "CoM mm (object frame)", "principal inertia g·cm²"
    );
    for o in &lib.objects {
        let m = &o.mass;
        let c = m.com_in_object_m * 1e3;
        let i = m.principal_moments_kg_m2 * 1e7;
        let mats: Vec<&str> = o.parts.iter().map(|p| p.material.as_str()).collect();
        let mut mats = mats;
        mats.dedup();
        println!(
            "{:<18} {:<7} {:>5} {:>8.1}  {:>6.1} {:>6.1} {:>6.1}  {:>8.1} {:>8.1} {:>8.1}  {}",
            o.name,
            format!("{:?}", o.set).to_lowercase(),
            o.parts.len(),
            m.mass_kg * 1e3,
            c.x,
            c.y,
            c.z,
            i.x,
            i.y,
            i.z,
            mats.join("+")
        );
    }
}

fn main() {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => e.exit(), // --help, --version
        Err(e) => {
            // clap's message on one line (the house style for bad input).
            let text = e.to_string();
            let lines: Vec<&str> = text
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty() && !l.starts_with("For more information"))
                .collect();
            eprintln!("{}", lines.join(" "));
            std::process::exit(2);
        }
    };
    if let Err(e) = run(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.cmd {
        Cmd::Demo {
            out,
            n,
            preset,
            threads,
        } => {
            let preset = Preset::parse(&preset).map_err(anyhow::Error::msg)?;
            let opts = GenerateOptions {
                preset,
                n,
                seed: 0,
                out: out.clone(),
                shard_size: 100,
                sim: SimConfig::default(),
                library: library(&cli.objects)?,
                shards: None,
            };
            println!(
                "tossnet demo: simulating {n} {} tosses into {}",
                preset.name(),
                out.display()
            );
            let secs = run_generate(&opts, threads, false)?;
            println!(
                "simulated {n} tosses in {secs:.1} s ({:.1} tosses/s)\n",
                n as f64 / secs
            );
            print!("{}", summarize(&out)?.report());
            println!("\nload a shard in Python: see docs/dataset.md\n");
            demo_train(&out)?;
        }
        Cmd::Simulate {
            preset,
            n,
            seed,
            out,
            threads,
            config,
            shard_size,
            shards,
        } => {
            let preset = Preset::parse(&preset).map_err(anyhow::Error::msg)?;
            let opts = GenerateOptions {
                preset,
                n: n.unwrap_or(preset.default_count()),
                seed,
                out: out.clone(),
                shard_size,
                sim: sim_config(&config)?,
                library: library(&cli.objects)?,
                shards: shards.as_deref().map(parse_shard_range).transpose()?,
            };
            let secs = run_generate(&opts, threads, false)?;
            println!(
                "{}: {} tosses in {secs:.1} s ({:.1} tosses/s) → {}",
                preset.name(),
                opts.tosses_to_make(),
                opts.tosses_to_make() as f64 / secs,
                out.display()
            );
        }
        Cmd::Merge { out, parts } => {
            let m = tossnet_data::merge(&parts, &out)?;
            println!(
                "{}: {} tosses in {} shards from {} parts → {}",
                m.preset.name(),
                m.n_tosses,
                m.shards.len(),
                parts.len(),
                out.display()
            );
        }
        Cmd::Summary { data } => print!("{}", summarize(&data)?.report()),
        Cmd::Objects { cmd } => {
            let lib = library(&cli.objects)?;
            match cmd {
                ObjectsCmd::List => print_objects(&lib),
                ObjectsCmd::Show { name } => {
                    let o = lib.get(&name)?;
                    println!("{}", serde_json::to_string_pretty(o)?);
                }
            }
        }
        Cmd::Bench {
            cmd: BenchCmd::Sim { n, reps, threads },
        } => bench_sim::bench_sim(&cli.objects, n, reps, threads)?,
        Cmd::Bench {
            cmd:
                BenchCmd::Infer {
                    data,
                    run,
                    window,
                    tosses,
                    model,
                },
        } => predict::bench_infer(
            &data,
            run.as_deref(),
            window,
            tosses,
            tossnet_model::model::Variant::parse(&model)
                .map_err(|e| anyhow::anyhow!("--model: {e}"))?,
        )?,
        Cmd::Bench {
            cmd:
                BenchCmd::Train {
                    data,
                    steps,
                    window,
                    model,
                },
        } => predict::bench_train(&data, steps, window, &model)?,
        Cmd::Report {
            runs,
            data_root,
            out,
        } => report::report_cmd(&runs, &data_root, out.as_deref())?,
        Cmd::Figures {
            runs,
            data,
            set,
            out,
            toss,
        } => figures::figures_cmd(&runs, &data, &set, &out, toss)?,
        Cmd::Predict {
            run,
            input,
            entry,
            out,
            save_input,
        } => predict::predict_cmd(&run, &input, entry, out.as_deref(), save_input.as_deref())?,
        Cmd::Config => print!("{}", toml::to_string_pretty(&SimConfig::default())?),
        Cmd::Identify {
            data,
            split,
            config,
            json,
        } => identify(&data, split, config.as_deref(), json.as_deref())?,
        Cmd::Eval {
            data,
            split,
            run,
            baseline,
            json,
            csv,
        } => eval(
            &data,
            split,
            run.as_deref(),
            baseline,
            json.as_deref(),
            csv.as_deref(),
        )?,
        Cmd::Train {
            data,
            model,
            embedding_run,
            out,
            config,
            epochs,
            window,
            fold,
            folds,
            no_fused,
            ft_compensation,
        } => match folds {
            None => {
                tossnet_model::lstm_fused::set_enabled(!no_fused);
                train_cmd(
                    &data,
                    &out,
                    &TrainArgs {
                        model: &model,
                        config: config.as_deref(),
                        embedding_run: embedding_run.as_deref(),
                        epochs,
                        window,
                        fold,
                        ft_compensation: ft_compensation.as_deref(),
                    },
                )?
            }
            Some(k) => {
                if k == 0 || k > tossnet_data::splits::FOLDS {
                    bail!("--folds: {k} is not in 1..={}", tossnet_data::splits::FOLDS);
                }
                tossnet_model::lstm_fused::set_enabled(!no_fused);
                for f in 0..k {
                    println!("fold {f} of {k}:");
                    let dir = out.join(format!("fold-{f}"));
                    train_cmd(
                        &data,
                        &dir,
                        &TrainArgs {
                            model: &model,
                            config: config.as_deref(),
                            embedding_run: embedding_run.as_deref(),
                            epochs,
                            window,
                            fold: Some(f),
                            ft_compensation: ft_compensation.as_deref(),
                        },
                    )?;
                }
            }
        },
    }
    Ok(())
}

fn identified_baseline(
    d: &tossnet_data::loader::TossData,
    carry: bool,
) -> Vec<tossnet_model::metrics::TossErrors> {
    let (e, fell_back) = tossnet_model::baseline::evaluate_identified(d, carry);
    if fell_back > 0 {
        eprintln!("identified: {fell_back} tosses not identified, scored as the ballistic guess");
    }
    e
}

fn identify(
    data: &std::path::Path,
    split: SplitArg,
    config: Option<&std::path::Path>,
    json: Option<&std::path::Path>,
) -> Result<()> {
    use tossnet_model::identify::{dataset::evaluate, IdentifyConfig};
    let cfg: IdentifyConfig = match config {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("{}", p.display()))?;
            toml::from_str(&text)
                .map_err(|e| anyhow::anyhow!("{}: {}", p.display(), e.message()))?
        }
        None => IdentifyConfig::default(),
    };
    let d = tossnet_data::loader::TossData::load(data, split.subset())?;
    let report = evaluate(&d, &cfg);
    print!("{}", report.markdown());
    if let Some(path) = json {
        let v = serde_json::json!({ "data": data, "split": split.name(), "config": cfg, "rows": report.rows, "tosses": report.tosses });
        tossnet_data::dataset::write_atomic(path, &serde_json::to_vec_pretty(&v)?)?;
    }
    Ok(())
}

fn eval(
    data: &std::path::Path,
    split_arg: SplitArg,
    run: Option<&std::path::Path>,
    baseline: BaselineArg,
    json: Option<&std::path::Path>,
    csv: Option<&std::path::Path>,
) -> Result<()> {
    use tossnet_model::metrics::summarize;
    let (split, subset) = (split_arg.name(), split_arg.subset());
    if let Some(r) = run {
        let folds = report::fold_dirs(r);
        if !folds.is_empty() {
            return report::eval_folds(data, split, subset, r, &folds, json);
        }
    }
    let (errors, predictor) = match run {
        Some(r) => {
            let trained = tossnet_model::runs::Run::load(r)?;
            let name = format!("{} ({})", trained.name(), r.display());
            (trained.evaluate(data, subset)?, name)
        }
        None => {
            use tossnet_model::baseline as b;
            let eval: fn(&tossnet_data::loader::TossData) -> Vec<_> = match baseline {
                BaselineArg::Ballistic => b::evaluate_ballistic,
                BaselineArg::Analytical => b::evaluate_analytical,
                BaselineArg::AnalyticalLatency => b::evaluate_analytical_carried,
                BaselineArg::Identified => |d| identified_baseline(d, false),
                BaselineArg::IdentifiedLatency => |d| identified_baseline(d, true),
            };
            let d = tossnet_data::loader::TossData::load(data, subset)?;
            let name = clap::ValueEnum::to_possible_value(&baseline)
                .map(|v| v.get_name().to_string())
                .unwrap_or_default();
            (eval(&d), format!("{name} baseline"))
        }
    };
    let s = summarize(&errors);
    println!(
        "{split} split of {} ({} tosses), {predictor}",
        data.display(),
        s.n
    );
    println!("| metric | ADE | FDE |\n|---|---|---|");
    println!(
        "| position [m] | {:.3e} ({:.3e}) | {:.3e} ({:.3e}) |",
        s.mean.ade_pos_m, s.std.ade_pos_m, s.mean.fde_pos_m, s.std.fde_pos_m
    );
    println!(
        "| orientation, rotation-vector L2 [rad] | {:.3e} ({:.3e}) | {:.3e} ({:.3e}) |",
        s.mean.ade_rotvec_rad, s.std.ade_rotvec_rad, s.mean.fde_rotvec_rad, s.std.fde_rotvec_rad
    );
    println!(
        "| orientation, geodesic [rad] | {:.3e} ({:.3e}) | {:.3e} ({:.3e}) |",
        s.mean.ade_geodesic_rad,
        s.std.ade_geodesic_rad,
        s.mean.fde_geodesic_rad,
        s.std.fde_geodesic_rad
    );
    if let Some(path) = json {
        let v = serde_json::json!({ "dataset": data, "split": split, "predictor": predictor, "summary": s, "per_toss": errors });
        tossnet_data::dataset::write_atomic(path, &serde_json::to_vec_pretty(&v)?)?;
    }
    if let Some(path) = csv {
        let mut text = String::from(
            "toss,ade_pos_m,fde_pos_m,ade_rotvec_rad,fde_rotvec_rad,ade_geodesic_rad,fde_geodesic_rad\n",
        );
        // Rows are the split's tosses in ascending global index (the loader's order).
        let m = tossnet_data::Manifest::load(data)?;
        let mut idx = subset.indices(m.n_tosses, m.seed);
        idx.sort_unstable();
        for (i, e) in idx.iter().zip(&errors) {
            text += &format!(
                "{i},{},{},{},{},{},{}\n",
                e.ade_pos_m,
                e.fde_pos_m,
                e.ade_rotvec_rad,
                e.fde_rotvec_rad,
                e.ade_geodesic_rad,
                e.fde_geodesic_rad
            );
        }
        tossnet_data::dataset::write_atomic(path, text.as_bytes())?;
    }
    Ok(())
}

/// What `tossnet train` was asked for, beside the dataset and the run directory.
struct TrainArgs<'a> {
    model: &'a str,
    config: Option<&'a std::path::Path>,
    embedding_run: Option<&'a std::path::Path>,
    epochs: Option<usize>,
    window: Option<f64>,
    fold: Option<usize>,
    ft_compensation: Option<&'a str>,
}

fn train_cmd(data: &std::path::Path, out: &std::path::Path, a: &TrainArgs) -> Result<()> {
    use tossnet_model::baseline::run::{train_baseline, BaselineConfig, BaselineKind};
    use tossnet_model::compensation::FtCompensation;
    use tossnet_model::model::{TossNetConfig, Variant};
    use tossnet_model::training::{train, TrainConfig};
    if let Some(f) = a.fold {
        if f >= tossnet_data::splits::FOLDS {
            bail!("--fold: {f} is not in 0..{}", tossnet_data::splits::FOLDS);
        }
    }
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template(
            "epoch {prefix} [{bar:30}] {pos}/{len} steps, loss {msg} eta {eta}",
        )?
        .progress_chars("=> "),
    );
    let epoch_no = std::cell::Cell::new(1);
    let mut on_step = |step: usize, steps: usize, loss: f64| {
        bar.set_length(steps as u64);
        bar.set_position(step as u64);
        bar.set_prefix(epoch_no.get().to_string());
        bar.set_message(format!("{loss:.4}"));
    };
    let mut on_epoch = |log: &tossnet_model::training::EpochLog| {
        let line = format!(
            "epoch {:>3}: train {:.5}  val {:.5}  ({:.1} s)",
            log.epoch, log.train_loss, log.val_loss, log.seconds
        );
        // A hidden bar (output not a terminal) drops println; logs still need the line.
        if bar.is_hidden() {
            eprintln!("{line}");
        } else {
            bar.println(line);
        }
        epoch_no.set(log.epoch + 1);
    };
    // --epochs / --window / --fold over either configuration (the fields share their names).
    macro_rules! overrides {
        ($cfg:ident) => {
            if let Some(e) = a.epochs {
                $cfg.epochs = e;
            }
            if let Some(w) = a.window {
                $cfg.window_s = w;
            }
            if a.fold.is_some() {
                $cfg.fold = a.fold;
            }
        };
    }
    let (name, state, weights) = if let Some(kind) = BaselineKind::parse(a.model) {
        let mut cfg = match a.config {
            Some(p) => BaselineConfig::read(p)?,
            None => BaselineConfig::new(kind),
        };
        if a.ft_compensation.is_some() {
            bail!("--ft-compensation: only the TossNet variants take it (baselines see raw F/T)");
        }
        cfg.baseline = kind;
        overrides!(cfg);
        if let Some(r) = a.embedding_run {
            // Absolute, so the run loads from any working directory.
            let abs = std::fs::canonicalize(r)
                .map_err(|e| anyhow::anyhow!("--embedding-run: {}: {e}", r.display()))?;
            cfg.embedding_run = Some(abs.display().to_string());
        } else if kind.needs_embedding() && cfg.embedding_run.is_none() {
            bail!(
                "--embedding-run: {} needs a trained TossNet run",
                kind.name()
            );
        }
        let state = train_baseline(data, out, &cfg, &mut on_step, &mut on_epoch)?;
        let weights = match kind {
            BaselineKind::Analytical => "config.json",
            BaselineKind::EGpr => "gp.json",
            _ => "model.safetensors",
        };
        (kind.name(), state, weights)
    } else {
        let variant = Variant::parse(a.model).map_err(|e| {
            anyhow::anyhow!(
                "--model: {e}; or a baseline: analytical, mlp, e-mlp, e-gpr, atten-s2s, conv-s2s"
            )
        })?;
        if a.embedding_run.is_some() {
            bail!("--embedding-run: only e-mlp and e-gpr take an embedding run");
        }
        let mut cfg = match a.config {
            Some(p) => TrainConfig::read(p)?,
            None => TrainConfig::new(TossNetConfig::new(variant)),
        };
        cfg.model.variant = variant;
        overrides!(cfg);
        match a.ft_compensation {
            Some("none") => cfg.ft_compensation = FtCompensation::None,
            Some(_) => cfg.ft_compensation = FtCompensation::Tool,
            None => {}
        }
        let state = train(data, out, &cfg, &mut on_step, &mut on_epoch)?;
        (variant.name(), state, "model.safetensors")
    };
    bar.finish_and_clear();
    if state.epochs_done == 0 {
        println!("{name}: nothing to train; run directory {}", out.display());
        return Ok(());
    }
    println!(
        "{name}: best val loss {:.5} at epoch {} of {} → {}",
        state.best_val.unwrap_or(f64::NAN),
        state.best_epoch,
        state.epochs_done,
        out.join(weights).display()
    );
    Ok(())
}

/// The demo's training step: a small TossNet on the demo dataset, scored on its test split.
fn demo_train(data: &std::path::Path) -> Result<()> {
    use tossnet_data::loader::{Subset, TossData};
    use tossnet_model::metrics::summarize as score;
    use tossnet_model::model::{TossNetConfig, Variant};
    use tossnet_model::training::TrainConfig;
    let run = data.join("run-tossnet");
    let _ = std::fs::remove_dir_all(&run);
    let cfg = TrainConfig::new(
        TossNetConfig::new(Variant::TossNet)
            .with_encoder_hidden(32)
            .with_embedding(32)
            .with_decoder_hidden(32),
    )
    .with_window_s(0.5)
    .with_batch_size(16)
    .with_epochs(20)
    .with_patience(5)
    .with_learning_rate(3e-3);
    println!(
        "training a small TossNet (hidden 32, 0.5 s window) → {}",
        run.display()
    );
    let t0 = Instant::now();
    let state = tossnet_model::training::train(data, &run, &cfg, &mut |_, _, _| {}, &mut |log| {
        println!(
            "  epoch {:>2}: train {:.4}  val {:.4}",
            log.epoch, log.train_loss, log.val_loss
        )
    })?;
    println!(
        "trained {} epochs in {:.1} s (best val {:.4} at epoch {})",
        state.epochs_done,
        t0.elapsed().as_secs_f64(),
        state.best_val.unwrap_or(f64::NAN),
        state.best_epoch
    );
    let trained = tossnet_model::inference::TrainedRun::load(&run)?;
    let model = score(&trained.evaluate(data, Subset::Test)?);
    let ball = score(&tossnet_model::baseline::evaluate_ballistic(
        &TossData::load(data, Subset::Test)?,
    ));
    println!("\ntest split ({} tosses), mean rooted ADE / FDE:", model.n);
    println!("| predictor | position ADE [m] | position FDE [m] | orientation ADE [rad] | orientation FDE [rad] |");
    println!("|---|---|---|---|---|");
    for (name, s) in [
        ("small TossNet", model),
        ("ballistic (end-effector release state)", ball),
    ] {
        println!(
            "| {name} | {:.4} | {:.4} | {:.4} | {:.4} |",
            s.mean.ade_pos_m, s.mean.fde_pos_m, s.mean.ade_rotvec_rad, s.mean.fde_rotvec_rad
        );
    }
    println!("\ntrain the full model: tossnet train --data DIR --model tossnet --out RUN (docs/model.md)");
    Ok(())
}
