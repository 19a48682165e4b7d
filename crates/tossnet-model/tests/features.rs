//! Features and targets built from a real (tiny) dataset invert back to the paper's trajectory.

use tossnet_data::loader::{Subset, TossData};
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_model::baseline::truth;
use tossnet_model::features::{build, to_trajectory, InputWindow, OUT_DIM};
use tossnet_sim::object::ObjectLibrary;
use tossnet_sim::SimConfig;

#[test]
fn targets_invert_to_the_true_trajectory_and_windows_truncate() {
    let dir = std::env::temp_dir().join(format!("tossnet-feat-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut sim = SimConfig::default();
    sim.grasp.grasps_per_object = 3;
    let o = GenerateOptions {
        preset: Preset::Gs,
        n: 4,
        seed: 1,
        out: dir.clone(),
        shard_size: 4,
        sim,
        library: ObjectLibrary::builtin(),
    };
    generate(&o, &|| {}).unwrap();
    let data = TossData::load(&dir, Subset::All).unwrap();
    let f = build(&data, InputWindow { window_s: 1.0 }).unwrap();
    assert_eq!((f.n, f.tx, f.tf, f.tc, f.tw), (4, 101, 101, 101, 60));
    assert_eq!(f.pose.len(), 4 * 101 * 10);
    assert_eq!(f.ft.len(), 4 * 101 * 7);
    assert_eq!(f.sync.len(), 4 * 101 * 21);
    for i in 0..f.n {
        let row = &f.target[i * f.tw * OUT_DIM..(i + 1) * f.tw * OUT_DIM];
        let (t, _) = truth(&data, i);
        let back = to_trajectory(row, &data.traj_t_s, &f.reference[i]);
        for (a, b) in back.iter().zip(&t) {
            assert!((a.0 - b.0).norm() < 1e-5, "position");
            // The release orientation is estimated from the last (noisy) robot sample.
            assert!(
                (a.1 - b.1).norm() < 2e-3,
                "orientation {}",
                (a.1 - b.1).norm()
            );
        }
        // Last pose sample time is the last robot stamp, within 2 ms of release.
        let last_t = f.pose[(i * f.tx + f.tx - 1) * 10 + 9];
        assert!((-0.0025..=0.0).contains(&last_t));
    }
    let short = build(&data, InputWindow { window_s: 0.1 }).unwrap();
    assert_eq!((short.tx, short.tf, short.tc), (11, 11, 11));
    // The short window is the tail of the long one.
    assert_eq!(&short.pose[..11 * 10], &f.pose[90 * 10..101 * 10]);
    let e = build(&data, InputWindow { window_s: 2.0 }).unwrap_err();
    assert!(e.contains("--window"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
