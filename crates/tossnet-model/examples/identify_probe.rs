//! Residuals of the identification model with the true parameters, for one toss: where in the
//! window does the reading depart from A·φ? `cargo run --release --example identify_probe -- DATA ROW`
use nalgebra::{Matrix3, Vector3, Vector6};
use tossnet_data::loader::{Subset, TossData};
use tossnet_model::data::compensation::ToolModel;
use tossnet_model::data::features::quat_wxyz;
use tossnet_model::identify::kinematics::Smoother;
use tossnet_model::identify::regressor::{params, regressor_from_outer};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let data = TossData::load(std::path::Path::new(&a[1]), Subset::All).unwrap();
    let i: usize = a[2].parse().unwrap();
    let hw: f64 = a.get(3).map(|s| s.parse().unwrap()).unwrap_or(0.02);
    let shift: f64 = a.get(4).map(|s| s.parse().unwrap()).unwrap_or(0.0);
    let sim = &data.manifest.sim_config;
    let tool = ToolModel::from_robot(&sim.robot);
    let v3 = |x: [f64; 3]| Vector3::new(x[0], x[1], x[2]);
    let s = v3(tool.sensor_in_tcp_m);
    let tool_phi = params(
        tool.mass_kg,
        &(v3(tool.com_in_tcp_m) - s),
        &tool.inertia_com(),
    );
    let g = data.object_in_gripper_release().row(i);
    let f = |x: &[f32]| Vector3::new(x[0] as f64, x[1] as f64, x[2] as f64);
    let rg = quat_wxyz(&g[3..7]);
    let com_tcp = f(&g[..3]) + rg * f(data.com_in_object_m().row(i));
    let io: Vec<f64> = data
        .inertia_com_object_kg_m2()
        .row(i)
        .iter()
        .map(|&x| x as f64)
        .collect();
    let ic = rg.to_rotation_matrix()
        * Matrix3::from_row_slice(&io)
        * rg.to_rotation_matrix().transpose();
    let m = data.mass_kg().row(i)[0] as f64;
    let obj_phi = params(m, &(com_tcp - s), &ic);
    let delay = shift;
    let mut sm = Smoother::new(
        hw,
        delay,
        0.0,
        sim.sensor.robot_rate_hz,
        sim.sensor.ft_rate_hz,
        s,
    );
    let (rt, rp, rw) = (
        data.robot_t_s().row(i),
        data.robot_pose().row(i),
        data.robot_twist().row(i),
    );
    let (ft, fw) = (data.ft_t_s().row(i), data.ft_wrench().row(i));
    let (mut nr, mut nf) = (0, 0);
    println!("t_s  |res_f| N  |res_t| mNm   |obj f| N   |a-g|");
    let mut sum = nalgebra::Vector6::<f64>::zeros();
    for k in 0..rt.len() {
        let t = rt[k] as f64 + delay;
        while nr < rt.len() && (rt[nr] as f64) <= t + 2.0 * hw {
            let q = quat_wxyz(&rp[7 * nr + 3..7 * nr + 7]);
            sm.push_robot(rt[nr] as f64, &q, &f(&rw[6 * nr..]), &f(&rw[6 * nr + 3..]));
            nr += 1;
        }
        while nf < ft.len() && (ft[nf] as f64) <= t + 2.0 * hw {
            sm.push_ft(
                ft[nf] as f64,
                &Vector6::from_fn(|j, _| fw[6 * nf + j] as f64),
            );
            nf += 1;
        }
        let Some((mo, y)) = sm.at(t) else { continue };
        sm.forget_before(t);
        let a = regressor_from_outer(&mo.a_minus_g, &mo.alpha, &mo.w_outer);
        let res = -y - a * tool_phi - a * obj_phi;
        sum += res.abs();
        let objf = (a * obj_phi).fixed_rows::<3>(0).norm();
        if k % 25 == 0 || res.fixed_rows::<3>(0).norm() > 0.05 {
            println!(
                "{:.4} {:.4} {:.3} {:.3} {:.2}  {:.3} {:.3} {:.3}",
                t,
                res.fixed_rows::<3>(0).norm(),
                1e3 * res.fixed_rows::<3>(3).norm(),
                objf,
                mo.a_minus_g.norm(),
                1e3 * res[3],
                1e3 * res[4],
                1e3 * res[5]
            );
        }
    }
    println!(
        "mean |res| {:.4} {:.4} {:.4} N  {:.3} {:.3} {:.3} mNm",
        sum[0] / rt.len() as f64,
        sum[1] / rt.len() as f64,
        sum[2] / rt.len() as f64,
        1e3 * sum[3] / rt.len() as f64,
        1e3 * sum[4] / rt.len() as f64,
        1e3 * sum[5] / rt.len() as f64
    );
}
