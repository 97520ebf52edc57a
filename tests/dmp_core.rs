//! Tests that fail if the DMP math is wrong.

mod support;

use dmp_planner::dmp::forcing::{phases, unit_grid, ForcingTerm};
use dmp_planner::dmp::layout::kernels;
use dmp_planner::dmp::quaternion::{self, learn_orientation};
use dmp_planner::dmp::regression::fit;
use dmp_planner::dmp::*;
use nalgebra::{UnitQuaternion, Vector3};
use support::{min_jerk, reach};

/// Two ways of learning that a test checks alike: equally spaced kernels fitted by least squares,
/// and optimized kernels fitted by locally weighted regression.
const EQUAL_LS_AND_OPTIMIZED_LWR: [(LayoutKind, RegressionKind); 2] = [
    (LayoutKind::Equal, RegressionKind::Ls),
    (LayoutKind::Optimized, RegressionKind::Lwr),
];

fn opts(layout: LayoutKind, regression: RegressionKind, n: usize) -> LearnOptions {
    LearnOptions {
        layout,
        regression,
        kernels: KernelCount::Fixed(n),
        ..Default::default()
    }
}

/// The primitive learned from `demo` with `n` equally spaced kernels by least squares.
fn equal_ls_primitive(demo: &Trajectory, n: usize) -> Primitive {
    learn(demo, &opts(LayoutKind::Equal, RegressionKind::Ls, n))
        .unwrap()
        .primitive
}

/// The default learning options with 40 kernels.
fn forty_kernels() -> LearnOptions {
    LearnOptions {
        kernels: KernelCount::Fixed(40),
        ..Default::default()
    }
}

/// A Cartesian demonstration made of the 3-dimensional `reach` (its columns the position), the
/// hand turned along it by `orientation` of the position.
fn cartesian_reach(orientation: impl Fn(&Vector3<f64>) -> UnitQuaternion<f64>) -> CartesianDemo {
    let demo = reach(500, 1.0, 3);
    let poses = (0..demo.len())
        .map(|k| {
            let position = Vector3::new(demo.columns[0][k], demo.columns[1][k], demo.columns[2][k]);
            Pose {
                orientation: orientation(&position),
                position,
            }
        })
        .collect();
    CartesianDemo {
        times: demo.times,
        poses,
    }
}

#[test]
fn least_squares_recovers_known_weights() {
    let phase = PhaseSystem::default();
    for layout in [
        LayoutKind::Equal,
        LayoutKind::Optimized,
        LayoutKind::EqualPhase,
    ] {
        let k = kernels(
            layout,
            25,
            &[0.3, 0.55],
            &LayoutParams::default_for(RegressionKind::Ls),
            &phase,
        )
        .unwrap();
        let weights: Vec<f64> = (0..25).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        let term = ForcingTerm {
            kernels: k.clone(),
            weights: weights.clone(),
        };
        let s = unit_grid(1000);
        let x = phases(&s, &phase);
        let amplitude = 0.7;
        let target = term.values(&s, &x, amplitude);
        let learned = fit(
            RegressionKind::Ls,
            &k.rows(&s),
            &x,
            amplitude,
            &target,
            1e-14,
        )
        .unwrap();
        for (a, b) in learned.iter().zip(&weights) {
            assert!((a - b).abs() < 1e-5, "{layout}: learned {a}, true {b}");
        }
    }
}

#[test]
fn a_trajectory_made_by_a_dmp_is_reproduced_by_learning() {
    // Generate with known weights, learn it back, reproduce it.
    let demo = reach(800, 2.0, 3);
    let learned = learn(&demo, &opts(LayoutKind::Equal, RegressionKind::Ls, 30)).unwrap();
    let mut generator = learned.primitive.clone();
    for (d, dim) in generator.dims.iter_mut().enumerate() {
        for (i, w) in dim.forcing.weights.iter_mut().enumerate() {
            *w += 0.3 * ((i + d) as f64).sin();
        }
    }
    let generated = generator.rollout(&RolloutSpec::default()).unwrap();
    let traj = Trajectory::new(
        generated.names.clone(),
        generated.times.clone(),
        generated.position.clone(),
    )
    .unwrap();
    let relearned = learn(&traj, &opts(LayoutKind::Equal, RegressionKind::Ls, 30)).unwrap();
    for r in &relearned.report {
        assert!(r.nde_max < 1e-3, "{}: NDE {}", r.name, r.nde_max);
    }
}

#[test]
fn reproduction_on_the_demonstrations_own_samples_has_no_integration_error() {
    // With as many kernels as the data allow, what is left is regression error only.
    let demo = reach(400, 1.0, 2);
    let a = learn(&demo, &opts(LayoutKind::Equal, RegressionKind::Ls, 30)).unwrap();
    let b = learn(&demo, &opts(LayoutKind::Equal, RegressionKind::Ls, 120)).unwrap();
    for (ra, rb) in a.report.iter().zip(&b.report) {
        assert!(rb.nde_max < ra.nde_max);
        assert!(rb.nde_max < 1e-4, "{}", rb.nde_max);
    }
}

#[test]
fn a_new_goal_is_reached() {
    let demo = reach(1000, 1.5, 7);
    for (layout, regression) in EQUAL_LS_AND_OPTIMIZED_LWR {
        let learned = learn(&demo, &opts(layout, regression, 40)).unwrap();
        let p = &learned.primitive;
        let start: Vec<f64> = p.start().iter().map(|v| v - 0.1).collect();
        let goal: Vec<f64> = p
            .goal()
            .iter()
            .enumerate()
            .map(|(i, g)| g + 0.2 + 0.05 * i as f64)
            .collect();
        let r = two_second_rollout(p, GoalScaling::Paper, Some(&start), Some(&goal));
        for d in 0..7 {
            let end = *r.position[d].last().unwrap();
            let movement = (goal[d] - start[d]).abs();
            assert!(
                (end - goal[d]).abs() < 1e-3 * movement,
                "{layout}/{regression} dim {d}: end {end}, goal {}",
                goal[d]
            );
            assert!((r.position[d][0] - start[d]).abs() < 1e-12);
        }
        assert!((r.times.last().unwrap() - 2.0).abs() < 1e-12);
    }
}

#[test]
fn temporal_scaling_keeps_the_path() {
    let demo = reach(500, 1.0, 2);
    let p = equal_ls_primitive(&demo, 30);
    // The same number of steps over three times the duration.
    let over = |duration: f64, dt: f64| {
        p.rollout(&RolloutSpec {
            duration: Some(duration),
            dt: Some(dt),
            ..Default::default()
        })
        .unwrap()
    };
    let (fast, slow) = (over(1.0, 0.01), over(3.0, 0.03));
    assert_eq!(fast.times.len(), slow.times.len());
    for d in 0..2 {
        for k in 0..fast.times.len() {
            assert!((fast.position[d][k] - slow.position[d][k]).abs() < 1e-9);
            assert!((fast.velocity[d][k] - 3.0 * slow.velocity[d][k]).abs() < 1e-7);
        }
    }
}

#[test]
fn a_movement_that_returns_to_its_start_is_reproduced_and_its_goal_can_move() {
    // Out and back: g = y0, the x (g - y0) factor of eq. 2 would wipe the forcing term out.
    let n = 600;
    let times: Vec<f64> = (0..n).map(|k| k as f64 / (n - 1) as f64).collect();
    let y: Vec<f64> = times
        .iter()
        .map(|t| 0.8 * (std::f64::consts::PI * t).sin().powi(2))
        .collect();
    let demo = Trajectory::new(vec!["elbow".into()], times, vec![y]).unwrap();
    let learned = learn(&demo, &opts(LayoutKind::Equal, RegressionKind::Ls, 30)).unwrap();
    let report = &learned.report[0];
    assert_eq!(report.normaliser, Normaliser::RangeOfMotion);
    assert!(report.nde_max < 0.01, "NDE {}", report.nde_max);
    assert!(matches!(
        learned.primitive.dims[0].amplitude,
        Amplitude::RangeOfMotion { .. }
    ));
    // Move the goal by 10 % of the range: no blow-up, the shape keeps its size, the goal is reached.
    let r = learned
        .primitive
        .rollout(&RolloutSpec {
            goal: Some(vec![0.08]),
            ..Default::default()
        })
        .unwrap();
    let peak = r.position[0]
        .iter()
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(peak > 0.75 && peak < 0.95, "peak {peak}");
    assert!((r.position[0].last().unwrap() - 0.08).abs() < 1e-3);
}

#[test]
fn orientation_stays_on_the_unit_sphere_and_reaches_a_new_goal() {
    let n = 800;
    let duration = 1.6;
    let times: Vec<f64> = (0..n)
        .map(|k| duration * k as f64 / (n - 1) as f64)
        .collect();
    let axis_a = Vector3::new(0.2, 0.9, 0.3).normalize();
    let axis_b = Vector3::new(-0.5, 0.1, 0.8).normalize();
    let q: Vec<UnitQuaternion<f64>> = times
        .iter()
        .map(|t| {
            let s = t / duration;
            UnitQuaternion::from_scaled_axis(axis_a * 1.2 * min_jerk(s))
                * UnitQuaternion::from_scaled_axis(axis_b * 0.4 * (std::f64::consts::PI * s).sin())
        })
        .collect();
    let o = forty_kernels();
    let learned = learn_orientation(&times, &q, &o).unwrap();
    assert!(learned.nde.max < 0.01, "angular NDE {}", learned.nde.max);
    let goal = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.6, 0.9));
    let grid = TimeGrid::new(2.0, 0.002).unwrap();
    let r = learned.primitive.rollout_in(
        &quaternion::OrientationSpec {
            opts: o,
            demo_duration: duration,
            start: None,
            goal: Some(goal),
            grid,
            substeps: 1,
        },
        &quaternion::OrientationMemo::default(),
    );
    for qk in &r.orientation {
        assert!((qk.into_inner().norm() - 1.0).abs() < 1e-12);
    }
    let end = r.orientation.last().unwrap();
    assert!(
        end.angle_to(&goal) < 1e-3,
        "ends {} rad from the goal",
        end.angle_to(&goal)
    );
}

#[test]
fn cartesian_primitive_learns_and_plans_a_pose() {
    let cart = cartesian_reach(|p| UnitQuaternion::from_euler_angles(0.3 * p.x, 0.1, -0.2 * p.z));
    let o = forty_kernels();
    let learned = learn_cartesian(&cart, &o).unwrap();
    assert_eq!(learned.report.len(), 4);
    assert!(
        learned.report.iter().all(|r| r.nde_max < 0.01),
        "{:?}",
        learned.report
    );
    let mut goal = learned.primitive.goal();
    goal.position.x += 0.1;
    let r = learned
        .primitive
        .rollout(None, Some(goal), None, Some(0.01))
        .unwrap();
    let end = r.poses.last().unwrap();
    assert!(
        (end.position - goal.position).norm() < 1e-3,
        "{} {} {:?}",
        end.position,
        goal.position,
        r.times.last()
    );
}

/// RK4 where every stage reads the forcing term (the phase) one step ahead, as a popular library
/// does: the accuracy the closed-form phase avoids losing.
fn rk4_with_phase_one_step_ahead(p: &Primitive, steps: usize) -> Vec<f64> {
    let d = &p.dims[0];
    let tau = p.duration;
    let h = tau / steps as f64;
    let s = unit_grid(steps + 1);
    let x = phases(&s, &p.phase);
    let f = d.forcing_values(&s, &x, d.start, d.goal);
    let sys = p.system;
    let (mut y, mut z) = (d.start, tau * d.start_velocity);
    let deriv = |y: f64, z: f64, f: f64| (z / tau, (sys.spring(d.goal, y, z) + f) / tau);
    let mut out = vec![y];
    for k in 0..steps {
        let fa = f[k + 1];
        let (k1y, k1z) = deriv(y, z, fa);
        let (k2y, k2z) = deriv(y + 0.5 * h * k1y, z + 0.5 * h * k1z, fa);
        let (k3y, k3z) = deriv(y + 0.5 * h * k2y, z + 0.5 * h * k2z, fa);
        let (k4y, k4z) = deriv(y + h * k3y, z + h * k3z, fa);
        y += h / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y);
        z += h / 6.0 * (k1z + 2.0 * k2z + 2.0 * k3z + k4z);
        out.push(y);
    }
    out
}

#[test]
fn rk4_reads_the_phase_at_every_stage_time() {
    let demo = reach(1000, 1.0, 1);
    let p = equal_ls_primitive(&demo, 30);
    let rk4 = |steps: usize| {
        p.rollout(&RolloutSpec {
            dt: Some(1.0 / steps as f64),
            integrator: Integrator::Rk4,
            start_velocity: Some(vec![p.dims[0].start_velocity]),
            ..Default::default()
        })
        .unwrap()
        .position[0]
            .clone()
    };
    let reference = rk4(12800);
    let error = |path: &[f64], steps: usize| {
        path.iter()
            .enumerate()
            .map(|(k, y)| (y - reference[k * 12800 / steps]).abs())
            .fold(0.0, f64::max)
    };
    let e100 = error(&rk4(100), 100);
    let e200 = error(&rk4(200), 200);
    let stale = error(&rk4_with_phase_one_step_ahead(&p, 100), 100);
    // Fourth order: halving the step divides the error by about 16.
    assert!(e100 / e200 > 10.0, "order ratio {}", e100 / e200);
    assert!(
        stale / e100 > 5.0,
        "stale phase error {stale}, closed form {e100}"
    );
}

#[test]
fn rollout_refuses_inconsistent_requests() {
    let p = equal_ls_primitive(&reach(100, 1.0, 2), 10);
    assert!(matches!(
        p.rollout(&RolloutSpec {
            goal: Some(vec![1.0]),
            ..Default::default()
        }),
        Err(DmpError::Inconsistent(_))
    ));
    assert!(p
        .rollout(&RolloutSpec {
            duration: Some(-1.0),
            ..Default::default()
        })
        .is_err());
    assert!(p
        .rollout(&RolloutSpec {
            dt: Some(f64::NAN),
            ..Default::default()
        })
        .is_err());
    assert!(p
        .rollout(&RolloutSpec {
            start: Some(vec![f64::INFINITY, 0.0]),
            ..Default::default()
        })
        .is_err());
    assert!(learn(
        &reach(100, 1.0, 2),
        &opts(LayoutKind::Equal, RegressionKind::Ls, 80)
    )
    .is_err());
}

#[test]
fn primitives_round_trip_through_json() {
    let learned = learn(
        &reach(300, 1.0, 2),
        &opts(LayoutKind::Optimized, RegressionKind::Lwr, 20),
    )
    .unwrap();
    let text = serde_json::to_string(&learned.primitive).unwrap();
    let back: Primitive = serde_json::from_str(&text).unwrap();
    assert_eq!(back, learned.primitive);
    assert_eq!(
        back.rollout(&RolloutSpec::default()).unwrap(),
        learned.primitive.rollout(&RolloutSpec::default()).unwrap()
    );
}

#[test]
fn fitting_weights_alone_gives_the_primitive_learning_gives() {
    let demo = reach(400, 1.0, 3);
    for (layout, regression) in EQUAL_LS_AND_OPTIMIZED_LWR {
        let o = opts(layout, regression, 25);
        assert_eq!(
            fit_weights(&demo, &o).unwrap(),
            learn(&demo, &o).unwrap().primitive
        );
    }
}

#[test]
fn a_remembered_forcing_profile_gives_the_same_rollout_as_a_fresh_one() {
    let p = equal_ls_primitive(&reach(500, 1.0, 3), 25);
    let spec = |dt: f64| RolloutSpec {
        dt: Some(dt),
        goal: Some(vec![0.5, 0.6, 0.7]),
        ..Default::default()
    };
    let memo = RolloutMemo::default();
    let first = p.rollout_in(&spec(0.01), &memo).unwrap();
    let other = p.rollout_in(&spec(0.004), &memo).unwrap();
    assert_ne!(first.times.len(), other.times.len());
    // Same grid again: served from the memo, and what a rollout without one computes.
    assert_eq!(p.rollout_in(&spec(0.01), &memo).unwrap(), first);
    assert_eq!(p.rollout(&spec(0.01)).unwrap(), first);
    assert_eq!(p.rollout(&spec(0.004)).unwrap(), other);
    // The memo is beside the primitive, not in it: the primitive is plain data, compared and
    // cloned whole.
    let mut changed = p.clone();
    assert_eq!(changed, p);
    changed.duration *= 2.0;
    assert_ne!(changed, p);
}

/// A learned 7-dimensional reach and a start and goal moved by several times the demonstrated
/// displacement of some dimensions.
fn moved_reach() -> (Primitive, Vec<f64>, Vec<f64>) {
    let demo = reach(1000, 1.5, 7);
    let p = equal_ls_primitive(&demo, 40);
    let start: Vec<f64> = p.start().iter().map(|v| v - 0.1).collect();
    let goal: Vec<f64> = p
        .goal()
        .iter()
        .enumerate()
        .map(|(i, g)| g + 0.6 - 0.2 * i as f64)
        .collect();
    (p, start, goal)
}

/// A 2 s rollout of `p` at 1 ms from `start` to `goal` (the demonstrated ones where `None`),
/// generalised the `generalisation` way.
fn two_second_rollout(
    p: &Primitive,
    generalisation: GoalScaling,
    start: Option<&[f64]>,
    goal: Option<&[f64]>,
) -> Rollout {
    p.rollout(&RolloutSpec {
        start: start.map(<[f64]>::to_vec),
        goal: goal.map(<[f64]>::to_vec),
        duration: Some(2.0),
        dt: Some(0.001),
        generalisation,
        ..Default::default()
    })
    .unwrap()
}

#[test]
fn offset_generalisation_lands_on_the_goal_the_plain_rollout_only_approaches() {
    let (p, start, goal) = moved_reach();
    let shifted = two_second_rollout(&p, GoalScaling::Offset, Some(&start), Some(&goal));
    let demo = two_second_rollout(&p, GoalScaling::Paper, None, None);
    let last = demo.times.len() - 1;
    for d in 0..7 {
        assert!((shifted.position[d][0] - start[d]).abs() < 1e-12, "dim {d}");
        // The end is the goal exactly, and the demonstrated rollout's end was not (the
        // remainder faded in).
        assert!(
            (shifted.position[d][last] - goal[d]).abs() < 1e-12,
            "dim {d}"
        );
        assert!(
            (demo.position[d][last] - p.goal()[d]).abs() < 1e-3,
            "dim {d}"
        );
        assert!(
            (demo.position[d][last] - p.goal()[d]).abs() > 0.0,
            "dim {d}"
        );
        assert!(shifted.velocity[d][last].abs() < 1e-2, "dim {d}");
    }
}

#[test]
fn a_zero_offset_reproduces_the_demonstration_in_both_ways() {
    let (p, _, _) = moved_reach();
    let offset = two_second_rollout(&p, GoalScaling::Offset, Some(&p.start()), Some(&p.goal()));
    let paper = two_second_rollout(&p, GoalScaling::Paper, None, None);
    let last = paper.times.len() - 1;
    for d in 0..7 {
        // Up to the rollout's remainder at its end, faded in.
        let remainder = (p.goal()[d] - paper.position[d][last]).abs();
        for k in 0..paper.times.len() {
            assert!((offset.position[d][k] - paper.position[d][k]).abs() <= remainder + 1e-12);
        }
        assert!((offset.position[d][last] - p.goal()[d]).abs() < 1e-12);
        assert!((offset.velocity[d][0] - paper.velocity[d][0]).abs() < 1e-12);
    }
}

#[test]
fn similarity_generalisation_lands_on_both_ends_and_keeps_the_speed_profile() {
    let (p, start, _) = moved_reach();
    // A goal displaced along a direction the demonstration did not move in.
    let goal: Vec<f64> = p
        .start()
        .iter()
        .zip(p.goal())
        .enumerate()
        .map(|(i, (s, g))| s - 0.1 + (g - s) * 0.8 + if i == 2 { 0.3 } else { 0.0 })
        .collect();
    let moved = two_second_rollout(&p, GoalScaling::Similarity, Some(&start), Some(&goal));
    let demo = two_second_rollout(&p, GoalScaling::Similarity, None, None);
    let last = demo.times.len() - 1;
    let norm = |r: &Rollout, k: usize| (0..7).map(|d| r.velocity[d][k].powi(2)).sum::<f64>().sqrt();
    let length = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let scale = length(&goal, &start) / length(&p.goal(), &p.start());
    for d in 0..7 {
        assert!((moved.position[d][0] - start[d]).abs() < 1e-12, "dim {d}");
        assert!((moved.position[d][last] - goal[d]).abs() < 1e-12, "dim {d}");
        assert!(
            (demo.position[d][last] - p.goal()[d]).abs() < 1e-12,
            "dim {d}"
        );
    }
    for k in 0..=last {
        assert!(
            (norm(&moved, k) - scale * norm(&demo, k)).abs() < 1e-9,
            "sample {k}"
        );
    }
    // The offset way changes the speed profile for the same ends.
    let offset = two_second_rollout(&p, GoalScaling::Offset, Some(&start), Some(&goal));
    let worst = (0..=last)
        .map(|k| (norm(&offset, k) - scale * norm(&demo, k)).abs())
        .fold(0.0, f64::max);
    assert!(worst > 1e-2, "{worst}");
}

#[test]
fn offset_generalisation_keeps_the_swing_the_paper_s_scaling_stretches() {
    let (p, start, goal) = moved_reach();
    let swing = |r: &Rollout, d: usize| {
        // Largest departure from the straight line between the ends.
        let n = r.times.len() - 1;
        let (a, b) = (r.position[d][0], r.position[d][n]);
        (0..=n)
            .map(|k| (r.position[d][k] - (a + (b - a) * k as f64 / n as f64)).abs())
            .fold(0.0, f64::max)
    };
    let demo = two_second_rollout(&p, GoalScaling::Offset, None, None);
    let offset = two_second_rollout(&p, GoalScaling::Offset, Some(&start), Some(&goal));
    let paper = two_second_rollout(&p, GoalScaling::Paper, Some(&start), Some(&goal));
    // Dimension 0 moves 0.3 in the demonstration and 1.0 now: eq. 2 stretches its swing by that
    // ratio, the offset way adds only the ramp's departure from a straight line.
    let ramp_swing = {
        let change: f64 = 1.0 - 0.3;
        (0..=100)
            .map(|k| {
                let s = k as f64 / 100.0;
                (change * (generalisation::ramp(s).0 - s)).abs()
            })
            .fold(0.0, f64::max)
    };
    assert!(swing(&paper, 0) > 2.0 * swing(&demo, 0));
    assert!(swing(&offset, 0) <= swing(&demo, 0) + ramp_swing + 1e-3);
}

#[test]
fn offset_velocity_and_acceleration_are_the_derivatives_of_the_position() {
    let (p, start, goal) = moved_reach();
    let r = two_second_rollout(&p, GoalScaling::Offset, Some(&start), Some(&goal));
    let h = r.dt;
    for d in 0..7 {
        for k in 1..r.times.len() - 1 {
            let v = (r.position[d][k + 1] - r.position[d][k - 1]) / (2.0 * h);
            let a = (r.velocity[d][k + 1] - r.velocity[d][k - 1]) / (2.0 * h);
            assert!((v - r.velocity[d][k]).abs() < 2e-3, "dim {d} sample {k}");
            assert!((a - r.acceleration[d][k]).abs() < 0.1, "dim {d} sample {k}");
        }
    }
}

#[test]
fn offset_orientation_stays_unit_and_reaches_the_moved_pose() {
    let cart = cartesian_reach(|p| UnitQuaternion::from_euler_angles(0.8 * p.x, 0.1, -0.2));
    let o = forty_kernels();
    let p = learn_cartesian(&cart, &o).unwrap().primitive;
    let mut start = p.start();
    start.position.y -= 0.2;
    start.orientation = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5) * start.orientation;
    let mut goal = p.goal();
    goal.position.x += 0.3;
    goal.orientation = UnitQuaternion::from_euler_angles(-0.4, 0.2, 0.0) * goal.orientation;
    let r = p
        .rollout_with(&CartesianSpec {
            start: Some(start),
            goal: Some(goal),
            dt: Some(0.001),
            scaling: GoalScaling::Offset,
            ..Default::default()
        })
        .unwrap();
    let plain = p.rollout(None, None, None, Some(0.001)).unwrap();
    let last = r.poses.len() - 1;
    assert!((r.poses[0].position - start.position).norm() < 1e-12);
    assert!(r.poses[0].orientation.angle_to(&start.orientation) < 1e-9);
    assert!((r.poses[last].position - goal.position).norm() < 1e-3);
    assert!(r.poses[last].orientation.angle_to(&goal.orientation) < 1e-2);
    let d_goal = goal.orientation * p.goal().orientation.inverse();
    assert!(
        r.poses[last]
            .orientation
            .angle_to(&(d_goal * plain.poses[last].orientation))
            < 1e-9
    );
    for (k, pose) in r.poses.iter().enumerate() {
        assert!((pose.orientation.into_inner().norm() - 1.0).abs() < 1e-12);
        if k > 0 && k < last {
            // The angular velocity is the derivative of the orientation.
            let step = r.poses[k + 1].orientation * r.poses[k - 1].orientation.inverse();
            let w = step.scaled_axis() / (2.0 * r.dt);
            assert!((w - r.angular_velocity[k]).norm() < 2e-2, "sample {k}");
        }
    }
}
