//! simulate → export-recording → import: the imported dataset holds the simulated streams and
//! flight back (to float32, and to the interpolation's error where motion capture's frames
//! do not fall on the waypoints), the physics baselines score the same on both, and every
//! malformed log is an error naming its file, line and column, with nothing written.

use std::path::{Path, PathBuf};
use tossnet_data::loader::{Subset, TossData};
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_model::report::eval::PhysicsBaseline;
use tossnet_model::report::{evaluate, Predictor};
use tossnet_real::config::ImportConfig;
use tossnet_real::export::{export_recording, ExportOptions};
use tossnet_real::formats::rtde::RtdeDialect;
use tossnet_real::import::{import, ImportReport, SessionFiles};
use tossnet_sim::object::ObjectLibrary;

fn dataset(dir: &Path, n: usize) -> PathBuf {
    let data = dir.join("data");
    generate(
        &GenerateOptions::new(Preset::Os, n, data.clone()).with_seed(3),
        &|| {},
    )
    .unwrap();
    data
}

/// `n` simulated tosses exported with the default options: (dataset, session).
fn default_session(dir: &Path, n: usize) -> (PathBuf, PathBuf) {
    let data = dataset(dir, n);
    let session = dir.join("session");
    export_recording(
        &data,
        &session,
        &ObjectLibrary::builtin(),
        &ExportOptions::default(),
    )
    .unwrap();
    (data, session)
}

fn files(session: &Path) -> SessionFiles {
    SessionFiles {
        robot: session.join("robot.csv"),
        ft: session.join("ft.csv"),
        mocap: session.join("mocap.csv"),
        gripper: session.join("gripper.csv"),
    }
}

fn import_session(session: &Path, out: &Path) -> Result<ImportReport, tossnet_real::RealError> {
    import_with(session, out, |_| {})
}

/// The clocks `export-recording` wrote, trusted: no estimation from the data.
fn known_clocks(c: &mut ImportConfig) {
    for f in [&mut c.ft.fit, &mut c.mocap.fit] {
        f.offset = false;
        f.drift = false;
    }
}

fn import_with(
    session: &Path,
    out: &Path,
    edit: impl FnOnce(&mut ImportConfig),
) -> Result<ImportReport, tossnet_real::RealError> {
    let cfg_path = session.join("import.toml");
    let mut cfg = ImportConfig::load(&cfg_path)?;
    edit(&mut cfg);
    import(
        &files(session),
        &cfg,
        &cfg_path,
        &ObjectLibrary::builtin(),
        out,
    )
}

fn max_abs(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

fn ade(data: &Path, kind: PhysicsBaseline) -> (f64, f64) {
    let e = evaluate(data, "all", Subset::All, &Predictor::Baseline(kind)).unwrap();
    (e.summary.mean.ade_pos_m, e.summary.mean.ade_geodesic_rad)
}

#[test]
fn exact_session_reads_back_the_simulated_tosses() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path(), 8);
    let session = dir.path().join("session");
    let o = ExportOptions {
        robot_dialect: RtdeDialect::RecordPy,
        mocap_rate_hz: 100.0,
        mocap_units: "Meters".into(),
        ft_drop_rate: 0.0,
        robot_repeat_rate: 0.0,
        mocap_occlusion_rate: 0.0,
        mocap_occlusion_bursts: false,
        ..ExportOptions::default()
    };
    export_recording(&data, &session, &ObjectLibrary::builtin(), &o).unwrap();
    let out = dir.path().join("imported");
    let r = import_with(&session, &out, known_clocks).unwrap();
    assert_eq!((r.events, r.written), (8, 8));
    assert_eq!(r.clocks.ft.offset_from, "config");
    // The stream after the command, and its load drop: at the last loaded entry of the true
    // series, the midpoint of the step before the first free tick, 1.5 physics steps before
    // it (0.25 ms for the filter's discretization), or earlier where an opening pad dragged
    // the object on.
    let shard = tossnet_data::npz::read_npz(&data.join("shard_00000.npz")).unwrap();
    let sep = shard["separation_t_s"].as_f64().unwrap().to_vec();
    let dt = 1e-3;
    for (q, &s) in r.tosses.iter().zip(&sep) {
        let d = q.load_drop.unwrap();
        assert!(d.t_s < s + 5e-4, "{d:?} {s}");
        if s <= 0.0115 {
            assert!((d.t_s - (s - 1.5 * dt)).abs() < 2.5e-4, "{d:?} {s}");
        }
    }
    let ia = tossnet_data::npz::read_npz(&out.join("shard_00000.npz")).unwrap();
    // The import keeps two samples fewer after the command (a margin for the clock).
    for (name, per) in [("ft_after_t_s", 1), ("ft_after_wrench", 6)] {
        let (x, y) = (shard[name].to_f32(), ia[name].to_f32());
        let (lx, ly) = (x.len() / 8, y.len() / 8);
        assert_eq!(lx - ly, 2 * per);
        for i in 0..8 {
            assert!(
                max_abs(&x[i * lx..i * lx + ly], &y[i * ly..(i + 1) * ly]) <= 5.1e-7,
                "{name}"
            );
        }
    }
    let (a, b) = (
        TossData::load(&data, Subset::All).unwrap(),
        TossData::load(&out, Subset::All).unwrap(),
    );
    // The streams, to float32 (the pose through a rotation vector and back).
    assert_eq!(a.robot_t_s().data, b.robot_t_s().data);
    assert_eq!(a.robot_twist().data, b.robot_twist().data);
    assert!(max_abs(&a.robot_pose().data, &b.robot_pose().data) < 2e-7);
    assert_eq!(a.ft_t_s().data, b.ft_t_s().data);
    // Counts of 1e-6 N and N·m: the box's resolution.
    assert!(max_abs(&a.ft_wrench().data, &b.ft_wrench().data) <= 5.1e-7);
    assert!(max_abs(&a.sync().data, &b.sync().data) < 2e-5);
    // Frames on the waypoints: the flight itself.
    assert!(max_abs(&a.traj_pos().data, &b.traj_pos().data) < 1e-6);
    assert!(max_abs(&a.traj_rotvec().data, &b.traj_rotvec().data) < 1e-6);
    assert_eq!(a.traj_valid().data, b.traj_valid().data);
    assert_eq!(a.mass_kg().data, b.mass_kg().data);
    // What only motion capture and the robot's stream give: the grasp at release to the
    // measured TCP's precision.
    assert!(
        max_abs(
            &a.object_in_gripper_release().data,
            &b.object_in_gripper_release().data
        ) < 1e-3
    );
    // The same scores: ballistic from the streams exactly; Analytical also reads the release
    // TCP state (the stream carried to t = 0) and the grasp (measured at the window's start).
    let (pa, oa) = ade(&data, PhysicsBaseline::Ballistic);
    let (pb, ob) = ade(&out, PhysicsBaseline::Ballistic);
    assert!(
        (pa - pb).abs() < 1e-6 * pa && (oa - ob).abs() < 1e-6 * oa,
        "{pa} {pb} {oa} {ob}"
    );
    // (Analytical-latency flies the nominal grasp: the simulator's planned one, the import's
    // measured by motion capture at the window's start, to the millimetre asserted above.
    // Revision 5 holds the object at its planned grasp to micrometres, so the simulator's
    // score is 7e-5 m and the import's, 4.5e-4 m, is the capture's grasp error.)
    let (pa, _) = ade(&data, PhysicsBaseline::AnalyticalLatency);
    let (pb, _) = ade(&out, PhysicsBaseline::AnalyticalLatency);
    assert!((pa - pb).abs() < 0.2 * pa + 1e-3, "{pa} {pb}");
    // The manifest says what a recording lacks.
    let m = tossnet_data::Manifest::load(&out).unwrap();
    assert_eq!(m.preset, Preset::Recording);
    assert!(m.absent.iter().any(|a| a == "ft_bias") && m.absent.iter().any(|a| a == "landing_t_s"));
}

#[test]
fn realistic_session_repairs_what_it_can_and_reports_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path(), 10);
    let session = dir.path().join("session");
    let o = ExportOptions {
        ft_drop_rate: 0.005,
        robot_repeat_rate: 0.02,
        ..ExportOptions::default()
    };
    let ex = export_recording(&data, &session, &ObjectLibrary::builtin(), &o).unwrap();
    assert!(ex.ft_dropped > 0 && ex.robot_repeated > 0 && ex.mocap_occluded > 0);
    let out = dir.path().join("imported");
    let r = import_with(&session, &out, known_clocks).unwrap();
    assert_eq!(r.written, 10);
    assert_eq!(r.robot_duplicates_removed, ex.robot_repeated);
    let filled: usize = r.tosses.iter().map(|q| q.ft_filled).sum();
    assert_eq!(filled, ex.ft_dropped);
    let (a, b) = (
        TossData::load(&data, Subset::All).unwrap(),
        TossData::load(&out, Subset::All).unwrap(),
    );
    assert_eq!(a.robot_t_s().data, b.robot_t_s().data);
    // F/T: every sample that was not dropped is back; the filled ones lie between neighbours.
    let m3 = a.ft_t_s().row_len();
    for (i, q) in r.tosses.iter().enumerate() {
        for k in 0..m3 {
            let (ta, tb) = (a.ft_t_s().row(i)[k], b.ft_t_s().row(i)[k]);
            if q.ft_filled_at.contains(&k) {
                assert!((ta - tb).abs() < 2e-3, "toss {i} sample {k}: {ta} vs {tb}");
            } else {
                assert!((ta - tb).abs() < 1e-7, "toss {i} sample {k}: {ta} vs {tb}");
            }
        }
    }
    // Motion capture at 240 Hz: exact on the parabola once the object has left the hand;
    // waypoints in the 60 ms occlusion of every fifth flight are invalid, no others.
    let t = &a.traj_t_s;
    let shard = tossnet_data::npz::read_npz(&data.join("shard_00000.npz")).unwrap();
    let sep = shard["separation_t_s"].as_f64().unwrap().to_vec();
    for (i, &sep_i) in sep.iter().enumerate() {
        let (pa, pb) = (a.traj_pos().row(i), b.traj_pos().row(i));
        let (va, vb) = (a.traj_valid().row(i), b.traj_valid().row(i));
        for j in 0..t.len() {
            // Three frames (8.3 ms) past the last pad contact: the flight's parabola.
            if vb[j] > 0.5 && t[j] as f64 > sep_i + 0.0125 {
                let d = (0..3)
                    .map(|c| (pa[3 * j + c] - pb[3 * j + c]).abs())
                    .fold(0.0, f32::max);
                assert!(
                    d < 1e-6,
                    "toss {i} waypoint {j} ({} s after separation): {d}",
                    t[j] as f64 - sep_i
                );
            }
            let in_burst = i % 5 == 1 && t[j] > 0.14 && t[j] < 0.22;
            if va[j] > 0.5 && vb[j] < 0.5 {
                assert!(
                    in_burst,
                    "toss {i} waypoint {j} lost outside the long occlusion"
                );
            }
        }
        assert_eq!(
            r.tosses[i].waypoints_invalid > 0,
            i % 5 == 1 && va.iter().skip(14).take(8).any(|v| *v > 0.5)
        );
    }
    let (pa, _) = ade(&data, PhysicsBaseline::Ballistic);
    let (pb, _) = ade(&out, PhysicsBaseline::Ballistic);
    assert!((pa - pb).abs() < 0.05 * pa, "{pa} {pb}");
}

/// The clocks estimated from the session, from priors 7.3 ms (F/T) and 4.1 ms (motion
/// capture) off and no drift: the F/T drift (30 ppm) from the RDT sequence counter and the
/// tosses' offsets, both offsets from the tosses; the stamps back to the clock model's tolerance and the physics
/// baselines scoring as on the simulated tosses.
#[test]
fn clocks_are_estimated_from_the_session() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path(), 8);
    let session = dir.path().join("session");
    // No dropped records: the filled ones are not the simulated samples.
    let o = ExportOptions {
        ft_drop_rate: 0.0,
        ..ExportOptions::default()
    };
    export_recording(&data, &session, &ObjectLibrary::builtin(), &o).unwrap();
    let out = dir.path().join("imported");
    let r = import_with(&session, &out, |c| {
        c.ft.clock.offset_s += 0.0073;
        c.ft.clock.drift = 0.0;
        c.mocap.clock.offset_s -= 0.0041;
    })
    .unwrap();
    assert_eq!(r.written, 8);
    let (ft, mc) = (&r.clocks.ft, &r.clocks.mocap);
    assert_eq!(
        (ft.offset_from.as_str(), ft.drift_from.as_str()),
        ("data", "rdt sequence and tosses")
    );
    assert_eq!(
        (mc.offset_from.as_str(), mc.drift_from.as_str()),
        ("data", "tosses")
    );
    assert_eq!((ft.tosses_fitted, mc.tosses_fitted), (8, 8));
    // One slope over eight 1.05 s runs of ±0.1 ms jitter: σ ≈ 2e-6.
    assert!((ft.used.drift - o.ft_clock.drift).abs() < 8e-6, "{ft:?}");
    // At the tosses (robot time 20–41 s): the clock's error in mapping a stamp.
    for t in [20.0, 41.0] {
        let e_ft = ft.used.from_robot(t) - o.ft_clock.from_robot(t);
        let e_mc = mc.used.from_robot(t) + o.mocap_offset_s - t;
        assert!(
            e_ft.abs() < 2.5e-4,
            "F/T clock off by {e_ft} s at {t} s: {ft:?}"
        );
        assert!(
            e_mc.abs() < 5e-5,
            "mocap clock off by {e_mc} s at {t} s: {mc:?}"
        );
    }
    assert!(ft.residual_rms_s.unwrap() < 5e-4 && mc.residual_rms_s.unwrap() < 1e-4);
    let (a, b) = (
        TossData::load(&data, Subset::All).unwrap(),
        TossData::load(&out, Subset::All).unwrap(),
    );
    // The same samples, stamped to the clock's error; where the last sample fell within that
    // error of the open command, the window may hold one sample more or less at its ends.
    let m3 = a.ft_t_s().row_len();
    for i in 0..8 {
        let (ta, tb) = (a.ft_t_s().row(i), b.ft_t_s().row(i));
        let (wa, wb) = (a.ft_wrench().row(i), b.ft_wrench().row(i));
        let shift = [0usize, 1]
            .into_iter()
            .flat_map(|s| [(s, 0), (0, s)])
            .find(|&(sa, sb)| {
                (0..m3 - 1).all(|k| {
                    let (ka, kb) = (k + sa, k + sb);
                    (ta[ka] - tb[kb]).abs() < 2.5e-4
                        && (0..6).all(|c| (wa[6 * ka + c] - wb[6 * kb + c]).abs() <= 5.1e-7)
                })
            });
        match shift {
            Some((0, 0)) => {}
            Some(_) => assert!(ta[m3 - 1].abs() < 2.5e-4, "toss {i}: {}", ta[m3 - 1]),
            None => panic!("toss {i}: the F/T window differs"),
        }
    }
    // Motion capture on the flight's parabola (three frames past the last pad contact):
    // tens of µs of clock at a few m/s.
    let shard = tossnet_data::npz::read_npz(&data.join("shard_00000.npz")).unwrap();
    let sep = shard["separation_t_s"].as_f64().unwrap().to_vec();
    let t = &a.traj_t_s;
    let mut worst = 0.0f32;
    for (i, &sep_i) in sep.iter().enumerate() {
        let (pa, pb, vb) = (
            a.traj_pos().row(i),
            b.traj_pos().row(i),
            b.traj_valid().row(i),
        );
        for j in (0..t.len()).filter(|&j| vb[j] > 0.5 && t[j] as f64 > sep_i + 0.0125) {
            for c in 0..3 {
                worst = worst.max((pa[3 * j + c] - pb[3 * j + c]).abs());
            }
        }
    }
    assert!(worst < 2e-4, "{worst}");
    for kind in [
        PhysicsBaseline::Ballistic,
        PhysicsBaseline::AnalyticalLatency,
    ] {
        // (Analytical-latency: the captured grasp's millimetre, as in the test above.)
        let ((pa, _), (pb, _)) = (ade(&data, kind), ade(&out, kind));
        assert!((pa - pb).abs() < 0.2 * pa + 1e-3, "{kind:?}: {pa} {pb}");
    }
    // A toss whose streams disagree with the session's clock is rejected, not used: the
    // fourth toss's F/T stamps moved 3 ms.
    let d = broken(dir.path(), &session, "late_ft", "ft.csv", |l| {
        let runs = runs_of(l);
        for line in l[runs[3].clone()].iter_mut() {
            let mut c: Vec<String> = line.split(',').map(str::to_string).collect();
            let t: f64 = c[9].trim().parse().unwrap();
            c[9] = format!("{:.9}", t + 0.003);
            *line = c.join(",");
        }
    });
    let out2 = dir.path().join("imported2");
    let r = import_session(&d, &out2).unwrap();
    assert_eq!(r.written, 7);
    let why = r.tosses[3].rejected.as_deref().unwrap();
    let ms: f64 = why
        .strip_prefix("F/T clock: this toss's own offset is +")
        .and_then(|w| w.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("{why}"));
    assert!((ms - 3.0).abs() < 0.25, "{why}");
    assert!(r
        .tosses
        .iter()
        .enumerate()
        .all(|(i, q)| i == 3 || q.rejected.is_none()));
}

/// Open commands logged 4 ms late (a gripper status polled coarsely) are dated by the F/T
/// load drop: with `[release] refine` and the delay a session with exact commands measured,
/// each release lands within 1.5 ms of the true command (the median within 0.5 ms: the delay
/// itself varies by a physics step or two); a toss whose object an opening pad
/// dragged on (its drop later than the delay allows) is rejected, not misdated.
#[test]
fn the_load_drop_dates_a_coarsely_logged_release() {
    let dir = tempfile::tempdir().unwrap();
    let (_, session) = default_session(dir.path(), 8);
    let exact = import_with(&session, &dir.path().join("exact"), known_clocks).unwrap();
    let delay = exact.load_drop_delay_median_s.unwrap();
    // The opening's 10 ms latency, then the fingers' travel; the load drop dated at the last
    // loaded step's midpoint (physics revision 4; 10.1 ms with revision 3's step ends).
    assert!((delay - 0.0096).abs() < 5e-4, "{delay}");
    let late = broken(dir.path(), &session, "late", "gripper.csv", |l| {
        let head: Vec<&str> = l[0].split(',').map(str::trim).collect();
        let (ct, cp) = (
            head.iter().position(|h| *h == "timestamp").unwrap(),
            head.iter().position(|h| *h == "gPR").unwrap(),
        );
        for line in l.iter_mut().skip(1) {
            let mut c: Vec<String> = line.split(',').map(str::to_string).collect();
            if c[cp].trim() == "0" {
                let t: f64 = c[ct].trim().parse().unwrap();
                c[ct] = format!("{:.6}", t + 0.004);
                *line = c.join(",");
            }
        }
    });
    // The exported streams hold the windows only: from a second before the true command to
    // 50 ms after it. Take 0.99 s before and 40 ms after the moved ones.
    let desc = late.join("robot.toml");
    let text = std::fs::read_to_string(&desc).unwrap();
    for key in ["ft_after_s = 0.05\n", "window_s = 1.0\n"] {
        assert!(text.contains(key), "{key}");
    }
    let text = text
        .replace("ft_after_s = 0.05\n", "ft_after_s = 0.04\n")
        .replace("window_s = 1.0\n", "window_s = 0.99\n");
    std::fs::write(&desc, text).unwrap();
    let r = import_with(&late, &dir.path().join("refined"), |c| {
        known_clocks(c);
        c.release.refine = true;
        c.release.delay_s = Some(delay);
    })
    .unwrap();
    let mut errors = Vec::new();
    for (q, e) in r.tosses.iter().zip(&exact.tosses) {
        assert!((q.release_t_s - e.release_t_s - 0.004).abs() < 1e-9);
        match (&q.rejected, q.release_shift_s) {
            (None, Some(shift)) => {
                // Within the spread of the delay itself (the parting takes one or two physics
                // steps, and a drop in two stages is dated to either).
                let err = q.release_t_s + shift - e.release_t_s;
                assert!(err.abs() < 1.5e-3, "{q:?}");
                errors.push(err.abs());
            }
            (Some(why), _) => {
                assert!(why.starts_with("release: the load drop"), "{why}");
                assert!(e.load_drop.unwrap().t_s > delay + 0.005, "{e:?}");
            }
            other => panic!("{other:?}"),
        }
    }
    assert!(r.written >= 6, "{}", r.written);
    assert!(
        tossnet_real::align::median(&errors).unwrap() < 5e-4,
        "{errors:?}"
    );
}

/// Line ranges of the F/T log's records, one per run of consecutive RDT sequence numbers
/// (one per toss's window in an exported session).
fn runs_of(lines: &[String]) -> Vec<std::ops::Range<usize>> {
    let seq = |l: &String| {
        let c: Vec<&str> = l.split(',').collect();
        (c.len() == 10)
            .then(|| c[1].trim().parse::<u64>().ok())
            .flatten()
    };
    let mut runs = Vec::new();
    let mut start: Option<usize> = None;
    for i in 0..=lines.len() {
        let cur = lines.get(i).and_then(seq);
        match (start, cur) {
            (None, Some(_)) => start = Some(i),
            (Some(a), c) => {
                let prev = seq(&lines[i - 1]).unwrap();
                if c.is_none_or(|c| c > prev + 100) {
                    runs.push(a..i);
                    start = c.map(|_| i);
                }
            }
            _ => {}
        }
    }
    runs
}

/// A copy of `session` with `file` edited by `edit` (its lines).
fn broken(
    dir: &Path,
    session: &Path,
    name: &str,
    file: &str,
    edit: impl Fn(&mut Vec<String>),
) -> PathBuf {
    let d = dir.join(name);
    std::fs::create_dir_all(&d).unwrap();
    for f in tossnet_real::export::FILES {
        std::fs::copy(session.join(f), d.join(f)).unwrap();
    }
    let text = std::fs::read_to_string(d.join(file)).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    edit(&mut lines);
    std::fs::write(d.join(file), lines.join("\n") + "\n").unwrap();
    d
}

#[test]
fn malformed_logs_name_file_line_and_column_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (_, session) = default_session(dir.path(), 3);
    let replace_cell = |line: usize, col: usize, v: &'static str| {
        move |l: &mut Vec<String>| {
            let mut c: Vec<String> = l[line].split(',').map(str::to_string).collect();
            c[col] = v.into();
            l[line] = c.join(",");
        }
    };
    type Edit = Box<dyn Fn(&mut Vec<String>)>;
    let cases: Vec<(&str, &str, Edit, &str)> = vec![
        (
            "robot.csv",
            "missing",
            Box::new(|l| l[0] = l[0].replace("actual_TCP_speed_2", "speed")),
            "robot.csv:1: missing column 'actual_TCP_speed_2'",
        ),
        (
            "robot.csv",
            "text",
            Box::new(replace_cell(5, 2, "abc")),
            "robot.csv:6: column 3 (actual_TCP_pose_1): 'abc' is not a number",
        ),
        (
            "robot.csv",
            "nan",
            Box::new(replace_cell(9, 8, "NaN")),
            "robot.csv:10: column 9 (actual_TCP_speed_1): 'NaN' is not finite",
        ),
        (
            "robot.csv",
            "order",
            Box::new(|l| l.swap(20, 30)),
            "robot.csv:22: column 1 (timestamp): time goes backwards",
        ),
        (
            "robot.csv",
            "short",
            Box::new(|l| {
                let s = l[7].rsplit_once(',').unwrap().0.to_string();
                l[7] = s;
            }),
            "robot.csv:8: 12 cells, the header has 13",
        ),
        (
            "ft.csv",
            "header",
            Box::new(|l| l[6] = l[6].replace("Fz", "F_z")),
            "ft.csv:7: missing column 'Fz'",
        ),
        (
            "ft.csv",
            "units",
            Box::new(|l| {
                l[1] = "x,y".into();
                l[2] = "x,y".into();
            }),
            "counts per force and torque: not in the header rows",
        ),
        (
            "ft.csv",
            "force-unit",
            Box::new(|l| l[3] = "Force Units,lbf".into()),
            "ft.csv:4: Force Units 'lbf' not supported",
        ),
        (
            "ft.csv",
            "status",
            Box::new(replace_cell(20, 0, "0xZZ")),
            "ft.csv:21: column 1 (Status (hex)): '0xZZ' is not a hexadecimal integer",
        ),
        (
            "ft.csv",
            "sequence",
            Box::new(replace_cell(30, 1, "1")),
            "ft.csv:31: column 2 (RDT Sequence): RDT sequence 1 after",
        ),
        (
            "mocap.csv",
            "units",
            Box::new(|l| l[0] = l[0].replace(",Length Units,Millimeters", "")),
            "mocap.csv:1: 'Length Units' missing from the header line",
        ),
        (
            "mocap.csv",
            "rotation",
            Box::new(|l| l[0] = l[0].replace("Rotation Type,Quaternion", "Rotation Type,XYZ")),
            "mocap.csv:1: Rotation Type 'XYZ' not supported",
        ),
        (
            "mocap.csv",
            "body",
            Box::new(|l| l[3] = l[3].replace("tossed_object", "other")),
            "mocap.csv:4: no rigid body 'tossed_object'",
        ),
        (
            "mocap.csv",
            "time",
            Box::new(|l| {
                let c: Vec<String> = l[40].split(',').map(str::to_string).collect();
                let mut c = c;
                c[1] = "0".into();
                l[40] = c.join(",");
            }),
            "mocap.csv:41: column 2 (Time (Seconds)): time 0 after",
        ),
        (
            "gripper.csv",
            "register",
            Box::new(replace_cell(1, 2, "300")),
            "gripper.csv:2: column 3 (gPO): 300 outside 0..=255",
        ),
        (
            "gripper.csv",
            "missing",
            Box::new(|l| l[0] = l[0].replace("gOBJ", "obj")),
            "gripper.csv:1: missing column 'gOBJ'",
        ),
    ];
    for (file, name, edit, want) in cases {
        let d = broken(dir.path(), &session, &format!("{file}-{name}"), file, edit);
        let out = dir.path().join(format!("out-{file}-{name}"));
        let e = import_session(&d, &out).expect_err(name).to_string();
        assert!(e.contains(want), "{file} {name}: got '{e}', want '{want}'");
        assert!(!e.contains('\n'), "{e}");
        assert!(!out.exists(), "{file} {name}: partial output");
    }
}

#[test]
fn out_of_range_reading_is_flagged_and_its_toss_not_used() {
    let dir = tempfile::tempdir().unwrap();
    let (_, session) = default_session(dir.path(), 3);
    // A 1e6 N Fz in the second toss's window.
    let d = broken(dir.path(), &session, "saturated", "ft.csv", |l| {
        let i = runs_of(l)[1].start + 500;
        let mut c: Vec<String> = l[i].split(',').map(str::to_string).collect();
        c[5] = "1000000000000".into();
        l[i] = c.join(",");
    });
    let out = dir.path().join("imported");
    let r = import_session(&d, &out).unwrap();
    assert_eq!(r.written, 2);
    let why = r.tosses[1].rejected.as_deref().unwrap();
    assert!(
        why.contains("Fz = 1000000") && why.contains("flagged, not used"),
        "{why}"
    );
    assert!(r.tosses[0].rejected.is_none() && r.tosses[2].rejected.is_none());
}
