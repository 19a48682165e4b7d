//! `tossnet bench live`: the live path's latency on loopback — protocol-exact RTDE and RDT
//! peers replaying tosses of a dataset — beside the offline replay of the same tosses
//! (`tossnet predict`'s path: the window pushed through the real-time predictor, then
//! release), measured in the same run.

use anyhow::{bail, Result};
use std::path::Path;
use std::time::Instant;
use tossnet_data::loader::{Subset, TossData};
use tossnet_model::predict::realtime::RealtimePredictor;
use tossnet_model::predict::record::StreamRecord;
use tossnet_real::live::rdt::{RdtPeer, RdtPeerOptions};
use tossnet_real::live::rtde::{RtdePeer, RtdePeerOptions};
use tossnet_real::live::{predict_next_toss, replay_streams, FtStamp, LiveConfig};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Run `tossnet bench live`.
pub fn run(data: &Path, run: &Path, tosses: usize) -> Result<()> {
    let d = TossData::load(data, Subset::Test)?;
    if d.is_empty() || tosses == 0 {
        bail!("{}: no test tosses to replay", data.display());
    }
    let sim = d.manifest.sim_config.clone();
    let loaded = tossnet_model::predict::run::Run::load(run)?;
    let mut p = RealtimePredictor::for_run(&loaded)?;
    let (mut live, mut offline, mut worst) = (Vec::new(), Vec::new(), 0.0f64);
    for k in 0..tosses.min(d.len()) {
        let rec = StreamRecord::of_row(&d, k);
        let t0 = Instant::now();
        p.reset();
        let _ = rec.replay(&mut p);
        let reference = p.release()?.to_vec();
        offline.push(t0.elapsed().as_secs_f64());
        let (states, records, clock) = replay_streams(
            &rec,
            1000.0 + 10.0 * k as f64,
            1 << 20,
            0,
            sim.sensor.ft_rate_hz,
        );
        let robot = RtdePeer::spawn(states, RtdePeerOptions::default())?;
        let ft = RdtPeer::spawn(records, RdtPeerOptions::default())?;
        let cfg = LiveConfig {
            ft_stamp: FtStamp::Sequence,
            ft_clock: clock,
            grasp_width_m: rec.grasp_width_m.map(|w| w as f64),
            ..LiveConfig::default()
        };
        let l = predict_next_toss(
            &robot.addr.to_string(),
            &ft.addr.to_string(),
            &cfg,
            &sim,
            &mut p,
        )?;
        live.push(l.latency_s);
        for (a, b) in l.waypoints.iter().zip(&reference) {
            worst = worst.max((a.0 - b.0).norm());
        }
        drop(robot);
        let _ = ft.join();
    }
    let n = live.len();
    println!(
        "{} ({}), {n} test tosses of {} replayed over loopback RTDE + RDT:",
        loaded.name(),
        run.display(),
        data.display()
    );
    println!("| path | median [ms] |");
    println!("|---|---|");
    println!(
        "| live: last package received → predicted trajectory | {:.3} |",
        median(&mut live) * 1e3
    );
    println!(
        "| offline (`tossnet predict`): replay the window + release | {:.3} |",
        median(&mut offline) * 1e3
    );
    println!("largest live − offline waypoint difference: {worst:.2e} m (the F/T counts' 1e-6 N resolution; stamps exact only on data without F/T stamp jitter)");
    Ok(())
}
