//! Where the time of one toss goes (planning/IK, rapier, sensors+flight).
use std::time::Instant;
use tossnet_sim::grasp::sample_grasps;
use tossnet_sim::object::ObjectLibrary;
use tossnet_sim::rng::Rng;
use tossnet_sim::robot::toss_plan::TossPlan;
use tossnet_sim::robot::tracking::realize;
use tossnet_sim::robot::ToolStack;
use tossnet_sim::toss::{run_in_hand, simulate_toss};
use tossnet_sim::SimConfig;

fn main() {
    let lib = ObjectLibrary::builtin();
    let obj = lib.get("cuboid").unwrap();
    let cfg = SimConfig::default();
    let ur5 = ToolStack::from_config(&cfg.robot).ur5();
    let mut rng = Rng::new(3);
    let set = sample_grasps(obj, &cfg.grasp, &mut rng).unwrap();
    let n = 30;
    let (mut t_plan, mut t_rapier, mut t_total) = (0.0, 0.0, 0.0);
    let mut ok = 0;
    for i in 0..n {
        let t = Instant::now();
        let plan = TossPlan::sample(&cfg.toss, &ur5, &mut rng);
        let r = realize(&plan, &ur5, &cfg.robot, cfg.grasp.dt_s, cfg.grasp.settle_s);
        t_plan += t.elapsed().as_secs_f64();
        if let Ok(m) = r {
            ok += 1;
            let t = Instant::now();
            let _ = run_in_hand(&cfg, obj, &set.grasps[i % set.grasps.len()], 40.0, m);
            t_rapier += t.elapsed().as_secs_f64();
        }
        let t = Instant::now();
        let _ = simulate_toss(&cfg, obj, &set.grasps[0], 40.0, &mut rng);
        t_total += t.elapsed().as_secs_f64();
    }
    println!(
        "per plan attempt {:.2} ms; rapier per accepted toss {:.2} ms; full toss {:.2} ms",
        t_plan / n as f64 * 1e3,
        t_rapier / ok as f64 * 1e3,
        t_total / n as f64 * 1e3
    );
}
