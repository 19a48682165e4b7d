//! Sample grasps for every built-in object and try a few tosses (library sanity check).
use tossnet_sim::grasp::sample_grasps;
use tossnet_sim::object::ObjectLibrary;
use tossnet_sim::rng::Rng;
use tossnet_sim::toss::simulate_toss;
use tossnet_sim::SimConfig;

fn main() {
    let lib = ObjectLibrary::builtin();
    let cfg = SimConfig::default();
    for (i, obj) in lib.objects.iter().enumerate() {
        let mut rng = Rng::new(i as u64);
        let t = std::time::Instant::now();
        match sample_grasps(obj, &cfg.grasp, &mut rng) {
            Ok(set) => {
                let dt = t.elapsed().as_secs_f64();
                let mut ok = 0;
                let mut slip = 0.0_f64;
                let mut att = 0;
                for k in 0..4 {
                    if let Ok(r) = simulate_toss(&cfg, obj, &set.grasps[k], 40.0, &mut rng) {
                        ok += 1;
                        slip = slip.max(r.slip_translation_m);
                        att += r.attempts;
                    }
                }
                println!("{:<28} {:>3} grasps / {:>5} cand {:.2}s; tosses ok {ok}/4 attempts {att} max slip {:.1} mm", obj.name, set.grasps.len(), set.candidates, dt, slip * 1e3);
            }
            Err(e) => println!("{:<28} FAIL {e}", obj.name),
        }
    }
}
