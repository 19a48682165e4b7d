//! The LeRobot-style export read back: the parquet frames are the dataset's synchronized
//! stream, the metadata counts and the flights are the dataset's, and a failed export leaves
//! nothing behind.

use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::record::{ListAccessor, RowAccessor};
use std::path::PathBuf;
use tossnet_data::loader::{Subset, TossData};
use tossnet_data::{generate, GenerateOptions, Preset};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tossnet-lerobot-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn exported_frames_and_flights_are_the_datasets() {
    let data = tmp("data");
    let mut sim = tossnet_sim::SimConfig::default();
    sim.grasp.grasps_per_object = 3;
    generate(
        &GenerateOptions::new(Preset::Ms, 4, &data)
            .with_seed(4)
            .with_sim(sim),
        &|| {},
    )
    .unwrap();
    let out = tmp("out");
    let e = tossnet_data::lerobot::export(&data, &out).unwrap();
    let d = TossData::load(&data, Subset::All).unwrap();
    let frames = d.sync_t_s.len();
    assert_eq!((e.episodes, e.frames, e.fps), (4, 4 * frames, 100.0));

    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("meta/info.json")).unwrap())
            .unwrap();
    assert_eq!(info["total_episodes"], 4);
    assert_eq!(info["total_frames"], 4 * frames);
    assert_eq!(info["features"]["observation.state"]["shape"][0], 13);
    let episodes: Vec<serde_json::Value> = std::fs::read_to_string(out.join("meta/episodes.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(episodes.len(), 4);

    for (i, episode) in episodes.iter().enumerate() {
        let path = out.join(format!("data/chunk-000/episode_{i:06}.parquet"));
        let reader = SerializedFileReader::new(std::fs::File::open(&path).unwrap()).unwrap();
        let rows: Vec<_> = reader
            .get_row_iter(None)
            .unwrap()
            .map(|r| r.unwrap())
            .collect();
        assert_eq!(rows.len(), frames);
        let sync = d.sync().row(i);
        for (f, row) in rows.iter().enumerate() {
            let state = row.get_list(0).unwrap();
            let wrench = row.get_list(1).unwrap();
            assert_eq!((state.len(), wrench.len()), (13, 6));
            for k in 0..13 {
                assert_eq!(state.get_float(k).unwrap(), sync[19 * f + k]);
            }
            for k in 0..6 {
                assert_eq!(wrench.get_float(k).unwrap(), sync[19 * f + 13 + k]);
            }
            assert_eq!(row.get_long(3).unwrap(), f as i64);
            assert_eq!(row.get_long(4).unwrap(), i as i64);
            assert_eq!(row.get_long(5).unwrap(), (i * frames + f) as i64);
        }
        // The flight the predictor learns, per episode.
        let last = &episode["flight_com_world_m"][59];
        let p = d.traj_pos().row(i);
        assert_eq!(last[2].as_f64().unwrap() as f32, p[3 * 59 + 2]);
    }

    // Same dataset, same bytes; an existing output is refused, a missing dataset leaves nothing.
    let again = tmp("again");
    tossnet_data::lerobot::export(&data, &again).unwrap();
    let f = "data/chunk-000/episode_000002.parquet";
    assert_eq!(
        std::fs::read(out.join(f)).unwrap(),
        std::fs::read(again.join(f)).unwrap()
    );
    let e = tossnet_data::lerobot::export(&data, &out)
        .unwrap_err()
        .to_string();
    assert!(e.contains("already exists"), "{e}");
    let none = tmp("none");
    assert!(tossnet_data::lerobot::export(&tmp("no-data"), &none).is_err());
    assert!(!none.exists());
    for d in [data, out, again] {
        let _ = std::fs::remove_dir_all(d);
    }
}
