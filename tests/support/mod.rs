//! Shared helpers of the integration tests.
#![allow(dead_code)]

use dmp_planner::dmp::Trajectory;

/// Minimum-jerk profile from 0 to 1 over normalised time `s`.
pub fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

/// A smooth multi-dimensional reach with a bump, `samples` samples over `duration` seconds.
pub fn reach(samples: usize, duration: f64, dims: usize) -> Trajectory {
    let times: Vec<f64> = (0..samples)
        .map(|k| duration * k as f64 / (samples - 1) as f64)
        .collect();
    let columns = (0..dims)
        .map(|d| {
            let amp = 0.3 + 0.1 * d as f64;
            times
                .iter()
                .map(|t| {
                    let s = t / duration;
                    0.1 * d as f64
                        + amp * min_jerk(s)
                        + 0.05 * (std::f64::consts::PI * 2.0 * s).sin() * (1.0 - s)
                })
                .collect()
        })
        .collect();
    Trajectory::new(
        (0..dims).map(|d| format!("j{}", d + 1)).collect(),
        times,
        columns,
    )
    .expect("valid trajectory")
}

/// Path of the shipped LASA data.
pub fn lasa_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/lasa")
}

/// Checks every command the simulator executed in CMD against the bridge's guard: inside the
/// joint limits (with the guard's margin), and no joint stepping further between two CMD cycles
/// of `cycle_s` than the guard allows. Returns how many commands it checked.
pub fn assert_cmd_commands_within_the_guard(
    report: &dmp_planner::krc_sim::SimReport,
    cycle_s: f64,
) -> usize {
    use dmp_planner::fri::{FriState, SafetyConfig};
    let safety = SafetyConfig::default();
    let max_step = safety.max_step(cycle_s);
    let mut prev: Option<[f32; 7]> = None;
    let mut checked = 0;
    for c in &report.seen {
        if c.state != FriState::Cmd {
            prev = None;
            continue;
        }
        checked += 1;
        safety.check_position(&c.jnt_pos).unwrap();
        if let Some(p) = prev {
            for (j, (now, before)) in c.jnt_pos.iter().zip(p).enumerate() {
                let step = (f64::from(*now) - f64::from(before)).abs();
                assert!(step <= max_step[j] + 1e-6, "joint {j} step {step}");
            }
        }
        prev = Some(c.jnt_pos);
    }
    checked
}
