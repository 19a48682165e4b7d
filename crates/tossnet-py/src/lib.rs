//! Python bindings (`tossnet._native`, wrapped by the `tossnet` package in python/): simulate
//! a dataset, load one as arrays, train a model, predict a dataset, and the streaming predictor
//! of Algorithm 1 fed sample by sample. Arrays cross as (bytes, shape) of little-endian float32
//! or float64; python/tossnet/__init__.py turns them into numpy arrays.

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::path::PathBuf;
use tossnet_data::loader::{Subset, TossData};
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_model::predict::realtime::RealtimePredictor;
use tossnet_model::predict::run::Run;
use tossnet_model::train::{ModelKind, Overrides, TrainRequest};

/// A simulator configuration TOML (missing fields take defaults), or the defaults; not yet
/// validated.
fn sim_config(path: Option<&PathBuf>) -> PyResult<tossnet_sim::SimConfig> {
    match path {
        None => Ok(tossnet_sim::SimConfig::default()),
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| PyValueError::new_err(format!("{}: {e}", p.display())))?;
            toml::from_str::<tossnet_sim::SimConfig>(&text)
                .map_err(|e| PyValueError::new_err(format!("{}: {}", p.display(), e.message())))
        }
    }
}

/// Any library error as a Python exception with its one-line message.
fn err(e: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(e.to_string())
}

fn subset(split: &str) -> PyResult<Subset> {
    Subset::named(split).ok_or_else(|| {
        PyValueError::new_err(format!(
            "unknown split '{split}': expected one of all, train, val, test"
        ))
    })
}

fn f32_bytes<'py>(py: Python<'py>, v: &[f32]) -> Bound<'py, PyBytes> {
    let b: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    PyBytes::new(py, &b)
}

fn f64_bytes<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyBytes> {
    let b: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    PyBytes::new(py, &b)
}

/// Simulate `n` tosses of `preset` into `out` (resumes an interrupted run), with the
/// simulator configuration `config` (a TOML file, missing fields default) and the arm of the
/// URDF `robot` (`base_link`, `flange_link` as `tossnet simulate --robot`; docs/robots.md).
#[pyfunction]
#[pyo3(signature = (preset, n, out, seed = 0, shard_size = 500, config = None, robot = None, base_link = None, flange_link = None))]
#[allow(clippy::too_many_arguments)]
fn simulate(
    py: Python<'_>,
    preset: &str,
    n: usize,
    out: PathBuf,
    seed: u64,
    shard_size: usize,
    config: Option<PathBuf>,
    robot: Option<PathBuf>,
    base_link: Option<String>,
    flange_link: Option<String>,
) -> PyResult<()> {
    let preset = Preset::parse(preset).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let mut sim = sim_config(config.as_ref())?;
    if let Some(urdf) = &robot {
        let arm = tossnet_sim::robot::chain::ArmDescription::from_urdf_file(
            urdf,
            base_link.as_deref(),
            flange_link.as_deref(),
            sim.toss.release_joint_center_rad,
        )
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
        sim.robot.arm = Some(arm);
    }
    sim.validate()
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let opts = GenerateOptions::new(preset, n, out)
        .with_seed(seed)
        .with_shard_size(shard_size)
        .with_sim(sim);
    py.allow_threads(|| generate(&opts, &|| {}).map(|_| ()))
        .map_err(err)
}

/// The loaded arrays of `split` of the dataset in `dir`: name → (float32 bytes, shape), the
/// toss axis first; plus `sync_t_s`, `traj_t_s` and `toss_index` (the global indices).
#[pyfunction]
#[pyo3(signature = (dir, split = "all"))]
fn load_dataset<'py>(py: Python<'py>, dir: PathBuf, split: &str) -> PyResult<Bound<'py, PyDict>> {
    let subset = subset(split)?;
    let d = py
        .allow_threads(|| TossData::load(&dir, subset))
        .map_err(err)?;
    let out = PyDict::new(py);
    for (spec, col) in d.arrays.each() {
        let mut shape = vec![d.len()];
        shape.extend(&col.row_shape);
        out.set_item(spec.name, (f32_bytes(py, &col.data), shape))?;
    }
    out.set_item(
        "sync_t_s",
        (f32_bytes(py, &d.sync_t_s), vec![d.sync_t_s.len()]),
    )?;
    out.set_item(
        "traj_t_s",
        (f32_bytes(py, &d.traj_t_s), vec![d.traj_t_s.len()]),
    )?;
    let idx: Vec<f64> = d.indices.iter().map(|&i| i as f64).collect();
    out.set_item("toss_index", (f64_bytes(py, &idx), vec![idx.len()]))?;
    Ok(out)
}

/// Train (or resume) `model` on the dataset in `data` into `out`; `config` is a JSON file as
/// written to RUN/config.json. Returns the best validation loss.
#[pyfunction]
#[pyo3(signature = (data, out, model = "tossnet", config = None, epochs = None, window_s = None))]
fn train(
    py: Python<'_>,
    data: PathBuf,
    out: PathBuf,
    model: &str,
    config: Option<PathBuf>,
    epochs: Option<usize>,
    window_s: Option<f64>,
) -> PyResult<f64> {
    let model = ModelKind::parse(model).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let req = TrainRequest {
        model,
        config,
        overrides: Overrides {
            epochs,
            window_s,
            ..Default::default()
        },
    };
    let done = py
        .allow_threads(|| req.run(&data, &out, &mut |_, _, _| {}, &mut |_| {}))
        .map_err(err)?;
    Ok(done.state.best_val.unwrap_or(f64::NAN))
}

/// The default training configuration of `model` as JSON (what RUN/config.json holds; edit
/// it and pass it to `train`).
#[pyfunction]
fn default_config(model: &str) -> PyResult<String> {
    use tossnet_model::baseline::run::BaselineConfig;
    use tossnet_model::nn::model::TossNetConfig;
    use tossnet_model::train::TrainConfig;
    let json = match ModelKind::parse(model).map_err(|e| PyValueError::new_err(e.to_string()))? {
        ModelKind::Net(v) => serde_json::to_string_pretty(&TrainConfig::new(TossNetConfig::new(v))),
        ModelKind::Baseline(b) => serde_json::to_string_pretty(&BaselineConfig::new(b)),
    };
    json.map_err(err)
}

/// Export the dataset in `data` to a LeRobot-style layout in `out` (must not exist); returns
/// (episodes, frames, fps).
#[pyfunction]
fn export_lerobot(py: Python<'_>, data: PathBuf, out: PathBuf) -> PyResult<(usize, usize, f64)> {
    let e = py
        .allow_threads(|| tossnet_data::lerobot::export(&data, &out))
        .map_err(err)?;
    Ok((e.episodes, e.frames, e.fps))
}

/// A run's predicted trajectories for `split` of `data`: (float64 bytes, [tosses, n, 6]) of
/// CoM position [m] and mock-frame rotation vector [rad] per waypoint.
#[pyfunction]
#[pyo3(signature = (run, data, split = "test"))]
fn predict_dataset<'py>(
    py: Python<'py>,
    run: PathBuf,
    data: PathBuf,
    split: &str,
) -> PyResult<(Bound<'py, PyBytes>, Vec<usize>)> {
    let subset = subset(split)?;
    let traj = py
        .allow_threads(|| {
            let d = TossData::load(&data, subset)?;
            Run::load(&run)?.predict(&d)
        })
        .map_err(err)?;
    let n = traj.first().map_or(0, |t| t.len());
    let flat: Vec<f64> = traj
        .iter()
        .flat_map(|t| t.iter().flat_map(|(p, o)| [p.x, p.y, p.z, o.x, o.y, o.z]))
        .collect();
    Ok((f64_bytes(py, &flat), vec![traj.len(), n, 6]))
}

/// The streaming predictor (Algorithm 1) of a trained TossNet or phys-TossNet run: push the
/// samples as they arrive (time stamps relative to the release, ≤ 0), then `release()`.
#[pyclass(unsendable)]
struct Predictor {
    inner: RealtimePredictor,
}

fn sample<const N: usize>(v: Vec<f32>, what: &str) -> PyResult<[f32; N]> {
    v.try_into().map_err(|v: Vec<f32>| {
        PyValueError::new_err(format!("{what}: expected {N} values, got {}", v.len()))
    })
}

#[pymethods]
impl Predictor {
    #[new]
    fn new(run_dir: PathBuf) -> PyResult<Self> {
        let run = Run::load(&run_dir).map_err(err)?;
        let inner = RealtimePredictor::for_run(&run)
            .map_err(|e| err(format!("{}: {e}", run_dir.display())))?;
        Ok(Self { inner })
    }
    /// Forget the current toss.
    fn reset(&mut self) {
        self.inner.reset();
    }
    /// The finger opening the gripper reports [m] (phys-TossNet uses it).
    fn set_grasp_width(&mut self, width_m: f32) -> PyResult<()> {
        self.inner.set_grasp_width(width_m).map_err(err)
    }
    /// A TCP pose sample (x, y, z [m], qw, qx, qy, qz) at `t_s`.
    fn push_pose(&mut self, t_s: f32, pose: Vec<f32>) -> PyResult<()> {
        let s = sample::<7>(pose, "pose")?;
        self.inner.push_pose(t_s, &s).map_err(err)
    }
    /// A TCP twist sample (v [m/s], ω [rad/s]) at `t_s`.
    fn push_twist(&mut self, t_s: f32, twist: Vec<f32>) -> PyResult<()> {
        let s = sample::<6>(twist, "twist")?;
        self.inner.push_twist(t_s, &s).map_err(err)
    }
    /// A wrist F/T sample (Fx, Fy, Fz [N], Tx, Ty, Tz [N m], sensor frame) at `t_s`.
    fn push_ft(&mut self, t_s: f32, wrench: Vec<f32>) -> PyResult<()> {
        let s = sample::<6>(wrench, "wrench")?;
        self.inner.push_ft(t_s, &s).map_err(err)
    }
    /// The predicted trajectory at release: one (x, y, z, rx, ry, rz) row per waypoint.
    fn release(&mut self) -> PyResult<Vec<[f64; 6]>> {
        let t = self.inner.release().map_err(err)?;
        Ok(t.iter()
            .map(|(p, o)| [p.x, p.y, p.z, o.x, o.y, o.z])
            .collect())
    }
    /// The waypoints' times after release [s].
    fn waypoint_times(&self) -> Vec<f32> {
        self.inner.waypoint_times().to_vec()
    }
}

fn library(objects: Option<PathBuf>) -> PyResult<tossnet_sim::object::ObjectLibrary> {
    match objects {
        None => Ok(tossnet_sim::object::ObjectLibrary::builtin()),
        Some(p) => tossnet_sim::object::ObjectLibrary::from_file(&p).map_err(err),
    }
}

/// Write the simulated dataset `data` as the recording session a real set-up would log
/// (`tossnet export-recording` with its defaults): robot.csv, ft.csv, mocap.csv, gripper.csv,
/// import.toml, robot.toml in `out`. Returns the number of tosses written.
#[pyfunction]
#[pyo3(signature = (data, out, seed = 0, objects = None))]
fn export_recording(
    py: Python<'_>,
    data: PathBuf,
    out: PathBuf,
    seed: u64,
    objects: Option<PathBuf>,
) -> PyResult<usize> {
    let lib = library(objects)?;
    let o = tossnet_real::export::ExportOptions {
        seed,
        ..Default::default()
    };
    py.allow_threads(|| tossnet_real::export::export_recording(&data, &out, &lib, &o))
        .map(|e| e.tosses)
        .map_err(err)
}

/// Import a recording session as a dataset in `out` (`tossnet import`): returns the quality
/// report (clocks, per-toss lines) as JSON text.
#[pyfunction]
#[pyo3(signature = (robot, ft, mocap, gripper, config, out, objects = None))]
#[allow(clippy::too_many_arguments)]
fn import_recording(
    py: Python<'_>,
    robot: PathBuf,
    ft: PathBuf,
    mocap: PathBuf,
    gripper: PathBuf,
    config: PathBuf,
    out: PathBuf,
    objects: Option<PathBuf>,
) -> PyResult<String> {
    let lib = library(objects)?;
    let cfg = tossnet_real::config::ImportConfig::load(&config).map_err(err)?;
    let files = tossnet_real::import::SessionFiles {
        robot,
        ft,
        mocap,
        gripper,
    };
    let r = py
        .allow_threads(|| tossnet_real::import::import(&files, &cfg, &config, &lib, &out))
        .map_err(err)?;
    serde_json::to_string(&r).map_err(err)
}

/// Identify the gripper and the F/T zero offset from an excitation recording
/// (`tossnet calibrate-tool`), writing robot.toml, import.toml and calibration.json into
/// `out`; returns the calibration as JSON text.
#[pyfunction]
fn calibrate_tool(
    py: Python<'_>,
    robot: PathBuf,
    ft: PathBuf,
    config: PathBuf,
    out: PathBuf,
) -> PyResult<String> {
    let cfg = tossnet_real::config::ImportConfig::load(&config).map_err(err)?;
    let files = tossnet_real::calibrate::ExcitationFiles { robot, ft };
    let c = py
        .allow_threads(|| tossnet_real::calibrate::calibrate_tool(&files, &cfg, &out))
        .map_err(err)?;
    serde_json::to_string(&c).map_err(err)
}

/// Write a simulated excitation session into `out` (`tossnet export-excitation`): the
/// gripper the sensor feels is the robot description's (`robot_description`, a simulator
/// TOML; default the built-in set-up), `robot.gripper_identified` included. Returns the
/// sensor's zero offset the session was made with.
#[pyfunction]
#[pyo3(signature = (out, robot_description = None, seed = 0))]
fn export_excitation(
    py: Python<'_>,
    out: PathBuf,
    robot_description: Option<PathBuf>,
    seed: u64,
) -> PyResult<[f64; 6]> {
    let sim = sim_config(robot_description.as_ref())?;
    sim.validate()
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let exc = tossnet_real::calibrate::excitation::Excitation::default();
    let o = tossnet_real::calibrate::excitation::SessionOptions {
        seed,
        ..Default::default()
    };
    let s = py
        .allow_threads(|| tossnet_real::calibrate::export_excitation(&sim, &exc, &o, &out))
        .map_err(err)?;
    Ok(std::array::from_fn(|i| s.bias[i]))
}

/// The native module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(load_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(train, m)?)?;
    m.add_function(wrap_pyfunction!(default_config, m)?)?;
    m.add_function(wrap_pyfunction!(export_lerobot, m)?)?;
    m.add_function(wrap_pyfunction!(predict_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(export_recording, m)?)?;
    m.add_function(wrap_pyfunction!(import_recording, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate_tool, m)?)?;
    m.add_function(wrap_pyfunction!(export_excitation, m)?)?;
    m.add_class::<Predictor>()?;
    Ok(())
}
