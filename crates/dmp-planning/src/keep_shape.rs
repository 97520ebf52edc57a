//! An activity's subtask learned so that its plans keep the hand's speed profile.
//!
//! The kernel-count search holds each dimension's displacement error (eq. 13) within the
//! upload's `max_nde`, 5 % of the movement by default. That bounds where the hand goes, not how
//! fast: a fit that is a few percent off everywhere can shift the speed peak or flatten a
//! second one, and an activity's plans are judged (and look like the patient's) by their speed
//! profile ([`dmp_core::activities::shape`]). Measured on drinking (the held-out table's
//! `shape_losses` diagnostic, `tests/generalisation.rs`): the averaged demonstration keeps the
//! trials' profile (r 0.97-1.00), the rollout of the searched fit loses it (r 0.62-0.97), and
//! the held poses, the grasp and the time scaling change it by at most 0.01; with 60 kernels
//! per dimension the rollout keeps it (r 0.97-1.00).
//!
//! **Choice: the hand path of an activity's subtask is refitted with more kernels until its
//! rollout at the demonstrated start and goal, held at rest as a plan holds it
//! ([`dmp_core::dmp::landing`]), has the averaged demonstration's speed profile within
//! [`SHAPE_KEPT`]** (each step 1.5 times the kernels of the step before, from the most any
//! dimension's search took, at most the upload's `max_kernels` and two samples per kernel).
//! The refit uses the same count for every dimension (position and orientation), as a fixed
//! `kernels` option does. A fit that reaches the bound without the shape is kept as the last
//! refit (it is the closest) and judged as any other by `max_nde`.

use dmp_core::activities::shape::{correlation, speed_profile};
use dmp_core::dmp::learn::max_kernels_for;
use dmp_core::dmp::{
    learn_cartesian, CartesianDemo, CartesianPrimitive, CartesianSpec, DmpError, GoalScaling,
    KernelCount, LearnOptions, LearnedCartesian,
};
use nalgebra::Vector3;

/// Correlation of the learned rollout's speed profile with the averaged demonstration's that a
/// fit must reach (chosen on the service's own generator: every subtask of its drinking,
/// eating and pouring demonstrations reaches it with at most 3 refits).
pub const SHAPE_KEPT: f64 = 0.98;

/// Growth of the kernel count from one refit to the next.
const GROWTH: f64 = 1.5;

/// `learned` (searched on `demo` with `opts`), refitted with more kernels while its rollout's
/// speed profile is further than [`SHAPE_KEPT`] from the demonstration's.
pub fn keep_speed_profile(
    demo: &CartesianDemo,
    learned: LearnedCartesian,
    opts: &LearnOptions,
    max_kernels: usize,
) -> Result<LearnedCartesian, DmpError> {
    let positions: Vec<Vector3<f64>> = demo.poses.iter().map(|p| p.position).collect();
    let target = movement_profile(&demo.times, &positions);
    if target.iter().all(|v| *v == 0.0) {
        return Ok(learned);
    }
    let bound = max_kernels.min(max_kernels_for(demo.times.len()));
    let mut kernels = learned.report.iter().map(|r| r.kernels).max().unwrap_or(0);
    let mut learned = learned;
    while shape_of(&learned.primitive, &target)? < SHAPE_KEPT && kernels < bound {
        kernels = ((kernels as f64 * GROWTH).ceil() as usize).clamp(kernels + 1, bound);
        let fixed = LearnOptions {
            kernels: KernelCount::Fixed(kernels),
            ..*opts
        };
        learned = learn_cartesian(demo, &fixed)?;
    }
    Ok(learned)
}

/// Correlation of `primitive`'s rollout at its demonstrated start and goal, held at rest, with
/// `target`.
pub fn shape_of(primitive: &CartesianPrimitive, target: &[f64]) -> Result<f64, DmpError> {
    let mut r = primitive.rollout_with(&CartesianSpec {
        scaling: GoalScaling::Similarity,
        ..Default::default()
    })?;
    r.settle(primitive.goal());
    let positions: Vec<Vector3<f64>> = r.poses.iter().map(|p| p.position).collect();
    Ok(correlation(&movement_profile(&r.times, &positions), target))
}

/// Fraction of the peak speed above which the hand is moving.
pub const MOVING: f64 = 0.05;

/// The speed profile of the movement itself: from the first to the last sample faster than
/// [`MOVING`] of the peak. The rests a subtask was cut with (longer or shorter, depending on
/// where it was cut) would otherwise count as most of its shape: two profiles that agree on
/// their long rests correlate well whatever the hand did in between.
pub fn movement_profile(times: &[f64], positions: &[Vector3<f64>]) -> Vec<f64> {
    let n = times.len().min(positions.len());
    let speed: Vec<f64> = (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
            if b > a {
                (positions[b] - positions[a]).norm() / (times[b] - times[a])
            } else {
                0.0
            }
        })
        .collect();
    let peak = speed.iter().cloned().fold(0.0, f64::max);
    let first = speed.iter().position(|v| *v > MOVING * peak).unwrap_or(0);
    let last = speed.iter().rposition(|v| *v > MOVING * peak).unwrap_or(0);
    if last < first + 2 {
        return speed_profile(&times[..n], &positions[..n]);
    }
    speed_profile(&times[first..=last], &positions[first..=last])
}

#[cfg(test)]
mod tests {
    use super::*;
    use dmp_core::dmp::Pose;
    use nalgebra::UnitQuaternion;

    /// A reach whose speed rises slowly and falls fast, then pauses and moves on a little (a
    /// second, smaller peak): a shape a handful of kernels flattens.
    fn skewed_demo() -> CartesianDemo {
        let n = 2001;
        let times: Vec<f64> = (0..n).map(|k| k as f64 * 0.001).collect();
        let poses = times
            .iter()
            .map(|&t| {
                let u = t / 2.0;
                // Position along x: a skewed main movement and a late small one.
                let main = 1.0 - (1.0 - u.powf(2.5)).powi(3);
                let late = if u > 0.8 {
                    let v = (u - 0.8) / 0.2;
                    v * v * (3.0 - 2.0 * v)
                } else {
                    0.0
                };
                Pose {
                    position: Vector3::new(0.3 * main + 0.05 * late, 0.02 * u, 0.0),
                    orientation: UnitQuaternion::identity(),
                }
            })
            .collect();
        CartesianDemo { times, poses }
    }

    #[test]
    fn a_searched_fit_that_loses_the_speed_profile_is_refitted_until_it_keeps_it() {
        let demo = skewed_demo();
        let opts = LearnOptions {
            kernels: KernelCount::Search {
                max_nde: 0.05,
                max_kernels: 100,
            },
            ..LearnOptions::default()
        };
        let searched = learn_cartesian(&demo, &opts).unwrap();
        let positions: Vec<Vector3<f64>> = demo.poses.iter().map(|p| p.position).collect();
        let target = movement_profile(&demo.times, &positions);
        let before = shape_of(&searched.primitive, &target).unwrap();
        assert!(
            before < SHAPE_KEPT,
            "the search alone keeps the shape: {before}"
        );
        let kept = keep_speed_profile(&demo, searched.clone(), &opts, 100).unwrap();
        let after = shape_of(&kept.primitive, &target).unwrap();
        assert!(after >= SHAPE_KEPT, "{before} -> {after}");
        let count = |l: &LearnedCartesian| l.report.iter().map(|r| r.kernels).max().unwrap();
        assert!(count(&kept) > count(&searched));
    }

    #[test]
    fn a_fit_that_keeps_the_shape_is_left_as_it_is() {
        let demo = skewed_demo();
        let opts = LearnOptions {
            kernels: KernelCount::Fixed(80),
            ..LearnOptions::default()
        };
        let fitted = learn_cartesian(&demo, &opts).unwrap();
        let kept = keep_speed_profile(&demo, fitted.clone(), &opts, 100).unwrap();
        assert_eq!(kept, fitted);
    }
}
