//! Trace the object in the gripper through one toss (debugging aid).
use tossnet_sim::grasp::sample_grasps;
use tossnet_sim::object::ObjectLibrary;
use tossnet_sim::rng::Rng;
use tossnet_sim::robot::toss_plan::TossPlan;
use tossnet_sim::robot::tracking::realize;
use tossnet_sim::robot::ToolStack;
use tossnet_sim::toss::run_in_hand;
use tossnet_sim::SimConfig;

fn main() {
    let name = std::env::args().nth(1).unwrap_or_else(|| "cuboid".into());
    let lib = ObjectLibrary::builtin();
    let obj = lib.get(&name).expect("object");
    let cfg = SimConfig::default();
    let ur5 = ToolStack::from_config(&cfg.robot).ur5();
    let mut rng = Rng::new(11);
    let set = sample_grasps(obj, &cfg.grasp, &mut rng).expect("grasps");
    let g = &set.grasps[0];
    println!("grasp width {:.4} object_in_gripper {:?}", g.width_m, g.object_in_gripper.translation.vector);
    let motion = loop {
        let plan = TossPlan::sample(&cfg.toss, &ur5, &mut rng);
        if let Ok(m) = realize(&plan, &ur5, &cfg.robot, cfg.grasp.dt_s, cfg.grasp.settle_s) {
            break m;
        }
    };
    {
        use tossnet_sim::grasp::InHandSim;
        let mut sim = InHandSim::new(obj, g, 40.0, &cfg.grasp, &motion.tcp_pose[0]);
        for k in 0..200 {
            sim.step(&motion.tcp_pose[0]);
            if k % 20 == 0 {
                let f = sim.finger_in_gripper();
                let rel = motion.tcp_pose[0].inverse() * sim.object_state().pose_world;
                println!("static k={k} finger ({:+.5},{:+.5},{:+.5}) tilt {:.3} deg obj ({:+.5},{:+.5},{:+.5}) grav_in_gripper {:.2?} pads {:.2?}", f.translation.x, f.translation.y, f.translation.z, f.rotation.angle().to_degrees(), rel.translation.x, rel.translation.y, rel.translation.z, (motion.tcp_pose[0].rotation.inverse() * nalgebra::Vector3::new(0.0,0.0,-1.0)).as_slice(), sim.pad_normal_forces_n());
            }
        }
    }
    let run = run_in_hand(&cfg, obj, g, 40.0, motion);
    for k in (0..run.object.len()).step_by(50).chain([run.object.len() - 1]) {
        let rel = run.motion.tcp_pose[k].inverse() * run.object[k].pose_world;
        let d = rel.translation.vector - g.object_in_gripper.translation.vector;
        let a = run.motion.tcp_acceleration[k].norm();
        println!(
            "t={:+.3} rel_disp_mm=({:+.2},{:+.2},{:+.2}) rot_deg={:.2} |a_tcp|={:.1} |v_obj|={:.2}",
            run.motion.time(k),
            d.x * 1e3,
            d.y * 1e3,
            d.z * 1e3,
            rel.rotation.angle_to(&g.object_in_gripper.rotation).to_degrees(),
            a,
            run.object[k].com_velocity_world.norm()
        );
    }
}
