//! `tossnet report`: the paper's Tables V–IX (and I–IV) as Markdown from trained runs named
//! by convention (see experiments/ablations.sh and `tossnet_model::report`).

use anyhow::{Context, Result};
use std::path::PathBuf;

/// Flags of `tossnet report`.
#[derive(clap::Args)]
pub struct Args {
    /// Directory of run directories ({M_s,G_s,O_s}-{variant}, O_s-tossnet-w0.1, …).
    #[arg(long)]
    runs: PathBuf,
    /// Directory holding the datasets M_s, G_s, O_s and unseen.
    #[arg(long)]
    data_root: PathBuf,
    /// Also write the Markdown here.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Run `tossnet report`.
pub fn run(a: Args) -> Result<()> {
    let md = tossnet_model::report::tables(&a.runs, &a.data_root).context("--runs")?;
    print!("{md}");
    if let Some(path) = &a.out {
        tossnet_data::dataset::write_atomic(path, md.as_bytes())?;
    }
    Ok(())
}
