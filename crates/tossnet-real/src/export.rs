//! `tossnet export-recording`: simulated tosses written as the recording session a real set-up
//! would have logged — an RTDE CSV, a Net F/T log, a Motive CSV and a Robotiq status log —
//! with the imperfections of real logs, so that the importer is tested on files whose truth
//! is known.
//!
//! The session lays the tosses on the robot's clock `first_release_s + k·spacing_s` (each
//! release moved onto Motive's frame grid). What is written:
//! - **robot**: the toss's robot states at `T + robot_t_s`, the pose as a rotation vector;
//!   in the ur_rtde dialect some rows are written twice (ur_rtde repeats states);
//! - **F/T**: the readings in counts (`counts_per_force`, `counts_per_torque`, in the header
//!   rows) stamped on the logging computer's clock (`ft_clock`: offset and drift), RDT
//!   sequence numbers counting the box's samples, and dropped records (in the window, never
//!   its first or last three: a real log has neighbours there, these windows do not); the
//!   stream after the open command (`ft_after_*`, schema ≥ 5) follows each window;
//! - **motion capture**: the object frame in Motive's Y-up world (`base_from_mocap`), in
//!   millimetres by default, at `mocap_rate_hz` on Motive's clock (`mocap_clock`). Before the
//!   open command the object rides the measured TCP at its release grasp; after it, the
//!   dataset's waypoints where a frame falls on one, else the exact flight re-integrated
//!   from the separation state at the frame rate (the opening hand's few milliseconds
//!   between release and separation are interpolated). Frames after touchdown are blank (the
//!   object left the volume) and random frames are occluded, with a 60 ms occlusion in
//!   every fifth flight; the grasp slides linearly from the window's start to the release
//!   (the simulator's slip, whose time course a dataset does not keep);
//! - **gripper**: holding, the open command at T, open.
//!
//! `import.toml` and `robot.toml` (the dataset's simulator configuration as the robot
//! description) are written beside them with the clocks and the calibration used, so that
//! `tossnet import` reads the session back.

use crate::config::{Clock, ImportConfig, MocapSettings};
use crate::error::{io, RealError};
use crate::formats::gripper::{self, GripperStatus};
use crate::formats::motive::{self, BodyPose};
use crate::formats::netft::{self, Calibration, RdtRecord};
use crate::formats::rtde::{self, RobotState, RtdeDialect};
use nalgebra::{Isometry3, Quaternion, UnitQuaternion, Vector3};
use std::collections::BTreeMap;
use std::path::Path;
use tossnet_data::npz::{read_npz, NpyArray};
use tossnet_data::Manifest;
use tossnet_sim::flight::{FlightInit, FlightIntegrator};
use tossnet_sim::math::{iso, pose7};
use tossnet_sim::object::ObjectLibrary;
use tossnet_sim::rng::Rng;

/// How the session is written.
#[derive(Clone, Debug)]
pub struct ExportOptions {
    /// Seed of the dropped records, repeated rows and occlusions.
    pub seed: u64,
    /// The robot log's dialect.
    pub robot_dialect: RtdeDialect,
    /// Motive's export frame rate [Hz].
    pub mocap_rate_hz: f64,
    /// Motive's length unit ("Millimeters" or "Meters").
    pub mocap_units: String,
    /// The F/T logging computer's clock.
    pub ft_clock: Clock,
    /// Motive's clock offset from the robot's [s] (no drift: a frame grid is kept).
    pub mocap_offset_s: f64,
    /// Motive's world in the robot base frame.
    pub base_from_mocap: Isometry3<f64>,
    /// Fraction of F/T records dropped.
    pub ft_drop_rate: f64,
    /// Fraction of robot rows repeated (ur_rtde dialect).
    pub robot_repeat_rate: f64,
    /// Fraction of flight frames occluded.
    pub mocap_occlusion_rate: f64,
    /// A 60 ms occlusion in the flight of every fifth toss (from the second).
    pub mocap_occlusion_bursts: bool,
    /// Counts per newton and per newton-metre of the F/T box.
    pub calibration: Calibration,
    /// Robot time of the first release [s].
    pub first_release_s: f64,
    /// Time between releases [s].
    pub spacing_s: f64,
}

impl Default for ExportOptions {
    fn default() -> Self {
        Self {
            seed: 0,
            robot_dialect: RtdeDialect::UrRtde,
            mocap_rate_hz: 240.0,
            mocap_units: "Millimeters".into(),
            ft_clock: Clock {
                offset_s: 1234.0371,
                drift: 3e-5,
            },
            mocap_offset_s: -2.5,
            // Motive's Y-up world: its y is the robot's z; its origin 1.2 m in front of the
            // robot, 0.4 m to the side, on the floor 0.75 m below the base.
            base_from_mocap: iso(
                Vector3::new(1.2, -0.4, -0.75),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
            ),
            ft_drop_rate: 0.002,
            robot_repeat_rate: 0.01,
            mocap_occlusion_rate: 0.01,
            mocap_occlusion_bursts: true,
            calibration: Calibration {
                counts_per_force: 1e6,
                counts_per_torque: 1e6,
            },
            first_release_s: 20.0,
            spacing_s: 3.0,
        }
    }
}

/// The files of an exported session (names inside the output directory).
pub const FILES: [&str; 6] = [
    "robot.csv",
    "ft.csv",
    "mocap.csv",
    "gripper.csv",
    "import.toml",
    "robot.toml",
];

/// What was exported.
#[derive(Clone, Debug)]
pub struct Exported {
    /// Tosses written.
    pub tosses: usize,
    /// F/T records dropped.
    pub ft_dropped: usize,
    /// Robot rows repeated.
    pub robot_repeated: usize,
    /// Motion-capture frames written, and occluded among them.
    pub mocap_frames: usize,
    /// Occluded frames.
    pub mocap_occluded: usize,
}

struct Arrays {
    map: BTreeMap<String, NpyArray>,
    file: std::path::PathBuf,
}

impl Arrays {
    fn get(&self, name: &str) -> Result<&NpyArray, RealError> {
        self.map
            .get(name)
            .ok_or_else(|| RealError::file(&self.file, format!("missing array '{name}'")))
    }
    fn f64_row(&self, name: &str, i: usize) -> Result<Vec<f64>, RealError> {
        let a = self.get(name)?;
        let v = a
            .as_f64()
            .ok_or_else(|| RealError::file(&self.file, format!("array '{name}' is not float64")))?;
        let l = v.len() / a.shape[0].max(1);
        Ok(v[i * l..(i + 1) * l].to_vec())
    }
    fn f32_row(&self, name: &str, i: usize) -> Result<Vec<f32>, RealError> {
        let a = self.get(name)?;
        let v = a.to_f32();
        let l = v.len() / a.shape[0].max(1);
        Ok(v[i * l..(i + 1) * l].to_vec())
    }
}

fn q4(v: &[f64]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(v[0], v[1], v[2], v[3]))
}

fn v3(v: &[f64]) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

/// Export every toss of the dataset `data` as one session in `out` (which must not exist).
pub fn export_recording(
    data: &Path,
    out: &Path,
    library: &ObjectLibrary,
    o: &ExportOptions,
) -> Result<Exported, RealError> {
    let manifest = Manifest::load(data)?;
    if manifest.status != "complete" {
        return Err(RealError::file(
            &data.join("manifest.json"),
            "dataset is incomplete",
        ));
    }
    if out.exists() {
        return Err(RealError::file(
            out,
            "exists; choose a new output directory",
        ));
    }
    let min_spacing_s =
        manifest.sim_config.sensor.window_s + manifest.sim_config.flight.horizon_s + 0.5;
    if o.mocap_rate_hz.is_nan()
        || o.mocap_rate_hz <= 0.0
        || o.spacing_s.is_nan()
        || o.spacing_s <= min_spacing_s
    {
        return Err(RealError::Invalid(
            "export: the motion-capture rate must be positive and the spacing longer than window + horizon + 0.5 s".into(),
        ));
    }
    let names = manifest.object_names();
    let sim = &manifest.sim_config;
    let mut rng = Rng::derive(o.seed, 0x5e55_1011);
    let rate = o.mocap_rate_hz;
    let mut robot_rows: Vec<RobotState> = Vec::new();
    let mut repeats: Vec<bool> = Vec::new();
    let mut ft_rows: Vec<RdtRecord> = Vec::new();
    let mut frames: Vec<(u64, f64, Option<BodyPose>)> = Vec::new();
    let mut grip: Vec<GripperStatus> = Vec::new();
    let mut ex = Exported {
        tosses: 0,
        ft_dropped: 0,
        robot_repeated: 0,
        mocap_frames: 0,
        mocap_occluded: 0,
    };
    let mocap_from_base = o.base_from_mocap.inverse();
    for shard in &manifest.shards {
        let file = data.join(&shard.file);
        let a = Arrays {
            map: read_npz(&file).map_err(tossnet_data::DataError::from)?,
            file: file.clone(),
        };
        for i in 0..shard.count {
            let k = ex.tosses;
            // The release, on the robot's clock and on Motive's frame grid.
            let nominal = o.first_release_s + k as f64 * o.spacing_s;
            let frame0 = ((nominal - o.mocap_offset_s) * rate).round();
            let t_rel = o.mocap_offset_s + frame0 / rate;
            let id = a.get("object_id")?.to_f32()[i] as usize;
            let name = names.get(id).ok_or_else(|| {
                RealError::file(&file, format!("object_id {id} not in the manifest"))
            })?;
            let obj = library
                .get(name)
                .map_err(|e| RealError::file(&file, e.to_string()))?;

            // Robot.
            let rt = a.f32_row("robot_t_s", i)?;
            let rp = a.f32_row("robot_pose", i)?;
            let rw = a.f32_row("robot_twist", i)?;
            let tcp_at = |m: usize| {
                let p: Vec<f64> = rp[7 * m..7 * m + 7].iter().map(|&x| x as f64).collect();
                iso(v3(&p), q4(&p[3..]))
            };
            for m in 0..rt.len() {
                let tcp = tcp_at(m);
                robot_rows.push(RobotState {
                    t_s: t_rel + rt[m] as f64,
                    position_m: tcp.translation.vector,
                    orientation: tcp.rotation,
                    twist: std::array::from_fn(|c| rw[6 * m + c] as f64),
                    digital_outputs: None,
                });
                let rep = rng.uniform() < o.robot_repeat_rate;
                ex.robot_repeated += (rep && o.robot_dialect == RtdeDialect::UrRtde) as usize;
                repeats.push(rep);
            }

            // F/T.
            // The window, then the stream after the command where the dataset has it.
            let mut ft = a.f32_row("ft_t_s", i)?;
            let mut fw = a.f32_row("ft_wrench", i)?;
            let n_window = ft.len();
            if a.map.contains_key("ft_after_t_s") {
                ft.extend(a.f32_row("ft_after_t_s", i)?);
                fw.extend(a.f32_row("ft_after_wrench", i)?);
            }
            // The box's counter: one per sample at its rate, on the robot's clock (the last
            // sample the one at the release), so that the stamps against it show the
            // logging clock's drift; between windows it runs on unlogged.
            let seq0 = (100 + (t_rel * sim.sensor.ft_rate_hz).round() as i64 - n_window as i64 + 1)
                .max(0) as u64;
            for m in 0..ft.len() {
                let inner = m >= 3 && m + 3 < n_window;
                if inner && rng.uniform() < o.ft_drop_rate {
                    ex.ft_dropped += 1;
                    continue;
                }
                let counts = std::array::from_fn(|c| {
                    let cpu = if c < 3 {
                        o.calibration.counts_per_force
                    } else {
                        o.calibration.counts_per_torque
                    };
                    (fw[6 * m + c] as f64 * cpu).round() as i64
                });
                ft_rows.push(RdtRecord {
                    line: 0,
                    status: 0,
                    rdt_sequence: seq0 + m as u64,
                    ft_sequence: seq0 + m as u64 + 7,
                    counts,
                    t_s: o.ft_clock.from_robot(t_rel + ft[m] as f64),
                });
            }

            // Motion capture.
            let g_rel = {
                let p = a.f64_row("object_in_gripper_release", i)?;
                iso(v3(&p), q4(&p[3..]))
            };
            let g_start = {
                let p = a.f64_row("object_in_gripper_start", i)?;
                iso(v3(&p), q4(&p[3..]))
            };
            let release = FlightInit {
                com_world: v3(&a.f64_row("release_com_world", i)?),
                orientation_world: q4(&a.f64_row("release_object_quat_world", i)?),
                com_velocity_world: v3(&a.f64_row("release_com_velocity_world", i)?),
                angular_velocity_world: v3(&a.f64_row("release_angular_velocity_world", i)?),
            };
            let has_sep = a.map.contains_key("separation_t_s");
            let (sep_t, sep) = match has_sep {
                true => (
                    a.f64_row("separation_t_s", i)?[0],
                    FlightInit {
                        com_world: v3(&a.f64_row("separation_com_world", i)?),
                        orientation_world: q4(&a.f64_row("separation_object_quat_world", i)?),
                        com_velocity_world: v3(&a.f64_row("separation_com_velocity_world", i)?),
                        angular_velocity_world: v3(
                            &a.f64_row("separation_angular_velocity_world", i)?
                        ),
                    },
                ),
                false => (0.0, release),
            };
            let held = |t: f64| -> FlightInit {
                let f = if sep_t > 0.0 {
                    (t / sep_t).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                FlightInit {
                    com_world: release.com_world.lerp(&sep.com_world, f),
                    orientation_world: release
                        .orientation_world
                        .try_slerp(&sep.orientation_world, f, 1e-12)
                        .unwrap_or(sep.orientation_world),
                    com_velocity_world: release.com_velocity_world.lerp(&sep.com_velocity_world, f),
                    angular_velocity_world: release
                        .angular_velocity_world
                        .lerp(&sep.angular_velocity_world, f),
                }
            };
            let mut fcfg = sim.flight.clone();
            fcfg.waypoint_rate_hz = rate;
            let integ = FlightIntegrator::new(&obj.mass, &fcfg);
            let flight = integ.run_from(
                &sep,
                sep_t,
                held,
                |p| obj.min_z_world(p),
                obj.bounding_radius_m(),
            );
            let traj_pos = a.f64_row("traj_pos", i)?;
            let traj_q = a.f64_row("traj_object_quat", i)?;
            let traj_valid = a.get("traj_valid")?.to_f32();
            let nw = traj_pos.len() / 3;
            let wp_rate = sim.flight.waypoint_rate_hz;
            let com = obj.mass.com_in_object_m;
            let origin = |c: Vector3<f64>, q: UnitQuaternion<f64>| iso(c - q * com, q);
            // One longer occlusion (60 ms) in every fifth toss's flight.
            let burst = (o.mocap_occlusion_bursts && k % 5 == 1).then_some(0.15..0.21);
            let first = (rt[0] as f64 - 0.05).min(-sim.sensor.window_s - 0.05);
            let k_lo = (first * rate).floor() as i64;
            let k_hi = ((sim.flight.horizon_s + 0.05) * rate).ceil() as i64;
            for kk in k_lo..=k_hi {
                let t = kk as f64 / rate;
                let pose: Option<Isometry3<f64>> = if t <= 0.0 {
                    // The object in the hand at its release grasp, on the measured TCP.
                    let m = rt.partition_point(|&s| (s as f64) < t);
                    let tcp = match m {
                        0 => tcp_at(0),
                        m if m >= rt.len() => {
                            // After the last state: carried by its twist, as the importer does.
                            let l = rt.len() - 1;
                            let (p, dt) = (tcp_at(l), t - rt[l] as f64);
                            let h = (rt[l] - rt[l - 1]) as f64;
                            let w = |c: usize| {
                                let (a, b) = (rw[6 * (l - 1) + c] as f64, rw[6 * l + c] as f64);
                                b + 0.5 * (b - a) / h * dt
                            };
                            iso(
                                p.translation.vector + Vector3::new(w(0), w(1), w(2)) * dt,
                                UnitQuaternion::from_scaled_axis(
                                    Vector3::new(w(3), w(4), w(5)) * dt,
                                ) * p.rotation,
                            )
                        }
                        m => {
                            let (a0, b0) = (rt[m - 1] as f64, rt[m] as f64);
                            let f = (t - a0) / (b0 - a0);
                            let (pa, pb) = (tcp_at(m - 1), tcp_at(m));
                            iso(
                                pa.translation.vector.lerp(&pb.translation.vector, f),
                                pa.rotation
                                    .try_slerp(&pb.rotation, f, 1e-12)
                                    .unwrap_or(pb.rotation),
                            )
                        }
                    };
                    // The grasp slides from the window's start to the release as the
                    // simulator's slip went (its time course is not recorded: linear).
                    let f = ((t - rt[0] as f64) / -(rt[0] as f64)).clamp(0.0, 1.0);
                    let g = iso(
                        g_start
                            .translation
                            .vector
                            .lerp(&g_rel.translation.vector, f),
                        g_start
                            .rotation
                            .try_slerp(&g_rel.rotation, f, 1e-12)
                            .unwrap_or(g_rel.rotation),
                    );
                    Some(tcp * g)
                } else {
                    let j = (t * wp_rate).round() as usize;
                    if j >= 1 && j <= nw && (t - j as f64 / wp_rate).abs() < 1e-9 {
                        (traj_valid[i * nw + j - 1] > 0.5).then(|| {
                            origin(v3(&traj_pos[3 * (j - 1)..]), q4(&traj_q[4 * (j - 1)..]))
                        })
                    } else {
                        let f = (t * rate).round() as usize;
                        (f >= 1 && f <= flight.t_s.len() && flight.valid[f - 1]).then(|| {
                            origin(flight.com_world[f - 1], flight.orientation_world[f - 1])
                        })
                    }
                };
                // Occlusions in the flight, away from the release.
                let occluded = t > 0.02
                    && (rng.uniform() < o.mocap_occlusion_rate
                        || burst.as_ref().is_some_and(|b| b.contains(&t)));
                let pose = pose.filter(|_| !occluded);
                ex.mocap_frames += 1;
                ex.mocap_occluded += pose.is_none() as usize;
                let index = (frame0 as i64 + kk) as u64;
                frames.push((
                    index,
                    index as f64 / rate,
                    pose.map(|p| {
                        let m = mocap_from_base * p;
                        BodyPose {
                            position_m: m.translation.vector,
                            orientation: m.rotation,
                        }
                    }),
                ));
            }

            // Gripper.
            let res = sim.sensor.gripper_position_resolution_m;
            let width = a
                .f32_row("gripper_width_m", i)
                .map(|w| w[0] as f64)
                .unwrap_or(0.0);
            let counts = (width / res).round().clamp(0.0, 255.0) as u8;
            let status = |t: f64, req: u8, pos: u8, obj: u8| GripperStatus {
                t_s: t,
                requested: req,
                position: pos,
                object_status: obj,
                object: Some(name.clone()),
            };
            grip.push(status(
                t_rel - sim.sensor.window_s - 0.5,
                255,
                255 - counts,
                2,
            ));
            grip.push(status(t_rel, 0, 255 - counts, 0));
            grip.push(status(t_rel + 0.2, 0, 0, 3));
            ex.tosses += 1;
        }
    }
    if ex.tosses == 0 {
        return Err(RealError::file(data, "no tosses to export"));
    }
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(io(&parent))?;
    let tmp = tempfile::Builder::new()
        .prefix(".tossnet-export-")
        .tempdir_in(&parent)
        .map_err(io(&parent))?;
    let d = tmp.path();
    rtde::write(&d.join(FILES[0]), o.robot_dialect, &robot_rows, |i| {
        repeats[i]
    })?;
    netft::write(
        &d.join(FILES[1]),
        &o.calibration,
        sim.sensor.ft_rate_hz,
        &ft_rows,
    )?;
    motive::write(
        &d.join(FILES[2]),
        "tossed_object",
        rate,
        &o.mocap_units,
        &frames,
    )?;
    gripper::write(&d.join(FILES[3]), &grip)?;
    let cfg = ImportConfig {
        robot_description: Some(FILES[5].into()),
        ft: crate::config::FtSettings {
            clock: o.ft_clock,
            // The simulated sensor's own latency, known here (a real set-up calibrates it):
            // from physics revision 4 its filter's, run at the physics step; before, the
            // import's default (a continuous filter's) was within 0.05 ms of it.
            latency_s: tossnet_model::identify::dataset::sim_ft_latency_s(&manifest),
            ..Default::default()
        },
        mocap: MocapSettings {
            body: Some("tossed_object".into()),
            base_from_mocap: Some(pose7(&o.base_from_mocap)),
            clock: Clock {
                offset_s: -o.mocap_offset_s,
                drift: 0.0,
            },
            ..Default::default()
        },
        seed: manifest.seed,
        ..Default::default()
    };
    let toml_err = |e: toml::ser::Error| RealError::Invalid(e.to_string());
    let head =
        "# tossnet import configuration of a session written by `tossnet export-recording`\n\
                # (docs/real-robots.md describes every field).\n";
    let text = format!("{head}{}", toml::to_string_pretty(&cfg).map_err(toml_err)?);
    std::fs::write(d.join(FILES[4]), text).map_err(io(&d.join(FILES[4])))?;
    let robot = toml::to_string_pretty(sim).map_err(toml_err)?;
    std::fs::write(d.join(FILES[5]), robot).map_err(io(&d.join(FILES[5])))?;
    let kept = tmp.keep();
    std::fs::rename(&kept, out).map_err(|e| {
        let _ = std::fs::remove_dir_all(&kept);
        io(out)(e)
    })?;
    Ok(ex)
}
