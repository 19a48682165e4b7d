//! Simulate single tosses of one object and print what happened (debugging aid).
//! Usage: cargo run --release -p tossnet-sim --example toss_one [OBJECT] [N]
use tossnet_sim::grasp::sample_grasps;
use tossnet_sim::object::ObjectLibrary;
use tossnet_sim::rng::Rng;
use tossnet_sim::toss::simulate_toss;
use tossnet_sim::SimConfig;

fn main() {
    let name = std::env::args().nth(1).unwrap_or_else(|| "cuboid".into());
    let n: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let lib = ObjectLibrary::builtin();
    let obj = lib.get(&name).expect("object");
    let cfg = SimConfig::default();
    let mut rng = Rng::new(11);
    let t = std::time::Instant::now();
    let set = sample_grasps(obj, &cfg.grasp, &mut rng).expect("grasps");
    println!(
        "{} grasps from {} candidates in {:.2} s",
        set.grasps.len(),
        set.candidates,
        t.elapsed().as_secs_f64()
    );
    for i in 0..n {
        let g = &set.grasps[i % set.grasps.len()];
        let t = std::time::Instant::now();
        match simulate_toss(&cfg, obj, g, 40.0, &mut rng) {
            Ok(r) => println!(
                "toss {i}: {:.1} ms, attempts {}, slip {:.2} mm / {:.2} deg, |v| {:.2} m/s, |w| {:.2} rad/s, landed {:?}, ft[last] {:.2?}",
                t.elapsed().as_secs_f64() * 1e3,
                r.attempts,
                r.slip_translation_m * 1e3,
                r.slip_rotation_rad.to_degrees(),
                r.release.com_velocity_world.norm(),
                r.release.angular_velocity_world.norm(),
                r.flight.landing.map(|l| l.t_s),
                r.ft.last().unwrap()
            ),
            Err(e) => println!("toss {i}: {e}"),
        }
    }
}
