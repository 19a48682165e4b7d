//! `tossnet identify`: each held object's mass, CoM and inertia identified from the raw F/T
//! and robot streams, scored against the dataset's truth, per object.

use super::DataSplit;
use anyhow::{Context, Result};
use std::path::PathBuf;
use tossnet_model::identify::{dataset::evaluate, IdentifyConfig};

/// Flags of `tossnet identify`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    set: DataSplit,
    /// Identification settings (TOML, the fields of `IdentifyConfig`; missing fields take
    /// defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Also write the scores as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Run `tossnet identify`.
pub fn run(a: Args) -> Result<()> {
    let cfg: IdentifyConfig = match &a.config {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("{}", p.display()))?;
            toml::from_str(&text)
                .map_err(|e| anyhow::anyhow!("{}: {}", p.display(), e.message()))?
        }
        None => IdentifyConfig::default(),
    };
    let d = tossnet_data::loader::TossData::load(&a.set.data, a.set.split.subset())?;
    let report = evaluate(&d, &cfg);
    print!("{}", report.markdown());
    if let Some(path) = &a.json {
        let v = serde_json::json!({ "data": a.set.data, "split": a.set.split.name(), "config": cfg,
            "rows": report.rows, "tosses": report.tosses });
        tossnet_data::dataset::write_atomic(path, &serde_json::to_vec_pretty(&v)?)?;
    }
    Ok(())
}
