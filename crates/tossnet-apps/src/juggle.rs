//! Blind juggling (paper Sec. IV-D, Fig. 15): toss, predict once at release, catch blind.
//!
//! Each trial tosses one object with a random verified grasp and grip force and a random toss
//! action of the datasets' distribution (a lob: [`JuggleConfig::release_speed_m_s`],
//! [`JuggleConfig::elevation_rad`]), turned about the base axis so that the TCP's free flight
//! at [`JuggleConfig::aim_s`] points at the catcher; a toss whose TCP flight is not
//! [`REACH_MARGIN_M`] inside the catcher's reach at every intercept time is redrawn (the choice
//! uses the robot's plan only, not the object or any predictor). Every predictor then predicts the flight from the same toss, and
//! for every intercept time the catcher plans a direct catch at the predicted pose
//! ([`tossnet_sim::catch`]): unreachable within its limits is a failure, otherwise rapier
//! simulates the catch of the real object from its true state.

use crate::predictor::{Predicted, Predictor};
use crate::scene::{tcp_ballistic, yaw_between, Scene};
use crate::AppError;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rayon::prelude::*;
use serde::Serialize;
use tossnet_sim::catch::{simulate_catch, CatchMotion, CatcherConfig, Intercept};
use tossnet_sim::config::Range;
use tossnet_sim::flight::FlightInit;
use tossnet_sim::rng::Rng;
use tossnet_sim::robot::arm::Arm;
use tossnet_sim::robot::toss_plan::TossPlan;
use tossnet_sim::toss::{simulate_planned_toss, TossRecord};

/// A drawn toss is kept when the TCP's free flight is this far inside the catcher's reach
/// sphere at every intercept time (room to brake) [m].
pub const REACH_MARGIN_M: f64 = 0.2;

/// A juggling experiment.
#[derive(Clone, Debug, Serialize)]
pub struct JuggleConfig {
    /// Trials (tosses).
    pub trials: usize,
    /// Intercept times after release [s] (waypoint times of the prediction).
    pub intercept_s: Vec<f64>,
    /// Seed of the trials.
    pub seed: u64,
    /// The catching hand and arm.
    pub catcher: CatcherConfig,
    /// The toss is aimed so that the TCP's free flight is at the catcher then [s].
    pub aim_s: f64,
    /// Toss draws per trial before it is given up.
    pub max_draws: usize,
    /// Release speed of the drawn tosses [m/s] (lobs: the catcher must match the flight).
    pub release_speed_m_s: Range,
    /// Release elevation of the drawn tosses [rad].
    pub elevation_rad: Range,
    /// The "load-drop" policy beside the others (None: off): the catcher waits for the end of
    /// the F/T stream after the open command (50 ms), and where the release measurably
    /// disturbed the object (its measured velocity more than this off the clean release's
    /// [m/s]) plans on the measured flight ([`release_impulse_of`]).
    pub load_drop_m_s: Option<f64>,
}

impl Default for JuggleConfig {
    fn default() -> Self {
        Self {
            trials: 200,
            intercept_s: vec![0.3, 0.4, 0.5, 0.6],
            seed: 0,
            catcher: CatcherConfig::default(),
            aim_s: 0.45,
            max_draws: 400,
            release_speed_m_s: Range::new(1.0, 2.5),
            elevation_rad: Range::new(0.7, 1.3),
            load_drop_m_s: None,
        }
    }
}

/// One catch: a predictor's attempt at one toss and intercept time.
#[derive(Clone, Debug, Serialize)]
pub struct Catch {
    /// Trial.
    pub trial: usize,
    /// Object name.
    pub object: String,
    /// Predictor name.
    pub predictor: String,
    /// Intercept time [s].
    pub intercept_s: f64,
    /// How the catch was planned: "fixed" (each intercept time of the sweep), "min-sigma"
    /// (the reachable one of the sweep with the smallest predicted σ; predictors with an
    /// uncertainty only), or "load-drop" (each of the sweep, the catcher waiting for the F/T
    /// stream after the open command: [`JuggleConfig::load_drop_m_s`]).
    pub policy: String,
    /// Predicted σ at the intercept [m], if the predictor has one.
    pub sigma_m: Option<f64>,
    /// Predicted CoM's distance from the true one at the intercept [m].
    pub miss_m: f64,
    /// Angle between predicted and true b′ at the intercept [rad].
    pub miss_rad: f64,
    /// The catcher could plan the catch within its limits.
    pub reachable: bool,
    /// Held still in the hand at the check.
    pub caught: bool,
    /// Why not.
    pub reason: String,
}

/// Success of one predictor at one intercept time.
#[derive(Clone, Debug, Serialize)]
pub struct Rate {
    /// Predictor name.
    pub predictor: String,
    /// Intercept time [s] (NaN for the min-sigma policy, whose time varies).
    pub intercept_s: f64,
    /// "fixed", "min-sigma" or "load-drop".
    pub policy: String,
    /// Catches tried.
    pub trials: usize,
    /// Catches that held.
    pub caught: usize,
    /// caught / trials.
    pub success: f64,
    /// Catches the arm could not reach in time.
    pub unreachable: usize,
    /// Median miss distance [m].
    pub median_miss_m: f64,
}

/// The results of [`juggle`].
#[derive(Clone, Debug, Serialize)]
pub struct JuggleReport {
    /// The experiment.
    pub config: JuggleConfig,
    /// Predictor labels, in order.
    pub predictors: Vec<String>,
    /// Every catch.
    pub catches: Vec<Catch>,
    /// Per predictor and intercept time.
    pub rates: Vec<Rate>,
    /// Median wall time of a trial [s] (its toss, every prediction and catch; one thread).
    pub wall_s_per_trial: f64,
}

/// One accepted toss of a trial.
pub struct Toss {
    /// Object id in the scene.
    pub object_id: usize,
    /// Grasp id.
    pub grasp_id: usize,
    /// The simulated toss.
    pub record: TossRecord,
}

/// Draw and simulate the toss of trial `trial` (module docs).
pub fn draw_toss(scene: &Scene, cfg: &JuggleConfig, trial: usize) -> Result<Toss, AppError> {
    let mut toss = scene.sim.toss.clone();
    toss.release_speed_m_s = cfg.release_speed_m_s;
    toss.release_elevation_rad = cfg.elevation_rad;
    let sim = &scene.sim;
    let arm = Arm::from_config(&sim.robot);
    let mut rng = Rng::derive(cfg.seed, trial as u64);
    let object_id = trial % scene.objects.len();
    let center = Vector3::from(cfg.catcher.reach_center_m);
    // Why draws failed, with counts (grouped by the reason's kind, the last of each kept in
    // full): the error names them all, not only the last draw's.
    let mut reasons: Vec<(String, usize, String)> = Vec::new();
    let mut failed = |r: String| {
        let kind = r.split("; last rejection").next().unwrap_or(&r).to_string();
        match reasons.iter_mut().find(|(k, _, _)| *k == kind) {
            Some((_, n, last)) => {
                *n += 1;
                *last = r;
            }
            None => reasons.push((kind, 1, r)),
        }
    };
    for _ in 0..cfg.max_draws {
        let set = &scene.grasps[object_id];
        let grasp_id = rng.below(set.grasps.len());
        let force = sim.grasp.grip_force_n.sample(&mut rng);
        let template = TossPlan::sample(&toss, &arm, &mut rng);
        let yaw = yaw_between(&tcp_ballistic(&template, cfg.aim_s), &center);
        let plan = template.aimed(yaw, 1.0);
        let inside = |t: &f64| {
            (tcp_ballistic(&plan, *t) - center).norm()
                <= cfg.catcher.reach_radius_m - REACH_MARGIN_M
        };
        if !cfg.intercept_s.iter().all(inside) {
            failed("the TCP's flight does not pass through the catcher's reach".into());
            continue;
        }
        match simulate_planned_toss(
            sim,
            &scene.objects[object_id],
            &set.grasps[grasp_id],
            force,
            plan,
            &mut rng,
        ) {
            Ok(record) => {
                return Ok(Toss {
                    object_id,
                    grasp_id,
                    record,
                })
            }
            Err(e) => failed(e.to_string()),
        }
    }
    let reason = if reasons.is_empty() {
        "no draws".to_string()
    } else {
        let all: Vec<String> = reasons
            .iter()
            .map(|(_, n, last)| format!("{n} × {last}"))
            .collect();
        format!(
            "{} draws failed (each kind with its last message): {}",
            cfg.max_draws,
            all.join("; ")
        )
    };
    Err(AppError::NoToss { trial, reason })
}

/// Where the hand is to meet the object at waypoint `j` of `predicted`.
fn intercept_of(
    cfg: &CatcherConfig,
    rec: &TossRecord,
    predicted: &Predicted,
    j: usize,
) -> Intercept {
    let p = predicted.state(j);
    let gap = (rec.gripper_width_m + 2.0 * cfg.clearance_m).min(cfg.max_gap_m);
    // Where the CoM sat in the tossing hand, from the robot's own state and the prediction:
    // at the first waypoint the hand has followed through at its release twist, and b′ has
    // the hand's axes.
    let t1 = predicted.t_s[0];
    let hand_t1 =
        tossnet_sim::toss::follow_through(&rec.tcp_pose_release, &rec.tcp_twist_release, t1);
    let com_in_hand =
        predicted.frame_world[0].inverse() * (predicted.com_world[0] - hand_t1.translation.vector);
    Intercept {
        t_s: p.t_s,
        pose_world: tossnet_sim::math::iso(
            p.com_world - p.frame_world * com_in_hand,
            p.frame_world,
        ),
        com_in_hand_m: com_in_hand,
        velocity_world: p.velocity_world,
        angular_velocity_world: p.angular_velocity_world,
        gap_m: gap,
    }
}

/// The catch of `toss` at intercept time `t_s` planned on `predicted`: (miss [m], miss [rad],
/// outcome or why it was unreachable).
pub fn catch_at(
    scene: &Scene,
    cfg: &CatcherConfig,
    toss: &Toss,
    predicted: &Predicted,
    t_s: f64,
) -> Result<(f64, f64, Result<tossnet_sim::catch::CatchOutcome, String>), AppError> {
    catch_at_from(scene, cfg, toss, predicted, t_s, None)
}

/// As [`catch_at`], and where `replan` gives a second prediction and an instant, the catcher
/// re-plans on that prediction then, from where its first plan has brought it
/// ([`CatchMotion::replan`]); the misses are the plan it ends with.
pub fn catch_at_from(
    scene: &Scene,
    cfg: &CatcherConfig,
    toss: &Toss,
    predicted: &Predicted,
    t_s: f64,
    replan: Option<(&Predicted, f64)>,
) -> Result<(f64, f64, Result<tossnet_sim::catch::CatchOutcome, String>), AppError> {
    let rec = &toss.record;
    let j = predicted.index_at(t_s).ok_or_else(|| {
        AppError::Config(format!("intercept time {t_s} s is not a waypoint time"))
    })?;
    // The catcher waits at its home, oriented as the tossing hand will be at release (the
    // plan says so before the toss).
    let home = Isometry3::from_parts(
        Vector3::from(cfg.home_position_m).into(),
        rec.plan.release_pose_world.rotation,
    );
    let first = CatchMotion::plan(cfg, &home, intercept_of(cfg, rec, predicted, j));
    let (final_prediction, motion) = match (first, replan) {
        (Ok(m), Some((second, at_s))) => (
            second,
            m.replan(cfg, intercept_of(cfg, rec, second, j), at_s),
        ),
        (m, _) => (predicted, m),
    };
    let p = final_prediction.state(j);
    let truth_com = rec.flight.com_world[j];
    let truth_frame = UnitQuaternion::from_scaled_axis(rec.mock.rotvec[j]);
    let miss_m = (p.com_world - truth_com).norm();
    let miss_rad = p.frame_world.angle_to(&truth_frame);
    let motion = match motion {
        Ok(m) => m,
        Err(e) => return Ok((miss_m, miss_rad, Err(e.0))),
    };
    // The rapier phase starts at the waypoint `lead_s` before the intercept, from the true
    // state there (after the object has left the tossing hand).
    let f = &rec.flight;
    let lead = ((cfg.lead_s / (f.t_s[1] - f.t_s[0])).ceil() as usize).max(1);
    let k = j.saturating_sub(lead);
    if f.t_s[k] <= rec.separation_t_s || !f.valid[j] {
        return Err(AppError::Config(format!(
            "intercept at {t_s} s: the object is not in free flight then"
        )));
    }
    let state = FlightInit {
        com_world: f.com_world[k],
        com_velocity_world: f.com_velocity_world[k],
        orientation_world: f.orientation_world[k],
        angular_velocity_world: f.angular_velocity_world[k],
    };
    let outcome = simulate_catch(
        &scene.sim.grasp,
        cfg,
        &scene.objects[toss.object_id],
        &motion,
        &state,
        f.t_s[k],
    );
    Ok((miss_m, miss_rad, Ok(outcome)))
}

/// What the release did to the object of the one toss in `data`, as the robot measures it
/// ([`tossnet_model::identify::release`]): the object identified from the window (default
/// settings), the release state sensed, the F/T stream after the open command integrated.
/// None when the object is not identified or the stream is missing.
pub fn release_impulse_of(
    scene: &Scene,
    data: &tossnet_data::loader::TossData,
) -> Option<tossnet_model::identify::release::ReleaseImpulse> {
    use tossnet_model::identify::{dataset, release, IdentifyConfig};
    let mut id = dataset::identifier(data, &IdentifyConfig::default());
    let est = dataset::identify_row(&mut id, data, 0).ok()?;
    let r = tossnet_model::baseline::sensed_release_of(data, 0);
    let tool = tossnet_model::data::compensation::ToolModel::from_robot(&scene.sim.robot);
    let latency_s = tossnet_model::baseline::nominal_separation_s(data);
    release::release_impulse(
        data,
        0,
        &est,
        &r,
        &tool,
        release::lowpass_time_constant_s(scene.sim.sensor.ft_lowpass_hz),
        latency_s,
    )
}

/// Run the experiment: every predictor on the same tosses; `on_trial` after each trial.
pub fn juggle(
    scene: &Scene,
    predictors: &[Predictor],
    cfg: &JuggleConfig,
    on_trial: &(dyn Fn() + Sync),
) -> Result<JuggleReport, AppError> {
    cfg.catcher.validate().map_err(AppError::Config)?;
    if cfg.trials == 0 || cfg.intercept_s.is_empty() || predictors.is_empty() {
        return Err(AppError::Config(
            "juggling needs at least one trial, intercept time and predictor".into(),
        ));
    }
    let f = &scene.sim.flight;
    for &t in &cfg.intercept_s {
        let k = t * f.waypoint_rate_hz;
        if !(t > 0.0 && t <= f.horizon_s + 1e-9 && (k - k.round()).abs() < 1e-6) {
            return Err(AppError::Config(format!(
                "intercept time {t} s: must be a waypoint time (a multiple of {} s) within the {} s horizon",
                1.0 / f.waypoint_rate_hz,
                f.horizon_s
            )));
        }
    }
    let per_trial: Result<Vec<(Vec<Catch>, f64)>, AppError> = (0..cfg.trials)
        .into_par_iter()
        .map(|trial| {
            let start = std::time::Instant::now();
            let toss = draw_toss(scene, cfg, trial)?;
            let data = scene.toss_data(toss.object_id, toss.grasp_id, &toss.record)?;
            let object = scene.objects[toss.object_id].name.clone();
            let impulse = cfg
                .load_drop_m_s
                .and_then(|thr| release_impulse_of(scene, &data).map(|imp| (imp, thr)));
            let mut out = Vec::new();
            for p in predictors {
                let predicted = p.predict(&data)?.remove(0);
                // One catch at intercept `t`, planned on `predicted` (re-planned as `replan`).
                let catch = |t: f64, policy: &str, replan: Option<(&Predicted, f64)>| {
                    let (miss_m, miss_rad, outcome) =
                        catch_at_from(scene, &cfg.catcher, &toss, &predicted, t, replan)?;
                    let (reachable, caught, reason) = match outcome {
                        Ok(o) => (true, o.caught, o.reason),
                        Err(why) => (false, false, format!("unreachable: {why}")),
                    };
                    Ok::<_, AppError>(Catch {
                        trial,
                        object: object.clone(),
                        predictor: p.name(),
                        intercept_s: t,
                        policy: policy.into(),
                        sigma_m: predicted.sigma_at(t),
                        miss_m,
                        miss_rad,
                        reachable,
                        caught,
                        reason,
                    })
                };
                // The load-drop policy: the catcher moves on the prediction at release and,
                // when the F/T stream after the command says the release went wrong,
                // re-plans on the measured flight at the end of that stream.
                if let Some((imp, thr)) = &impulse {
                    let measured = imp.disturbed(*thr).then(|| predicted.released(imp));
                    for &t in &cfg.intercept_s {
                        let replan = measured.as_ref().map(|m| (m, imp.t_s));
                        out.push(catch(t, "load-drop", replan)?);
                    }
                }
                let mut tried = Vec::new();
                for &t in &cfg.intercept_s {
                    tried.push(catch(t, "fixed", None)?);
                }
                // With an uncertainty: the reachable intercept the predictor is surest of (the
                // catcher knows reachability from its plan, not from the outcome).
                if predicted.sigma_m.is_some() {
                    let chosen = tried
                        .iter()
                        .filter(|c| c.reachable)
                        .min_by(|a, b| {
                            a.sigma_m
                                .unwrap_or(0.0)
                                .total_cmp(&b.sigma_m.unwrap_or(0.0))
                        })
                        .or_else(|| tried.first())
                        .cloned();
                    if let Some(mut c) = chosen {
                        c.policy = "min-sigma".into();
                        tried.push(c);
                    }
                }
                out.extend(tried);
            }
            on_trial();
            Ok((out, start.elapsed().as_secs_f64()))
        })
        .collect();
    let (catches, mut walls): (Vec<Vec<Catch>>, Vec<f64>) = per_trial?.into_iter().unzip();
    let catches: Vec<Catch> = catches.into_iter().flatten().collect();
    walls.sort_by(f64::total_cmp);
    let mut rates = Vec::new();
    let mut groups: Vec<(String, f64, String)> = Vec::new();
    for p in predictors {
        for &t in &cfg.intercept_s {
            groups.push((p.name(), t, "fixed".into()));
        }
        if catches
            .iter()
            .any(|c| c.predictor == p.name() && c.policy == "min-sigma")
        {
            groups.push((p.name(), f64::NAN, "min-sigma".into()));
        }
        if cfg.load_drop_m_s.is_some() {
            for &t in &cfg.intercept_s {
                groups.push((p.name(), t, "load-drop".into()));
            }
        }
    }
    for (name, t, policy) in groups {
        let rows: Vec<&Catch> = catches
            .iter()
            .filter(|c| c.predictor == name && c.policy == policy)
            .filter(|c| t.is_nan() || c.intercept_s == t)
            .collect();
        let caught = rows.iter().filter(|c| c.caught).count();
        let mut misses: Vec<f64> = rows.iter().map(|c| c.miss_m).collect();
        misses.sort_by(f64::total_cmp);
        rates.push(Rate {
            predictor: name,
            intercept_s: t,
            policy,
            trials: rows.len(),
            caught,
            success: caught as f64 / rows.len().max(1) as f64,
            unreachable: rows.iter().filter(|c| !c.reachable).count(),
            median_miss_m: misses.get(misses.len() / 2).copied().unwrap_or(f64::NAN),
        });
    }
    Ok(JuggleReport {
        config: cfg.clone(),
        predictors: predictors.iter().map(Predictor::label).collect(),
        catches,
        rates,
        wall_s_per_trial: walls[walls.len() / 2],
    })
}

impl JuggleReport {
    /// The success table (markdown).
    pub fn markdown(&self) -> String {
        let mut s = String::from(
            "| predictor | intercept [s] | caught / trials | success | unreachable | median miss [m] |\n|---|---|---|---|---|---|\n",
        );
        for r in &self.rates {
            let t = match r.policy.as_str() {
                "min-sigma" => "least σ".to_string(),
                "load-drop" => format!("{:.2}, load drop", r.intercept_s),
                _ => format!("{:.2}", r.intercept_s),
            };
            s += &format!(
                "| {} | {} | {} / {} | {:.1} % | {} | {:.2e} |\n",
                r.predictor,
                t,
                r.caught,
                r.trials,
                100.0 * r.success,
                r.unreachable,
                r.median_miss_m
            );
        }
        s
    }
}
