//! `tossnet import`: a recording session (robot, F/T, motion capture, gripper) cut into tosses
//! at the gripper's open commands and written as a dataset.
//!
//! Per release event at robot time T (the open command, t = 0 of the toss):
//! 1. **Robot**: the last `window_s·robot_rate_hz + 1` states at or before T; a gap over 2.5
//!    periods rejects the toss. Quaternions: the first with w ≥ 0, then sign-continuous, as
//!    the simulator writes them.
//! 2. **F/T**: stamps mapped to the robot clock ([`Clock::to_robot`]); a gap in the RDT
//!    sequence (dropped UDP packets) is filled by linear interpolation in stamp and reading,
//!    up to `ft.max_filled_run` records; a non-zero status word or a reading beyond the
//!    sensor's range (the robot description's `sensor.ft_range_*`) rejects the toss — such a
//!    value is flagged, not used. Then the last `window_s·ft_rate_hz + 1` samples.
//! 3. **Synchronized stream**: the simulator's resampling ([`synchronize`]) of the two.
//! 4. **Motion capture**: frames mapped to the robot clock and base frame
//!    (`mocap.base_from_mocap`), the rigid body to the object frame, then to the CoM with the
//!    objects file's mass properties; the state at t = 0 gives the release state and, with
//!    the TCP pose there (the last robot state carried to T by its twist), the object's pose
//!    in the hand; the waypoints are resampled ([`crate::resample`]); waypoints in a gap of the
//!    track are invalid; the mock frame as the simulator defines it
//!    ([`mock_frame_trajectory`]).
//!
//! Every toss gets a line in the quality report: sample counts, filled records, occluded
//! frames, invalid waypoints, or why it was rejected.

use crate::align::{self, SourceClock};
use crate::config::{pose, Clock, ImportConfig};
use crate::error::RealError;
use crate::formats::{gripper, motive, netft, rtde};
use crate::release::{load_drop, LoadDrop};
use crate::resample::{com_frames, sample, sample_before, Frame};
use crate::window::{ft_after, ft_window, robot_window};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use tossnet_data::recording::{write_recorded_dataset, Clocks, RecordedToss};
use tossnet_data::{Manifest, Preset};
use tossnet_sim::config::SensorConfig;
use tossnet_sim::flight::Flight;
use tossnet_sim::math::{iso, quat_continuous};
use tossnet_sim::object::{ObjectLibrary, ObjectSpec};
use tossnet_sim::sensor::streams::{sync_times, synchronize, RobotStream};
use tossnet_sim::trajectory::mock_frame_trajectory;
use tossnet_sim::SimConfig;

/// The session's files.
#[derive(Clone, Debug)]
pub struct SessionFiles {
    /// RTDE recording.
    pub robot: PathBuf,
    /// Net F/T log.
    pub ft: PathBuf,
    /// Motive CSV.
    pub mocap: PathBuf,
    /// Robotiq status log.
    pub gripper: PathBuf,
}

/// One toss's line of the quality report.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct TossQuality {
    /// Index of the release event in the session.
    pub event: usize,
    /// The open command's robot time [s] and its line in the gripper log.
    pub release_t_s: f64,
    /// Line of the open command in the gripper log.
    pub gripper_line: usize,
    /// The object.
    pub object: String,
    /// Index in the written dataset (None: rejected).
    pub toss_index: Option<usize>,
    /// Why it was rejected.
    pub rejected: Option<String>,
    /// F/T records filled across dropped packets inside the window.
    pub ft_filled: usize,
    /// Window positions of the filled F/T samples.
    pub ft_filled_at: Vec<usize>,
    /// Motion-capture frames from the window's start to the horizon, and of them occluded.
    pub mocap_frames: usize,
    /// Occluded frames among them.
    pub mocap_occluded: usize,
    /// Waypoints without motion capture around them (marked invalid).
    pub waypoints_invalid: usize,
    /// This toss's own F/T clock offset less the session's [s] (None: not estimated, or the
    /// toss gave no measurement).
    pub ft_clock_residual_s: Option<f64>,
    /// Likewise for the motion capture's clock [s].
    pub mocap_clock_residual_s: Option<f64>,
    /// The F/T load drop after the logged open command (None: no drop found, or no stream
    /// after the command).
    pub load_drop: Option<LoadDrop>,
    /// How far the release was moved from the logged command to its load drop (with
    /// `[release] refine`) [s].
    pub release_shift_s: Option<f64>,
}

/// The clocks the import used.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ClockReport {
    /// The F/T logging computer's clock.
    pub ft: SourceClock,
    /// Motive's clock.
    pub mocap: SourceClock,
}

/// What an import did.
#[derive(Clone, Debug, Serialize)]
pub struct ImportReport {
    /// Release events found in the gripper log.
    pub events: usize,
    /// Tosses written.
    pub written: usize,
    /// Robot rows dropped as repeats of the previous timestamp.
    pub robot_duplicates_removed: usize,
    /// The clocks used (estimated from the session where `[ft.fit]` / `[mocap.fit]` ask).
    pub clocks: ClockReport,
    /// Median delay from the logged open command to the F/T load drop over the tosses that
    /// showed one [s] (`[release] delay_s` for a session whose commands are logged coarsely).
    pub load_drop_delay_median_s: Option<f64>,
    /// One line per event.
    pub tosses: Vec<TossQuality>,
}

struct Streams {
    robot: rtde::RobotLog,
    ft: netft::FtLog,
    cal: netft::Calibration,
    /// Motion-capture frames on the robot clock: (t, object frame pose in base) or occluded.
    mocap: Vec<(f64, Option<Isometry3<f64>>)>,
    /// The F/T log's clock.
    ft_clock: Clock,
    max_filled_run: usize,
    bias: [f64; 6],
    mocap_max_gap_s: f64,
}

/// Import a session into the dataset `out` (which must not exist); the quality report is
/// returned, and written as `out/quality.json`.
pub fn import(
    files: &SessionFiles,
    cfg: &ImportConfig,
    config_path: &Path,
    library: &ObjectLibrary,
    out: &Path,
) -> Result<ImportReport, RealError> {
    let sim = cfg.sim()?;
    let robot = rtde::read(&files.robot)?;
    let ft = netft::read(&files.ft)?;
    let cal = match (ft.calibration, cfg.ft.counts_per_force, cfg.ft.counts_per_torque) {
        (Some(c), _, _) => c,
        (None, Some(f), Some(t)) => netft::Calibration {
            counts_per_force: f,
            counts_per_torque: t,
        },
        _ => {
            return Err(RealError::file(
                &files.ft,
                format!(
                    "counts per force and torque: not in the header rows, and {} sets no ft.counts_per_force / ft.counts_per_torque",
                    config_path.display()
                ),
            ))
        }
    };
    let track = motive::read(&files.mocap, cfg.mocap.body.as_deref())?;
    let base_from_mocap = cfg.mocap.base_from_mocap.ok_or_else(|| {
        RealError::file(
            config_path,
            "mocap.base_from_mocap missing: the motion-capture world in the robot base frame (docs/real-robots.md: calibration)",
        )
    })?;
    let base_from_mocap = pose(&base_from_mocap).map_err(RealError::Invalid)?;
    let body_in_object = pose(&cfg.mocap.body_in_object).map_err(RealError::Invalid)?;
    let object_from_body = body_in_object;
    let mocap_raw = track
        .t_s
        .iter()
        .zip(&track.pose)
        .map(|(&t, p)| {
            let pose = p.map(|p| {
                base_from_mocap * iso(p.position_m, p.orientation) * object_from_body.inverse()
            });
            (t, pose)
        })
        .collect::<Vec<_>>();
    let (_, releases) = gripper::read(&files.gripper)?;
    if releases.is_empty() {
        return Err(RealError::file(
            &files.gripper,
            "no open command (gPR → 0 while holding, gOBJ = 2): no toss to cut",
        ));
    }
    // The objects, in order of first appearance.
    let mut names: Vec<String> = Vec::new();
    for r in &releases {
        let name = r.object.clone().or(cfg.object.clone()).ok_or_else(|| {
            RealError::file(
                &files.gripper,
                format!(
                    "line {}: no object named (the log has no 'object' column and {} sets no object)",
                    r.line,
                    config_path.display()
                ),
            )
        })?;
        if !names.contains(&name) {
            names.push(name);
        }
    }
    let objects: Vec<&ObjectSpec> = names
        .iter()
        .map(|n| library.get(n))
        .collect::<Result<_, _>>()
        .map_err(|e| RealError::file(&files.gripper, e.to_string()))?;
    let (clocks_used, ft_res, mocap_res) =
        estimate_clocks(&robot, &ft, &cal, &mocap_raw, &sim, cfg, &releases);
    let mocap = mocap_raw
        .iter()
        .map(|(t, p)| (clocks_used.mocap.used.to_robot(*t), *p))
        .collect();
    let streams = Streams {
        robot,
        ft,
        cal,
        mocap,
        ft_clock: clocks_used.ft.used,
        max_filled_run: cfg.ft.max_filled_run.unwrap_or(5),
        bias: cfg.ft.bias,
        mocap_max_gap_s: cfg.mocap.max_gap_s,
    };
    let mut tosses: Vec<RecordedToss> = Vec::new();
    let mut report = ImportReport {
        events: releases.len(),
        written: 0,
        robot_duplicates_removed: streams.robot.duplicates_removed,
        clocks: clocks_used.clone(),
        load_drop_delay_median_s: None,
        tosses: Vec::new(),
    };
    for (e, r) in releases.iter().enumerate() {
        let name = r.object.clone().or(cfg.object.clone()).unwrap_or_default();
        let id = names.iter().position(|n| *n == name).unwrap_or(0);
        let mut q = TossQuality {
            event: e,
            release_t_s: r.t_s,
            gripper_line: r.line,
            object: name,
            toss_index: None,
            rejected: None,
            ft_filled: 0,
            ft_filled_at: Vec::new(),
            mocap_frames: 0,
            mocap_occluded: 0,
            waypoints_invalid: 0,
            ft_clock_residual_s: ft_res[e],
            mocap_clock_residual_s: mocap_res[e],
            load_drop: drop_after(&streams, &sim, r.t_s),
            release_shift_s: None,
        };
        let mut r = r.clone();
        let rel = &cfg.release;
        let refined = match (rel.refine, rel.delay_s, q.load_drop) {
            (false, _, _) => Ok(()),
            (true, Some(delay), Some(d)) if (d.t_s - delay).abs() <= rel.max_shift_s => {
                let shift = d.t_s - delay;
                q.release_shift_s = Some(shift);
                r.t_s += shift;
                Ok(())
            }
            (true, _, Some(d)) => Err(format!(
                "release: the load drop {:.1} ms after the logged command is more than {:.1} ms from where release.delay_s puts it",
                1e3 * d.t_s,
                1e3 * rel.max_shift_s
            )),
            (true, _, None) => Err("release: no F/T load drop after the open command to date it by".into()),
        };
        let disagree = |what: &str, res: Option<f64>, max: f64| {
            res.filter(|r| r.abs() > max).map(|r| {
                format!(
                    "{what} clock: this toss's own offset is {:+.3} ms from the session's (limit {:.3} ms): its streams do not agree",
                    1e3 * r,
                    1e3 * max
                )
            })
        };
        let result = match disagree("F/T", q.ft_clock_residual_s, cfg.ft.fit.max_residual_s)
            .or_else(|| {
                disagree(
                    "motion-capture",
                    q.mocap_clock_residual_s,
                    cfg.mocap.fit.max_residual_s,
                )
            }) {
            Some(why) => Err(why),
            None => refined.and_then(|()| cut_toss(&streams, &sim, objects[id], &r, &mut q)),
        };
        match result {
            Ok(mut t) => {
                t.toss_index = tosses.len() as u64;
                t.object_id = id;
                q.toss_index = Some(tosses.len());
                tosses.push(t);
            }
            Err(why) => q.rejected = Some(why),
        }
        report.tosses.push(q);
    }
    report.written = tosses.len();
    report.load_drop_delay_median_s = align::median(
        &report
            .tosses
            .iter()
            .filter_map(|q| q.load_drop.map(|d| d.t_s))
            .collect::<Vec<_>>(),
    );
    let mut manifest = Manifest::describe(Preset::Recording, &sim, &objects, Vec::new())?;
    manifest.seed = cfg.seed;
    manifest.generator = format!(
        "tossnet-real {} (tossnet import of {}, {}, {}, {})",
        env!("CARGO_PKG_VERSION"),
        files.robot.display(),
        files.ft.display(),
        files.mocap.display(),
        files.gripper.display()
    );
    let clocks = Clocks {
        sync_t_s: sync_times(sim.sensor.window_s, sim.sensor.sync_rate_hz)
            .into_iter()
            .map(|t| t as f32)
            .collect(),
        traj_t_s: waypoint_times(&sim),
    };
    write_recorded_dataset(out, manifest, &tosses, &clocks, cfg.shard_size)?;
    let json = serde_json::to_vec_pretty(&report).map_err(|e| RealError::Invalid(e.to_string()))?;
    tossnet_data::dataset::write_atomic(&out.join("quality.json"), &json)?;
    Ok(report)
}

fn waypoint_times(sim: &SimConfig) -> Vec<f64> {
    let n = (sim.flight.horizon_s * sim.flight.waypoint_rate_hz).round() as usize;
    (1..=n)
        .map(|j| j as f64 / sim.flight.waypoint_rate_hz)
        .collect()
}

/// Cut one toss; Err is the reason it is rejected.
fn cut_toss(
    s: &Streams,
    sim: &SimConfig,
    object: &ObjectSpec,
    release: &gripper::Release,
    q: &mut TossQuality,
) -> Result<RecordedToss, String> {
    let sc = &sim.sensor;
    let t0 = release.t_s;

    // 1. Robot.
    let win = robot_window(&s.robot.states, t0, sc)?;
    let (robot_t_s, robot_pose, robot_twist) = (win.t_s, win.pose, win.twist);

    // 2. F/T.
    let clock: Clock = s.ft_clock;
    let ftw = ft_window(
        &s.ft.records,
        |r| clock.to_robot(r.t_s) - t0,
        |r| format!("line {}", r.line),
        &s.cal,
        sc,
        s.max_filled_run,
        &s.bias,
    )?;
    q.ft_filled_at = ftw.filled_at;
    q.ft_filled = q.ft_filled_at.len();
    let (ft_t_s, ft_wrench) = (ftw.t_s, ftw.wrench);
    let after = s.ft_after(sc, t0)?;

    // 3. The synchronized stream from the stored (float32) streams, as a predictor sees them.
    let stream = RobotStream {
        t_s: robot_t_s.iter().map(|&t| t as f64).collect(),
        pose: robot_pose.iter().map(|p| p.map(|x| x as f64)).collect(),
        twist: robot_twist.iter().map(|p| p.map(|x| x as f64)).collect(),
    };
    let ft64: Vec<f64> = ft_t_s.iter().map(|&t| t as f64).collect();
    let ftw64: Vec<[f64; 6]> = ft_wrench.iter().map(|w| w.map(|x| x as f64)).collect();
    let sync = synchronize(
        &stream,
        &ft64,
        &ftw64,
        &sync_times(sc.window_s, sc.sync_rate_hz),
    )
    .into_iter()
    .map(|r| r.map(|x| x as f32))
    .collect();

    // 4. Motion capture.
    let horizon = sim.flight.horizon_s;
    let first_t = stream.t_s[0];
    let span = |t: f64| t >= first_t - 0.1 && t <= horizon + 0.1;
    let in_span: Vec<&(f64, Option<Isometry3<f64>>)> =
        s.mocap.iter().filter(|(t, _)| span(t - t0)).collect();
    q.mocap_frames = in_span.len();
    q.mocap_occluded = in_span.iter().filter(|(_, p)| p.is_none()).count();
    let (ts, poses): (Vec<f64>, Vec<Isometry3<f64>>) = in_span
        .iter()
        .filter_map(|(t, p)| p.map(|p| (t - t0, p)))
        .unzip();
    let com = object.mass.com_in_object_m;
    let frames: Vec<Frame> = com_frames(&ts, &poses, &com);
    let gap = s.mocap_max_gap_s;
    // The release state from the frames up to the open command: the object still in the hand.
    let at0 = sample_before(&frames, 0.0, gap)
        .ok_or("motion capture: no frames just before the open command")?;
    let last = stream.t_s.len() - 1;
    let tcp_at = |i: usize| -> Isometry3<f64> {
        let p = stream.pose[i];
        iso(
            Vector3::new(p[0], p[1], p[2]),
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(p[3], p[4], p[5], p[6])),
        )
    };
    // The TCP at the open command: the last state carried to t = 0 by its twist, the twist
    // extrapolated linearly from the last two states (the arm still accelerates there).
    let dt = -stream.t_s[last];
    let (tw_a, tw_b) = (stream.twist[last - 1], stream.twist[last]);
    let h = stream.t_s[last] - stream.t_s[last - 1];
    let tw: [f64; 6] = std::array::from_fn(|c| tw_b[c] + (tw_b[c] - tw_a[c]) / h * dt);
    let mean: [f64; 6] = std::array::from_fn(|c| 0.5 * (tw_b[c] + tw[c]));
    let tcp_last = tcp_at(last);
    let tcp0 = iso(
        tcp_last.translation.vector + Vector3::new(mean[0], mean[1], mean[2]) * dt,
        UnitQuaternion::from_scaled_axis(Vector3::new(mean[3], mean[4], mean[5]) * dt)
            * tcp_last.rotation,
    );
    let object_pose =
        |smp: &crate::resample::Sample| iso(smp.com_m - smp.orientation * com, smp.orientation);
    let start = sample(&frames, first_t, gap)
        .ok_or("motion capture: no frames around the window's start (the object in the hand)")?;
    let object_in_gripper_start = tcp_at(0).inverse() * object_pose(&start);
    let object_in_gripper_release = tcp0.inverse() * object_pose(&at0);
    let t_wp = waypoint_times(sim);
    let mut flight = Flight {
        t_s: t_wp.clone(),
        com_world: Vec::with_capacity(t_wp.len()),
        orientation_world: Vec::with_capacity(t_wp.len()),
        com_velocity_world: Vec::with_capacity(t_wp.len()),
        angular_velocity_world: Vec::with_capacity(t_wp.len()),
        valid: Vec::with_capacity(t_wp.len()),
        landing: None,
    };
    let mut held = at0;
    for &t in &t_wp {
        let smp = sample(&frames, t, gap);
        if let Some(x) = smp {
            held = x;
        }
        flight.valid.push(smp.is_some());
        flight.com_world.push(held.com_m);
        flight.orientation_world.push(held.orientation);
        flight.com_velocity_world.push(held.velocity_m_s);
        flight
            .angular_velocity_world
            .push(held.angular_velocity_rad_s);
    }
    q.waypoints_invalid = flight.valid.iter().filter(|v| !**v).count();
    if q.waypoints_invalid == flight.valid.len() {
        return Err("motion capture: no waypoint of the flight was seen".into());
    }
    let mock = mock_frame_trajectory(&flight, &at0.orientation, &tcp0.rotation);
    let mut prev = at0.orientation;
    let traj_object_quat = flight
        .orientation_world
        .iter()
        .map(|o| {
            let c = quat_continuous(o, &prev);
            prev = c;
            [c.w, c.i, c.j, c.k]
        })
        .collect();
    let v3 = |v: &Vector3<f64>| [v.x, v.y, v.z];
    Ok(RecordedToss {
        toss_index: 0,
        object_id: 0,
        mass: object.mass.clone(),
        gripper_width_m: (255 - release.position as i64) as f64 * sc.gripper_position_resolution_m,
        object_in_gripper_start,
        object_in_gripper_release,
        release_tcp_pose: tcp0,
        release_tcp_twist: tw,
        release_com_world: at0.com_m,
        release_object_quat_world: at0.orientation,
        release_com_velocity_world: at0.velocity_m_s,
        release_angular_velocity_world: at0.angular_velocity_rad_s,
        robot_t_s,
        robot_pose,
        robot_twist,
        ft_t_s,
        ft_wrench,
        ft_after_t_s: after.t_s,
        ft_after_wrench: after.wrench,
        sync,
        traj_pos: flight.com_world.iter().map(v3).collect(),
        traj_rotvec: mock.rotvec.iter().map(v3).collect(),
        traj_delta_rotvec: mock.delta_rotvec.iter().map(v3).collect(),
        traj_object_quat,
        traj_com_velocity: flight.com_velocity_world.iter().map(v3).collect(),
        traj_angular_velocity: flight.angular_velocity_world.iter().map(v3).collect(),
        traj_valid: flight.valid,
    })
}

/// The F/T and motion-capture clocks of the session (see [`crate::align`]): the prior of
/// `import.toml`, refined from the data as `[ft.fit]` and `[mocap.fit]` ask; with each
/// toss's residual against the session's clock.
fn estimate_clocks(
    robot: &rtde::RobotLog,
    ft: &netft::FtLog,
    cal: &netft::Calibration,
    mocap: &[(f64, Option<Isometry3<f64>>)],
    sim: &SimConfig,
    cfg: &ImportConfig,
    releases: &[gripper::Release],
) -> (ClockReport, Vec<Option<f64>>, Vec<Option<f64>>) {
    let sc = &sim.sensor;
    let window = sc.window_s;
    let states_near = |t0: f64, before: f64, after: f64| {
        let a = robot.states.partition_point(|s| s.t_s < t0 - before);
        let b = robot.states.partition_point(|s| s.t_s <= t0 + after);
        &robot.states[a..b]
    };

    // F/T: the drift from the sequence counter, then each toss's lag.
    let ffit = cfg.ft.fit;
    let sequence = ffit
        .drift
        .then(|| align::drift_from_sequence(&ft.records, sc.ft_rate_hz))
        .flatten();
    let ft_prior = Clock {
        offset_s: cfg.ft.clock.offset_s,
        drift: sequence.map_or(cfg.ft.clock.drift, |s| s.drift),
    };
    let latency = cfg
        .ft
        .latency_s
        .unwrap_or_else(|| tossnet_model::identify::lowpass_delay_s(sc.ft_lowpass_hz, None));
    let id_cfg = tossnet_model::identify::IdentifyConfig::default();
    let tool = tossnet_model::data::compensation::ToolModel::from_robot(&sim.robot);
    let range = crate::window::ft_range(sc);
    let h = id_cfg.half_window_s;
    // Each toss's fit is independent of the others': in parallel, collected in order.
    let ft_measured: Vec<Option<(f64, f64)>> = releases
        .par_iter()
        .map(|r| {
            if !ffit.offset {
                return None;
            }
            let t0 = r.t_s;
            let st = states_near(t0, window + 0.1, 0.05);
            let rob: Vec<(f64, [f64; 7], [f64; 6])> = st
                .iter()
                .map(|s| {
                    let (p, q) = (s.position_m, s.orientation.quaternion());
                    (s.t_s - t0, [p.x, p.y, p.z, q.w, q.i, q.j, q.k], s.twist)
                })
                .collect();
            let span = window + ffit.search_s + 2.0 * h + 0.1;
            let f: Vec<(f64, [f64; 6])> = ft
                .records
                .iter()
                .filter(|rec| rec.status == 0)
                .map(|rec| (ft_prior.to_robot(rec.t_s) - t0, rec))
                .filter(|(t, _)| *t >= -span && *t <= ffit.search_s + 2.0 * h + 0.1)
                .filter_map(|(t, rec)| {
                    let x = cal.to_si(&rec.counts);
                    (0..6)
                        .all(|a| x[a].abs() <= range[a])
                        .then(|| (t, std::array::from_fn(|a| x[a] - cfg.ft.bias[a])))
                })
                .collect();
            let (r0, r1) = (rob.first()?.0, rob.last()?.0);
            let (f0, f1) = (f.first()?.0, f.last()?.0);
            let margin = 2.0 / sc.robot_rate_hz + 2.0 / sc.ft_rate_hz;
            let lo = (-window)
                .max(r0 + h + margin)
                .max(f0 - latency + ffit.search_s + h + margin);
            let hi = 0.0f64
                .min(r1 - h - margin)
                .min(f1 - latency - ffit.search_s - h - margin);
            let rows: Vec<f64> = rob
                .iter()
                .map(|x| x.0)
                .filter(|&t| t >= lo && t <= hi)
                .collect();
            let fit = tossnet_model::identify::LagFit::new(&id_cfg, &tool, sc, &rob, &f);
            let lag = align::ft_lag(&fit, &rows, latency, ffit.search_s)?;
            Some((t0, ft_prior.from_robot(t0 + lag - latency)))
        })
        .collect();
    // The drift: the sequence counter's, and the tosses' offsets over the session where they
    // span enough of it, weighted by their variances (a log of windows only has short runs
    // of the counter; a continuous one pins the drift by itself).
    let toss_drift = ffit
        .drift
        .then(|| align::drift_from_tosses(ft_prior, &ffit, &ft_measured))
        .flatten();
    let (drift, ft_drift_from) = match (sequence, toss_drift) {
        (Some(q), Some((d, sd))) => {
            let (wq, wd) = (1.0 / q.drift_std.powi(2), 1.0 / sd.powi(2));
            (
                (q.drift * wq + d * wd) / (wq + wd),
                "rdt sequence and tosses",
            )
        }
        (Some(q), None) => (q.drift, "rdt sequence"),
        (None, Some((d, _))) => (d, "tosses"),
        (None, None) => (ft_prior.drift, "config"),
    };
    let (ft_used, ft_res, _) = align::session_clock(ft_prior, &ffit, Some(drift), &ft_measured);
    let n_ft = ft_measured.iter().flatten().count();
    let rms = |res: &[Option<f64>], max: f64| {
        let v: Vec<f64> = res
            .iter()
            .flatten()
            .copied()
            .filter(|r| r.abs() <= max)
            .collect();
        (!v.is_empty()).then(|| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
    };
    let off =
        |res: &[Option<f64>], max: f64| res.iter().flatten().filter(|r| r.abs() > max).count();
    let ft_report = SourceClock {
        prior: cfg.ft.clock,
        used: if n_ft > 0 { ft_used } else { ft_prior },
        offset_from: if n_ft > 0 { "data" } else { "config" }.into(),
        drift_from: ft_drift_from.into(),
        tosses_drift: toss_drift,
        tosses_fitted: n_ft,
        tosses_off: off(&ft_res, ffit.max_residual_s),
        residual_rms_s: rms(&ft_res, ffit.max_residual_s),
        sequence,
    };

    // Motion capture: each toss's shift from the held object.
    let mfit = cfg.mocap.fit;
    let m_prior = cfg.mocap.clock;
    let m_measured: Vec<Option<(f64, f64)>> = releases
        .par_iter()
        .map(|r| {
            if !mfit.offset {
                return None;
            }
            let t0 = r.t_s;
            let st: Vec<(f64, Isometry3<f64>)> = states_near(t0, window + 0.1, 0.05)
                .iter()
                .map(|s| (s.t_s - t0, iso(s.position_m, s.orientation)))
                .collect();
            let (r0, r1) = (st.first()?.0, st.last()?.0);
            // The throw, the object held: up to 5 ms before the command.
            let lo = (r0 + mfit.search_s).max(-0.5);
            let hi = (r1 - mfit.search_s).min(-0.005);
            let frames: Vec<(f64, Isometry3<f64>)> = mocap
                .iter()
                .filter_map(|(t, p)| p.map(|p| (m_prior.to_robot(*t) - t0, p)))
                .filter(|(t, _)| *t >= lo && *t <= hi)
                .collect();
            let shift = align::mocap_shift(&st, &frames, mfit.search_s)?;
            Some((t0, m_prior.from_robot(t0 + shift)))
        })
        .collect();
    let (m_used, m_res, m_drift_from) = align::session_clock(
        m_prior,
        &mfit,
        (!mfit.drift).then_some(m_prior.drift),
        &m_measured,
    );
    let n_m = m_measured.iter().flatten().count();
    let mocap_report = SourceClock {
        prior: m_prior,
        used: if n_m > 0 { m_used } else { m_prior },
        offset_from: if n_m > 0 { "data" } else { "config" }.into(),
        drift_from: if m_drift_from.is_empty() {
            "config"
        } else {
            m_drift_from
        }
        .into(),
        tosses_fitted: n_m,
        tosses_off: off(&m_res, mfit.max_residual_s),
        residual_rms_s: rms(&m_res, mfit.max_residual_s),
        sequence: None,
        tosses_drift: None,
    };
    (
        ClockReport {
            ft: ft_report,
            mocap: mocap_report,
        },
        ft_res,
        m_res,
    )
}

impl Streams {
    /// The F/T stream after the open command at robot time `t0` ([`ft_after`]).
    fn ft_after(&self, sc: &SensorConfig, t0: f64) -> Result<crate::window::FtWindow, String> {
        ft_after(
            &self.ft.records,
            |r| self.ft_clock.to_robot(r.t_s) - t0,
            |r| format!("line {}", r.line),
            &self.cal,
            sc,
            self.max_filled_run,
            &self.bias,
        )
    }
}

/// The F/T load drop after the open command at robot time `t0` (see [`crate::release`]);
/// None without a clean stream after it or without a drop. The channels are weighted by the
/// sensor's noise as the identification weights them; the filter's time constant is its
/// low-frequency delay.
fn drop_after(s: &Streams, sim: &SimConfig, t0: f64) -> Option<LoadDrop> {
    let sc = &sim.sensor;
    let after = s.ft_after(sc, t0).ok()?;
    let t: Vec<f64> = after.t_s.iter().map(|&x| x as f64).collect();
    let w: Vec<[f64; 6]> = after.wrench.iter().map(|x| x.map(|v| v as f64)).collect();
    let e = tossnet_model::identify::IdentifyConfig::default().estimator(sc);
    let (sf, st) = (e.force_sigma_n, e.torque_sigma_nm);
    let tau = tossnet_model::identify::lowpass_delay_s(sc.ft_lowpass_hz, None);
    load_drop(&t, &w, &[sf, sf, sf, st, st, st], tau)
}
