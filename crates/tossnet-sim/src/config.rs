//! Every simulator parameter, with the defaults used by the dataset presets.
//!
//! The whole struct is written into each dataset manifest, so a dataset records exactly how it
//! was made. Units are in the field names.

use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};

/// A closed interval [lo, hi] to sample uniformly from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Range {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

impl Range {
    /// Interval [lo, hi].
    pub const fn new(lo: f64, hi: f64) -> Self {
        Self { lo, hi }
    }
    /// Degenerate interval holding one value.
    pub const fn fixed(v: f64) -> Self {
        Self { lo: v, hi: v }
    }
    /// Whether `v` lies in [lo, hi].
    pub fn contains(&self, v: f64) -> bool {
        v >= self.lo && v <= self.hi
    }
    /// Uniform sample.
    pub fn sample(&self, rng: &mut crate::rng::Rng) -> f64 {
        rng.range(self.lo, self.hi)
    }
    fn check(&self, field: &str, errors: &mut Vec<String>) {
        if !(self.lo.is_finite() && self.hi.is_finite()) || self.lo > self.hi {
            errors.push(format!(
                "{field}: need finite lo <= hi, got [{}, {}]",
                self.lo, self.hi
            ));
        }
    }
}

/// Robot, tool stack and velocity-control tracking.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// F/T sensor frame origin above the flange along flange z (Mini45 + adapter).
    pub sensor_offset_m: f64,
    /// TCP (between the fingertip pads) above the sensor frame along z (2F-85 body + fingers).
    pub tcp_in_sensor_m: f64,
    /// Gripper mass including coupling and fingers (2F-85 ≈ 0.9 kg).
    pub gripper_mass_kg: f64,
    /// Gripper centre of mass above the sensor frame along z.
    pub gripper_com_in_sensor_m: f64,
    /// Gripper modelled as a solid cylinder of this radius for its inertia.
    pub gripper_radius_m: f64,
    /// Gripper cylinder length for its inertia.
    pub gripper_length_m: f64,
    /// Joint speed limit used to accept a toss (UR5: π rad/s), times this safety factor.
    pub joint_speed_margin: f64,
    /// Velocity-loop time constant: realised joint velocity lags the command by this first-order lag.
    pub velocity_lag_s: f64,
    /// Position-feedback gain of the velocity controller [1/s].
    pub position_gain_per_s: f64,
    /// Lowest allowed TCP height above the robot base plane during a toss.
    pub min_tcp_height_m: f64,
    /// Smallest allowed TCP distance from the base z axis (keeps away from the shoulder singularity).
    pub min_tcp_radius_m: f64,
    /// The gripper's inertial parameters as identified on the arm (`tossnet calibrate-tool`);
    /// when given they replace `gripper_mass_kg`, `gripper_com_in_sensor_m` and the cylinder.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gripper_identified: Option<IdentifiedTool>,
    /// The arm, as read from its URDF (`--robot FILE`); absent: the built-in UR5 (DH table).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub arm: Option<crate::robot::chain::ArmDescription>,
}

/// A tool's inertial parameters in the F/T sensor frame (its axes are the TCP's).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentifiedTool {
    /// Mass on the tool side of the sensor [kg].
    pub mass_kg: f64,
    /// CoM in the sensor frame [m].
    pub com_in_sensor_m: [f64; 3],
    /// Inertia about the CoM, sensor axes (xx, yy, zz, xy, xz, yz) [kg·m²].
    pub inertia_com_kg_m2: [f64; 6],
}

impl IdentifiedTool {
    /// The inertia about the CoM as a symmetric matrix.
    pub fn inertia(&self) -> nalgebra::Matrix3<f64> {
        let i = self.inertia_com_kg_m2;
        nalgebra::Matrix3::new(i[0], i[3], i[4], i[3], i[1], i[5], i[4], i[5], i[2])
    }
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            sensor_offset_m: 0.0157,
            tcp_in_sensor_m: 0.15,
            gripper_mass_kg: 0.9,
            gripper_com_in_sensor_m: 0.06,
            gripper_radius_m: 0.045,
            gripper_length_m: 0.13,
            joint_speed_margin: 0.95,
            velocity_lag_s: 0.008,
            position_gain_per_s: 30.0,
            min_tcp_height_m: 0.05,
            min_tcp_radius_m: 0.2,
            gripper_identified: None,
            arm: None,
        }
    }
}

/// Ranges of the random toss actions (Sec. IV-A: random release position and velocity).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TossConfig {
    /// Joint configuration at the centre of the release region [rad] (elbow up, gripper down,
    /// facing +x).
    pub release_joint_center_rad: [f64; 6],
    /// Half-width of the uniform release configuration region per joint [rad].
    pub release_joint_halfwidth_rad: [f64; 6],
    /// Relative weight of each joint in the random release joint velocity direction.
    pub release_joint_speed_weight: [f64; 6],
    /// Fastest release joint speed as a fraction of the UR5 limit (π rad/s).
    pub release_joint_speed_fraction: Range,
    /// Accepted release TCP speed.
    pub release_speed_m_s: Range,
    /// Accepted release velocity elevation above the horizontal.
    pub release_elevation_rad: Range,
    /// Accepted release TCP height in the robot base frame.
    pub release_z_m: Range,
    /// Toss motion duration from rest to release; must be at least the recorded window.
    pub duration_s: Range,
    /// Duration of the throw segment (wind-up pose at rest → release).
    pub throw_duration_s: Range,
    /// Throw displacement as a fraction of release speed · throw duration (1/3: acceleration
    /// grows linearly from zero; smaller values swing back before throwing).
    pub windup_fraction: Range,
    /// Throw rotation angle as a fraction of release angular speed · throw duration.
    pub rotation_fraction: Range,
    /// Random offset of the initial toss pose from the wind-up pose, per axis.
    pub start_offset_m: f64,
    /// Rotation of the initial toss pose away from the wind-up orientation.
    pub start_rotation_rad: Range,
    /// Maximum attempts to sample a feasible toss before giving up.
    pub max_attempts: usize,
}

impl Default for TossConfig {
    fn default() -> Self {
        Self {
            release_joint_center_rad: [PI, -FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, -FRAC_PI_2, 0.0],
            release_joint_halfwidth_rad: [0.6, 0.5, 0.6, 0.8, 0.5, PI],
            release_joint_speed_weight: [0.6, 1.0, 1.0, 0.8, 0.3, 0.3],
            release_joint_speed_fraction: Range::new(0.5, 0.95),
            release_speed_m_s: Range::new(1.0, 3.0),
            release_elevation_rad: Range::new(0.2, 1.2),
            release_z_m: Range::new(0.1, 0.8),
            duration_s: Range::new(1.0, 1.2),
            throw_duration_s: Range::new(0.25, 0.45),
            windup_fraction: Range::new(0.2, 0.4),
            rotation_fraction: Range::new(0.2, 0.5),
            start_offset_m: 0.08,
            start_rotation_rad: Range::new(0.0, 0.3),
            max_attempts: 200,
        }
    }
}

/// In-hand contact phase (rapier3d) and grasping.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GraspConfig {
    /// Physics step of the contact phase.
    pub dt_s: f64,
    /// Solver sub-steps per step of the in-hand phase (rapier's `num_solver_iterations`). In
    /// the world frame the in-hand velocity error of a rigidly held object is first order in
    /// the sub-step down to a floor that 12 per 1 ms step reaches (physics revisions 2–4); in
    /// the hand frame ([`InHandFrame::Hand`]) 6 leave it ~50× smaller, with F/T chatter in
    /// 0.5 % of O_s tosses (4: 0.6 %, and a held cylinder off by 1.5 mm/s;
    /// docs/simulator.md §3). Datasets before 2026-12-16: 4 (world).
    pub solver_iterations: usize,
    /// Natural frequency of rapier's soft contacts in the in-hand phase (stiffness ∝ effective
    /// mass · ω²). The 30 Hz default lets a light finger sink in; 10 kHz (datasets before
    /// 2026-12-16) made the held object rattle at the 1 ms step; in the world frame 2 kHz holds
    /// every object without that chatter (revisions 3–4). In the hand frame at 4–6 sub-steps 1
    /// kHz (k ≈ 8·10⁶ N/m for 0.2 kg) has the least chatter; 2 kHz makes the hammer rattle.
    pub contact_frequency_hz: f64,
    /// Grip force pushing the moving finger.
    pub grip_force_n: Range,
    /// Static hold before the toss motion starts (lets the contacts settle).
    pub settle_s: f64,
    /// Finger pad width (2F-85 ≈ 22 mm), along the gripper x axis.
    pub pad_width_m: f64,
    /// Finger pad length along the approach (z) axis.
    pub pad_length_m: f64,
    /// Finger pad thickness along the closing (y) axis.
    pub pad_thickness_m: f64,
    /// Distance from the TCP back to the palm face along −z (2F-85 finger length ≈ 50 mm).
    pub palm_offset_m: f64,
    /// Gripper stroke (2F-85: 85 mm).
    pub stroke_m: f64,
    /// Mass of the motor-driven finger (a 2F-85 finger linkage with its pad, ≈ 0.1 kg). The
    /// feed-forward cancels its inertia, so the grip force does not depend on it; a light finger
    /// (20 g, datasets before 2026-12-16) made a soft, poorly conditioned contact that let the
    /// held object rattle at high grip forces.
    pub finger_mass_kg: f64,
    /// Number of verified grasps sampled per object.
    pub grasps_per_object: usize,
    /// Fewest verified grasps an object may have (else it is rejected as ungraspable).
    pub min_grasps_per_object: usize,
    /// Slip allowed in the static verification of a grasp (translation).
    pub verify_max_slip_m: f64,
    /// Slip allowed in the static verification of a grasp (rotation).
    pub verify_max_slip_rad: f64,
    /// Static verification hold time per gravity direction.
    pub verify_hold_s: f64,
    /// Radius of each pad's contact patch, for the torsional (spin) friction about the closing
    /// axis, at most 2·(2/3)·μ·F_grip·a for two uniformly pressed disc patches. rapier's point
    /// contacts have none, so a ball spins freely between the pads. 0: off (datasets made
    /// before this option read as 0).
    pub pad_patch_radius_m: f64,
    /// Radius of the pads' rounded edges (the faces stay in place). With sharp cuboid pads the
    /// contact manifold against curved and compound parts came back empty for single steps (an
    /// impulse of 30–100 N when the object fell into the far pad and was struck back); at 1–2 mm
    /// polyhedra chatter instead; 0.2 mm has the least (docs/simulator.md §3). 0: sharp
    /// (datasets made before this option read as 0).
    pub pad_edge_radius_m: f64,
    /// The pads' edge radius against objects made of boxes and hulls only. Two sharp flat
    /// shapes meet in parry's polygon clipping, which keeps a face's contact points from step
    /// to step; against a rounded pad a polyhedron's face alternates between one and four
    /// points (the F/T chatter of the truncated tetrahedron, 7 % of its tosses, and of the
    /// block with an insert). On 300 tosses each: tetrahedron 7.0 % → 0 %, block with insert
    /// 6.7 % → 0 % with sharp pads; curved objects chatter more with them (dumbbell 0 → 13 %),
    /// so `pad_edge_radius_m` stays theirs. None: `pad_edge_radius_m` for every object
    /// (datasets made before this option).
    pub polyhedron_pad_edge_radius_m: Option<f64>,
    /// How the object leaves the hand at t = 0 (datasets made before this option: instant).
    pub release: Release,
    /// Opening release: time from the open command (t = 0) to the fingers starting to move
    /// [s]. The arm follows through at its release twist meanwhile.
    pub open_latency_s: f64,
    /// Opening release: speed of each finger moving away from the object [m/s] (2F-85: 20–150
    /// mm/s; default its maximum).
    pub open_speed_m_s: f64,
    /// The frame rapier integrates the in-hand phase in (datasets made before this option:
    /// world).
    pub frame: InHandFrame,
    /// Solver sub-steps of the world-frame impact worlds (the catching hand, the cup). None:
    /// `solver_iterations` (datasets made before this option).
    pub impact_solver_iterations: Option<usize>,
    /// Contact natural frequency of the impact worlds [Hz]. None: `contact_frequency_hz`.
    pub impact_contact_frequency_hz: Option<f64>,
    /// Stick fast path of the hand frame (physics revision 6): while the held object is at
    /// rest in the hand and the load the pads must carry is inside this fraction of what
    /// their friction can carry (Coulomb on each pad, the patches' torsional friction), rapier
    /// is not stepped and the object is carried rigidly (docs/simulator.md §3). 0: rapier on
    /// every step (datasets made before this option read as 0).
    pub stick_margin: f64,
}

/// The frame the in-hand phase is integrated in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InHandFrame {
    /// The world: the gripper is a kinematic body moved between the ticks' poses.
    #[default]
    World,
    /// The gripper's own (accelerating, rotating) frame: the gripper stands still and the
    /// object and finger feel gravity and the frame's inertial forces, from the hand's exact
    /// motion (docs/simulator.md §3).
    Hand,
}

/// How the object leaves the hand.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Release {
    /// The pads vanish at t = 0: the object leaves with its in-hand state at the command.
    #[default]
    Instant,
    /// The open command at t = 0; after `open_latency_s` both fingers move away at
    /// `open_speed_m_s`, the arm keeping its release twist, and the flight starts when the last
    /// pad contact ends.
    Open,
}

impl Default for GraspConfig {
    fn default() -> Self {
        Self {
            dt_s: 0.001,
            solver_iterations: 6,
            contact_frequency_hz: 1000.0,
            grip_force_n: Range::new(25.0, 80.0),
            settle_s: 0.05,
            pad_width_m: 0.022,
            pad_length_m: 0.037,
            pad_thickness_m: 0.008,
            palm_offset_m: 0.05,
            stroke_m: 0.085,
            finger_mass_kg: 0.1,
            grasps_per_object: 16,
            min_grasps_per_object: 4,
            verify_max_slip_m: 0.002,
            verify_max_slip_rad: 0.035,
            verify_hold_s: 0.15,
            pad_patch_radius_m: 0.003,
            pad_edge_radius_m: 0.0002,
            polyhedron_pad_edge_radius_m: Some(0.0),
            release: Release::Open,
            open_latency_s: 0.01,
            open_speed_m_s: 0.15,
            frame: InHandFrame::Hand,
            // The catch and the cup keep the settings they were validated at (revisions 3–4).
            impact_solver_iterations: Some(12),
            impact_contact_frequency_hz: Some(2000.0),
            stick_margin: 0.5,
        }
    }
}

/// Free flight after release (ground truth).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlightConfig {
    /// Recorded flight duration.
    pub horizon_s: f64,
    /// Waypoint rate of the recorded trajectory (100 Hz → T = 10 ms).
    pub waypoint_rate_hz: f64,
    /// RK4 step for rotation (and translation when drag is on).
    pub integration_dt_s: f64,
    /// Quadratic drag coefficient k in a = g − k|v|v [1/m] (½ρC_dA/m); 0 disables drag.
    pub drag_per_m: f64,
    /// Height of the landing plane (table/floor) in the robot base frame.
    pub landing_plane_z_m: f64,
}

impl Default for FlightConfig {
    fn default() -> Self {
        Self {
            horizon_s: 0.6,
            waypoint_rate_hz: 100.0,
            integration_dt_s: 1e-4,
            drag_per_m: 0.0,
            landing_plane_z_m: -1.5,
        }
    }
}

/// Taring convention of the F/T sensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Tare {
    /// Zeroed unloaded (factory zero): readings contain gripper and object weight; only a random residual bias remains.
    Unloaded,
    /// Zeroed while holding the object at rest at the initial toss pose (the mean static reading is subtracted).
    InitialPose,
}

fn default_gripper_position_resolution_m() -> f64 {
    0.085 / 255.0
}

/// Sensor rates, noise, bias and the recorded window.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Window of proprioception recorded before release.
    pub window_s: f64,
    /// Robot state stream rate (UR e-Series RTDE: 500 Hz).
    pub robot_rate_hz: f64,
    /// Robot stream timestamp jitter (uniform ±).
    pub robot_jitter_s: f64,
    /// Joint encoder noise (std).
    pub joint_position_noise_rad: f64,
    /// Joint velocity noise (std).
    pub joint_velocity_noise_rad_s: f64,
    /// F/T stream rate.
    pub ft_rate_hz: f64,
    /// F/T timestamp jitter (uniform ±).
    pub ft_jitter_s: f64,
    /// How long the F/T stream is recorded on after the open command [s] (`ft_after_*`):
    /// the load drop as the object leaves the opening hand, which dates the release on a
    /// real set-up (`tossnet import`). Not part of the predictors' window.
    pub ft_after_s: f64,
    /// Step of the gripper's reported finger opening [m] (the 2F-85's position register: 85 mm
    /// of stroke in 255 counts); 0: exact.
    #[serde(default = "default_gripper_position_resolution_m")]
    pub gripper_position_resolution_m: f64,
    /// F/T white noise (std) per force axis.
    pub ft_noise_force_n: f64,
    /// F/T white noise (std) per torque axis.
    pub ft_noise_torque_nm: f64,
    /// Force resolution (Mini45 SI-145-5: 1/16 N).
    pub ft_resolution_force_n: f64,
    /// Torque resolution (Mini45 SI-145-5: 1/752 N·m).
    pub ft_resolution_torque_nm: f64,
    /// Residual bias per toss (std) per force axis. Default 0.01 N: the sensor is tared with
    /// the empty gripper at rest just before each grasp, leaving the tare's averaging error.
    /// Datasets made before 2026-12-14 used 0.2 N, drift since a tare at the start of a
    /// session (`experiments/sensor-session-drift.toml`).
    pub ft_bias_force_n: f64,
    /// Residual bias per toss (std) per torque axis (default 0.2 mN·m, see the force's).
    pub ft_bias_torque_nm: f64,
    /// First-order low-pass cutoff of the sensor's filter (Net F/T setting); 0 disables it.
    pub ft_lowpass_hz: f64,
    /// Saturation of Fx, Fy (Mini45: 145 N).
    pub ft_range_fxy_n: f64,
    /// Saturation of Fz (Mini45: 290 N).
    pub ft_range_fz_n: f64,
    /// Saturation of torques (Mini45: 5 N·m).
    pub ft_range_torque_nm: f64,
    /// Taring convention.
    pub tare: Tare,
    /// Rate of the synchronized (resampled) multimodal stream.
    pub sync_rate_hz: f64,
}

impl SensorConfig {
    /// Ideal sensors: no noise, jitter, bias or quantization (the same tosses and flights as
    /// the defaults; only the readings differ; as experiments/ideal-sensors.toml).
    pub fn ideal() -> Self {
        Self {
            robot_jitter_s: 0.0,
            joint_position_noise_rad: 0.0,
            joint_velocity_noise_rad_s: 0.0,
            ft_jitter_s: 0.0,
            ft_noise_force_n: 0.0,
            ft_noise_torque_nm: 0.0,
            ft_resolution_force_n: 0.0,
            ft_resolution_torque_nm: 0.0,
            ft_bias_force_n: 0.0,
            ft_bias_torque_nm: 0.0,
            ..Self::default()
        }
    }
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            window_s: 1.0,
            robot_rate_hz: 500.0,
            robot_jitter_s: 0.0002,
            joint_position_noise_rad: 2e-5,
            joint_velocity_noise_rad_s: 1e-3,
            ft_rate_hz: 1000.0,
            ft_jitter_s: 0.0001,
            gripper_position_resolution_m: default_gripper_position_resolution_m(),
            ft_after_s: 0.05,
            ft_noise_force_n: 0.06,
            ft_noise_torque_nm: 0.0015,
            ft_resolution_force_n: 1.0 / 16.0,
            ft_resolution_torque_nm: 1.0 / 752.0,
            ft_bias_force_n: 0.01,
            ft_bias_torque_nm: 0.0002,
            ft_lowpass_hz: 200.0,
            ft_range_fxy_n: 145.0,
            ft_range_fz_n: 290.0,
            ft_range_torque_nm: 5.0,
            tare: Tare::Unloaded,
            sync_rate_hz: 100.0,
        }
    }
}

/// The complete simulator configuration.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Robot and tracking.
    pub robot: RobotConfig,
    /// Toss action sampling.
    pub toss: TossConfig,
    /// Grasp and in-hand phase.
    pub grasp: GraspConfig,
    /// Flight.
    pub flight: FlightConfig,
    /// Sensors.
    pub sensor: SensorConfig,
}

/// The `[grasp]` fields added after the first datasets, with what a configuration recorded
/// before each means (a dataset manifest's `sim_config` lacks them). A configuration a user
/// writes takes the current defaults for whatever it leaves out instead.
fn recorded_grasp_legacy() -> [(&'static str, serde_json::Value); 10] {
    use serde_json::Value;
    [
        ("pad_patch_radius_m", 0.0.into()),
        ("pad_edge_radius_m", 0.0.into()),
        ("polyhedron_pad_edge_radius_m", Value::Null),
        ("release", "instant".into()),
        ("open_latency_s", 0.0.into()),
        ("open_speed_m_s", 0.0.into()),
        ("frame", "world".into()),
        ("impact_solver_iterations", Value::Null),
        ("impact_contact_frequency_hz", Value::Null),
        ("stick_margin", 0.0.into()),
    ]
}

impl SimConfig {
    /// A configuration recorded with a dataset (its manifest's `sim_config`): fields added
    /// since read as what the simulator did before them ([`GraspConfig`]'s field docs), not
    /// as today's defaults.
    pub fn from_recorded(mut value: serde_json::Value) -> Result<Self, serde_json::Error> {
        if let Some(grasp) = value.get_mut("grasp").and_then(|g| g.as_object_mut()) {
            for (key, old) in recorded_grasp_legacy() {
                grasp.entry(key).or_insert(old);
            }
        }
        serde_json::from_value(value)
    }

    /// Check the configuration; Err lists every bad field.
    pub fn validate(&self) -> Result<(), crate::SimError> {
        self.check().map_err(crate::SimError::Config)
    }

    fn check(&self) -> Result<(), String> {
        let mut e = Vec::new();
        let pos = |v: f64, name: &str, e: &mut Vec<String>| {
            if !(v.is_finite() && v > 0.0) {
                e.push(format!("{name}: must be finite and > 0, got {v}"));
            }
        };
        let nonneg = |v: f64, name: &str, e: &mut Vec<String>| {
            if !(v.is_finite() && v >= 0.0) {
                e.push(format!("{name}: must be finite and >= 0, got {v}"));
            }
        };
        let t = &self.toss;
        for (r, n) in [
            (
                &t.release_joint_speed_fraction,
                "toss.release_joint_speed_fraction",
            ),
            (&t.release_speed_m_s, "toss.release_speed_m_s"),
            (&t.release_elevation_rad, "toss.release_elevation_rad"),
            (&t.release_z_m, "toss.release_z_m"),
            (&t.duration_s, "toss.duration_s"),
            (&t.throw_duration_s, "toss.throw_duration_s"),
            (&t.start_rotation_rad, "toss.start_rotation_rad"),
            (&t.windup_fraction, "toss.windup_fraction"),
            (&t.rotation_fraction, "toss.rotation_fraction"),
            (&self.grasp.grip_force_n, "grasp.grip_force_n"),
        ] {
            r.check(n, &mut e);
        }
        if t.duration_s.lo < self.sensor.window_s {
            e.push(format!(
                "toss.duration_s: lower bound {} s is shorter than sensor.window_s {} s",
                t.duration_s.lo, self.sensor.window_s
            ));
        }
        if t.throw_duration_s.lo <= 0.0 || t.throw_duration_s.hi > t.duration_s.lo {
            e.push("toss.throw_duration_s: must be > 0 and not longer than toss.duration_s".into());
        }
        if !(t.start_offset_m.is_finite() && t.start_offset_m >= 0.0) {
            e.push("toss.start_offset_m: must be finite and >= 0".into());
        }
        if t.release_speed_m_s.lo < 0.0 {
            e.push("toss.release_speed_m_s: must be >= 0".into());
        }
        if t.release_joint_speed_fraction.lo <= 0.0 || t.release_joint_speed_fraction.hi > 1.0 {
            e.push("toss.release_joint_speed_fraction: must lie in (0, 1]".into());
        }
        if t.release_joint_speed_weight
            .iter()
            .any(|w| !w.is_finite() || *w < 0.0)
            || t.release_joint_speed_weight.iter().all(|w| *w == 0.0)
        {
            e.push("toss.release_joint_speed_weight: need finite weights >= 0, not all 0".into());
        }
        if t.release_joint_center_rad
            .iter()
            .chain(&t.release_joint_halfwidth_rad)
            .any(|x| !x.is_finite())
        {
            e.push("toss.release_joint_center_rad/halfwidth: must be finite".into());
        }
        if t.max_attempts == 0 {
            e.push("toss.max_attempts: must be >= 1".into());
        }
        let g = &self.grasp;
        if g.grip_force_n.lo < 20.0 || g.grip_force_n.hi > 235.0 {
            e.push(format!(
                "grasp.grip_force_n: 2F-85 grip force is 20–235 N, got [{}, {}]",
                g.grip_force_n.lo, g.grip_force_n.hi
            ));
        }
        pos(g.dt_s, "grasp.dt_s", &mut e);
        if g.solver_iterations == 0 || g.impact_solver_iterations == Some(0) {
            e.push("grasp.solver_iterations, impact_solver_iterations: must be >= 1".into());
        }
        for (v, n) in [
            (g.pad_width_m, "grasp.pad_width_m"),
            (g.pad_length_m, "grasp.pad_length_m"),
            (g.pad_thickness_m, "grasp.pad_thickness_m"),
            (g.stroke_m, "grasp.stroke_m"),
            (g.palm_offset_m, "grasp.palm_offset_m"),
            (g.finger_mass_kg, "grasp.finger_mass_kg"),
            (g.contact_frequency_hz, "grasp.contact_frequency_hz"),
            (g.verify_max_slip_m, "grasp.verify_max_slip_m"),
            (g.verify_max_slip_rad, "grasp.verify_max_slip_rad"),
            (g.verify_hold_s, "grasp.verify_hold_s"),
        ] {
            pos(v, n, &mut e);
        }
        if let Some(f) = g.impact_contact_frequency_hz {
            pos(f, "grasp.impact_contact_frequency_hz", &mut e);
        }
        nonneg(g.settle_s, "grasp.settle_s", &mut e);
        nonneg(g.pad_edge_radius_m, "grasp.pad_edge_radius_m", &mut e);
        if !(0.0..1.0).contains(&g.stick_margin) {
            e.push(format!(
                "grasp.stick_margin: a fraction of the friction limits in [0, 1), got {}",
                g.stick_margin
            ));
        }
        if g.release == Release::Open {
            nonneg(g.open_latency_s, "grasp.open_latency_s", &mut e);
            if !(g.open_speed_m_s > 0.0 && g.open_speed_m_s <= 0.15) {
                e.push(format!(
                    "grasp.open_speed_m_s: the 2F-85 opens at up to 0.15 m/s, got {}",
                    g.open_speed_m_s
                ));
            }
        }
        if let Some(r) = g.polyhedron_pad_edge_radius_m {
            nonneg(r, "grasp.polyhedron_pad_edge_radius_m", &mut e);
        }
        let half_min = 0.5 * g.pad_width_m.min(g.pad_length_m).min(g.pad_thickness_m);
        if g.polyhedron_pad_edge_radius_m.is_some_and(|r| r > half_min) {
            e.push(format!(
                "grasp.polyhedron_pad_edge_radius_m: more than half the pad's smallest size ({half_min} m)"
            ));
        }
        if g.pad_edge_radius_m > half_min {
            e.push(format!(
                "grasp.pad_edge_radius_m: {} m is more than half the pad's smallest size ({half_min} m)",
                g.pad_edge_radius_m
            ));
        }
        if g.grasps_per_object == 0 || g.min_grasps_per_object == 0 {
            e.push("grasp.grasps_per_object, grasp.min_grasps_per_object: must be >= 1".into());
        }
        let f = &self.flight;
        pos(f.horizon_s, "flight.horizon_s", &mut e);
        pos(f.waypoint_rate_hz, "flight.waypoint_rate_hz", &mut e);
        pos(f.integration_dt_s, "flight.integration_dt_s", &mut e);
        nonneg(f.drag_per_m, "flight.drag_per_m", &mut e);
        if !f.landing_plane_z_m.is_finite() {
            e.push("flight.landing_plane_z_m: must be finite".into());
        }
        if f.integration_dt_s * f.waypoint_rate_hz > 1.0 {
            e.push("flight.integration_dt_s: must not exceed the waypoint interval".into());
        }
        let s = &self.sensor;
        for (v, n) in [
            (s.window_s, "sensor.window_s"),
            (s.robot_rate_hz, "sensor.robot_rate_hz"),
            (s.ft_rate_hz, "sensor.ft_rate_hz"),
            (s.sync_rate_hz, "sensor.sync_rate_hz"),
            (s.ft_range_fxy_n, "sensor.ft_range_fxy_n"),
            (s.ft_range_fz_n, "sensor.ft_range_fz_n"),
            (s.ft_range_torque_nm, "sensor.ft_range_torque_nm"),
        ] {
            pos(v, n, &mut e);
        }
        for (v, n) in [
            (s.robot_jitter_s, "sensor.robot_jitter_s"),
            (s.ft_jitter_s, "sensor.ft_jitter_s"),
            (
                s.gripper_position_resolution_m,
                "sensor.gripper_position_resolution_m",
            ),
            (
                s.joint_position_noise_rad,
                "sensor.joint_position_noise_rad",
            ),
            (
                s.joint_velocity_noise_rad_s,
                "sensor.joint_velocity_noise_rad_s",
            ),
            (s.ft_noise_force_n, "sensor.ft_noise_force_n"),
            (s.ft_noise_torque_nm, "sensor.ft_noise_torque_nm"),
            (s.ft_resolution_force_n, "sensor.ft_resolution_force_n"),
            (s.ft_resolution_torque_nm, "sensor.ft_resolution_torque_nm"),
            (s.ft_bias_force_n, "sensor.ft_bias_force_n"),
            (s.ft_bias_torque_nm, "sensor.ft_bias_torque_nm"),
            (s.ft_lowpass_hz, "sensor.ft_lowpass_hz"),
            (s.ft_after_s, "sensor.ft_after_s"),
        ] {
            nonneg(v, n, &mut e);
        }
        if s.ft_after_s > crate::toss::MAX_OPENING_S {
            e.push(format!(
                "sensor.ft_after_s: at most {} s (the longest opening simulated)",
                crate::toss::MAX_OPENING_S
            ));
        }
        if s.robot_jitter_s * s.robot_rate_hz >= 0.5 || s.ft_jitter_s * s.ft_rate_hz >= 0.5 {
            e.push("sensor: jitter must be below half the sample interval".into());
        }
        if s.robot_rate_hz * g.dt_s > 1.0 || s.ft_rate_hz * g.dt_s > 1.0 {
            e.push("sensor: stream rates must not exceed the physics rate 1/grasp.dt_s".into());
        }
        if let Some(arm) = &self.robot.arm {
            if let Err(m) = arm.validate() {
                e.push(m);
            }
        }
        if e.is_empty() {
            Ok(())
        } else {
            Err(e.join("; "))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_users_partial_config_takes_todays_defaults_for_what_it_leaves_out() {
        // `[grasp] grasps_per_object = 1000` changes that field only: the hand frame, the
        // patches, the opening gripper and the stick fast path stay today's.
        let cfg: SimConfig = toml::from_str("[grasp]\ngrasps_per_object = 1000\n").unwrap();
        let want = GraspConfig {
            grasps_per_object: 1000,
            ..GraspConfig::default()
        };
        assert_eq!(cfg.grasp, want);
        // A recorded configuration missing the same fields reads them as before they existed.
        let mut v = serde_json::to_value(&cfg).unwrap();
        for (key, _) in recorded_grasp_legacy() {
            v["grasp"].as_object_mut().unwrap().remove(key);
        }
        let old = SimConfig::from_recorded(v).unwrap();
        assert_eq!(old.grasp.frame, InHandFrame::World);
        assert_eq!(old.grasp.stick_margin, 0.0);
        assert_eq!(old.grasp.grasps_per_object, 1000);
        // And a complete one reads back unchanged.
        let full = serde_json::to_value(SimConfig::default()).unwrap();
        assert_eq!(
            SimConfig::from_recorded(full).unwrap(),
            SimConfig::default()
        );
        // The stick margin is a fraction of the friction limits.
        for bad in [1.0, -0.1, f64::NAN] {
            let mut c = SimConfig::default();
            c.grasp.stick_margin = bad;
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains("grasp.stick_margin"), "{e}");
        }
    }

    #[test]
    fn the_contact_experiments_change_only_the_fields_they_set() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments");
        let read = |f: &str| {
            let text = std::fs::read_to_string(dir.join(f)).unwrap();
            let cfg: SimConfig = toml::from_str(&text).unwrap();
            cfg.validate().unwrap();
            cfg
        };
        let r5 = read("revision-5-contacts.toml");
        let want5 = GraspConfig {
            stick_margin: 0.0,
            ..GraspConfig::default()
        };
        assert_eq!(r5.grasp, want5);
        let r4 = read("revision-4-contacts.toml");
        let want4 = GraspConfig {
            frame: InHandFrame::World,
            solver_iterations: 12,
            contact_frequency_hz: 2000.0,
            ..GraspConfig::default()
        };
        assert_eq!(r4.grasp, want4);
        assert_eq!(read("scattered-grasps.toml").grasp.release, Release::Open);
    }

    #[test]
    fn configs_written_before_pad_patches_read_without_torsional_friction() {
        // A dataset manifest's sim_config from before the option: the field is absent.
        let mut v = serde_json::to_value(SimConfig::default()).unwrap();
        v["grasp"]
            .as_object_mut()
            .unwrap()
            .remove("pad_patch_radius_m");
        let old = SimConfig::from_recorded(v).unwrap();
        assert_eq!(old.grasp.pad_patch_radius_m, 0.0);
        // New configs have 3 mm patches, and a written config reads back unchanged.
        let new = SimConfig::default();
        assert_eq!(new.grasp.pad_patch_radius_m, 0.003);
        let text = toml::to_string(&new).unwrap();
        assert_eq!(toml::from_str::<SimConfig>(&text).unwrap(), new);
    }

    #[test]
    fn configs_written_before_rounded_pads_read_with_sharp_pads() {
        let mut v = serde_json::to_value(SimConfig::default()).unwrap();
        v["grasp"]
            .as_object_mut()
            .unwrap()
            .remove("pad_edge_radius_m");
        let old = SimConfig::from_recorded(v).unwrap();
        assert_eq!(old.grasp.pad_edge_radius_m, 0.0);
        assert_eq!(SimConfig::default().grasp.pad_edge_radius_m, 0.0002);
    }

    #[test]
    fn configs_written_before_sharp_pads_for_polyhedra_read_with_one_edge_radius() {
        let mut v = serde_json::to_value(SimConfig::default()).unwrap();
        v["grasp"]
            .as_object_mut()
            .unwrap()
            .remove("polyhedron_pad_edge_radius_m");
        let old = SimConfig::from_recorded(v).unwrap();
        assert_eq!(old.grasp.polyhedron_pad_edge_radius_m, None);
        let new = SimConfig::default();
        assert_eq!(new.grasp.polyhedron_pad_edge_radius_m, Some(0.0));
        let text = toml::to_string(&new).unwrap();
        assert_eq!(toml::from_str::<SimConfig>(&text).unwrap(), new);
    }

    #[test]
    fn configs_written_before_the_hand_frame_read_as_world_frame_with_one_contact_setting() {
        let mut v = serde_json::to_value(SimConfig::default()).unwrap();
        let g = v["grasp"].as_object_mut().unwrap();
        for f in [
            "frame",
            "impact_solver_iterations",
            "impact_contact_frequency_hz",
        ] {
            g.remove(f);
        }
        let old = SimConfig::from_recorded(v).unwrap();
        assert_eq!(old.grasp.frame, InHandFrame::World);
        assert_eq!(old.grasp.impact_solver_iterations, None);
        assert_eq!(old.grasp.impact_contact_frequency_hz, None);
        let new = SimConfig::default();
        assert_eq!(new.grasp.frame, InHandFrame::Hand);
        let text = toml::to_string(&new).unwrap();
        assert_eq!(toml::from_str::<SimConfig>(&text).unwrap(), new);
        let mut bad = SimConfig::default();
        bad.grasp.impact_solver_iterations = Some(0);
        assert!(bad.validate().is_err());
    }

    #[test]
    fn configs_written_before_the_opening_gripper_read_with_the_instant_release() {
        let mut v = serde_json::to_value(SimConfig::default()).unwrap();
        let g = v["grasp"].as_object_mut().unwrap();
        for f in ["release", "open_latency_s", "open_speed_m_s"] {
            g.remove(f);
        }
        let old = SimConfig::from_recorded(v).unwrap();
        assert_eq!(old.grasp.release, Release::Instant);
        assert!(old.validate().is_ok());
        assert_eq!(SimConfig::default().grasp.release, Release::Open);
        let mut bad = SimConfig::default();
        bad.grasp.open_speed_m_s = 0.3;
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("grasp.open_speed_m_s"));
    }
}
