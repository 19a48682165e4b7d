//! Tally why sampled toss actions are rejected (tuning aid for the sampling ranges).
//! Usage: cargo run --release -p tossnet-sim --example feasibility [N]

use std::collections::BTreeMap;
use tossnet_sim::rng::Rng;
use tossnet_sim::robot::arm::Arm;
use tossnet_sim::robot::toss_plan::TossPlan;
use tossnet_sim::robot::tracking::realize;
use tossnet_sim::SimConfig;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000);
    let cfg = SimConfig::default();
    let arm = Arm::from_config(&cfg.robot);
    let mut rng = Rng::new(1);
    let mut tally: BTreeMap<String, usize> = BTreeMap::new();
    let mut ok = 0;
    for _ in 0..n {
        let plan = TossPlan::sample(&cfg.toss, &arm, &mut rng);
        match realize(&plan, &arm, &cfg.robot, cfg.grasp.dt_s, cfg.grasp.settle_s) {
            Ok(_) => ok += 1,
            Err(r) => {
                if std::env::var("VERBOSE").is_ok() {
                    let v = plan.release_velocity_world;
                    let p = plan.release_pose_world.translation.vector;
                    println!(
                        "{} | p=({:.2},{:.2},{:.2}) v=({:.2},{:.2},{:.2}) |v|={:.2}",
                        r.reason,
                        p.x,
                        p.y,
                        p.z,
                        v.x,
                        v.y,
                        v.z,
                        v.norm()
                    );
                }
                let key: String = r
                    .reason
                    .as_str()
                    .split(" at t")
                    .next()
                    .unwrap_or("")
                    .split('.')
                    .next()
                    .unwrap_or("")
                    .chars()
                    .take(48)
                    .collect();
                *tally.entry(key).or_default() += 1;
            }
        }
    }
    println!("accepted {ok}/{n}");
    for (k, v) in tally {
        println!("{v:>6}  {k}");
    }
}
