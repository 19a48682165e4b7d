//! `import.toml`: what the recordings themselves do not say — the robot description, the
//! clocks, the motion-capture calibration, the F/T box's conversion when its log lacks it.

use crate::error::{io, RealError};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tossnet_sim::SimConfig;

/// A source's clock against the robot controller's: `t_source = (1 + drift)·t_robot +
/// offset_s`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Clock {
    /// The source's time at robot time 0 [s].
    pub offset_s: f64,
    /// Rate error against the robot's clock (30 ppm: 3e-5).
    pub drift: f64,
}

impl Clock {
    /// A source stamp on the robot's clock.
    pub fn to_robot(&self, t_source_s: f64) -> f64 {
        (t_source_s - self.offset_s) / (1.0 + self.drift)
    }
    /// A robot time on the source's clock.
    pub fn from_robot(&self, t_robot_s: f64) -> f64 {
        (1.0 + self.drift) * t_robot_s + self.offset_s
    }
}

/// What `tossnet import` estimates of a source's clock from the session itself
/// (`[ft.fit]`, `[mocap.fit]`; docs/real-robots.md, "Clocks"). The `clock` beside it is then
/// the prior: the offset is searched within ±`search_s` of it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClockFit {
    /// Estimate the offset: the F/T's from each toss's reading against its motion (the
    /// identification's fit, least residual), the motion capture's from the held object
    /// riding the TCP rigidly.
    pub offset: bool,
    /// Estimate the drift: the F/T's from the RDT sequence counter (the box samples at its
    /// configured rate), the motion capture's from the tosses' offsets over the session (at
    /// least three tosses over 10 s).
    pub drift: bool,
    /// Half-width of the offset search around the prior [s].
    pub search_s: f64,
    /// A toss whose own offset departs from the session's clock by more is rejected [s]: its
    /// streams do not agree with the others' (a collision, a wrong object, a clock jump).
    pub max_residual_s: f64,
}

impl Default for ClockFit {
    fn default() -> Self {
        Self {
            offset: true,
            drift: true,
            search_s: 0.05,
            max_residual_s: 0.001,
        }
    }
}

/// The F/T log's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct FtSettings {
    /// Counts per newton, when the log's header rows do not give it.
    pub counts_per_force: Option<f64>,
    /// Counts per newton-metre, likewise.
    pub counts_per_torque: Option<f64>,
    /// The logging computer's clock (the prior when `fit` estimates it).
    pub clock: Clock,
    /// What is estimated of that clock from the session.
    pub fit: ClockFit,
    /// How much the reading lags the motion it measures, besides the clock [s]: the offset
    /// fit aligns the stored F/T stream to lag the robot's by this. From the data alone a
    /// clock offset and the sensor's own latency are indistinguishable. Default: the delay
    /// of a first-order low-pass at the description's `sensor.ft_lowpass_hz`, 1/(2π f_c)
    /// (0.80 ms at 200 Hz, as `tossnet calibrate-tool` assumes); set your box's filter delay
    /// (and any transport latency the box's stamps do not include) here.
    pub latency_s: Option<f64>,
    /// Most consecutive dropped records filled by interpolation; a longer gap rejects the toss.
    pub max_filled_run: Option<usize>,
    /// The sensor's zero offset subtracted from every reading (Fx, Fy, Fz [N], Tx, Ty, Tz
    /// [N·m]): `tossnet calibrate-tool` identifies it with the gripper. Default zero (a
    /// sensor biased unloaded, the simulator's convention).
    pub bias: [f64; 6],
}

/// The motion capture's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MocapSettings {
    /// The rigid body on the object (default: the file's only rigid body).
    pub body: Option<String>,
    /// Motive's world in the robot base frame (x, y, z [m], qw, qx, qy, qz): from the
    /// calibration procedure of docs/real-robots.md. Required.
    pub base_from_mocap: Option<[f64; 7]>,
    /// The rigid body's frame in the object's frame (default: identity: the rigid body was
    /// defined with its pivot and axes on the object frame of the objects file).
    pub body_in_object: [f64; 7],
    /// Motive's clock (the prior when `fit` estimates it).
    pub clock: Clock,
    /// What is estimated of that clock from the session.
    pub fit: ClockFit,
    /// Longest span between two valid frames a waypoint may be interpolated across [s];
    /// waypoints in a longer gap are marked invalid.
    pub max_gap_s: f64,
}

impl Default for MocapSettings {
    fn default() -> Self {
        Self {
            body: None,
            base_from_mocap: None,
            body_in_object: [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            clock: Clock::default(),
            fit: ClockFit::default(),
            max_gap_s: 0.025,
        }
    }
}

/// How the release is dated (`[release]`): the logged open command, or the F/T load drop.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReleaseSettings {
    /// Take each toss's open command from its F/T load drop: t = drop − `delay_s` (for a
    /// command logged coarsely, e.g. the gripper's status polled at a few ms). The drop is
    /// reported for every toss either way (`quality.json`).
    pub refine: bool,
    /// The delay from the open command to the load drop [s], e.g. the median `tossnet
    /// import` reports on a session whose commands were logged exactly. Required with
    /// `refine`.
    pub delay_s: Option<f64>,
    /// A drop further than this from where the logged command and `delay_s` put it rejects
    /// the toss when refining [s].
    pub max_shift_s: f64,
}

impl Default for ReleaseSettings {
    fn default() -> Self {
        Self {
            refine: false,
            delay_s: None,
            max_shift_s: 0.005,
        }
    }
}

/// The whole `import.toml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImportConfig {
    /// The robot description: a simulator configuration TOML (`tossnet config` writes one)
    /// whose robot, grasp and sensor sections describe the real set-up (sensor mounting,
    /// gripper inertia, stream rates, window) and whose flight section gives the waypoint
    /// clock. Relative to this file. Default: the built-in UR5 set-up.
    pub robot_description: Option<PathBuf>,
    /// The object tossed, when the gripper log has no `object` column.
    pub object: Option<String>,
    /// Tosses per shard.
    pub shard_size: usize,
    /// Seed of the 70/20/10 split.
    pub seed: u64,
    /// F/T settings.
    pub ft: FtSettings,
    /// Motion-capture settings.
    pub mocap: MocapSettings,
    /// How the release is dated.
    pub release: ReleaseSettings,
}

impl Default for ImportConfig {
    fn default() -> Self {
        Self {
            robot_description: None,
            object: None,
            shard_size: 1000,
            seed: 0,
            ft: FtSettings::default(),
            mocap: MocapSettings::default(),
            release: ReleaseSettings::default(),
        }
    }
}

impl ImportConfig {
    /// Read `path`; `robot_description` is resolved against its directory.
    pub fn load(path: &Path) -> Result<Self, RealError> {
        let text = std::fs::read_to_string(path).map_err(io(path))?;
        let mut c: ImportConfig =
            toml::from_str(&text).map_err(|e| RealError::file(path, e.message().to_string()))?;
        if let Some(r) = &c.robot_description {
            if r.is_relative() {
                c.robot_description = Some(path.parent().unwrap_or(Path::new(".")).join(r));
            }
        }
        c.check(path)?;
        Ok(c)
    }

    fn check(&self, path: &Path) -> Result<(), RealError> {
        let bad = |field: &str, why: &str| Err(RealError::file(path, format!("{field}: {why}")));
        if self.shard_size == 0 {
            return bad("shard_size", "must be at least 1");
        }
        if !(self.mocap.max_gap_s > 0.0 && self.mocap.max_gap_s.is_finite()) {
            return bad("mocap.max_gap_s", "must be a positive number of seconds");
        }
        for (name, c) in [
            ("ft.clock", self.ft.clock),
            ("mocap.clock", self.mocap.clock),
        ] {
            if !c.offset_s.is_finite() || !c.drift.is_finite() || c.drift.abs() > 1e-2 {
                return bad(name, "offset_s must be finite and |drift| below 1e-2");
            }
        }
        let r = &self.release;
        if r.refine
            && !r
                .delay_s
                .is_some_and(|d| d.is_finite() && (0.0..1.0).contains(&d))
        {
            return bad(
                "release.delay_s",
                "refine needs the delay from the open command to the load drop, 0 to 1 s",
            );
        }
        if !(r.max_shift_s > 0.0 && r.max_shift_s.is_finite()) {
            return bad(
                "release.max_shift_s",
                "must be a positive number of seconds",
            );
        }
        for (name, f) in [("ft.fit", self.ft.fit), ("mocap.fit", self.mocap.fit)] {
            if !(f.search_s >= 0.0 && f.search_s <= 10.0) {
                return bad(name, "search_s must be between 0 and 10 s");
            }
            if !(f.max_residual_s > 0.0 && f.max_residual_s.is_finite()) {
                return bad(name, "max_residual_s must be a positive number of seconds");
            }
        }
        if self
            .ft
            .latency_s
            .is_some_and(|l| !(l.is_finite() && l.abs() < 1.0))
        {
            return bad("ft.latency_s", "must be a finite number of seconds below 1");
        }
        for (name, v) in [
            ("ft.counts_per_force", self.ft.counts_per_force),
            ("ft.counts_per_torque", self.ft.counts_per_torque),
        ] {
            if v.is_some_and(|x| !(x > 0.0 && x.is_finite())) {
                return bad(name, "must be a positive number");
            }
        }
        if self.ft.bias.iter().any(|x| !x.is_finite()) {
            return bad("ft.bias", "must be six finite numbers");
        }
        for (name, p) in [
            ("mocap.base_from_mocap", self.mocap.base_from_mocap),
            ("mocap.body_in_object", Some(self.mocap.body_in_object)),
        ] {
            if let Some(p) = p {
                pose(&p).map_err(|e| RealError::file(path, format!("{name}: {e}")))?;
            }
        }
        Ok(())
    }

    /// The robot description.
    pub fn sim(&self) -> Result<SimConfig, RealError> {
        let cfg = match &self.robot_description {
            None => SimConfig::default(),
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(io(p))?;
                toml::from_str(&text).map_err(|e| RealError::file(p, e.message().to_string()))?
            }
        };
        cfg.validate().map_err(|e| match &self.robot_description {
            Some(p) => RealError::file(p, e.to_string()),
            None => RealError::Invalid(e.to_string()),
        })?;
        Ok(cfg)
    }
}

/// A pose 7-vector (x, y, z, qw, qx, qy, qz) as an isometry; the quaternion must be unit
/// (to 1e-6).
pub fn pose(p: &[f64; 7]) -> Result<Isometry3<f64>, String> {
    if p.iter().any(|x| !x.is_finite()) {
        return Err("not finite".into());
    }
    let q = Quaternion::new(p[3], p[4], p[5], p[6]);
    if (q.norm() - 1.0).abs() > 1e-6 {
        return Err(format!("quaternion norm {}, not 1", q.norm()));
    }
    Ok(Isometry3::from_parts(
        Translation3::from(Vector3::new(p[0], p[1], p[2])),
        UnitQuaternion::from_quaternion(q),
    ))
}
