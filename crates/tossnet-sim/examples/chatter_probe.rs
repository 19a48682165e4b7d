//! Where does F/T chatter come from? Simulates one toss of OBJECT (seed SEED) step by step and
//! prints each tick whose object force m·a jumps by more than 5 N, with the solver's contact
//! points on each pad, the pads' normal forces and the object's position in the hand.
//! Usage: cargo run --release -p tossnet-sim --example chatter_probe [OBJECT] [SEED] [GRIP_N]
use tossnet_sim::grasp::{sample_grasps, InHandSim};
use tossnet_sim::object::ObjectLibrary;
use tossnet_sim::rng::Rng;
use tossnet_sim::robot::arm::Arm;
use tossnet_sim::robot::toss_plan::TossPlan;
use tossnet_sim::robot::tracking::realize;
use tossnet_sim::SimConfig;

fn main() {
    let arg = |i: usize| std::env::args().nth(i);
    let name = arg(1).unwrap_or_else(|| "cylinder_wood".into());
    let seed: u64 = arg(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let grip: f64 = arg(3).and_then(|s| s.parse().ok()).unwrap_or(40.0);
    let lib = ObjectLibrary::builtin();
    let obj = lib.get(&name).expect("object");
    let cfg = SimConfig::default();
    let mut rng = Rng::new(seed);
    let set = sample_grasps(obj, &cfg.grasp, &mut rng).expect("grasps");
    let arm = Arm::from_config(&cfg.robot);
    let motion = loop {
        let plan = TossPlan::sample(&cfg.toss, &arm, &mut rng);
        if let Ok(m) = realize(&plan, &arm, &cfg.robot, cfg.grasp.dt_s, cfg.grasp.settle_s) {
            break m;
        }
    };
    let mut sim = InHandSim::new(obj, &set.grasps[0], grip, &cfg.grasp, &motion.tcp_pose[0]);
    let dt = motion.dt_s;
    let mut prev_v = sim.object_state().com_velocity_world;
    let mut prev_a: Option<nalgebra::Vector3<f64>> = None;
    let mut jumps = 0;
    for k in 1..motion.len() {
        sim.step_with_twist(&motion.tcp_pose[k], &motion.tcp_twist[k]);
        let s = sim.object_state();
        let a = (s.com_velocity_world - prev_v) / dt;
        if let Some(pa) = prev_a {
            let jump = (a - pa).norm() * obj.mass.mass_kg;
            if jump > 5.0 {
                jumps += 1;
                let rel = motion.tcp_pose[k].inverse() * s.pose_world;
                println!(
                    "t = {:+.3} s: Δ(m·a) {jump:6.1} N, contact points {:?}, pad forces {:.1?} N, CoM in hand {:.5?} m",
                    motion.time(k),
                    sim.pad_contact_points(),
                    sim.pad_normal_forces_n(),
                    rel.translation.vector.as_slice()
                );
            }
        }
        (prev_v, prev_a) = (s.com_velocity_world, Some(a));
    }
    println!("{jumps} of {} ticks with |Δ(m·a)| > 5 N", motion.len());
}
