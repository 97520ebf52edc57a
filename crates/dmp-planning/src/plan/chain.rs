//! Rolling a model's subtasks out one after the other: each starts where the previous one
//! ended and lasts the duration it is given; each starts and ends at rest, the end exactly on
//! its goal ([`dmp_core::dmp::landing`]), so the chain is continuous in position and velocity
//! whatever the subtasks' durations (held poses between them).
//!
//! **Decision: every sample is on the grid the plan states.** Sample `k` is at `k * dt`
//! exactly, so each subtask's end is moved to the nearest multiple of `dt` (at least one step
//! per subtask) and the plan lasts the sum of the given durations rounded to a whole number of
//! steps. (Rolling each subtask out over its exact duration would make its step the largest
//! that divides it, 0.009924 s instead of the 0.01 s the header states.)

use super::request::{pose_of, pose_row};
use super::Plan;
use crate::codec::Compiled;
use crate::error::{code, PlanError};
use crate::model::Space;
use crate::CARTESIAN_COLUMNS;
use dmp_core::dmp::landing::settle;
use dmp_core::dmp::{CartesianSpec, DmpError, GoalScaling, RolloutSpec};

/// What to roll out.
pub struct Chain<'a> {
    pub space: Space,
    /// The plan's start in its space; `None` is the recorded start.
    pub start: Option<&'a [f64]>,
    /// A goal per subtask in the plan's space; `None` keeps the recorded one.
    pub goals: &'a [Option<Vec<f64>>],
    /// Each subtask's duration, s.
    pub durations: &'a [f64],
    pub dt: f64,
    /// How goals other than the recorded ones are reached.
    pub generalisation: GoalScaling,
}

fn plan_failed(e: DmpError) -> PlanError {
    PlanError::invalid(
        code::PLAN_FAILED,
        format!("The plan could not be computed: {e}."),
    )
}

/// One subtask's rollout as columns.
struct Piece {
    times: Vec<f64>,
    position: Vec<Vec<f64>>,
    velocity: Vec<Vec<f64>>,
    acceleration: Vec<Vec<f64>>,
}

/// Rolls `model` out as `chain` says. The space must have been learned (checked by the
/// request).
pub fn roll(model: &Compiled, chain: &Chain<'_>) -> Result<Plan, PlanError> {
    let dims = 7;
    let (names, velocity_names, acceleration_names) = match chain.space {
        Space::Joint => {
            let names = model.subtasks[0]
                .joint
                .as_ref()
                .map(|p| p.names())
                .unwrap_or_default();
            let v = names.iter().map(|n| format!("{n}_vel")).collect();
            let a = names.iter().map(|n| format!("{n}_acc")).collect();
            (names, v, a)
        }
        Space::Cartesian => (
            CARTESIAN_COLUMNS.iter().map(|s| s.to_string()).collect(),
            ["vx", "vy", "vz", "wx", "wy", "wz"]
                .map(String::from)
                .to_vec(),
            Vec::new(),
        ),
    };
    let steps = grid_steps(chain.durations, chain.dt);
    // The samples the subtasks will give (chained ones share their first with the previous
    // one's last), so the plan's columns are allocated once.
    let samples: usize = steps.iter().sum::<usize>() + 1;
    let columns = |n: usize| (0..n).map(|_| Vec::with_capacity(samples)).collect();
    let mut plan = Plan {
        times: Vec::with_capacity(samples),
        position: columns(dims),
        velocity: columns(velocity_names.len()),
        acceleration: columns(acceleration_names.len()),
        names,
        velocity_names,
        acceleration_names,
        ..Plan::empty(chain.space, chain.dt)
    };
    let mut start: Option<Vec<f64>> = chain.start.map(<[f64]>::to_vec);
    for (i, sub) in model.subtasks.iter().enumerate() {
        let d = steps[i] as f64 * chain.dt;
        let piece = match chain.space {
            Space::Joint => {
                let p = sub.joint.as_ref().expect("checked by the request");
                let mut r = p
                    .rollout_in(
                        &RolloutSpec {
                            start: start.clone(),
                            goal: chain.goals[i].clone(),
                            duration: Some(d),
                            dt: Some(chain.dt),
                            generalisation: chain.generalisation,
                            ..Default::default()
                        },
                        &sub.joint_memo,
                    )
                    .map_err(plan_failed)?;
                let goal = chain.goals[i].clone().unwrap_or_else(|| p.goal());
                settle(
                    &r.times,
                    &mut r.position,
                    &mut r.velocity,
                    &mut r.acceleration,
                    Some(&goal),
                );
                Piece {
                    times: r.times,
                    position: r.position,
                    velocity: r.velocity,
                    acceleration: r.acceleration,
                }
            }
            Space::Cartesian => {
                let p = sub.cartesian.as_ref().expect("checked by the request");
                let s = start.as_deref().map(|v| pose_of("start", v)).transpose()?;
                let g = chain.goals[i]
                    .as_deref()
                    .map(|v| pose_of("goal", v))
                    .transpose()?;
                let mut r = p
                    .rollout_with_in(
                        &CartesianSpec {
                            start: s,
                            goal: g,
                            duration: Some(d),
                            dt: Some(chain.dt),
                            scaling: chain.generalisation,
                        },
                        &sub.cartesian_memo,
                    )
                    .map_err(plan_failed)?;
                r.settle(g.unwrap_or_else(|| p.goal()));
                let mut position = (0..7)
                    .map(|_| Vec::with_capacity(r.poses.len()))
                    .collect::<Vec<_>>();
                for p in &r.poses {
                    for (c, v) in position.iter_mut().zip(pose_row(p)) {
                        c.push(v);
                    }
                }
                let mut velocity = (0..6)
                    .map(|_| Vec::with_capacity(r.poses.len()))
                    .collect::<Vec<_>>();
                for (v, w) in r.velocity.iter().zip(&r.angular_velocity) {
                    for (c, x) in velocity.iter_mut().zip([v.x, v.y, v.z, w.x, w.y, w.z]) {
                        c.push(x);
                    }
                }
                Piece {
                    times: r.times,
                    position,
                    velocity,
                    acceleration: Vec::new(),
                }
            }
        };
        // Chained subtasks share their boundary sample: keep it once.
        let skip = usize::from(i > 0);
        plan.subtask_starts
            .push(plan.times.len().saturating_sub(skip));
        let first = plan.times.len();
        plan.times
            .extend((first..first + piece.times.len() - skip).map(|k| k as f64 * chain.dt));
        for (dst, src) in [
            (&mut plan.position, &piece.position),
            (&mut plan.velocity, &piece.velocity),
            (&mut plan.acceleration, &piece.acceleration),
        ] {
            for (dst, src) in dst.iter_mut().zip(src) {
                dst.extend_from_slice(&src[skip..]);
            }
        }
        start = Some(piece.position.iter().map(|c| c[c.len() - 1]).collect());
    }
    Ok(plan)
}

/// Steps of each subtask on the grid of `dt`: subtask `i`'s end at the multiple of `dt`
/// nearest to the sum of `durations[..=i]`, and at least one step each.
fn grid_steps(durations: &[f64], dt: f64) -> Vec<usize> {
    let mut out = Vec::with_capacity(durations.len());
    let (mut end, mut at) = (0.0, 0usize);
    for d in durations {
        end += d;
        let next = ((end / dt).round() as usize).max(at + 1);
        out.push(next - at);
        at = next;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::grid_steps;

    #[test]
    fn subtasks_end_on_the_grid_and_keep_their_shares() {
        // 1.3 + 2.0 + 1.7 s at 0.01 s: exact multiples stay.
        assert_eq!(grid_steps(&[1.3, 2.0, 1.7], 0.01), vec![130, 200, 170]);
        // Shares that fall between samples move to the nearest one; the total is the rounded
        // duration, not the sum of rounded shares.
        let s = grid_steps(&[1.234, 1.234, 1.234], 0.01);
        assert_eq!(s.iter().sum::<usize>(), 370);
        assert!(s.iter().all(|&n| n == 123 || n == 124), "{s:?}");
        // Shorter than a step each: one step each.
        assert_eq!(grid_steps(&[0.001, 0.001], 0.01), vec![1, 1]);
    }
}
