//! `dmp-planner krc-sim`: the simulator as a process, for trying the bridge by hand.

use super::{human_guided_reach, KrcSim, Playback, SimConfig};
use anyhow::Context;
use clap::Args;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Options of `krc-sim`. Everything else (faults, supervision, quality model) comes from
/// `--config`, a JSON [`SimConfig`]; flags override it.
#[derive(Debug, Args)]
pub struct KrcSimArgs {
    /// JSON file with a full or partial simulator configuration.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Where the bridge listens.
    #[arg(long, default_value = "127.0.0.1:49938")]
    pub remote: SocketAddr,
    /// The simulator's own address.
    #[arg(long, default_value = "127.0.0.1:0")]
    pub bind: SocketAddr,
    /// Cycle in milliseconds (1-100).
    #[arg(long, default_value_t = 2.0)]
    pub cycle_ms: f64,
    /// Call friStart this many milliseconds after friOpen.
    #[arg(long)]
    pub start_after_ms: Option<f64>,
    /// Play this `t,j1..j7` CSV back in monitor mode, `--playback-after-ms` after start.
    #[arg(long)]
    pub playback: Option<PathBuf>,
    #[arg(long, default_value_t = 1000.0)]
    pub playback_after_ms: f64,
    /// Write a generated human-guided reach to this CSV file and exit.
    #[arg(long)]
    pub write_demo: Option<PathBuf>,
    /// Stop after this many seconds (default: run until interrupted).
    #[arg(long)]
    pub duration_s: Option<f64>,
}

pub fn run(args: KrcSimArgs) -> anyhow::Result<()> {
    let mut cfg: SimConfig = match &args.config {
        Some(p) => serde_json::from_str(
            &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        )
        .with_context(|| format!("parsing {}", p.display()))?,
        None => SimConfig::default(),
    };
    if let Some(out) = &args.write_demo {
        let start = cfg.initial_joints;
        let goal = [0.5, 0.7, -0.2, -0.7, 0.3, 0.3, 0.4];
        let demo = human_guided_reach(start, goal, 2.0, 0.5, 2e-4, 0.002);
        std::fs::write(out, demo.to_csv()).with_context(|| format!("writing {}", out.display()))?;
        eprintln!("wrote {} samples to {}", demo.times.len(), out.display());
        return Ok(());
    }
    cfg.remote = args.remote;
    cfg.bind = args.bind;
    cfg.cycle_s = args.cycle_ms / 1000.0;
    if let Some(ms) = args.start_after_ms {
        cfg.start_after_cycles = Some((ms / args.cycle_ms).round() as u64);
    }
    let playback = args
        .playback
        .as_ref()
        .map(|p| Playback::from_csv(p).with_context(|| format!("playback {}", p.display())))
        .transpose()?;
    let sim = KrcSim::spawn(cfg)?;
    let handle = sim.handle();
    eprintln!(
        "krc-sim on {} sending to {} every {} ms",
        sim.local_addr(),
        args.remote,
        args.cycle_ms
    );
    let started = Instant::now();
    let mut playback = playback;
    loop {
        std::thread::sleep(Duration::from_secs(1));
        let elapsed = started.elapsed().as_secs_f64();
        if elapsed * 1000.0 >= args.playback_after_ms {
            if let Some(p) = playback.take() {
                handle.start_playback(p);
            }
        }
        let r = handle.report();
        eprintln!(
            "t={elapsed:.0}s state={} joints={:?} commands={} misses={} interpolation errors={} rejected={}",
            r.state.as_str(),
            r.joints.map(|v| (v * 1000.0).round() / 1000.0),
            r.seen.len(),
            r.miss_counter,
            r.interpolation_errors(),
            r.rejected.total()
        );
        if args.duration_s.is_some_and(|d| elapsed >= d) || sim.finished() {
            break;
        }
    }
    let r = sim.stop();
    let errors = r.counter_errors();
    eprintln!(
        "stopped after {} cycles; counter errors: {}",
        r.cycles,
        errors.len()
    );
    Ok(())
}
