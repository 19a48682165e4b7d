//! Precise pitching into a small cup (paper Sec. IV-D, Fig. 16), open and closed loop.
//!
//! **A trial.** An object, a random verified grasp and grip force, and a toss action of the
//! datasets' distribution with a steep release (elevation in [`PitchConfig::elevation_rad`]:
//! a 4–6 cm object only clears a 7 cm rim when it comes down steeply) are drawn; the cup stands
//! where that toss's TCP would pass down through the rim height at a random time in
//! [`PitchConfig::entry_s`], moved by a random turn about the base axis and a random change of
//! range, so that the search has a heading and a speed to find.
//!
//! **The search** moves the throw by two parameters, a turn ψ about the base axis and a scale
//! s of the release twist ([`TossPlan::aimed`]). Each candidate is a *mocked* throw: the arm
//! motion and in-hand phase simulated (not released), its streams given to the predictor,
//! which says where the CoM comes down through the rim plane. [`Search::Bisection`] is the
//! paper's: bisection on s, the heading set geometrically from the TCP's own free flight;
//! [`Search::NelderMead`] minimizes the predicted miss over (s, ψ) and so also corrects the
//! sideways miss of a CoM away from the TCP and of the spin. [`Search::Fit`] also uses the
//! predicted *orientation*, as the paper says pitching must ("accommodate both the position
//! and orientation of the target container"): an object about the cup's size only goes in
//! narrow side down. It turns the hand about its approach axis (the UR5's last joint: no
//! joint speed changes) and tilts it about its x axis ([`TossPlan::turned_in_hand`]), screens eight rolls × three tilts with one mocked throw
//! each by the radius of the predicted outline (seen from above, about the CoM) where the CoM
//! passes the rim plane, and runs Nelder–Mead on the miss for the narrowest few. The planner
//! knows the object's shape (the paper's knew its bounding box) and the grasp it chose; the
//! outline is the shape in the predicted mock frame b′ times the grasp's rotation, about the
//! shape's centroid ([`tossnet_sim::cup::outline_radius_m`]). The score is the miss plus
//! [`PitchConfig::fit_weight`] times the shortfall of the opening's clearance below
//! [`PitchConfig::fit_margin_m`]. [`Search::Land`] screens and searches as `fit` does, but
//! scores a candidate whose predicted CoM comes down within [`PitchConfig::land_check_m`] of
//! the axis by what the outline cannot tell (an object can touch the rim and still drop in, or
//! fit the opening and bounce out): the predicted flight's landing, simulated in rapier as the
//! executed throw's is, with the planner's model of the object ([`ObjectSpec::shape_model`]:
//! its shape and surfaces at one density, a homogeneous object's own mass properties) at the
//! planned speed and at the arm's speed errors [`PitchConfig::land_sigmas`]. It minimizes the
//! miss plus [`LAND_PENALTY_M`] times the share of those landings that fail, and stops at the
//! first candidate all of whose landings come to rest inside.
//!
//! **Execution.** The chosen throw runs with the opening gripper, with an execution error of
//! the arm's speed (the release twist scaled by 1 + ε, ε ~ N(0, [`PitchConfig::exec_speed_sigma`])),
//! flies exactly and lands in rapier ([`tossnet_sim::cup`]). **Closed loop**: during that
//! executed throw the predictor re-predicts from the streams so far at every 2 ms (the robot
//! stream's period) from −[`PitchConfig::window_s`] on, and the hand opens, causally, when the
//! predicted crossing is nearest the one the search validated ([`closed_release`],
//! [`TossPlan::released_at`]); open and closed loop see the same ε.

use crate::predictor::Predictor;
use crate::scene::{tcp_ballistic, yaw_between, Scene};
use crate::AppError;
use nalgebra::{UnitQuaternion, Vector2, Vector3};
use rayon::prelude::*;
use serde::Serialize;
use tossnet_sim::config::{Range, Release};
use tossnet_sim::cup::{land, simulate_landing, Cup, CupConfig, LandingOutcome};
use tossnet_sim::flight::FlightInit;
use tossnet_sim::object::ObjectSpec;
use tossnet_sim::rng::Rng;
use tossnet_sim::robot::arm::Arm;
use tossnet_sim::robot::toss_plan::TossPlan;
use tossnet_sim::toss::{simulate_planned_toss, TossRecord};
use tossnet_sim::SimConfig;

tossnet_sim::named! {
    /// How the release is searched.
    pub enum Search as "search" {
        /// The paper's: bisection on the release speed, heading from the TCP's flight.
        Bisection = "bisection",
        /// Nelder–Mead over speed and heading, on the predicted miss.
        NelderMead = "nelder-mead",
        /// The hand's roll and tilt picked so that the predicted pose fits through the
        /// opening, then Nelder–Mead over speed and heading.
        Fit = "fit",
        /// As `fit`, but a candidate near the target is scored by its predicted flight's
        /// landing, simulated in rapier with the planner's model of the object, under the
        /// arm's speed error.
        Land = "land",
    }
}

/// A pitching experiment.
#[derive(Clone, Debug, Serialize)]
pub struct PitchConfig {
    /// Trials per object.
    pub trials_per_object: usize,
    /// Seed.
    pub seed: u64,
    /// The cup.
    pub cup: CupConfig,
    /// Searches to run on every trial (each executes its own result).
    pub searches: Vec<Search>,
    /// Release elevation of the drawn tosses [rad].
    pub elevation_rad: Range,
    /// Time after release at which the drawn toss's TCP passes the rim height [s].
    pub entry_s: Range,
    /// Largest random turn of the cup about the base axis from that point [rad].
    pub cup_turn_rad: f64,
    /// Largest random relative change of the cup's distance from the base axis.
    pub cup_range_change: f64,
    /// A search stops when the predicted miss is below this [m].
    pub tolerance_m: f64,
    /// Most mocked throws per search.
    pub max_mocked: usize,
    /// Relative standard deviation of the executed release speed.
    pub exec_speed_sigma: f64,
    /// Closed loop: release instants within ± this of the planned one [s] (0: open loop only).
    pub window_s: f64,
    /// Closed loop: the period at which the release can be commanded, the robot stream's
    /// (500 Hz: 2 ms) [s].
    pub closed_step_s: f64,
    /// Trials whose predicted and executed CoM paths are kept for plots (per object).
    pub traces: usize,
    /// Toss draws per trial before it is given up.
    pub max_draws: usize,
    /// Reject candidates whose predicted 2σ disc at the rim leaves the cup (predictors with
    /// an uncertainty only); a trial with no candidate left is declined, not thrown.
    pub sigma_reject: bool,
    /// [`Search::Fit`]: the hand's rolls about its approach axis screened [rad].
    pub fit_rolls_rad: Vec<f64>,
    /// [`Search::Fit`]: tilts of the hand about its own x axis screened with every roll
    /// ([`TossPlan::turned_in_hand`] by Rz(roll)·Rx(tilt)) [rad]; `[0]`: rolls only.
    pub fit_tilts_rad: Vec<f64>,
    /// [`Search::Fit`]: how many of the narrowest orientations get a Nelder–Mead (each of at
    /// most `max_mocked` throws).
    pub fit_tries: usize,
    /// [`Search::Fit`]: the opening's clearance a candidate must keep to count as fitting [m].
    pub fit_margin_m: f64,
    /// [`Search::Fit`]: metres of objective per metre the clearance falls short of the margin.
    pub fit_weight: f64,
    /// [`Search::Land`]: candidates predicted to come down within this of the cup's axis get
    /// their landing simulated [m].
    pub land_check_m: f64,
    /// [`Search::Land`]: how many of the narrowest orientations get a Nelder–Mead (as
    /// `fit_tries`; a failed landing is a reason to try the next orientation).
    pub land_tries: usize,
    /// [`Search::Land`]: the arm's speed errors each candidate's landing is simulated at, in
    /// units of `exec_speed_sigma` (only the planned speed when that is 0).
    pub land_sigmas: Vec<f64>,
}

impl Default for PitchConfig {
    fn default() -> Self {
        Self {
            trials_per_object: 20,
            seed: 0,
            cup: CupConfig::default(),
            searches: vec![
                Search::Bisection,
                Search::NelderMead,
                Search::Fit,
                Search::Land,
            ],
            elevation_rad: Range::new(0.9, 1.25),
            entry_s: Range::new(0.35, 0.5),
            cup_turn_rad: 0.15,
            cup_range_change: 0.1,
            tolerance_m: 0.003,
            max_mocked: 30,
            exec_speed_sigma: 0.01,
            window_s: 0.03,
            closed_step_s: 0.002,
            traces: 2,
            max_draws: 50,
            sigma_reject: false,
            fit_rolls_rad: (0..8)
                .map(|k| k as f64 * std::f64::consts::FRAC_PI_4)
                .collect(),
            fit_tries: 3,
            fit_tilts_rad: vec![0.0, 0.3, -0.3],
            fit_margin_m: 0.002,
            fit_weight: 3.0,
            land_check_m: 0.01,
            land_tries: 6,
            land_sigmas: vec![0.0, -1.0, 1.0],
        }
    }
}

/// An executed throw's landing.
#[derive(Clone, Debug, Serialize)]
pub struct Landed {
    /// Release instant relative to the planned one [s].
    pub release_s: f64,
    /// The predicted miss of the release chosen [m].
    pub predicted_miss_m: f64,
    /// [`Search::Fit`]: the predicted clearance of the opening at the rim plane [m].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub predicted_clearance_m: Option<f64>,
    /// [`Search::Land`]: of the landings simulated for the release chosen (the planned speed
    /// and ± the arm's speed error), how many came to rest inside, and how many ran.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub predicted_landings: Option<[usize; 2]>,
    /// At rest inside the cup.
    pub inside: bool,
    /// The true CoM's distance from the cup axis at the rim plane [m].
    pub entry_offset_m: Option<f64>,
    /// What happened.
    pub reason: String,
}

/// One search and its executions.
#[derive(Clone, Debug, Serialize)]
pub struct Pitch {
    /// Object name.
    pub object: String,
    /// Trial (per object).
    pub trial: usize,
    /// Predictor name.
    pub predictor: String,
    /// Search.
    pub search: String,
    /// Mocked throws the search ran.
    pub mocked_throws: usize,
    /// The search reached the tolerance.
    pub converged: bool,
    /// Execution speed error ε.
    pub exec_speed_error: f64,
    /// Open loop (released as planned).
    pub open: Landed,
    /// Closed loop, if run.
    pub closed: Option<Landed>,
    /// Wall time of the search and executions [s].
    pub wall_s: f64,
    /// Predicted (chosen mocked throw) and executed CoM paths, for plots.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trace: Option<Trace>,
}

/// CoM paths of one pitch [m].
#[derive(Clone, Debug, Serialize)]
pub struct Trace {
    /// Cup base centre.
    pub cup_base: [f64; 3],
    /// Predicted CoM per waypoint.
    pub predicted: Vec<[f64; 3]>,
    /// True CoM of the executed throw per waypoint (until it lands in rapier).
    pub executed: Vec<[f64; 3]>,
}

/// Success per object, predictor and search.
#[derive(Clone, Debug, Serialize)]
pub struct PitchRate {
    /// Object name ("all" for the mean over objects).
    pub object: String,
    /// Predictor.
    pub predictor: String,
    /// Search.
    pub search: String,
    /// Trials.
    pub trials: usize,
    /// Open-loop successes.
    pub open_inside: usize,
    /// Closed-loop successes.
    pub closed_inside: Option<usize>,
    /// Mocked throws per open-loop success (all the searches' throws / successes).
    pub mocked_per_success: f64,
    /// Mean mocked throws per search.
    pub mocked_per_search: f64,
}

/// The results of [`pitch`].
#[derive(Clone, Debug, Serialize)]
pub struct PitchReport {
    /// The experiment.
    pub config: PitchConfig,
    /// Predictor labels.
    pub predictors: Vec<String>,
    /// Every pitch.
    pub pitches: Vec<Pitch>,
    /// Per object, predictor and search, and over all objects.
    pub rates: Vec<PitchRate>,
}

/// One drawn trial: the template toss and the cup.
pub struct Setup {
    /// Object id.
    pub object_id: usize,
    /// Grasp id.
    pub grasp_id: usize,
    /// Grip force [N].
    pub force_n: f64,
    /// The toss the search moves.
    pub template: TossPlan,
    /// The cup.
    pub cup: Cup,
}

/// The simulator for mocked throws (instant release unless the predictor reads the flight)
/// and for executions (opening gripper, a flight long enough to reach any cup).
fn sims(scene: &Scene, predictor: &Predictor) -> (SimConfig, SimConfig) {
    let mut mock = scene.sim.clone();
    if !predictor.needs_release() {
        mock.grasp.release = Release::Instant;
    }
    let mut exec = scene.sim.clone();
    exec.grasp.release = Release::Open;
    exec.flight.horizon_s = exec.flight.horizon_s.max(1.5);
    (mock, exec)
}

/// Draw trial `trial` of object `object_id` (module docs).
pub fn draw(
    scene: &Scene,
    cfg: &PitchConfig,
    object_id: usize,
    trial: usize,
) -> Result<Setup, AppError> {
    let mut sim = scene.sim.clone();
    sim.toss.release_elevation_rad = cfg.elevation_rad;
    let arm = Arm::from_config(&sim.robot);
    let mut rng = Rng::derive(cfg.seed, (object_id * 1_000_000 + trial) as u64);
    let set = &scene.grasps[object_id];
    let mut reason = String::from("no draws");
    for _ in 0..cfg.max_draws {
        let grasp_id = rng.below(set.grasps.len());
        let force_n = sim.grasp.grip_force_n.sample(&mut rng);
        let template = TossPlan::sample(&sim.toss, &arm, &mut rng);
        let t_e = cfg.entry_s.sample(&mut rng);
        let p = tcp_ballistic(&template, t_e);
        if template.release_velocity_world.z - tossnet_sim::math::G_M_S2 * t_e > 0.0 {
            reason = "the TCP's flight is still rising at the entry time".into();
            continue;
        }
        let turn = nalgebra::UnitQuaternion::from_axis_angle(
            &Vector3::z_axis(),
            rng.range(-cfg.cup_turn_rad, cfg.cup_turn_rad),
        );
        let scale = 1.0 + rng.range(-cfg.cup_range_change, cfg.cup_range_change);
        let rim = turn * Vector3::new(p.x * scale, p.y * scale, p.z);
        let cup = Cup {
            base_world: rim - Vector3::z() * cfg.cup.height_m,
        };
        // The template itself must be a toss the arm can make with this grasp.
        let mut probe = scene.sim.clone();
        probe.grasp.release = Release::Instant;
        match simulate_planned_toss(
            &probe,
            &scene.objects[object_id],
            &set.grasps[grasp_id],
            force_n,
            template.clone(),
            &mut rng.clone(),
        ) {
            Ok(_) => {
                return Ok(Setup {
                    object_id,
                    grasp_id,
                    force_n,
                    template,
                    cup,
                })
            }
            Err(e) => reason = e.to_string(),
        }
    }
    Err(AppError::NoToss { trial, reason })
}

/// A predictor's view of one candidate throw.
struct Evaluator<'a> {
    scene: &'a Scene,
    predictor: &'a Predictor,
    setup: &'a Setup,
    mock: SimConfig,
    rim: Vector3<f64>,
    seed: u64,
    count: usize,
    /// With the uncertainty rule: the radius the 2σ disc must stay inside [m].
    reject_outside_m: Option<f64>,
    cfg: &'a PitchConfig,
    /// [`Search::Fit`]'s scoring: the shape's centroid in the object frame (where the planner
    /// puts the CoM) when the opening's clearance is scored.
    fit_centroid_in_object_m: Option<Vector3<f64>>,
    /// [`Search::Land`]'s scoring: the planner's model of the object (its shape at one
    /// density, [`ObjectSpec::shape_model`]) whose landings are simulated.
    land_model: Option<ObjectSpec>,
    /// The candidates are one executed throw released at different instants (the closed
    /// loop): all draw that throw's random stream (its bias, grip force and noise).
    one_stream: bool,
}

/// [`Search::Land`]: metres of objective for a candidate all of whose simulated landings fail
/// (a share of it per failed landing), more than any miss that can still go in.
const LAND_PENALTY_M: f64 = 0.05;

/// The predicted outcome of a mocked throw.
#[derive(Clone, Debug)]
struct Predicted {
    /// Horizontal miss of the CoM from the cup axis at the rim plane [m].
    miss: Vector2<f64>,
    /// Predicted CoM path.
    path: Vec<[f64; 3]>,
    /// Not rejected by the uncertainty rule (always true without it).
    safe: bool,
    /// With the fit scoring: the opening's clearance of the predicted pose at the rim [m].
    clearance: Option<f64>,
    /// With the fit scoring: the predicted outline's radius about the CoM at the rim [m].
    outline: Option<f64>,
    /// With the landing scoring, for a candidate near the target: simulated landings inside,
    /// and simulated.
    landings: Option<[usize; 2]>,
    /// What the search minimizes: the miss, plus the fit's shortfall when scored.
    score: f64,
    /// Good enough to stop: miss within the tolerance (and fitting, when scored).
    good: bool,
}

impl<'a> Evaluator<'a> {
    /// The evaluator of `search`'s candidates on trial `setup`.
    fn new(
        scene: &'a Scene,
        predictor: &'a Predictor,
        setup: &'a Setup,
        cfg: &'a PitchConfig,
        search: Search,
        seed: u64,
        reject_outside_m: Option<f64>,
    ) -> Self {
        let object = &scene.objects[setup.object_id];
        let land_model = (search == Search::Land).then(|| object.shape_model(object.mass.mass_kg));
        Self {
            scene,
            predictor,
            setup,
            mock: sims(scene, predictor).0,
            rim: setup.cup.rim_center(&cfg.cup),
            seed,
            count: 0,
            reject_outside_m,
            cfg,
            fit_centroid_in_object_m: match (&land_model, search) {
                (Some(model), _) => Some(model.mass.com_in_object_m),
                (None, Search::Fit) => Some(object.shape_centroid_in_object_m()),
                (None, _) => None,
            },
            land_model,
            one_stream: false,
        }
    }

    /// Mock `plan` and predict where it crosses the rim plane (None: the arm cannot make it,
    /// the grasp drops, or the prediction never comes down through the rim).
    fn eval(&mut self, plan: &TossPlan) -> Result<Option<Predicted>, AppError> {
        self.count += 1;
        // The executed throw's stream is `execute`'s: Rng::derive(seed, 0).
        let stream = if self.one_stream {
            0
        } else {
            self.count as u64
        };
        let mut rng = Rng::derive(self.seed, stream);
        let rec = match simulate_planned_toss(
            &self.mock,
            &self.scene.objects[self.setup.object_id],
            &self.scene.grasps[self.setup.object_id].grasps[self.setup.grasp_id],
            self.setup.force_n,
            plan.clone(),
            &mut rng,
        ) {
            Ok(r) => r,
            Err(_) => return Ok(None),
        };
        self.predict(&rec)
    }

    fn predict(&self, rec: &TossRecord) -> Result<Option<Predicted>, AppError> {
        let data = self
            .scene
            .toss_data(self.setup.object_id, self.setup.grasp_id, rec)?;
        let p = self.predictor.predict(&data)?.remove(0);
        Ok(p.crossing(self.rim.z).map(|(t, c)| {
            let miss = (c - self.rim).xy();
            // The 2σ disc around the predicted entry must lie inside the cup's opening.
            let safe = match (self.reject_outside_m, p.sigma_at(t)) {
                (Some(r), Some(sigma)) => miss.norm() + 2.0 * sigma <= r,
                _ => true,
            };
            let fitted = self
                .fit_centroid_in_object_m
                .map(|centroid| self.clearance_at(&p, t, &c, &centroid));
            let (clearance, outline) = (fitted.map(|f| f.0), fitted.map(|f| f.1));
            let (margin, tolerance) = (self.cfg.fit_margin_m, self.cfg.tolerance_m);
            let landings = match &self.land_model {
                Some(model) if miss.norm() < self.cfg.land_check_m => {
                    Some(self.landings(&p, t, model))
                }
                _ => None,
            };
            let fit_score = |cl: f64| miss.norm() + self.cfg.fit_weight * (margin - cl).max(0.0);
            let (score, good) = match (&self.land_model, landings, clearance) {
                (Some(_), Some([inside, ran]), _) => (
                    miss.norm() + LAND_PENALTY_M * (ran - inside) as f64 / ran.max(1) as f64,
                    inside == ran,
                ),
                (Some(_), None, cl) => (fit_score(cl.unwrap_or(margin)) + LAND_PENALTY_M, false),
                (None, _, Some(cl)) => (fit_score(cl), miss.norm() < tolerance && cl >= margin),
                (None, _, None) => (miss.norm(), miss.norm() < tolerance),
            };
            Predicted {
                miss,
                path: p.com_world.iter().map(|v| [v.x, v.y, v.z]).collect(),
                safe,
                clearance,
                outline,
                landings,
                score,
                good,
            }
        }))
    }

    /// [`Search::Land`]: simulate the landing of the predicted flight `p`, whose CoM passes
    /// the rim plane at `t_cross`, with the planner's `model` of the object, at the planned
    /// speed and at ± the arm's speed error σ (`exec_speed_sigma`; only the planned one when
    /// it is 0): the landings that came to rest inside, and how many ran.
    ///
    /// rapier takes over from the predicted state at the last waypoint at least
    /// [`CupConfig::lead_s`] before the crossing, as for the executed throw; past the
    /// prediction's horizon, from the last waypoint carried on as free flight (constant spin)
    /// to that instant. The object's pose is the mock frame b′ times the grasp's rotation,
    /// the model's CoM on the predicted one. A speed error ε scales
    /// the release twist, so to first order it moves the state at time t after release by
    /// ε·v₀·t (v₀ = v − g·t the release velocity), its velocity by ε·v₀, its attitude by
    /// exp(ε·ω·t) and its spin by (1 + ε).
    fn landings(
        &self,
        p: &crate::predictor::Predicted,
        t_cross: f64,
        model: &ObjectSpec,
    ) -> [usize; 2] {
        let grasp = &self.scene.grasps[self.setup.object_id].grasps[self.setup.grasp_id];
        let g = tossnet_sim::math::gravity_world();
        let t0 = t_cross - self.cfg.cup.lead_s;
        let j = p.t_s.iter().rposition(|&t| t <= t0).unwrap_or(1);
        let s = p.state(j);
        let s = if j + 1 == p.t_s.len() {
            s.carried((t0 - s.t_s).max(0.0))
        } else {
            s
        };
        let (com, v, w, q, t) = (
            s.com_world,
            s.velocity_world,
            s.angular_velocity_world,
            s.frame_world,
            s.t_s,
        );
        let v0 = v - g * t;
        let sigma = self.cfg.exec_speed_sigma;
        let errors: Vec<f64> = if sigma > 0.0 {
            self.cfg.land_sigmas.iter().map(|k| k * sigma).collect()
        } else {
            vec![0.0]
        };
        let inside = errors
            .iter()
            .filter(|&&eps| {
                let start = FlightInit {
                    com_world: com + v0 * (eps * t),
                    com_velocity_world: v + v0 * eps,
                    orientation_world: UnitQuaternion::from_scaled_axis(w * (eps * t))
                        * q
                        * grasp.object_in_gripper.rotation,
                    angular_velocity_world: w * (1.0 + eps),
                };
                land(
                    &self.scene.sim.grasp,
                    &self.cfg.cup,
                    &self.setup.cup,
                    model,
                    &start,
                )
                .inside
            })
            .count();
        [inside, errors.len()]
    }

    /// The opening's clearance of the object in its predicted pose when the CoM passes the
    /// rim plane at `t` at `com`, and the radius of its outline about the CoM. The planner
    /// knows the shape of the object (as the paper's knew its bounding box) and the grasp it
    /// chose, not its mass distribution: the object's orientation is the predicted mock frame
    /// b′ (the gripper's at release, carried with the object) times the grasp's rotation, and
    /// the CoM is put at the shape's centroid `centroid` (object frame).
    fn clearance_at(
        &self,
        p: &crate::predictor::Predicted,
        t: f64,
        com: &Vector3<f64>,
        centroid: &Vector3<f64>,
    ) -> (f64, f64) {
        let object = &self.scene.objects[self.setup.object_id];
        let grasp = &self.scene.grasps[self.setup.object_id].grasps[self.setup.grasp_id];
        let j = p
            .t_s
            .partition_point(|&tj| tj < t)
            .clamp(1, p.t_s.len() - 1);
        let (t0, t1) = (p.t_s[j - 1], p.t_s[j]);
        let u = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        let frame = p.frame_world[j - 1].slerp(&p.frame_world[j], u);
        let q = frame * grasp.object_in_gripper.rotation;
        let pose =
            nalgebra::Isometry3::from_parts(nalgebra::Translation3::from(com - q * centroid), q);
        (
            self.setup
                .cup
                .opening_clearance_m(&self.cfg.cup, object, &pose),
            tossnet_sim::cup::outline_radius_m(object, &pose, com),
        )
    }

    /// The heading that puts the TCP's own free flight over the cup for speed scale `s`.
    fn geometric_yaw(&self, s: f64) -> f64 {
        let plan = self.setup.template.aimed(0.0, s);
        let (z0, vz) = (
            plan.release_pose_world.translation.vector.z,
            plan.release_velocity_world.z,
        );
        let g = tossnet_sim::math::G_M_S2;
        let disc = (vz * vz + 2.0 * g * (z0 - self.rim.z)).max(0.0);
        let t = (vz + disc.sqrt()) / g;
        yaw_between(&tcp_ballistic(&plan, t), &self.rim)
    }
}

/// What a search found: the best throw it mocked.
#[derive(Clone, Debug)]
pub struct Found {
    /// The throw.
    pub plan: TossPlan,
    /// Its predicted miss at the rim plane [m].
    pub miss_m: f64,
    /// Its predicted miss as a horizontal vector (world x, y) [m].
    pub miss_world_m: Vector2<f64>,
    /// Its predicted clearance of the opening (fit scoring only) [m].
    pub clearance_m: Option<f64>,
    /// Its simulated landings inside, and simulated (landing scoring only).
    pub landings: Option<[usize; 2]>,
    /// What the search minimized (the miss, or the fit's score).
    pub score: f64,
    /// Its predicted CoM path [m].
    pub path: Vec<[f64; 3]>,
    /// The miss is within the tolerance.
    pub converged: bool,
}

/// Run `search` on the trial `setup` with `predictor`: the best throw found (None: no
/// candidate was both throwable and predicted to reach the rim) and the mocked throws it took.
pub fn search(
    scene: &Scene,
    predictor: &Predictor,
    cfg: &PitchConfig,
    setup: &Setup,
    search: Search,
    seed: u64,
) -> Result<(Option<Found>, usize), AppError> {
    let reject = cfg.sigma_reject.then(|| cfg.cup.inner_radius_m());
    let mut ev = Evaluator::new(scene, predictor, setup, cfg, search, seed, reject);
    let found = match search {
        Search::Bisection => bisection(&mut ev, cfg)?,
        Search::NelderMead => {
            let base = setup.template.clone();
            nelder_mead(&mut ev, cfg, &base, None)?
        }
        Search::Fit | Search::Land => fit(&mut ev, cfg)?,
    };
    Ok((found, ev.count))
}

/// Execute `plan` as planned (opening gripper, exact flight, rapier landing in the cup).
pub fn execute_plan(
    scene: &Scene,
    setup: &Setup,
    cfg: &PitchConfig,
    plan: &TossPlan,
    seed: u64,
) -> Result<LandingOutcome, String> {
    let (_, exec) = sims(scene, &Predictor::Truth);
    execute(scene, setup, &exec, cfg, plan, seed).map(|r| r.0)
}

const INFEASIBLE_M: f64 = 10.0;

/// Keep `plan` as the search's best when it is safe and scores better than the best so far.
fn keep_best(best: &mut Option<Found>, plan: &TossPlan, p: &Predicted) {
    if p.safe && best.as_ref().is_none_or(|b| p.score < b.score) {
        *best = Some(Found {
            plan: plan.clone(),
            miss_m: p.miss.norm(),
            miss_world_m: p.miss,
            clearance_m: p.clearance,
            landings: p.landings,
            score: p.score,
            path: p.path.clone(),
            converged: p.good,
        });
    }
}

fn bisection(ev: &mut Evaluator, cfg: &PitchConfig) -> Result<Option<Found>, AppError> {
    // Signed range error along the horizontal from the release to the cup.
    let along = |ev: &Evaluator, plan: &TossPlan, miss: &Vector2<f64>| {
        let from = plan.release_pose_world.translation.vector;
        (ev.rim - from).xy().normalize().dot(miss)
    };
    let mut best: Option<Found> = None;
    let (mut lo, mut hi) = (0.75, 1.35);
    let eval_at = |ev: &mut Evaluator, best: &mut Option<Found>, s: f64| {
        let plan = ev.setup.template.aimed(ev.geometric_yaw(s), s);
        let r = ev.eval(&plan)?;
        Ok::<_, AppError>(r.map(|p| {
            let a = along(ev, &plan, &p.miss);
            keep_best(best, &plan, &p);
            a
        }))
    };
    // Bracket the speed: widen an end that lands on the same side, pull in an end the arm
    // cannot throw (or that never comes down through the rim), a few times each.
    let mut f_lo = eval_at(ev, &mut best, lo)?;
    let mut f_hi = eval_at(ev, &mut best, hi)?;
    for _ in 0..4 {
        match (f_lo, f_hi) {
            (Some(a), Some(b)) if a.signum() != b.signum() => break,
            (None, _) => {
                lo = 0.5 * (lo + 1.0);
                f_lo = eval_at(ev, &mut best, lo)?;
            }
            (_, None) => {
                hi = 0.5 * (hi + 1.0);
                f_hi = eval_at(ev, &mut best, hi)?;
            }
            (Some(a), Some(_)) if a > 0.0 => {
                // Both long: slower.
                hi = lo;
                f_hi = f_lo;
                lo *= 0.85;
                f_lo = eval_at(ev, &mut best, lo)?;
            }
            _ => {
                // Both short: faster.
                lo = hi;
                f_lo = f_hi;
                hi *= 1.15;
                f_hi = eval_at(ev, &mut best, hi)?;
            }
        }
    }
    let (Some(f_lo), Some(f_hi)) = (f_lo, f_hi) else {
        return Ok(best);
    };
    if f_lo.signum() == f_hi.signum() {
        return Ok(best);
    }
    let mut f_lo = f_lo;
    while ev.count < cfg.max_mocked && !best.as_ref().is_some_and(|b| b.converged) {
        let mid = 0.5 * (lo + hi);
        let Some(f) = eval_at(ev, &mut best, mid)? else {
            break;
        };
        if f.signum() == f_lo.signum() {
            lo = mid;
            f_lo = f;
        } else {
            hi = mid;
        }
    }
    Ok(best)
}

/// A plain Nelder–Mead over two parameters: the simplex `x0`, `x0 + (d₀, 0)`, `x0 + (0, d₁)`,
/// reflection, expansion, contraction (outside or inside) and shrink, until `f` says stop or
/// `evals` evaluations. `f` gives (value, stop). Returns the simplex's best point and value.
fn nelder_mead_2d<F>(
    mut f: F,
    x0: [f64; 2],
    d: [f64; 2],
    evals: usize,
) -> Result<([f64; 2], f64), AppError>
where
    F: FnMut([f64; 2]) -> Result<(f64, bool), AppError>,
{
    let (mut count, mut stop) = (0, false);
    let mut eval = |x: [f64; 2], count: &mut usize, stop: &mut bool| {
        *count += 1;
        let (v, s) = f(x)?;
        *stop |= s;
        Ok::<f64, AppError>(v)
    };
    let mut simplex: Vec<([f64; 2], f64)> = Vec::new();
    for x in [x0, [x0[0] + d[0], x0[1]], [x0[0], x0[1] + d[1]]] {
        let v = eval(x, &mut count, &mut stop)?;
        simplex.push((x, v));
    }
    while count < evals && !stop {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let (b, g, w) = (simplex[0], simplex[1], simplex[2]);
        let c = [0.5 * (b.0[0] + g.0[0]), 0.5 * (b.0[1] + g.0[1])];
        let at = |t: f64| [c[0] + t * (w.0[0] - c[0]), c[1] + t * (w.0[1] - c[1])];
        let xr = at(-1.0);
        let fr = eval(xr, &mut count, &mut stop)?;
        if fr < b.1 {
            let xe = at(-2.0);
            let fe = eval(xe, &mut count, &mut stop)?;
            simplex[2] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < g.1 {
            simplex[2] = (xr, fr);
        } else {
            let xc = if fr < w.1 { at(-0.5) } else { at(0.5) };
            let fc = eval(xc, &mut count, &mut stop)?;
            if fc < fr.min(w.1) {
                simplex[2] = (xc, fc);
            } else {
                // Shrink toward the best.
                for vertex in simplex.iter_mut().skip(1) {
                    let x = [
                        b.0[0] + 0.5 * (vertex.0[0] - b.0[0]),
                        b.0[1] + 0.5 * (vertex.0[1] - b.0[1]),
                    ];
                    let v = eval(x, &mut count, &mut stop)?;
                    *vertex = (x, v);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    Ok(simplex[0])
}

/// Nelder–Mead on the predicted miss over (speed scale, heading) of `base`, from the geometric
/// heading at no change of speed, until a safe candidate is within the tolerance or
/// `max_count` mocked throws in all (default `cfg.max_mocked`): the best candidate by the
/// evaluator's score.
fn nelder_mead(
    ev: &mut Evaluator,
    cfg: &PitchConfig,
    base: &TossPlan,
    max_count: Option<usize>,
) -> Result<Option<Found>, AppError> {
    let max_count = max_count.unwrap_or(cfg.max_mocked);
    let mut best: Option<Found> = None;
    let x0 = [1.0, ev.geometric_yaw(1.0)];
    let evals = max_count.saturating_sub(ev.count);
    nelder_mead_2d(
        |x| {
            let plan = base.aimed(x[1], x[0]);
            Ok(match ev.eval(&plan)? {
                Some(p) => {
                    keep_best(&mut best, &plan, &p);
                    // The landing scoring is what the search minimizes; otherwise the miss.
                    let (m, good) = if ev.land_model.is_some() {
                        (p.score, p.good)
                    } else {
                        (p.miss.norm(), p.miss.norm() < cfg.tolerance_m)
                    };
                    let hit = p.safe && good;
                    // A rejected candidate counts as a miss at the cup's wall at least.
                    let v = if p.safe {
                        m
                    } else {
                        m.max(cfg.cup.inner_radius_m())
                    };
                    (v, hit)
                }
                None => (INFEASIBLE_M, false),
            })
        },
        x0,
        [0.06, 0.04],
        evals,
    )?;
    Ok(best)
}

/// [`Search::Fit`]: screen the hand's rolls and tilts with one mocked throw each (the geometric
/// heading, no change of speed), rank them by the predicted outline's radius about the CoM
/// where it passes the rim plane (how narrow the object comes down, whatever the miss), and run
/// Nelder–Mead on the miss for the `fit_tries` narrowest; the best candidate by the fit's
/// score, stopping at the first on target that fits. [`Search::Land`]: the same, with the
/// landing scoring minimized and `land_tries` orientations.
fn fit(ev: &mut Evaluator, cfg: &PitchConfig) -> Result<Option<Found>, AppError> {
    let mut best: Option<Found> = None;
    let y0 = ev.geometric_yaw(1.0);
    let template = ev.setup.template.clone();
    let turn = |roll: f64, tilt: f64| {
        let rz = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll);
        let rx = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tilt);
        template.turned_in_hand(&(rz * rx))
    };
    let mut ranked: Vec<(f64, [f64; 2])> = Vec::new();
    for &tilt in &cfg.fit_tilts_rad {
        for &roll in &cfg.fit_rolls_rad {
            let plan = turn(roll, tilt).aimed(y0, 1.0);
            if let Some(p) = ev.eval(&plan)? {
                keep_best(&mut best, &plan, &p);
                ranked.push((p.outline.unwrap_or(f64::INFINITY), [roll, tilt]));
            }
        }
    }
    ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
    let tries = if ev.land_model.is_some() {
        cfg.land_tries
    } else {
        cfg.fit_tries
    };
    for &(_, at) in ranked.iter().take(tries) {
        if best.as_ref().is_some_and(|b| b.converged) {
            break;
        }
        let budget = ev.count + cfg.max_mocked;
        if let Some(f) = nelder_mead(ev, cfg, &turn(at[0], at[1]), Some(budget))? {
            if best.as_ref().is_none_or(|b| f.score < b.score) {
                best = Some(f);
            }
        }
    }
    Ok(best)
}

/// Execute `plan` (opening gripper, exact flight, rapier landing); with the CoM path.
fn execute(
    scene: &Scene,
    setup: &Setup,
    exec: &SimConfig,
    cfg: &PitchConfig,
    plan: &TossPlan,
    seed: u64,
) -> Result<(LandingOutcome, Vec<[f64; 3]>), String> {
    let mut rng = Rng::derive(seed, 0);
    let object = &scene.objects[setup.object_id];
    let rec = simulate_planned_toss(
        exec,
        object,
        &scene.grasps[setup.object_id].grasps[setup.grasp_id],
        setup.force_n,
        plan.clone(),
        &mut rng,
    )
    .map_err(|e| e.to_string())?;
    let out = simulate_landing(&exec.grasp, &cfg.cup, &setup.cup, object, &rec.flight);
    let path = rec
        .flight
        .com_world
        .iter()
        .zip(&rec.flight.t_s)
        .take_while(|(p, _)| p.z > setup.cup.base_world.z - 0.05)
        .map(|(p, _)| [p.x, p.y, p.z])
        .collect();
    Ok((out, path))
}

/// What the search predicted for the release chosen: miss, clearance, landings.
type Prediction = (f64, Option<f64>, Option<[usize; 2]>);

fn landed(
    release_s: f64,
    predicted: Prediction,
    r: &Result<(LandingOutcome, Vec<[f64; 3]>), String>,
) -> Landed {
    let (predicted_miss_m, predicted_clearance_m, predicted_landings) = predicted;
    match r {
        Ok((o, _)) => Landed {
            release_s,
            predicted_miss_m,
            predicted_clearance_m,
            predicted_landings,
            inside: o.inside,
            entry_offset_m: o.entry_offset_m,
            reason: o.reason.clone(),
        },
        Err(e) => Landed {
            release_s,
            predicted_miss_m,
            predicted_clearance_m,
            predicted_landings,
            inside: false,
            entry_offset_m: None,
            reason: format!("the executed throw failed: {e}"),
        },
    }
}

/// The closed loop's release instant for the executed throw `executed` of the search's
/// result `found`, and the predicted miss there (None: no instant of the window could be
/// predicted; the throw is released as planned).
///
/// **Causal.** At every commandable instant t_k (the robot's period
/// [`PitchConfig::closed_step_s`], 2 ms) from −[`PitchConfig::window_s`] on, the predictor
/// sees the executed throw's streams up to t_k and predicts the crossing of the rim plane for
/// a release now. Along the throw (the horizontal direction from the release to the cup) it
/// lies d_k past the crossing the search's landings validated (`found`'s predicted miss, not
/// the cup's axis: an object that goes in off-centre is aimed where it goes in). The plan
/// says how a later release moves the crossing: S(t), the shift of the TCP's crossing for a
/// release commanded at t instead of 0, the hand carrying on at its twist of t for the
/// gripper's latency and the TCP then flying free (closed form, known before the throw).
/// So e_k = d_k − S(t_k) estimates how far past the validated crossing the executed throw
/// would come down if released as planned — what the arm's speed error did. The estimates
/// so far are averaged to ē, and the hand opens at t_k unless S(t_{k+1}) is nearer −ē than
/// S(t_k) is; at the window's end at the latest. The timing corrects the along-track
/// miss, not the sideways one. On the true flight e_k drifts by about 0.4 mm per 10 ms (the
/// CoM is not the TCP), a tenth of a period's shift.
///
/// In simulation each instant's streams come from simulating the executed motion up to that
/// instant with the executed throw's random draws (`Rng::derive(seed, 0)`, as [`execute`]):
/// the same F/T bias, grip force and noise sequence, the noise laid on the window before that
/// instant's release (a robot's one stream would share the samples of the common prefix
/// too), and the predictor runs once per instant; a robot feeds the streaming predictor once
/// and reads it at each.
pub fn closed_release(
    scene: &Scene,
    setup: &Setup,
    cfg: &PitchConfig,
    predictor: &Predictor,
    found: &Found,
    executed: &TossPlan,
    exec_seed: u64,
) -> Result<Option<(f64, f64)>, AppError> {
    let step = cfg.closed_step_s;
    let mut seen = Evaluator::new(
        scene,
        predictor,
        setup,
        cfg,
        Search::NelderMead,
        exec_seed,
        None,
    );
    seen.one_stream = true;
    let rim = seen.rim;
    let from = found.plan.release_pose_world.translation.vector;
    let u = (rim - from).xy().normalize();
    // The plan's own along-track crossing for a release commanded at t_r: the hand carries
    // on at its twist of t_r for the gripper's latency, then the TCP flies free.
    let latency_s = scene.sim.grasp.open_latency_s;
    let along_tcp = |t_r: f64| {
        let plan = found.plan.released_at(t_r);
        tcp_crossing(&plan, latency_s, rim.z).map(|c| (c - rim).xy().dot(&u))
    };
    let n = (cfg.window_s / step).round() as i64;
    let Some(a0) = along_tcp(0.0) else {
        return Ok(None);
    };
    // S(t_k): the plan's shift of the crossing for a release at t_k instead of 0; nothing to
    // correct by timing where a later release does not throw farther.
    let mut shift = Vec::with_capacity((2 * n + 1) as usize);
    for k in -n..=n {
        match along_tcp(k as f64 * step) {
            Some(a) => shift.push(a - a0),
            None => return Ok(None),
        }
    }
    if shift.windows(2).any(|w| w[1] <= w[0]) {
        return Ok(None);
    }
    // The crossing the search's landings validated, not the cup's axis: an object that
    // goes in off-centre (its outline, its bounce) is aimed where it goes in.
    let target = found.miss_world_m.dot(&u);
    let (mut sum, mut count) = (0.0, 0usize);
    let mut last = None;
    for k in -n..=n {
        let t_r = k as f64 * step;
        let Some(p) = seen.eval(&executed.released_at(t_r))? else {
            continue;
        };
        // How long the executed throw released at 0 would land, from this prediction.
        sum += p.miss.dot(&u) - target - shift[(k + n) as usize];
        count += 1;
        last = Some((t_r, p.miss.norm()));
        // Release now unless the next instant's shift is nearer the correction −mean.
        let want = -sum / count as f64;
        let here = (shift[(k + n) as usize] - want).abs();
        let next = shift.get((k + n + 1) as usize).map(|x| (x - want).abs());
        if next.is_none_or(|nx| here <= nx) {
            break;
        }
    }
    Ok(last)
}

/// Where the TCP, carried on at `plan`'s release twist for `carry_s` and then flying free,
/// comes down through the height `z` (None: it never reaches it).
fn tcp_crossing(plan: &TossPlan, carry_s: f64, z: f64) -> Option<Vector3<f64>> {
    let v = plan.release_velocity_world;
    let p = plan.release_pose_world.translation.vector + v * carry_s;
    let g = tossnet_sim::math::G_M_S2;
    // p.z + v.z t − ½ g t² = z, the later root.
    let disc = v.z * v.z + 2.0 * g * (p.z - z);
    (disc >= 0.0).then(|| {
        let t = (v.z + disc.sqrt()) / g;
        p + v * t + 0.5 * tossnet_sim::math::gravity_world() * t * t
    })
}

/// One trial for one predictor: every configured search, executed open (and closed) loop.
pub fn pitch_trial(
    scene: &Scene,
    predictor: &Predictor,
    cfg: &PitchConfig,
    setup: &Setup,
    trial: usize,
) -> Result<Vec<Pitch>, AppError> {
    let (_, exec) = sims(scene, predictor);
    let trial_seed = cfg.seed ^ ((setup.object_id as u64) << 40) ^ ((trial as u64) << 20);
    let eps = Rng::derive(trial_seed, 7).normal() * cfg.exec_speed_sigma;
    let mut out = Vec::new();
    for search in &cfg.searches {
        let start = std::time::Instant::now();
        // Every search's mocked throws draw the same sensor noise: a paired comparison, and
        // a search's results do not depend on which others run beside it.
        let (found, mocked) = self::search(scene, predictor, cfg, setup, *search, trial_seed ^ 1)?;
        let Some(found) = found else {
            let none = Landed {
                release_s: 0.0,
                predicted_miss_m: f64::NAN,
                predicted_clearance_m: None,
                predicted_landings: None,
                inside: false,
                entry_offset_m: None,
                reason: if cfg.sigma_reject {
                    "declined: no throwable candidate reached the rim with its 2σ disc inside the cup"
                        .into()
                } else {
                    "no candidate throw the arm can make was predicted to reach the rim".into()
                },
            };
            out.push(Pitch {
                object: scene.objects[setup.object_id].name.clone(),
                trial,
                predictor: predictor.name(),
                search: search.name().into(),
                mocked_throws: mocked,
                converged: false,
                exec_speed_error: eps,
                open: none.clone(),
                closed: (cfg.window_s > 0.0).then_some(none),
                wall_s: start.elapsed().as_secs_f64(),
                trace: None,
            });
            continue;
        };
        let executed = found.plan.aimed(0.0, 1.0 + eps);
        let exec_seed = trial_seed ^ 0xE8EC;
        let open_run = execute(scene, setup, &exec, cfg, &executed, exec_seed);
        let open = landed(
            0.0,
            (found.miss_m, found.clearance_m, found.landings),
            &open_run,
        );
        let closed = if cfg.window_s > 0.0 {
            let r = closed_release(scene, setup, cfg, predictor, &found, &executed, exec_seed)?;
            Some(match r {
                Some((t_r, miss)) => {
                    let run = execute(
                        scene,
                        setup,
                        &exec,
                        cfg,
                        &executed.released_at(t_r),
                        exec_seed,
                    );
                    landed(t_r, (miss, None, None), &run)
                }
                None => open.clone(),
            })
        } else {
            None
        };
        let trace = (trial < cfg.traces).then(|| Trace {
            cup_base: setup.cup.base_world.into(),
            predicted: found.path.clone(),
            executed: open_run.as_ref().map(|r| r.1.clone()).unwrap_or_default(),
        });
        out.push(Pitch {
            object: scene.objects[setup.object_id].name.clone(),
            trial,
            predictor: predictor.name(),
            search: search.name().into(),
            mocked_throws: mocked,
            converged: found.converged,
            exec_speed_error: eps,
            open,
            closed,
            wall_s: start.elapsed().as_secs_f64(),
            trace,
        });
    }
    Ok(out)
}

/// Run the experiment on every object of `scene` with every predictor (same trials for all).
pub fn pitch(
    scene: &Scene,
    predictors: &[Predictor],
    cfg: &PitchConfig,
    on_trial: &(dyn Fn() + Sync),
) -> Result<PitchReport, AppError> {
    cfg.cup.validate().map_err(AppError::Config)?;
    if cfg.window_s > 0.0 && !(cfg.closed_step_s > 0.0 && cfg.closed_step_s <= cfg.window_s) {
        return Err(AppError::Config(format!(
            "closed_step_s {} must be in (0, window_s {}]",
            cfg.closed_step_s, cfg.window_s
        )));
    }
    if cfg.trials_per_object == 0 || predictors.is_empty() || cfg.searches.is_empty() {
        return Err(AppError::Config(
            "pitching needs at least one trial, predictor and search".into(),
        ));
    }
    let jobs: Vec<(usize, usize)> = (0..scene.objects.len())
        .flat_map(|o| (0..cfg.trials_per_object).map(move |t| (o, t)))
        .collect();
    let rows: Result<Vec<Vec<Pitch>>, AppError> = jobs
        .par_iter()
        .map(|&(o, t)| {
            let setup = draw(scene, cfg, o, t)?;
            let mut rows = Vec::new();
            for p in predictors {
                rows.extend(pitch_trial(scene, p, cfg, &setup, t)?);
            }
            on_trial();
            Ok(rows)
        })
        .collect();
    let pitches: Vec<Pitch> = rows?.into_iter().flatten().collect();
    let mut rates = Vec::new();
    let mut objects: Vec<String> = scene.objects.iter().map(|o| o.name.clone()).collect();
    objects.push("all".into());
    for p in predictors {
        for s in &cfg.searches {
            for o in &objects {
                let rows: Vec<&Pitch> = pitches
                    .iter()
                    .filter(|r| r.predictor == p.name() && r.search == s.name())
                    .filter(|r| o == "all" || &r.object == o)
                    .collect();
                let open_inside = rows.iter().filter(|r| r.open.inside).count();
                let mocked: usize = rows.iter().map(|r| r.mocked_throws).sum();
                rates.push(PitchRate {
                    object: o.clone(),
                    predictor: p.name(),
                    search: s.name().into(),
                    trials: rows.len(),
                    open_inside,
                    closed_inside: (cfg.window_s > 0.0).then(|| {
                        rows.iter()
                            .filter(|r| r.closed.as_ref().is_some_and(|c| c.inside))
                            .count()
                    }),
                    mocked_per_success: mocked as f64 / open_inside as f64,
                    mocked_per_search: mocked as f64 / rows.len().max(1) as f64,
                });
            }
        }
    }
    Ok(PitchReport {
        config: cfg.clone(),
        predictors: predictors.iter().map(Predictor::label).collect(),
        pitches,
        rates,
    })
}

impl PitchReport {
    /// The success table (markdown).
    pub fn markdown(&self) -> String {
        let mut s = String::from(
            "| object | predictor | search | open loop | closed loop | mocked throws / search | / success |\n|---|---|---|---|---|---|---|\n",
        );
        for r in &self.rates {
            let pct = |k: usize| {
                format!(
                    "{k}/{} ({:.0} %)",
                    r.trials,
                    100.0 * k as f64 / r.trials.max(1) as f64
                )
            };
            s += &format!(
                "| {} | {} | {} | {} | {} | {:.1} | {:.1} |\n",
                r.object,
                r.predictor,
                r.search,
                pct(r.open_inside),
                r.closed_inside.map(pct).unwrap_or_else(|| "–".into()),
                r.mocked_per_search,
                r.mocked_per_success
            );
        }
        s
    }
}
