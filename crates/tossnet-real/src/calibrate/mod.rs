//! `tossnet calibrate-tool`: the gripper's mass, CoM and inertia, and the F/T sensor's zero
//! offset, from a recorded excitation motion without an object.
//!
//! The predictor subtracts the gripper's own wrench from every reading, so an error in the
//! gripper's parameters passes into the object's estimate multiplied by m_gripper / m_object.
//! With the empty gripper on the sensor, the reading is the reaction to the gripper's
//! Newton–Euler wrench plus the zero offset b (see `tossnet_model::identify::regressor`):
//!
//! ```text
//! y(t) = −A(a − g, ω, α)(t) · φ + b,      φ = [m, m·c, I_o] (10),  b = [b_f; b_τ] (6)
//! ```
//!
//! linear in the 16 unknowns. Both sides are smoothed by the same Hann kernel
//! (`identify::kinematics::Smoother`: the accelerations come from the twist stream, and
//! smoothing y and A alike keeps S[y] = −S[A]·φ + b exact), and solved by weighted least
//! squares — force rows by 1/σ_f, torque rows by 1/σ_τ, the sensor's noise and quantization —
//! over the smoother's centres every robot period, skipping windows across a gap in either
//! stream. The columns are scaled to unit norm before the solve, whose condition number is
//! reported; the excitation must make it finite (a motion without rotation cannot tell the
//! weight from the offset).
//!
//! Standard errors: the weighted residual variance times (AᵀWA)⁻¹, inflated by the kernel's
//! correlation of neighbouring centres, 4h/(3Δ) for a Hann kernel of half width h sampled
//! every Δ (the variance of a sum of smoothed white noise over the naive sum of variances),
//! then propagated to (m, c, I_c) through the Jacobian of φ ↦ (m, m·c/m, I_o − m[c]×ᵀ[c]×).
//! They describe the noise, not the model: the round-trip test measures the error against
//! the simulated gripper.

pub mod excitation;

use crate::config::ImportConfig;
use crate::error::{io, RealError};
use crate::formats::netft::{self, Calibration, RdtRecord};
use crate::formats::rtde::{self, RobotState};
use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector3, Vector6};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tossnet_model::identify::kinematics::Smoother;
use tossnet_model::identify::lowpass_delay_s;
use tossnet_model::identify::regressor::{self, Params};
use tossnet_sim::config::IdentifiedTool;
use tossnet_sim::robot::ToolStack;
use tossnet_sim::SimConfig;

/// Unknowns: φ (10) and the zero offset (6).
const N: usize = 16;
type Normal = SMatrix<f64, N, N>;
type Rhs = SVector<f64, N>;

/// Settings of the fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitConfig {
    /// Half width of the smoothing kernel [s].
    pub half_window_s: f64,
    /// Largest gap bridged inside a window, in periods of the stream (a longer one skips the
    /// windows across it).
    pub max_gap_periods: f64,
    /// Largest scaled condition number accepted.
    pub max_condition: f64,
    /// Largest standard error of the mass accepted [kg] (the predictor needs about a gram).
    pub max_mass_std_kg: f64,
    /// Largest standard error of a CoM coordinate accepted [m] (about a tenth of a millimetre).
    pub max_com_std_m: f64,
}

impl Default for FitConfig {
    fn default() -> Self {
        Self {
            half_window_s: 0.02,
            max_gap_periods: 6.5,
            max_condition: 1e8,
            max_mass_std_kg: 1e-3,
            max_com_std_m: 1e-4,
        }
    }
}

/// What `calibrate-tool` identified, with its standard errors (noise only, see the module
/// docs) and the fit's diagnostics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ToolCalibration {
    /// The gripper (mass, CoM in the sensor frame, inertia about the CoM).
    pub tool: IdentifiedTool,
    /// The sensor's zero offset (Fx, Fy, Fz [N], Tx, Ty, Tz [N·m]).
    pub bias: [f64; 6],
    /// Standard error of the mass [kg].
    pub mass_std_kg: f64,
    /// Standard errors of the CoM [m].
    pub com_std_m: [f64; 3],
    /// Standard errors of the inertia (xx, yy, zz, xy, xz, yz) [kg·m²].
    pub inertia_std_kg_m2: [f64; 6],
    /// Standard errors of the zero offset.
    pub bias_std: [f64; 6],
    /// RMS of the smoothed residual per axis (N, N·m).
    pub residual_rms: [f64; 6],
    /// Condition number of the column-scaled weighted regressor.
    pub condition: f64,
    /// Smoother centres used (six rows each).
    pub centres: usize,
    /// Centres skipped for a gap in a stream.
    pub centres_skipped: usize,
    /// Length of the motion used [s].
    pub duration_s: f64,
    /// F/T records dropped (gaps in the RDT sequence).
    pub ft_dropped: usize,
    /// F/T records with a non-zero status or beyond the sensor's range: flagged, not used.
    pub ft_flagged: usize,
    /// Whether the inertia about the CoM is physically consistent (positive definite and the
    /// triangle inequalities hold).
    pub physically_consistent: bool,
}

/// φ ↦ (m, c, I_c as xx yy zz xy xz yz).
fn physical(phi: &Params) -> (f64, Vector3<f64>, [f64; 6]) {
    let m = phi[0];
    let c = Vector3::new(phi[1], phi[2], phi[3]) / m;
    let io = regressor::origin_inertia(phi);
    let ic = io - m * (nalgebra::Matrix3::identity() * c.norm_squared() - c * c.transpose());
    (
        m,
        c,
        [
            ic[(0, 0)],
            ic[(1, 1)],
            ic[(2, 2)],
            ic[(0, 1)],
            ic[(0, 2)],
            ic[(1, 2)],
        ],
    )
}

fn consistent(i: &[f64; 6]) -> bool {
    let m = nalgebra::Matrix3::new(i[0], i[3], i[4], i[3], i[1], i[5], i[4], i[5], i[2]);
    let e = m.symmetric_eigenvalues();
    let (a, b, c) = (e[0], e[1], e[2]);
    e.iter().all(|&x| x > 0.0) && a + b >= c && a + c >= b && b + c >= a
}

/// Identify the tool and the zero offset from a robot stream and F/T readings on the robot's
/// clock (`ft`: stamp, reading [N, N·m]) of the empty gripper moving. `sim` gives the
/// sensor's mounting (the sensor origin in the TCP frame), rates, noise and low-pass.
pub fn identify_tool(
    robot: &[RobotState],
    ft: &[(f64, [f64; 6])],
    sim: &SimConfig,
    fit: &FitConfig,
) -> Result<ToolCalibration, String> {
    let sc = &sim.sensor;
    if robot.len() < 10 || ft.len() < 10 {
        return Err(format!(
            "{} robot states and {} F/T readings: too short for an identification",
            robot.len(),
            ft.len()
        ));
    }
    let stack = ToolStack::from_config(&sim.robot);
    let sensor_in_tcp = stack.sensor_in_tcp().translation.vector;
    let h = fit.half_window_s;
    let delay = lowpass_delay_s(sc.ft_lowpass_hz, None);
    let mut sm = Smoother::new(
        h,
        delay,
        0.0,
        sc.robot_rate_hz,
        sc.ft_rate_hz,
        sensor_in_tcp,
    );
    // Gaps: [start, end] of every stretch without samples longer than the limit.
    let gaps = |t: &mut dyn Iterator<Item = f64>, period: f64| {
        let mut out = Vec::new();
        let mut prev: Option<f64> = None;
        for x in t {
            if let Some(p) = prev {
                if x - p > fit.max_gap_periods * period {
                    out.push((p, x));
                }
            }
            prev = Some(x);
        }
        out
    };
    let mut gap_list = gaps(&mut robot.iter().map(|s| s.t_s), 1.0 / sc.robot_rate_hz);
    gap_list.extend(gaps(&mut ft.iter().map(|s| s.0), 1.0 / sc.ft_rate_hz));
    let sigma =
        |noise: f64, res: f64, floor: f64| (noise * noise + res * res / 12.0).sqrt().max(floor);
    let wf = 1.0 / sigma(sc.ft_noise_force_n, sc.ft_resolution_force_n, 1e-3);
    let wt = 1.0 / sigma(sc.ft_noise_torque_nm, sc.ft_resolution_torque_nm, 2.5e-5);
    let weight = [wf, wf, wf, wt, wt, wt];

    let mut normal = Normal::zeros();
    let mut rhs = Rhs::zeros();
    let mut yy = 0.0;
    // Per axis (unweighted) for the residual RMS.
    let mut axis_n = [Normal::zeros(); 6];
    let mut axis_r = [Rhs::zeros(); 6];
    let mut axis_yy = [0.0; 6];
    let (mut centres, mut skipped) = (0usize, 0usize);
    let lead = 0.005;
    let t_first = robot[0].t_s.max(ft[0].0) + h + delay + 2.0 * lead;
    let t_last = robot[robot.len() - 1].t_s.min(ft[ft.len() - 1].0) - h - lead;
    let step = 1.0 / sc.robot_rate_hz;
    let (mut ir, mut jf) = (0usize, 0usize);
    let mut t = t_first;
    while t <= t_last {
        while ir < robot.len() && robot[ir].t_s <= t + h + lead {
            let s = &robot[ir];
            let tw = s.twist;
            sm.push_robot(
                s.t_s,
                &s.orientation,
                &Vector3::new(tw[0], tw[1], tw[2]),
                &Vector3::new(tw[3], tw[4], tw[5]),
            );
            ir += 1;
        }
        while jf < ft.len() && ft[jf].0 <= t + h + lead {
            sm.push_ft(ft[jf].0, &Vector6::from_column_slice(&ft[jf].1));
            jf += 1;
        }
        let lo = t - h - delay - lead;
        let hi = t + h + lead;
        if gap_list.iter().any(|&(a, b)| b > lo && a < hi) {
            skipped += 1;
        } else if let Some((motion, y)) = sm.at(t) {
            let a =
                regressor::regressor_from_outer(&motion.a_minus_g, &motion.alpha, &motion.w_outer);
            for row in 0..6 {
                let mut x = Rhs::zeros();
                for k in 0..10 {
                    x[k] = -a[(row, k)];
                }
                x[10 + row] = 1.0;
                let w2 = weight[row] * weight[row];
                normal += x * x.transpose() * w2;
                rhs += x * (y[row] * w2);
                yy += y[row] * y[row] * w2;
                axis_n[row] += x * x.transpose();
                axis_r[row] += x * y[row];
                axis_yy[row] += y[row] * y[row];
            }
            centres += 1;
        } else {
            skipped += 1;
        }
        sm.forget_before(t);
        t += step;
    }
    if centres < 100 {
        return Err(format!(
            "only {centres} windows of the recording are usable ({skipped} skipped for gaps)"
        ));
    }
    // Column scaling, then the symmetric eigen-solve (condition number and inverse).
    let d: Rhs = normal.diagonal().map(|x| x.sqrt().max(1e-300));
    let scaled = DMatrix::from_fn(N, N, |i, j| normal[(i, j)] / (d[i] * d[j]));
    let eig = scaled.symmetric_eigen();
    let (emax, emin) = eig
        .eigenvalues
        .iter()
        .fold((0.0f64, f64::INFINITY), |(a, b), &e| (a.max(e), b.min(e)));
    let condition = (emax / emin.max(1e-300)).sqrt();
    if !(condition.is_finite() && condition <= fit.max_condition) {
        return Err(format!(
            "the motion does not identify the tool: condition number {condition:.3e} (at most \
             {:.0e}); it must turn the gripper through many orientations and accelerate it",
            fit.max_condition
        ));
    }
    let inv_scaled = {
        let vt = &eig.eigenvectors;
        let dinv = DMatrix::from_diagonal(&eig.eigenvalues.map(|e| 1.0 / e));
        vt * dinv * vt.transpose()
    };
    let inv = Normal::from_fn(|i, j| inv_scaled[(i, j)] / (d[i] * d[j]));
    let x: Rhs = inv * rhs;
    let ss = (yy - 2.0 * x.dot(&rhs) + (x.transpose() * normal * x)[0]).max(0.0);
    let dof = (6 * centres).saturating_sub(N).max(1) as f64;
    let kappa = 4.0 * h / (3.0 * step);
    let cov: Normal = inv * (ss / dof * kappa);
    let residual_rms: [f64; 6] = std::array::from_fn(|r| {
        let v = axis_yy[r] - 2.0 * x.dot(&axis_r[r]) + (x.transpose() * axis_n[r] * x)[0];
        (v.max(0.0) / centres as f64).sqrt()
    });
    let phi = Params::from_fn(|i, _| x[i]);
    let (m, c, ic) = physical(&phi);
    if m.is_nan() || m <= 0.0 {
        return Err(format!("the identified mass {m:.4} kg is not positive"));
    }
    // Jacobian of (m, c, I_c) in φ by central differences, for the propagated errors.
    let f = |p: &Params| {
        let (m, c, i) = physical(p);
        let mut v = DVector::zeros(10);
        v[0] = m;
        v.rows_mut(1, 3).copy_from(&c);
        for k in 0..6 {
            v[4 + k] = i[k];
        }
        v
    };
    let mut jac = DMatrix::zeros(10, 10);
    for k in 0..10 {
        let e = 1e-7 * phi[k].abs().max(1e-6);
        let (mut a, mut b) = (phi, phi);
        a[k] += e;
        b[k] -= e;
        jac.set_column(k, &((f(&a) - f(&b)) / (2.0 * e)));
    }
    let cov_phi = DMatrix::from_fn(10, 10, |i, j| cov[(i, j)]);
    let cov_p = &jac * cov_phi * jac.transpose();
    let sd = |i: usize| cov_p[(i, i)].max(0.0).sqrt();
    // A motion that leaves a direction weakly excited can pass the condition test and still
    // give an estimate the predictor cannot use: refuse it, saying what is missing.
    let com_std = (1..4).map(sd).fold(0.0, f64::max);
    let refuse = |why: String| {
        Err(format!(
            "the motion does not identify the tool: {why}; record a longer excitation that \
             turns the wrist through large angles about every axis"
        ))
    };
    if sd(0) > fit.max_mass_std_kg {
        return refuse(format!(
            "mass standard error {:.2} g (at most {:.2} g)",
            1e3 * sd(0),
            1e3 * fit.max_mass_std_kg
        ));
    }
    if com_std > fit.max_com_std_m {
        return refuse(format!(
            "CoM standard error {:.3} mm (at most {:.3} mm)",
            1e3 * com_std,
            1e3 * fit.max_com_std_m
        ));
    }
    if !consistent(&ic) {
        return refuse(format!(
            "the inertia [{}] kg·m² is not physically consistent (positive moments obeying \
             the triangle inequalities)",
            ic.map(|v| format!("{v:.2e}")).join(", ")
        ));
    }
    Ok(ToolCalibration {
        tool: IdentifiedTool {
            mass_kg: m,
            com_in_sensor_m: [c.x, c.y, c.z],
            inertia_com_kg_m2: ic,
        },
        bias: std::array::from_fn(|i| x[10 + i]),
        mass_std_kg: sd(0),
        com_std_m: [sd(1), sd(2), sd(3)],
        inertia_std_kg_m2: std::array::from_fn(|k| sd(4 + k)),
        bias_std: std::array::from_fn(|i| cov[(10 + i, 10 + i)].max(0.0).sqrt()),
        residual_rms,
        condition,
        centres,
        centres_skipped: skipped,
        duration_s: t_last - t_first,
        ft_dropped: 0,
        ft_flagged: 0,
        physically_consistent: consistent(&ic),
    })
}

/// The F/T records as readings on the robot's clock: flagged records (a non-zero status or a
/// value beyond the range) are left out and counted; also the records dropped.
pub fn ft_readings(
    records: &[RdtRecord],
    cal: &Calibration,
    sim: &SimConfig,
    clock: &crate::config::Clock,
) -> (Vec<(f64, [f64; 6])>, usize, usize) {
    let range = crate::window::ft_range(&sim.sensor);
    let (mut out, mut flagged, mut dropped) = (Vec::with_capacity(records.len()), 0, 0);
    for (k, r) in records.iter().enumerate() {
        if k > 0 {
            dropped += (r.rdt_sequence - records[k - 1].rdt_sequence).saturating_sub(1) as usize;
        }
        let x = cal.to_si(&r.counts);
        if r.status != 0 || (0..6).any(|a| x[a].abs() > range[a]) {
            flagged += 1;
            continue;
        }
        out.push((clock.to_robot(r.t_s), x));
    }
    (out, flagged, dropped)
}

/// The files `calibrate-tool` writes in its output directory.
pub const FILES: [&str; 3] = ["robot.toml", "import.toml", "calibration.json"];

/// The recording of an excitation session.
#[derive(Clone, Debug)]
pub struct ExcitationFiles {
    /// UR RTDE recording.
    pub robot: PathBuf,
    /// ATI Net F/T log.
    pub ft: PathBuf,
}

/// Read an excitation session, identify the tool and write into `out` (which must not exist):
/// `robot.toml` (the robot description of `cfg` with `gripper_identified` set),
/// `import.toml` (`cfg` with that description and `ft.bias` set) and `calibration.json`
/// (the [`ToolCalibration`]). Nothing is written on an error.
pub fn calibrate_tool(
    files: &ExcitationFiles,
    cfg: &ImportConfig,
    out: &Path,
) -> Result<ToolCalibration, RealError> {
    if out.exists() {
        return Err(RealError::file(out, "already exists"));
    }
    let mut sim = cfg.sim()?;
    let robot = rtde::read(&files.robot)?;
    let log = netft::read(&files.ft)?;
    let cal = match log.calibration {
        Some(c) => c,
        None => Calibration {
            counts_per_force: cfg.ft.counts_per_force.ok_or_else(|| {
                RealError::file(
                    &files.ft,
                    "no counts per force in the header rows and none in the configuration (ft.counts_per_force)",
                )
            })?,
            counts_per_torque: cfg.ft.counts_per_torque.ok_or_else(|| {
                RealError::file(
                    &files.ft,
                    "no counts per torque in the header rows and none in the configuration (ft.counts_per_torque)",
                )
            })?,
        },
    };
    let (ft, flagged, dropped) = ft_readings(&log.records, &cal, &sim, &cfg.ft.clock);
    if flagged * 100 > log.records.len() {
        return Err(RealError::file(
            &files.ft,
            format!(
                "{flagged} of {} records flagged (status or beyond range): the excitation saturates the sensor",
                log.records.len()
            ),
        ));
    }
    // The nominal gripper does not enter the fit; the description's sensor mounting does.
    sim.robot.gripper_identified = None;
    let mut c = identify_tool(&robot.states, &ft, &sim, &FitConfig::default())
        .map_err(|e| RealError::file(&files.robot, e))?;
    c.ft_flagged = flagged;
    c.ft_dropped = dropped;
    sim.robot.gripper_identified = Some(c.tool);
    let mut import = cfg.clone();
    import.robot_description = Some(FILES[0].into());
    import.ft.bias = c.bias;
    let toml_err = |e: toml::ser::Error| RealError::Invalid(e.to_string());
    let tmp = staging_dir(out, ".tossnet-calibrate-")?;
    let d = tmp.path();
    let head = "# robot description with the gripper identified by `tossnet calibrate-tool`\n";
    let text = format!("{head}{}", toml::to_string_pretty(&sim).map_err(toml_err)?);
    std::fs::write(d.join(FILES[0]), text).map_err(io(&d.join(FILES[0])))?;
    let head = "# import configuration with the tool calibration (`tossnet calibrate-tool`)\n";
    let text = format!(
        "{head}{}",
        toml::to_string_pretty(&import).map_err(toml_err)?
    );
    std::fs::write(d.join(FILES[1]), text).map_err(io(&d.join(FILES[1])))?;
    let json = serde_json::to_string_pretty(&c).map_err(|e| RealError::Invalid(e.to_string()))?;
    std::fs::write(d.join(FILES[2]), json + "\n").map_err(io(&d.join(FILES[2])))?;
    publish(tmp, out)?;
    Ok(c)
}

/// Write a simulated excitation session of the robot described by `truth` (its gripper, e.g.
/// a `gripper_identified` that differs from the defaults, is what the sensor feels) into
/// `out` (which must not exist): `excitation.csv` (the joint trajectory), `robot.csv`,
/// `ft.csv`, `import.toml` (clocks) and `robot.toml` (the description without the gripper's
/// identification: what a user starts from). Returns the session (with its zero offset).
pub fn export_excitation(
    truth: &SimConfig,
    exc: &excitation::Excitation,
    o: &excitation::SessionOptions,
    out: &Path,
) -> Result<excitation::Session, RealError> {
    if out.exists() {
        return Err(RealError::file(out, "already exists"));
    }
    let session = excitation::simulate_session(truth, exc, o).map_err(RealError::Invalid)?;
    let mut nominal = truth.clone();
    nominal.robot.gripper_identified = None;
    let cfg = ImportConfig {
        robot_description: Some("robot.toml".into()),
        ft: crate::config::FtSettings {
            clock: o.ft_clock,
            ..Default::default()
        },
        ..Default::default()
    };
    let toml_err = |e: toml::ser::Error| RealError::Invalid(e.to_string());
    let tmp = staging_dir(out, ".tossnet-excitation-")?;
    let d = tmp.path();
    let p = d.join("excitation.csv");
    std::fs::write(&p, exc.to_csv(truth.sensor.robot_rate_hz)).map_err(io(&p))?;
    rtde::write(
        &d.join("robot.csv"),
        rtde::RtdeDialect::RecordPy,
        &session.robot,
        |_| false,
    )?;
    netft::write(
        &d.join("ft.csv"),
        &o.calibration,
        truth.sensor.ft_rate_hz,
        &session.ft,
    )?;
    let head =
        "# tossnet import configuration of an excitation session (`tossnet export-excitation`)\n";
    let text = format!("{head}{}", toml::to_string_pretty(&cfg).map_err(toml_err)?);
    std::fs::write(d.join("import.toml"), text).map_err(io(&d.join("import.toml")))?;
    let text = toml::to_string_pretty(&nominal).map_err(toml_err)?;
    std::fs::write(d.join("robot.toml"), text).map_err(io(&d.join("robot.toml")))?;
    publish(tmp, out)?;
    Ok(session)
}

/// A temporary directory beside `out`, where the files are written before [`publish`].
fn staging_dir(out: &Path, prefix: &str) -> Result<tempfile::TempDir, RealError> {
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(io(&parent))?;
    tempfile::Builder::new()
        .prefix(prefix)
        .tempdir_in(&parent)
        .map_err(io(&parent))
}

/// Move a staged directory to `out` in one rename: the output appears whole or not at all.
fn publish(tmp: tempfile::TempDir, out: &Path) -> Result<(), RealError> {
    let kept = tmp.keep();
    std::fs::rename(&kept, out).map_err(|e| {
        let _ = std::fs::remove_dir_all(&kept);
        io(out)(e)
    })
}
