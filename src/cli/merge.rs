//! `tossnet merge`: join the parts of a dataset made with `simulate --shards`.

use anyhow::Result;
use std::path::PathBuf;

/// Flags of `tossnet merge`.
#[derive(clap::Args)]
pub struct Args {
    /// Output directory (may be one of the parts).
    #[arg(long)]
    out: PathBuf,
    /// The parts' directories.
    #[arg(required = true)]
    parts: Vec<PathBuf>,
}

/// Run `tossnet merge`.
pub fn run(a: Args) -> Result<()> {
    let m = tossnet_data::merge(&a.parts, &a.out)?;
    println!(
        "{}: {} tosses in {} shards from {} parts → {}",
        m.preset.name(),
        m.n_tosses,
        m.shards.len(),
        a.parts.len(),
        a.out.display()
    );
    Ok(())
}
