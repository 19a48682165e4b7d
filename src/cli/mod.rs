//! One file per command: each defines its flags (`Args`, clap derive), parses them, calls the
//! library and prints. Shared here: the global options, the object library and simulator
//! configuration files, the worker pool, and value parsers that take their names from the
//! library's enums (each name written once, in the library).

pub mod apps;
pub mod bench;
pub mod calibrate;
pub mod compare;
pub mod config;
pub mod demo;
pub mod ensemble;
pub mod eval;
pub mod export;
pub mod figures;
pub mod identify;
pub mod import;
pub mod juggle;
pub mod live;
pub mod merge;
pub mod objects;
pub mod pitch;
pub mod predict;
pub mod report;
pub mod simulate;
pub mod summary;
pub mod train;

use anyhow::{bail, Context, Result};
use clap::builder::{PossibleValuesParser, TypedValueParser};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Instant;
use tossnet_data::{generate, GenerateOptions};
use tossnet_sim::names::Named;
use tossnet_sim::object::ObjectLibrary;
use tossnet_sim::SimConfig;

/// Options every command sees.
pub struct Ctx {
    /// `--objects FILE`: an object library instead of the built-in one.
    pub objects: Option<PathBuf>,
}

impl Ctx {
    /// The object library: `--objects FILE` or the built-in one.
    pub fn library(&self) -> Result<ObjectLibrary> {
        Ok(match &self.objects {
            Some(p) => ObjectLibrary::from_file(p)?,
            None => ObjectLibrary::builtin(),
        })
    }
}

/// A value parser for a library enum: its names are the possible values (`--help` lists them).
pub fn named<T: Named + Send + Sync>() -> impl TypedValueParser<Value = T> {
    PossibleValuesParser::new(T::ALL.iter().map(|v| v.name()))
        .map(|s| T::parse(&s).expect("a possible value"))
}

/// A value parser for the presets `simulate` can make (not `recording`: those are imported).
pub fn simulated_preset() -> impl TypedValueParser<Value = tossnet_data::Preset> {
    use tossnet_data::Preset;
    PossibleValuesParser::new(
        Preset::ALL
            .iter()
            .filter(|p| **p != Preset::Recording)
            .map(|v| v.name()),
    )
    .map(|s| Preset::parse(&s).expect("a possible value"))
}

/// A dataset and one of its splits (`--data DIR [--split test]`).
#[derive(clap::Args)]
pub struct DataSplit {
    /// Dataset directory.
    #[arg(long)]
    pub data: PathBuf,
    /// Split of the default 70/20/10 split.
    #[arg(long, value_enum, default_value = "test")]
    pub split: SplitArg,
}

/// A split of the default 70/20/10 split.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum SplitArg {
    /// The test split (shared by all folds).
    Test,
    /// The validation split.
    Val,
    /// The training split.
    Train,
    /// Every toss.
    All,
}

impl SplitArg {
    /// The loader's subset.
    pub fn subset(self) -> tossnet_data::loader::Subset {
        use tossnet_data::loader::Subset;
        match self {
            SplitArg::Test => Subset::Test,
            SplitArg::Val => Subset::Val(None),
            SplitArg::Train => Subset::Train(None),
            SplitArg::All => Subset::All,
        }
    }
    /// Its name.
    pub fn name(self) -> String {
        clap::ValueEnum::to_possible_value(&self)
            .map(|v| v.get_name().to_string())
            .unwrap_or_default()
    }
}

/// The simulator configuration: `--config FILE` (TOML, missing fields take defaults) or the
/// defaults.
pub fn sim_config(path: &Option<PathBuf>) -> Result<SimConfig> {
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

/// The arm flags of `simulate`, `juggle` and `pitch`: a URDF in place of the built-in UR5.
#[derive(clap::Args, Clone, Default)]
pub struct RobotArgs {
    /// The arm's URDF (six revolute joints base → flange; robots/ has the UR5 and the ABB IRB
    /// 1100). Default: the built-in UR5 (DH table). Pick the toss posture with `--config`'s
    /// `[toss] release_joint_center_rad`, which is also the IK branch's home.
    #[arg(long = "robot")]
    pub urdf: Option<PathBuf>,
    /// The URDF link that is the robot base frame (default: the root link).
    #[arg(long, requires = "urdf")]
    pub base_link: Option<String>,
    /// The URDF link that is the flange (default: tool0, else the chain's only leaf).
    #[arg(long, requires = "urdf")]
    pub flange_link: Option<String>,
}

/// [`sim_config`] with the arm of `--robot` read into `robot.arm`.
pub fn sim_config_with_robot(path: &Option<PathBuf>, robot: &RobotArgs) -> Result<SimConfig> {
    let mut cfg = sim_config(path)?;
    if let Some(urdf) = &robot.urdf {
        let arm = tossnet_sim::robot::chain::ArmDescription::from_urdf_file(
            urdf,
            robot.base_link.as_deref(),
            robot.flange_link.as_deref(),
            cfg.toss.release_joint_center_rad,
        )?;
        cfg.robot.arm = Some(arm);
        cfg.validate()
            .map_err(|e| anyhow::anyhow!("{}: {e}", urdf.display()))?;
    }
    Ok(cfg)
}

/// The worker pool of `--threads` (default: all cores).
pub fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        if t == 0 {
            bail!("--threads: must be at least 1");
        }
        b = b.num_threads(t);
    }
    Ok(b.build()?)
}

/// Generate a dataset with a progress bar; the wall time [s].
pub fn generate_with_progress(
    opts: &GenerateOptions,
    threads: Option<usize>,
    quiet: bool,
) -> Result<f64> {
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

/// The median of `v` (sorted in place).
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}
