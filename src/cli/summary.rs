//! `tossnet summary`: counts, slip and flight statistics of a dataset.

use anyhow::Result;
use std::path::PathBuf;

/// Flags of `tossnet summary`.
#[derive(clap::Args)]
pub struct Args {
    /// Dataset directory.
    #[arg(long)]
    data: PathBuf,
}

/// Run `tossnet summary`.
pub fn run(a: Args) -> Result<()> {
    print!("{}", tossnet_data::summary::summarize(&a.data)?.report());
    Ok(())
}
