//! `tossnet`: learning to predict where a robot-tossed object will fly, from proprioception.
//! One file per command under `cli/`: each parses its flags, calls the library and prints.

mod cli;

use clap::{Parser, Subcommand};
use std::path::PathBuf;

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
    /// Simulate a small dataset (M_s by default), train a small TossNet on it and score it
    /// against the ballistic baseline (the main job on defaults).
    Demo(cli::demo::Args),
    /// Generate a dataset: M_s, G_s, O_s or unseen (paper Sec. IV-A).
    Simulate(cli::simulate::Args),
    /// Join the parts of a dataset made with `simulate --shards` into one dataset: checks that
    /// they share one manifest and that every shard is there, complete and identical.
    Merge(cli::merge::Args),
    /// Print counts, slip and flight statistics of a dataset.
    Summary(cli::summary::Args),
    /// The object library.
    Objects {
        #[command(subcommand)]
        cmd: cli::objects::Cmd,
    },
    /// Benchmarks printing medians.
    Bench {
        #[command(subcommand)]
        cmd: cli::bench::Cmd,
    },
    /// Print the default simulator configuration as TOML (a starting point for --config).
    Config,
    /// Train a model (TossNet, its variants or a baseline of Sec. IV-B) on a dataset; resumes
    /// an interrupted run.
    Train(cli::train::Args),
    /// Regenerate the paper's Tables I–IX (Markdown) from trained runs named by convention
    /// (see experiments/ablations.sh).
    Report(cli::report::Args),
    /// Draw Fig. 14 (learning curves of the variants) and Fig. 13 (predicted vs true
    /// trajectory of one test toss) as PNG and SVG.
    Figures(cli::figures::Args),
    /// Predict one recorded toss with the real-time predictor (Algorithm 1).
    Predict(cli::predict::Args),
    /// Identify each held object's mass, CoM and inertia from the raw F/T and robot streams
    /// and score them against the dataset's truth, per object.
    Identify(cli::identify::Args),
    /// Score a trained run or a physics baseline on a dataset split: rooted ADE and FDE.
    Eval(cli::eval::Args),
    /// Compare two predictors' `eval --json` files on the same tosses: paired mean differences,
    /// their 95 % bootstrap intervals, and whether the split tells the two apart.
    Compare(cli::compare::Args),
    /// A deep ensemble of trained runs: its σ scale fitted on the validation split, its
    /// 1σ/2σ coverage on the test split; writes the ensemble.json `juggle`/`pitch` take.
    Ensemble(cli::ensemble::Args),
    /// Blind juggling in simulation (paper Fig. 15): toss, predict at release, catch with a
    /// second hand in rapier; success rates per predictor and intercept time.
    Juggle(cli::juggle::Args),
    /// Precise pitching into a 7 cm cup in simulation (paper Fig. 16): search the release on
    /// mocked throws, execute it (open and closed loop), land it in rapier.
    Pitch(cli::pitch::Args),
    /// Export a dataset to a LeRobot-style layout (parquet episodes, meta/info.json), one
    /// episode per toss.
    ExportLerobot(cli::export::Args),
    /// Import a real recording session (UR RTDE CSV, ATI Net F/T log, OptiTrack Motive CSV,
    /// Robotiq status log) as a dataset, cut into tosses at the gripper's open commands.
    Import(cli::import::Args),
    /// Write a simulated dataset's tosses as the recording session a real set-up would log
    /// (the formats `import` reads, with clock offsets, drops, repeats and occlusions).
    ExportRecording(cli::import::ExportArgs),
    /// Identify the gripper's mass, CoM and inertia and the F/T zero offset from an excitation
    /// motion without an object; writes the robot description the import and `live` use.
    CalibrateTool(cli::calibrate::Args),
    /// Write a simulated excitation session (joint trajectory, RTDE and Net F/T logs) of a
    /// robot description's gripper.
    ExportExcitation(cli::calibrate::ExportArgs),
    /// Predict from a live robot (UR RTDE) and a live ATI Net F/T box (RDT) at each open
    /// command: the predicted trajectory and the latency.
    Live(cli::live::Args),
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
    let ctx = cli::Ctx {
        objects: cli.objects,
    };
    let done = match cli.cmd {
        Cmd::Demo(a) => cli::demo::run(&ctx, a),
        Cmd::Simulate(a) => cli::simulate::run(&ctx, a),
        Cmd::Merge(a) => cli::merge::run(a),
        Cmd::Summary(a) => cli::summary::run(a),
        Cmd::Objects { cmd } => cli::objects::run(&ctx, cmd),
        Cmd::Bench { cmd } => cli::bench::run(&ctx, cmd),
        Cmd::Config => cli::config::run(),
        Cmd::Train(a) => cli::train::run(a),
        Cmd::Report(a) => cli::report::run(a),
        Cmd::Figures(a) => cli::figures::run(a),
        Cmd::Predict(a) => cli::predict::run(a),
        Cmd::Identify(a) => cli::identify::run(a),
        Cmd::Eval(a) => cli::eval::run(a),
        Cmd::ExportLerobot(a) => cli::export::run(a),
        Cmd::Import(a) => cli::import::run(&ctx, a),
        Cmd::ExportRecording(a) => cli::import::run_export(&ctx, a),
        Cmd::Live(a) => cli::live::run(a),
        Cmd::CalibrateTool(a) => cli::calibrate::run(a),
        Cmd::ExportExcitation(a) => cli::calibrate::run_export(a),
        Cmd::Compare(a) => cli::compare::run(a),
        Cmd::Ensemble(a) => cli::ensemble::run(a),
        Cmd::Juggle(a) => cli::juggle::run(&ctx, a),
        Cmd::Pitch(a) => cli::pitch::run(&ctx, a),
    };
    if let Err(e) = done {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
