//! What a trained phys-TossNet learned about the held object, against the dataset's truth:
//! per object, the median CoM error (the network's and the identification's) and the error of
//! the inertia's shape in the gripper frame, ‖Î/tr Î − I/tr I‖_F (Frobenius, trace-normalized:
//! only the shape matters to a torque-free flight), beside that of a sphere (constant spin), and
//! the median |δω| the network adds to the gripper's angular velocity.
//!
//! cargo run --release -p tossnet-model --example phys_params -- RUN DATA [test|all]

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use std::collections::BTreeMap;
use tossnet_data::loader::{Subset, TossData};
use tossnet_model::phys::flight::{AXES, COM, DW, LOG_S};
use tossnet_model::phys::train::PhysRun;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        return Err("usage: phys_params RUN DATA [test|all]".into());
    }
    let subset = match args.get(3).map(String::as_str) {
        Some("all") => Subset::All,
        _ => Subset::Test,
    };
    let run = PhysRun::load(std::path::Path::new(&args[1]))?;
    let data = TossData::load(std::path::Path::new(&args[2]), subset)?;
    let theta = run.parameters(&data)?;
    let names = data.manifest.object_names();
    let statics = tossnet_model::phys::data::identification(&data, &run.setup);
    let dim = tossnet_model::phys::data::STATIC_DIM;
    // Per object: (network CoM error, identified CoM error, inertia shape error, sphere's,
    // |δω|).
    let mut per: BTreeMap<String, [Vec<f64>; 5]> = BTreeMap::new();
    let shape = |i: &Matrix3<f64>| i / i.trace();
    for (i, th) in theta.iter().enumerate() {
        let truth = tossnet_model::identify::dataset::truth_row(&data, i);
        let c = Vector3::new(th[COM] as f64, th[COM + 1] as f64, th[COM + 2] as f64);
        let s = &statics[i * dim..];
        let c_id = Vector3::new(s[1] as f64, s[2] as f64, s[3] as f64);
        // The true inertia about the CoM in the gripper (= mock) frame at release.
        let g = data.object_in_gripper_release().row(i);
        let r = tossnet_model::data::features::quat_wxyz(&g[3..7]).to_rotation_matrix();
        let m = tossnet_model::baseline::mass_properties(&data, i);
        let i_true = r.matrix() * m.inertia_com_object_kg_m2 * r.matrix().transpose();
        let sv: Vec<f64> = (0..3).map(|k| (th[LOG_S + k] as f64).exp()).collect();
        let moments =
            Matrix3::from_diagonal(&Vector3::new(sv[1] + sv[2], sv[0] + sv[2], sv[0] + sv[1]));
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            th[AXES] as f64,
            th[AXES + 1] as f64,
            th[AXES + 2] as f64,
            th[AXES + 3] as f64,
        ));
        let ax = q.to_rotation_matrix();
        let i_pred = ax.matrix() * moments * ax.matrix().transpose();
        let e = per
            .entry(names[data.object_id().row(i)[0] as usize].clone())
            .or_default();
        e[0].push((c - truth.com_in_tcp_m).norm());
        e[1].push(if s[8] > 0.5 {
            (c_id - truth.com_in_tcp_m).norm()
        } else {
            f64::NAN
        });
        e[2].push((shape(&i_pred) - shape(&i_true)).norm());
        e[3].push((Matrix3::identity() / 3.0 - shape(&i_true)).norm());
        e[4].push(Vector3::new(th[DW] as f64, th[DW + 1] as f64, th[DW + 2] as f64).norm());
    }
    println!("| object | tosses | CoM error, network [mm] | identification [mm] | inertia shape error, network | sphere | |δω| [rad/s] |");
    println!("|---|---|---|---|---|---|---|");
    let mut all: [Vec<f64>; 5] = Default::default();
    for (name, mut v) in per {
        for k in 0..5 {
            all[k].extend(v[k].iter().copied().filter(|x| x.is_finite()));
        }
        let n = v[0].len();
        let [a, b, c, d, w] = &mut v;
        b.retain(|x| x.is_finite());
        println!(
            "| {name} | {n} | {:.2} | {:.2} | {:.3} | {:.3} | {:.3} |",
            1e3 * median(a),
            1e3 * median(b),
            median(c),
            median(d),
            median(w)
        );
    }
    let n = all[0].len();
    let [a, b, c, d, w] = &mut all;
    println!(
        "| all | {n} | {:.2} | {:.2} | {:.3} | {:.3} | {:.3} |",
        1e3 * median(a),
        1e3 * median(b),
        median(c),
        median(d),
        median(w)
    );
    Ok(())
}
