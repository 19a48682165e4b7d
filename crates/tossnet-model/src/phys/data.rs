//! phys-TossNet's extra inputs: the payload identification's estimate per toss (a normalized
//! input of the head) and the context the decoder needs (the sensed release reference in G₀,
//! the separation time, the identified CoM), which is not normalized.

use super::flight::{TossContext, CONTEXT};
use crate::features::Features;
use crate::identify::dataset::{identifier, identify_row};
use crate::identify::IdentifyConfig;
use rayon::prelude::*;
use tossnet_data::loader::TossData;

/// Identification features per toss: mass [kg], CoM in the TCP frame (3) [m], ln σ of the mass
/// and of the CoM (3), and 1 if identified (0 and zeros elsewhere if not).
pub const STATIC_DIM: usize = 9;

/// Context values per toss: [`TossContext::pack`] and the identified CoM (3) [m].
pub const CONTEXT_DIM: usize = CONTEXT + 3;

/// The identification features `[n, STATIC_DIM]` of every toss of `data` (default
/// identification settings, the whole recorded streams), computed in parallel; the result does
/// not depend on the thread count.
pub fn identification(data: &TossData) -> Vec<f32> {
    let cfg = IdentifyConfig::default();
    let rows: Vec<[f32; STATIC_DIM]> = (0..data.len())
        .into_par_iter()
        .map_init(
            || identifier(data, &cfg),
            |id, i| match identify_row(id, data, i) {
                Ok(e) => {
                    let ln = |s: f64| s.max(1e-12).ln() as f32;
                    let c = e.com_in_tcp_m;
                    let s = e.com_std_m;
                    [
                        e.mass_kg as f32,
                        c[0] as f32,
                        c[1] as f32,
                        c[2] as f32,
                        ln(e.mass_std_kg),
                        ln(s[0]),
                        ln(s[1]),
                        ln(s[2]),
                        1.0,
                    ]
                }
                Err(_) => [0.0; STATIC_DIM],
            },
        )
        .collect();
    rows.into_iter().flatten().collect()
}

/// The context rows `[n, CONTEXT_DIM]` of features `f` whose identification features are set,
/// the object leaving the hand `t_sep_s` after the release command.
pub fn contexts(f: &Features, t_sep_s: f64) -> Vec<f32> {
    assert_eq!(f.statics.len(), f.n * STATIC_DIM, "identification features");
    f.reference
        .iter()
        .zip(f.statics.chunks_exact(STATIC_DIM))
        .flat_map(|(r, s)| {
            let mut row = [0.0f32; CONTEXT_DIM];
            row[..CONTEXT].copy_from_slice(&TossContext::new(r, t_sep_s).pack());
            row[CONTEXT..].copy_from_slice(&s[1..4]);
            row
        })
        .collect()
}
