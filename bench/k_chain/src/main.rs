//! FK + Jacobian of the UR5 URDF: k 0.32 against tossnet-sim's chain, same configurations.
use std::time::Instant;
use tossnet_sim::robot::arm::Arm;
use tossnet_sim::robot::chain::ArmDescription;

fn main() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../robots/ur5.urdf");
    let d = ArmDescription::from_urdf_file(urdf.as_ref(), Some("base_link"), None, [0.0; 6]).unwrap();
    let arm = Arm::from_description(&d, nalgebra::Isometry3::identity());
    assert!(!arm.has_analytic_ik());
    let chain = k::Chain::<f64>::from_urdf_file(urdf).unwrap();
    // k names its nodes by joint: tool0 hangs on the fixed joint flange-tool0.
    let tip = chain.find("flange-tool0").unwrap();
    let serial = k::SerialChain::from_end(tip);
    let n = 20000;
    let qs: Vec<[f64; 6]> = (0..n)
        .map(|i| {
            let x = i as f64 * 0.001;
            [x.sin(), (1.3 * x).cos() - 1.0, 0.7 * x.sin(), -1.5 + 0.2 * x.cos(), 0.4 * x.sin(), x.cos()]
        })
        .collect();
    let mut ours = Vec::new();
    let mut theirs = Vec::new();
    let mut worst: f64 = 0.0;
    for _rep in 0..7 {
        let t = Instant::now();
        let mut acc = 0.0;
        for q in &qs {
            let p = arm.tcp_pose(q);
            let j = arm.jacobian(q);
            acc += p.translation.vector.x + j[(0, 0)];
        }
        ours.push(t.elapsed().as_secs_f64() / n as f64);
        let t = Instant::now();
        let mut acc2 = 0.0;
        for q in &qs {
            serial.set_joint_positions_unchecked(q);
            let p = serial.update_transforms().last().copied().unwrap();
            let j = k::jacobian(&serial);
            acc2 += p.translation.vector.x + j[(0, 0)];
        }
        theirs.push(t.elapsed().as_secs_f64() / n as f64);
        worst = worst.max((acc - acc2).abs() / n as f64);
    }
    ours.sort_by(f64::total_cmp);
    theirs.sort_by(f64::total_cmp);
    println!(
        "UR5 URDF, FK + Jacobian per configuration (median of 7 x {n}): tossnet chain {:.0} ns, k 0.32 {:.0} ns, ratio {:.1}x; mean |sum difference| {worst:.1e}",
        ours[3] * 1e9,
        theirs[3] * 1e9,
        theirs[3] / ours[3]
    );
}
