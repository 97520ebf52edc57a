//! Learns a two-dimensional reach with a bump (a demonstration with a maximum in y, where the
//! critical-point layout puts kernels) and plans it to new goals, printing where each plan
//! ends and how far its largest excursion is from the straight line.
//!
//! `cargo run -p dmp-core --example reach`

use dmp_core::dmp::{learn, LearnOptions, RolloutSpec, Trajectory};

fn main() {
    let times: Vec<f64> = (0..=300).map(|i| i as f64 * 0.01).collect();
    let s: Vec<f64> = times.iter().map(|&t| t / 3.0).collect();
    let x: Vec<f64> = s
        .iter()
        .map(|&s| 0.4 * (0.5 - 0.5 * (std::f64::consts::PI * s).cos()))
        .collect();
    let y: Vec<f64> = s
        .iter()
        .map(|&s| 0.1 * (std::f64::consts::PI * s).sin() + 0.2 * s)
        .collect();
    let demo = Trajectory::new(vec!["x".into(), "y".into()], times, vec![x, y])
        .expect("a valid demonstration");
    let learned = learn(&demo, &LearnOptions::default()).expect("learnable");
    for r in &learned.report {
        println!(
            "{}: {} kernels, largest error {:.2} % of the range",
            r.name,
            r.kernels,
            100.0 * r.nde_max
        );
    }
    for goal in [[0.4, 0.2], [0.5, 0.3], [0.3, 0.1]] {
        let plan = learned
            .primitive
            .rollout(&RolloutSpec {
                goal: Some(goal.to_vec()),
                ..Default::default()
            })
            .expect("a plan");
        let end: Vec<f64> = plan.position.iter().map(|c| *c.last().unwrap()).collect();
        let peak = plan.position[1]
            .iter()
            .zip(&plan.position[0])
            .map(|(y, x)| y - x * goal[1] / goal[0])
            .fold(f64::MIN, f64::max);
        println!(
            "goal ({:.2}, {:.2}): ends at ({:.4}, {:.4}), bump {:.3} above the straight line",
            goal[0], goal[1], end[0], end[1], peak
        );
    }
}
