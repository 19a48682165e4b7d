//! Who predicts the flight at release: a trained run (any model `tossnet train` makes), a
//! physics baseline of Sec. IV-B, or the recorded truth (the reference that checks the
//! applications' own physics; it is not a predictor a robot has).

use crate::AppError;
use nalgebra::{UnitQuaternion, Vector3};
use std::path::Path;
use tossnet_data::loader::TossData;
use tossnet_model::baseline::{self, Trajectory};
use tossnet_model::predict::run::Run;
use tossnet_model::report::eval::PhysicsBaseline;
use tossnet_sim::math::gravity_world;

/// A predictor of the flight from the tosses' arrays.
pub enum Predictor {
    /// A trained run directory.
    Run {
        /// Label (model name and directory).
        label: String,
        /// The loaded run.
        run: Box<Run>,
    },
    /// A physics baseline (ballistic, analytical, analytical-latency, identified, …).
    Baseline(PhysicsBaseline),
    /// The recorded flight itself.
    Truth,
    /// A deep ensemble: the members' mean flight, with their spread as the predictive
    /// uncertainty ([`crate::uncertainty`]).
    Ensemble(crate::uncertainty::Ensemble),
}

impl Predictor {
    /// Load a run directory.
    pub fn run(dir: &Path) -> Result<Self, AppError> {
        let run = Run::load(dir)?;
        Ok(Self::Run {
            label: format!("{} ({})", run.name(), dir.display()),
            run: Box::new(run),
        })
    }

    /// Short name for tables: the model's name, the baseline's, or "truth".
    pub fn name(&self) -> String {
        match self {
            Self::Run { run, .. } => run.name().to_string(),
            Self::Baseline(b) => b.name().to_string(),
            Self::Truth => "truth".into(),
            Self::Ensemble(e) => format!("ensemble-{}", e.name()),
        }
    }

    /// Long label.
    pub fn label(&self) -> String {
        match self {
            Self::Run { label, .. } => label.clone(),
            Self::Baseline(b) => format!("{} baseline", b.name()),
            Self::Truth => "the recorded flight (reference)".into(),
            Self::Ensemble(e) => e.label(),
        }
    }

    /// Whether this predictor needs the opening release simulated in its input tosses (only
    /// the truth does: the others read the streams before t = 0, which the release does not
    /// change).
    pub fn needs_release(&self) -> bool {
        matches!(self, Self::Truth)
    }

    /// The predicted flight of every toss of `data`.
    pub fn predict(&self, data: &TossData) -> Result<Vec<Predicted>, AppError> {
        let trajectories: Vec<Trajectory> = match self {
            Self::Ensemble(e) => return e.predict(data),
            Self::Run { run, .. } => run.predict(data)?,
            Self::Baseline(b) => (0..data.len())
                .map(|i| baseline_flight(*b, data, i))
                .collect(),
            Self::Truth => (0..data.len())
                .map(|i| baseline::truth(data, i).0)
                .collect(),
        };
        Ok(trajectories
            .iter()
            .map(|t| Predicted::new(&data.traj_t_s, t))
            .collect())
    }
}

fn baseline_flight(b: PhysicsBaseline, data: &TossData, i: usize) -> Trajectory {
    match b {
        PhysicsBaseline::Ballistic => baseline::ballistic_of(data, i),
        PhysicsBaseline::Analytical => baseline::analytical(data, i),
        PhysicsBaseline::AnalyticalLatency => baseline::analytical_carried(data, i),
        PhysicsBaseline::AnalyticalSensed => baseline::analytical_sensed(data, i),
        PhysicsBaseline::Identified | PhysicsBaseline::IdentifiedLatency => {
            let cfg = tossnet_model::identify::IdentifyConfig::default();
            let mut id = tossnet_model::identify::dataset::identifier(data, &cfg);
            let carry = b == PhysicsBaseline::IdentifiedLatency;
            // An object the window does not identify flies as the ballistic guess (as in eval).
            baseline::identified(data, i, &mut id, carry)
                .unwrap_or_else(|_| baseline::ballistic_of(data, i))
        }
    }
}

/// A predicted flight: CoM and mock body frame b′ (Sec. III-B) per waypoint.
#[derive(Clone, Debug)]
pub struct Predicted {
    /// Waypoint times after the release command [s].
    pub t_s: Vec<f64>,
    /// CoM, robot base frame [m].
    pub com_world: Vec<Vector3<f64>>,
    /// Orientation of b′ in the robot base frame.
    pub frame_world: Vec<UnitQuaternion<f64>>,
    /// Predictive standard deviation of the CoM per axis [m], per waypoint (ensembles).
    pub sigma_m: Option<Vec<f64>>,
}

/// The state of a predicted flight at one waypoint, velocities from the waypoints.
#[derive(Clone, Copy, Debug)]
pub struct PredictedState {
    /// Time [s].
    pub t_s: f64,
    /// CoM [m].
    pub com_world: Vector3<f64>,
    /// CoM velocity [m/s].
    pub velocity_world: Vector3<f64>,
    /// b′ orientation.
    pub frame_world: UnitQuaternion<f64>,
    /// Angular velocity [rad/s].
    pub angular_velocity_world: Vector3<f64>,
}

impl PredictedState {
    /// The state `tau_s` later in free flight: the CoM on its parabola, b′ turning at
    /// constant spin.
    pub fn carried(&self, tau_s: f64) -> Self {
        let g = gravity_world();
        Self {
            t_s: self.t_s + tau_s,
            com_world: self.com_world + self.velocity_world * tau_s + g * (0.5 * tau_s * tau_s),
            velocity_world: self.velocity_world + g * tau_s,
            frame_world: UnitQuaternion::from_scaled_axis(self.angular_velocity_world * tau_s)
                * self.frame_world,
            angular_velocity_world: self.angular_velocity_world,
        }
    }
}

impl Predicted {
    /// From waypoint times and a (CoM, rotation vector of b′) trajectory.
    pub fn new(t_s: &[f32], traj: &Trajectory) -> Self {
        Self {
            t_s: t_s.iter().map(|&t| t as f64).collect(),
            com_world: traj.iter().map(|p| p.0).collect(),
            frame_world: traj
                .iter()
                .map(|p| UnitQuaternion::from_scaled_axis(p.1))
                .collect(),
            sigma_m: None,
        }
    }

    /// The predictive σ at time `t_s` (the nearest waypoint's; the last one's beyond).
    pub fn sigma_at(&self, t_s: f64) -> Option<f64> {
        let s = self.sigma_m.as_ref()?;
        let j = self
            .t_s
            .iter()
            .position(|&t| t >= t_s - 1e-9)
            .unwrap_or(self.t_s.len() - 1);
        s.get(j).copied()
    }

    /// The state at waypoint `j` (j ≥ 1): the velocity from the step into it, exact for a
    /// free flight (v_j = (p_j − p_{j−1})/T + g·T/2); the angular velocity from the rotation
    /// over that step.
    pub fn state(&self, j: usize) -> PredictedState {
        let j = j.clamp(1, self.t_s.len() - 1);
        let dt = self.t_s[j] - self.t_s[j - 1];
        let v = (self.com_world[j] - self.com_world[j - 1]) / dt + gravity_world() * (0.5 * dt);
        let w = (self.frame_world[j] * self.frame_world[j - 1].inverse()).scaled_axis() / dt;
        PredictedState {
            t_s: self.t_s[j],
            com_world: self.com_world[j],
            velocity_world: v,
            frame_world: self.frame_world[j],
            angular_velocity_world: w,
        }
    }

    /// The flight with what the release measurably did to the object
    /// ([`tossnet_model::identify::release`]): every waypoint at or after the end of the F/T
    /// stream after the open command follows the free flight from the CoM state measured
    /// there; earlier waypoints and the orientation stay the prediction's.
    pub fn released(&self, imp: &tossnet_model::identify::release::ReleaseImpulse) -> Self {
        let g = gravity_world();
        let mut out = self.clone();
        for (t, c) in self.t_s.iter().zip(out.com_world.iter_mut()) {
            let s = t - imp.t_s;
            if s >= 0.0 {
                *c = imp.com_world + imp.com_velocity_world * s + g * (0.5 * s * s);
            }
        }
        out
    }

    /// The waypoint index at time `t_s` (nearest).
    pub fn index_at(&self, t_s: f64) -> Option<usize> {
        let j = self
            .t_s
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1 - t_s).abs().total_cmp(&(b.1 - t_s).abs()))?
            .0;
        ((self.t_s[j] - t_s).abs() < 1e-6).then_some(j)
    }

    /// Where the predicted CoM comes down through the height `z_m`: inside the predicted
    /// waypoints, or, when the flight is still above it at the last waypoint, on the free
    /// flight continued from the last waypoint's state. (t, CoM there).
    pub fn crossing(&self, z_m: f64) -> Option<(f64, Vector3<f64>)> {
        if let Some(c) = tossnet_sim::cup::rim_crossing(&self.t_s, &self.com_world, z_m) {
            return Some(c);
        }
        let last = self.state(self.t_s.len() - 1);
        if last.com_world.z < z_m {
            return None;
        }
        // z(s) = z0 + vz s − ½ g s² = z_m, the later root.
        let (z0, vz, g) = (
            last.com_world.z,
            last.velocity_world.z,
            tossnet_sim::math::G_M_S2,
        );
        let disc = vz * vz + 2.0 * g * (z0 - z_m);
        let s = (vz + disc.sqrt()) / g;
        let p = last.com_world + last.velocity_world * s + 0.5 * gravity_world() * s * s;
        Some((last.t_s + s, p))
    }
}
