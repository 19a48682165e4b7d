//! `tossnet config`: the default simulator configuration as TOML (a start for `--config`).

use anyhow::Result;

/// Run `tossnet config`.
pub fn run() -> Result<()> {
    print!(
        "{}",
        toml::to_string_pretty(&tossnet_sim::SimConfig::default())?
    );
    Ok(())
}
