//! Probe: the cylinder's constant-acceleration carry at given in-hand settings.
//! Usage: carry_probe FRAME ITERATIONS FREQ_HZ
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3, Vector6};
use tossnet_sim::config::InHandFrame;
use tossnet_sim::grasp::in_hand::Grasp;
use tossnet_sim::math::rotation_between;
use tossnet_sim::object::ObjectLibrary;
use tossnet_sim::robot::tracking::RealizedMotion;
use tossnet_sim::robot::ToolStack;
use tossnet_sim::toss::{run_in_hand, true_ft_series};
use tossnet_sim::SimConfig;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let mut cfg = SimConfig::default();
    cfg.grasp.frame = if a[1] == "hand" {
        InHandFrame::Hand
    } else {
        InHandFrame::World
    };
    cfg.grasp.solver_iterations = a[2].parse().unwrap();
    cfg.grasp.contact_frequency_hz = a[3].parse().unwrap();
    let toml = "[[objects]]\nname = \"c\"\nset = \"seen\"\ndescription = \"c\"\n[[objects.parts]]\nshape = \"cylinder\"\nradius_m = 0.03\nhalf_height_m = 0.05\ndensity_kg_m3 = 700.0\nfriction = 0.6\n";
    let obj = ObjectLibrary::from_toml_str(toml, "t")
        .unwrap()
        .objects
        .remove(0);
    let base = Isometry3::from_parts(
        Translation3::new(0.4, 0.1, 0.5),
        rotation_between(&Vector3::z(), &(-Vector3::z())),
    );
    let dt = cfg.grasp.dt_s;
    let acc = Vector3::new(12.0, -5.0, 20.0);
    let alpha_z: f64 = a.get(4).map(|s| s.parse().unwrap()).unwrap_or(0.0);
    let n = 351;
    let mut m = RealizedMotion {
        dt_s: dt,
        t0_s: -((n - 1) as f64) * dt,
        q: vec![[0.0; 6]; n],
        qd: vec![[0.0; 6]; n],
        tcp_pose: vec![base; n],
        tcp_twist: vec![Vector6::zeros(); n],
        tcp_acceleration: vec![Vector3::zeros(); n],
        tcp_angular_acceleration: vec![Vector3::zeros(); n],
    };
    for k in 50..n {
        let t = (k - 50) as f64 * dt;
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5 * alpha_z * t * t);
        m.tcp_pose[k] = Isometry3::from_parts(
            Translation3::from(base.translation.vector + 0.5 * acc * t * t),
            turn * base.rotation,
        );
        let v = acc * t;
        m.tcp_twist[k] = Vector6::new(v.x, v.y, v.z, 0.0, 0.0, alpha_z * t);
    }
    let grasp = Grasp {
        width_m: 0.06,
        ..Grasp::across_object_x(0.04)
    };
    let tool = ToolStack::from_config(&cfg.robot);
    let run = run_in_hand(&cfg, &obj, &grasp, 60.0, m);
    let ft = true_ft_series(&tool, &obj, &run);
    for k in (50..n).step_by(25) {
        let w = &ft[k];
        let j = (ft[k] - ft[k - 1]).fixed_rows::<3>(0).norm();
        let s = &run.object[k];
        let mm = &run.motion;
        let v = mm.tcp_twist[k].fixed_rows::<3>(0).into_owned();
        let wv = mm.tcp_twist[k].fixed_rows::<3>(3).into_owned();
        let carry = v + wv.cross(&(s.com_world - mm.tcp_pose[k].translation.vector));
        println!(
            "{k}: f [{:.3} {:.3} {:.3}] jump {:.4} dv {:.3} mm/s",
            w[0],
            w[1],
            w[2],
            j,
            1e3 * (s.com_velocity_world - carry).norm()
        );
    }
    let jump = ft[150..]
        .windows(2)
        .map(|w| (w[1] - w[0]).fixed_rows::<3>(0).norm())
        .fold(0.0, f64::max);
    println!("max jump after 150: {jump:.4}");
}
