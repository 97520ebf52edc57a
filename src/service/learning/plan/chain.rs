//! Rolling a model's subtasks out one after the other: each starts where the previous one
//! ended, with its velocity (a plan from a given start begins at rest), and lasts its recorded
//! share of the total duration.

use super::request::{pose_of, pose_row};
use super::Plan;
use crate::dmp::{DmpError, GoalScaling, RolloutSpec, TimeGrid};
use crate::http::error::{code, ApiError};
use crate::service::learning::codec::Compiled;
use crate::service::learning::CARTESIAN_COLUMNS;
use crate::storage::Space;

/// What to roll out.
pub struct Chain<'a> {
    pub space: Space,
    /// The plan's start in its space; `None` is the recorded start.
    pub start: Option<&'a [f64]>,
    /// A goal per subtask in the plan's space; `None` keeps the recorded one.
    pub goals: &'a [Option<Vec<f64>>],
    /// Total duration, s.
    pub duration: f64,
    pub dt: f64,
    /// How goals other than the recorded ones are reached.
    pub generalisation: GoalScaling,
}

fn plan_failed(e: DmpError) -> ApiError {
    ApiError::invalid(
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
pub fn roll(model: &Compiled, chain: &Chain<'_>) -> Result<Plan, ApiError> {
    let dims = 7;
    let recorded: Vec<f64> = model.subtasks.iter().map(|s| s.t_end - s.t_start).collect();
    let total: f64 = recorded.iter().sum();
    let scale = chain.duration / total;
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
    // The samples the subtasks will give (chained ones share their first with the previous
    // one's last), so the plan's columns are allocated once.
    let samples: usize = recorded
        .iter()
        .enumerate()
        .map(|(i, r)| {
            TimeGrid::new(r * scale, chain.dt).map_or(0, |g| g.steps + 1 - usize::from(i > 0))
        })
        .sum();
    let columns = |n: usize| (0..n).map(|_| Vec::with_capacity(samples)).collect();
    let mut plan = Plan {
        space: chain.space,
        dt: chain.dt,
        times: Vec::with_capacity(samples),
        position: columns(dims),
        velocity: columns(velocity_names.len()),
        acceleration: columns(acceleration_names.len()),
        names,
        velocity_names,
        acceleration_names,
        subtask_starts: Vec::new(),
        setpoints: None,
        activity: None,
        selection: None,
        path_bend_m: None,
    };
    let mut start: Option<Vec<f64>> = chain.start.map(<[f64]>::to_vec);
    let mut start_velocity: Option<Vec<f64>> = start.as_ref().map(|_| vec![0.0; dims]);
    let mut offset = 0.0;
    for (i, sub) in model.subtasks.iter().enumerate() {
        let d = recorded[i] * scale;
        let piece = match chain.space {
            Space::Joint => {
                let p = sub.joint.as_ref().expect("checked by the request");
                let r = p
                    .rollout(&RolloutSpec {
                        start: start.clone(),
                        goal: chain.goals[i].clone(),
                        duration: Some(d),
                        dt: Some(chain.dt),
                        start_velocity: start_velocity.clone(),
                        generalisation: chain.generalisation,
                        ..Default::default()
                    })
                    .map_err(plan_failed)?;
                start_velocity = Some(r.velocity.iter().map(|c| c[c.len() - 1]).collect());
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
                let r = p
                    .rollout_with(s, g, Some(d), Some(chain.dt), chain.generalisation)
                    .map_err(plan_failed)?;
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
        plan.times
            .extend(piece.times.iter().skip(skip).map(|t| t + offset));
        for (dst, src) in [
            (&mut plan.position, &piece.position),
            (&mut plan.velocity, &piece.velocity),
            (&mut plan.acceleration, &piece.acceleration),
        ] {
            for (dst, src) in dst.iter_mut().zip(src) {
                dst.extend_from_slice(&src[skip..]);
            }
        }
        offset += piece.times[piece.times.len() - 1];
        start = Some(piece.position.iter().map(|c| c[c.len() - 1]).collect());
    }
    Ok(plan)
}
