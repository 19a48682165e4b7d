//! The objects, their verified grasps and the simulator configuration of an application, and
//! the step from a simulated toss to the dataset's arrays (in memory) that predictors read.

use crate::AppError;
use nalgebra::Vector3;
use tossnet_data::loader::TossData;
use tossnet_data::shard::TossMeta;
use tossnet_data::{Manifest, Preset};
use tossnet_sim::grasp::GraspSet;
use tossnet_sim::object::ObjectSpec;
use tossnet_sim::robot::toss_plan::TossPlan;
use tossnet_sim::toss::TossRecord;
use tossnet_sim::SimConfig;

/// Objects, grasps and the simulator of one application run.
pub struct Scene {
    /// Simulator configuration (the datasets' defaults unless a file says otherwise).
    pub sim: SimConfig,
    /// The objects, by id.
    pub objects: Vec<ObjectSpec>,
    /// Their verified grasps (the dataset's sampler, seeded).
    pub grasps: Vec<GraspSet>,
    manifest: Manifest,
}

impl Scene {
    /// Sample the grasp sets of `objects` with `seed` (as `tossnet simulate` does).
    pub fn new(
        sim: SimConfig,
        objects: Vec<ObjectSpec>,
        preset: Preset,
        seed: u64,
    ) -> Result<Self, AppError> {
        sim.validate()
            .map_err(|e| AppError::Config(format!("simulator configuration: {e}")))?;
        if objects.is_empty() {
            return Err(AppError::Config("no objects".into()));
        }
        let refs: Vec<&ObjectSpec> = objects.iter().collect();
        let grasps = tossnet_data::dataset::grasp_sets(&refs, &sim, seed)?;
        let manifest = Manifest::describe(preset, &sim, &refs, grasps.clone())?;
        Ok(Self {
            sim,
            objects,
            grasps,
            manifest,
        })
    }

    /// With each object's verified grasps taken from `sets` (a dataset's `grasp_sets`, matched
    /// by object name; `source` names it in errors): trials then re-use the grasps a dataset
    /// was made with — a robot tossing the objects it has tossed before, held as before, which
    /// is what a predictor's recall prior recognizes (docs/phys-tossnet.md). Without it an
    /// application samples its own grasps, and an object listed in another position gets other
    /// grasps than in the dataset (the sampler is seeded per position).
    pub fn with_grasps_of(mut self, sets: &[GraspSet], source: &str) -> Result<Self, AppError> {
        for (k, o) in self.objects.iter().enumerate() {
            let set = sets.iter().find(|g| g.object == o.name).ok_or_else(|| {
                AppError::Config(format!("{source}: grasp_sets has no object '{}'", o.name))
            })?;
            if set.grasps.is_empty() {
                return Err(AppError::Config(format!(
                    "{source}: grasp_sets of '{}' is empty",
                    o.name
                )));
            }
            self.grasps[k] = set.clone();
            self.manifest.grasp_sets[k] = set.clone();
        }
        Ok(self)
    }

    /// The arrays of one simulated toss of object `object_id` with grasp `grasp_id`.
    pub fn toss_data(
        &self,
        object_id: usize,
        grasp_id: usize,
        rec: &TossRecord,
    ) -> Result<TossData, AppError> {
        let meta = TossMeta {
            toss_index: 0,
            object_id,
            grasp_id,
        };
        let mass = self.objects[object_id].mass.clone();
        Ok(TossData::from_records(
            self.manifest.clone(),
            &[(meta, rec.clone(), mass)],
        )?)
    }
}

/// Where the TCP would be `t_s` after release on a free flight from the plan's release state
/// (what a robot knows of a toss before it knows the object).
pub fn tcp_ballistic(plan: &TossPlan, t_s: f64) -> Vector3<f64> {
    plan.release_pose_world.translation.vector
        + plan.release_velocity_world * t_s
        + 0.5 * tossnet_sim::math::gravity_world() * t_s * t_s
}

/// The turn about the base z axis that brings the horizontal direction of `from` onto that of
/// `to` [rad].
pub fn yaw_between(from: &Vector3<f64>, to: &Vector3<f64>) -> f64 {
    let d = to.y.atan2(to.x) - from.y.atan2(from.x);
    (d + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}
