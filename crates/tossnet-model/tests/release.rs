//! The release's impulse from the F/T stream after the open command: Newton on the held object
//! through the opening recovers its flight where the clean-release model does not.

mod common;

use nalgebra::Vector3;
use tossnet_data::loader::{Subset, TossData};
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_model::baseline;
use tossnet_model::data::compensation::ToolModel;
use tossnet_model::identify::dataset::{identifier, identify_row};
use tossnet_model::identify::{release, IdentifyConfig};

#[test]
fn the_force_after_the_open_command_gives_the_flight_a_dragging_pad_leaves() {
    // Ideal sensors, and the 2F-85's slowest opening (20 mm/s): the pads stay on the object
    // longer and drag it more often. Where the object has left the hand by the end of the
    // 100 ms stream, the CoM flown on from the measured state is the true flight's at 0.3 s,
    // within 3 mm or a tenth of what the clean release (the identified object carried for
    // the latency, then free) misses by. (With ideal sensors the floor is ~2 mm, ~7 mm/s:
    // about g·dt, one physics step of support more or less around the separation tick.)
    let dir = common::tmp("release");
    let mut sim = common::sim3();
    sim.sensor = tossnet_sim::config::SensorConfig::ideal();
    sim.sensor.ft_after_s = 0.1;
    sim.grasp.open_speed_m_s = 0.02;
    let o = GenerateOptions::new(Preset::Os, 12, dir.clone())
        .with_seed(5)
        .with_shard_size(12)
        .with_sim(sim);
    generate(&o, &|| {}).unwrap();
    let data = TossData::load(&dir, Subset::All).unwrap();
    let mut id = identifier(&data, &IdentifyConfig::default());
    let tool = ToolModel::from_robot(&data.manifest.sim_config.robot);
    let latency = baseline::nominal_separation_s(&data);
    let lag = release::lowpass_time_constant_s(data.manifest.sim_config.sensor.ft_lowpass_hz);
    let j = data
        .traj_t_s
        .iter()
        .position(|&t| (t - 0.3).abs() < 1e-4)
        .unwrap();
    let g = tossnet_sim::math::gravity_world();
    let (mut checked, mut disturbed) = (0, 0);
    for i in 0..data.len() {
        let est = identify_row(&mut id, &data, i).unwrap();
        let r = baseline::sensed_release_of(&data, i);
        let imp = release::release_impulse(&data, i, &est, &r, &tool, lag, latency)
            .expect("the stream after the command");
        let truth = Vector3::from_iterator(
            data.traj_pos().row(i)[3 * j..3 * j + 3]
                .iter()
                .map(|&x| x as f64),
        );
        let clean = baseline::identified(&data, i, &mut id, true).unwrap()[j].0;
        let s = data.traj_t_s[j] as f64 - imp.t_s;
        let measured = imp.com_world + imp.com_velocity_world * s + g * (0.5 * s * s);
        let (e_measured, e_clean) = ((measured - truth).norm(), (clean - truth).norm());
        eprintln!(
            "toss {i}: left {} (end force {:.3} N), measured {:.2} mm, clean release {:.2} mm",
            imp.left(),
            imp.end_force_n,
            1e3 * e_measured,
            1e3 * e_clean
        );
        if !imp.left() {
            continue;
        }
        assert!(
            e_measured < 3e-3_f64.max(0.1 * e_clean),
            "toss {i}: measured {e_measured} m, clean {e_clean} m"
        );
        checked += 1;
        disturbed += usize::from(e_clean > 5e-3);
    }
    assert!(
        checked >= 6,
        "only {checked} of 12 left the hand within the stream"
    );
    assert!(
        disturbed >= 1,
        "no toss was disturbed: the test shows nothing"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
