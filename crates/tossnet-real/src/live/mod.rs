//! `tossnet live`: the real-time predictor fed from a live robot (RTDE) and a live Net F/T
//! box (RDT), each on its own clock, predicting the flight at the gripper's open command.
//!
//! Two reader threads receive robot states and F/T records; the main loop keeps the last
//! window of both. The release event is the first robot state with the configured digital
//! output set (the robot program sets it in the cycle it commands the gripper open): its
//! controller timestamp is t = 0, and only the states before it are proprioception. After it
//! the loop waits (at most `ft_settle_s`) for an F/T record stamped after the command, so the
//! F/T window is complete; then the window is cut exactly as `tossnet import` cuts a recorded
//! toss ([`crate::window`]: dropped records filled, late records put back in sequence order,
//! flagged readings refused) and replayed through the [`RealtimePredictor`].
//!
//! F/T records carry no time. They are stamped either from the box's own sample counter
//! (`ft_stamp = "sequence"`: t = ft_sequence / ft_rate_hz on the box's clock, mapped to the
//! robot's clock with `ft_clock`; exact when the clocks are known), or on receipt
//! (`"receive"`: the computer's clock, mapped to the controller's by the smallest observed
//! difference between a state's receipt and its timestamp — the transport latency is the
//! residual error).

pub mod rdt;
pub mod rtde;

use crate::config::Clock;
use crate::error::{io, RealError};
use crate::formats::netft::{Calibration, RdtRecord};
use crate::formats::rtde::RobotState;
use crate::window::{ft_window, robot_window};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use tossnet_model::predict::realtime::{RealtimePredictor, Waypoint};
use tossnet_model::predict::record::{FtSamples, RobotSamples, StreamRecord};
use tossnet_sim::SimConfig;

/// How F/T records are stamped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FtStamp {
    /// From the box's sample counter.
    Sequence,
    /// On receipt.
    Receive,
}

/// `live.toml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiveConfig {
    /// The robot description (a simulator configuration TOML), relative to this file;
    /// default: the built-in set-up.
    pub robot_description: Option<PathBuf>,
    /// RTDE output frequency [Hz] (default: the description's robot rate).
    pub rtde_frequency_hz: Option<f64>,
    /// The digital output the robot program sets at the open command.
    pub release_output_bit: u8,
    /// The box's counts per newton (its configuration page: `cfgcpf`).
    pub counts_per_force: f64,
    /// The box's counts per newton-metre (`cfgcpt`).
    pub counts_per_torque: f64,
    /// How F/T records are stamped.
    pub ft_stamp: FtStamp,
    /// With `ft_stamp = "sequence"`: the box's clock (ft_sequence / rate) against the
    /// robot's.
    pub ft_clock: Clock,
    /// Longest wait for any package [s]; a silent or dead peer is an error after it.
    pub timeout_s: f64,
    /// After the open command, how long to wait for the F/T records up to it [s].
    pub ft_settle_s: f64,
    /// Most dropped F/T records filled in a row.
    pub max_filled_run: usize,
    /// The finger opening at the grasp [m] (phys-TossNet's input), if the caller knows it.
    pub grasp_width_m: Option<f64>,
    /// The F/T zero offset subtracted from every reading (Fx, Fy, Fz [N], Tx, Ty, Tz [N·m]),
    /// as `tossnet calibrate-tool` identified it.
    pub ft_bias: [f64; 6],
}

impl Default for LiveConfig {
    fn default() -> Self {
        Self {
            robot_description: None,
            rtde_frequency_hz: None,
            release_output_bit: 0,
            counts_per_force: 1e6,
            counts_per_torque: 1e6,
            ft_stamp: FtStamp::Receive,
            ft_clock: Clock::default(),
            timeout_s: 1.0,
            ft_settle_s: 0.2,
            max_filled_run: 5,
            grasp_width_m: None,
            ft_bias: [0.0; 6],
        }
    }
}

impl LiveConfig {
    /// Read `path` (`robot_description` resolved against its directory).
    pub fn load(path: &Path) -> Result<Self, RealError> {
        let text = std::fs::read_to_string(path).map_err(io(path))?;
        let mut c: LiveConfig =
            toml::from_str(&text).map_err(|e| RealError::file(path, e.message().to_string()))?;
        if let Some(r) = &c.robot_description {
            if r.is_relative() {
                c.robot_description = Some(path.parent().unwrap_or(Path::new(".")).join(r));
            }
        }
        let bad = |f: &str| {
            Err(RealError::file(
                path,
                format!("{f}: must be a positive number"),
            ))
        };
        for (f, v) in [
            ("counts_per_force", c.counts_per_force),
            ("counts_per_torque", c.counts_per_torque),
            ("timeout_s", c.timeout_s),
            ("ft_settle_s", c.ft_settle_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(f);
            }
        }
        if c.release_output_bit > 63 {
            return Err(RealError::file(path, "release_output_bit: 0..=63"));
        }
        if c.ft_bias.iter().any(|x| !x.is_finite()) {
            return Err(RealError::file(path, "ft_bias: must be six finite numbers"));
        }
        Ok(c)
    }

    /// The robot description.
    pub fn sim(&self) -> Result<SimConfig, RealError> {
        crate::config::ImportConfig {
            robot_description: self.robot_description.clone(),
            ..Default::default()
        }
        .sim()
    }
}

/// One live prediction.
#[derive(Clone, Debug, Serialize)]
pub struct LivePrediction {
    /// The open command on the controller's clock [s].
    pub release_t_s: f64,
    /// Waypoint times after release [s].
    pub t_s: Vec<f32>,
    /// The predicted waypoints: CoM position [m] and mock-frame rotation vector [rad].
    pub waypoints: Vec<Waypoint>,
    /// Robot states and F/T records received.
    pub robot_states: usize,
    /// F/T records received.
    pub ft_records: usize,
    /// F/T samples filled across dropped records in the window.
    pub ft_filled: usize,
    /// F/T records that arrived after a later one.
    pub ft_late: usize,
    /// From the receipt of the last package the prediction needed to the predicted
    /// trajectory [s].
    pub latency_s: f64,
}

enum Event {
    Robot(RobotState, Instant),
    Ft(RdtRecord, Instant),
    Failed(RealError),
}

/// Connect to the robot at `robot` and the box at `ft`, wait for the next open command and
/// predict its flight with `predictor`.
pub fn predict_next_toss(
    robot: &str,
    ft: &str,
    cfg: &LiveConfig,
    sim: &SimConfig,
    predictor: &mut RealtimePredictor,
) -> Result<LivePrediction, RealError> {
    let timeout = Duration::from_secs_f64(cfg.timeout_s);
    let sc = &sim.sensor;
    let freq = cfg.rtde_frequency_hz.unwrap_or(sc.robot_rate_hz);
    let mut rtde = rtde::RtdeClient::connect(robot, freq, timeout)?;
    let mut rdt = rdt::RdtClient::connect(ft, timeout)?;
    let (tx, rx) = mpsc::channel::<Event>();
    let tx_ft = tx.clone();
    std::thread::spawn(move || loop {
        let e = match rtde.next_state() {
            Ok(s) => Event::Robot(s, Instant::now()),
            Err(e) => Event::Failed(e),
        };
        let stop = matches!(e, Event::Failed(_));
        if tx.send(e).is_err() || stop {
            return;
        }
    });
    std::thread::spawn(move || loop {
        let e = match rdt.next_record() {
            Ok(r) => Event::Ft(r, Instant::now()),
            Err(e) => Event::Failed(e),
        };
        let stop = matches!(e, Event::Failed(_));
        if tx_ft.send(e).is_err() || stop {
            return;
        }
    });
    let start = Instant::now();
    let keep_s = sc.window_s + 1.0;
    let mut states: Vec<RobotState> = Vec::new();
    let mut records: Vec<RdtRecord> = Vec::new();
    let (mut n_states, mut n_records, mut late) = (0usize, 0usize, 0usize);
    // Receipt minus controller time, smallest seen: the two clocks' offset plus the fastest
    // transport.
    let mut pc_minus_robot = f64::INFINITY;
    let mut release: Option<(f64, Instant)> = None;
    let mut last_bit = true; // a rising edge needs a state without the bit first
    let bit = 1u64 << cfg.release_output_bit;
    let mut last_used = start;
    let settle = Duration::from_secs_f64(cfg.ft_settle_s);
    let stamp = |r: &RdtRecord, at: Instant, offset: f64| -> f64 {
        match cfg.ft_stamp {
            FtStamp::Sequence => cfg.ft_clock.to_robot(r.ft_sequence as f64 / sc.ft_rate_hz),
            FtStamp::Receive => (at - start).as_secs_f64() - offset,
        }
    };
    loop {
        let wait = match release {
            Some((_, at)) => settle.saturating_sub(at.elapsed()),
            None => timeout,
        };
        let event = match rx.recv_timeout(wait) {
            Ok(e) => e,
            Err(mpsc::RecvTimeoutError::Timeout) if release.is_some() => break,
            Err(_) => {
                return Err(RealError::Peer(format!(
                    "robot {robot} and F/T {ft}: nothing received for {:.1} s",
                    cfg.timeout_s
                )))
            }
        };
        match event {
            Event::Failed(e) => return Err(e),
            Event::Robot(s, at) => {
                n_states += 1;
                pc_minus_robot = pc_minus_robot.min((at - start).as_secs_f64() - s.t_s);
                let set = s.digital_outputs.unwrap_or(0) & bit != 0;
                if release.is_none() {
                    if set && !last_bit {
                        release = Some((s.t_s, at));
                        last_used = at;
                    } else {
                        if states.last().is_some_and(|p| s.t_s < p.t_s) {
                            return Err(RealError::Peer(format!(
                                "robot {robot}: timestamp {} after {}: not increasing",
                                s.t_s,
                                states.last().map_or(0.0, |p| p.t_s)
                            )));
                        }
                        if states.last().is_none_or(|p| p.t_s != s.t_s) {
                            states.push(s);
                        }
                        let cut = states.partition_point(|p| p.t_s < s.t_s - keep_s);
                        states.drain(..cut);
                    }
                }
                last_bit = set;
            }
            Event::Ft(mut r, at) => {
                n_records += 1;
                r.t_s = stamp(&r, at, pc_minus_robot);
                // Late records go back in sequence order; repeats are dropped.
                let pos = records.partition_point(|p| p.rdt_sequence < r.rdt_sequence);
                if records
                    .get(pos)
                    .is_some_and(|p| p.rdt_sequence == r.rdt_sequence)
                {
                    continue;
                }
                if pos < records.len() {
                    late += 1;
                }
                records.insert(pos, r);
                let newest = records.last().map_or(r.t_s, |p| p.t_s);
                let cut = records.partition_point(|p| p.t_s < newest - keep_s);
                records.drain(..cut);
                if let Some((t0, _)) = release {
                    last_used = at;
                    if r.t_s > t0 {
                        break;
                    }
                }
            }
        }
    }
    let (t0, _) = release.expect("the loop ends after the release");
    let why = |e: String| RealError::Peer(format!("the toss at t = {t0:.3} s: {e}"));
    let rw = robot_window(&states, t0, sc).map_err(why)?;
    let cal = Calibration {
        counts_per_force: cfg.counts_per_force,
        counts_per_torque: cfg.counts_per_torque,
    };
    let fw = ft_window(
        &records,
        |r| r.t_s - t0,
        |r| format!("RDT sequence {}", r.rdt_sequence),
        &cal,
        sc,
        cfg.max_filled_run,
        &cfg.ft_bias,
    )
    .map_err(why)?;
    let rec = StreamRecord {
        robot: RobotSamples {
            t_s: rw.t_s,
            pose: rw.pose,
            twist: rw.twist,
        },
        ft: FtSamples {
            t_s: fw.t_s,
            wrench: fw.wrench,
        },
        sync: None,
        truth_pos: None,
        grasp_width_m: cfg.grasp_width_m.map(|w| w as f32),
    };
    predictor.reset();
    if let Some(e) = rec.replay(predictor).first() {
        return Err(RealError::Invalid(format!(
            "the toss at t = {t0:.3} s: {e}"
        )));
    }
    let waypoints = predictor
        .release()
        .map_err(|e| RealError::Invalid(format!("the toss at t = {t0:.3} s: {e}")))?
        .to_vec();
    Ok(LivePrediction {
        release_t_s: t0,
        t_s: predictor.waypoint_times().to_vec(),
        waypoints,
        robot_states: n_states,
        ft_records: n_records,
        ft_filled: fw.filled_at.len(),
        ft_late: late,
        latency_s: last_used.elapsed().as_secs_f64(),
    })
}

/// What the loopback peers replay for toss `rec`: the controller's states (the window's, then
/// five with digital output `bit` set from the open command at `t_release_s` on), the box's
/// records (counts of 1e-6 N and N·m, sample counter from `seq0`, five after the command),
/// and the box clock (at `ft_rate_hz`) under which the counter reproduces the toss's F/T stamps (exact when
/// the toss was simulated without F/T stamp jitter).
pub fn replay_streams(
    rec: &StreamRecord,
    t_release_s: f64,
    seq0: u64,
    bit: u8,
    ft_rate_hz: f64,
) -> (Vec<RobotState>, Vec<RdtRecord>, Clock) {
    use nalgebra::{Quaternion, UnitQuaternion, Vector3};
    let state = |t: f64, p: &[f32; 7], tw: &[f32; 6], bits: u64| RobotState {
        t_s: t,
        position_m: Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64),
        orientation: UnitQuaternion::from_quaternion(Quaternion::new(
            p[3] as f64,
            p[4] as f64,
            p[5] as f64,
            p[6] as f64,
        )),
        twist: tw.map(|x| x as f64),
        digital_outputs: Some(bits),
    };
    let r = &rec.robot;
    let mut states: Vec<RobotState> = (0..r.t_s.len())
        .map(|i| state(t_release_s + r.t_s[i] as f64, &r.pose[i], &r.twist[i], 0))
        .collect();
    if let (Some(lp), Some(lt)) = (r.pose.last(), r.twist.last()) {
        for k in 0..5 {
            states.push(state(t_release_s + 0.002 * k as f64, lp, lt, 1 << bit));
        }
    }
    let f = &rec.ft;
    let counts = |w: &[f32; 6]| std::array::from_fn(|c| (w[c] as f64 * 1e6).round() as i64);
    let mut records: Vec<RdtRecord> = (0..f.t_s.len().min(f.wrench.len()))
        .map(|k| RdtRecord {
            line: 0,
            status: 0,
            rdt_sequence: 100 + k as u64,
            ft_sequence: seq0 + k as u64,
            counts: counts(&f.wrench[k]),
            t_s: 0.0,
        })
        .collect();
    if let Some(&last) = records.last() {
        for k in 1..=5 {
            let mut r = last;
            r.rdt_sequence += k;
            r.ft_sequence += k;
            records.push(r);
        }
    }
    // Counter value seq0 + k at the k-th stamp: t_robot = (seq0 + k)/rate − offset.
    let clock = Clock {
        offset_s: seq0 as f64 / ft_rate_hz
            - (t_release_s + f.t_s.first().copied().unwrap_or(0.0) as f64),
        drift: 0.0,
    };
    (states, records, clock)
}
