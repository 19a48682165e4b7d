//! The configuration examples of docs/real-robots.md parse as the types they document (a
//! renamed field or a key that TOML puts in the wrong table fails here).

use tossnet_real::config::ImportConfig;
use tossnet_real::live::LiveConfig;

fn toml_blocks() -> Vec<String> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/real-robots.md");
    let text = std::fs::read_to_string(path).unwrap();
    let mut out = Vec::new();
    let mut cur: Option<String> = None;
    for line in text.lines() {
        match (&mut cur, line.trim_start()) {
            (None, "```toml") => cur = Some(String::new()),
            (Some(_), "```") => out.push(cur.take().unwrap()),
            (Some(b), _) => {
                b.push_str(line);
                b.push('\n');
            }
            _ => {}
        }
    }
    out
}

#[test]
fn the_import_and_live_examples_parse() {
    let blocks = toml_blocks();
    let import: Vec<_> = blocks.iter().filter(|b| b.contains("[mocap]")).collect();
    let live: Vec<_> = blocks
        .iter()
        .filter(|b| b.contains("release_output_bit"))
        .collect();
    assert_eq!((import.len(), live.len()), (1, 1), "{blocks:?}");
    let i: ImportConfig = toml::from_str(import[0]).unwrap();
    assert_eq!(i.ft.clock.offset_s, 1234.0371);
    assert_eq!(i.ft.bias, [0.0; 6]);
    let l: LiveConfig = toml::from_str(live[0]).unwrap();
    assert_eq!(l.timeout_s, 1.0);
    assert_eq!(l.max_filled_run, 5);
}
