//! `tossnet objects list|show NAME`: the object library.

use super::Ctx;
use anyhow::Result;
use tossnet_sim::object::ObjectLibrary;

/// Subcommands of `tossnet objects`.
#[derive(clap::Subcommand)]
pub enum Cmd {
    /// List objects with their mass properties.
    List,
    /// Show one object's parts and mass properties.
    Show {
        /// Object name.
        name: String,
    },
}

/// Run `tossnet objects …`.
pub fn run(ctx: &Ctx, cmd: Cmd) -> Result<()> {
    let lib = ctx.library()?;
    match cmd {
        Cmd::List => print_objects(&lib),
        Cmd::Show { name } => println!("{}", serde_json::to_string_pretty(lib.get(&name)?)?),
    }
    Ok(())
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
            o.set.name(),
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
