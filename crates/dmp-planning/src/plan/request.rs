//! A plan request checked against the model it is for, before anything is rolled out: every
//! vector has the right length and finite values, joints are inside the LWR 4+ limits,
//! quaternions are unit, duration and time step are sane, the plan is not too large.

use super::{OnTooFast, PlanSpec};
use crate::codec::Compiled;
use crate::error::{code, PlanError};
use crate::model::Space;
use dmp_core::dmp::{GoalScaling, Pose};
use dmp_core::kinematics::forward::pose_from_joints;
use dmp_core::kinematics::limits::JointLimits;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::collections::BTreeMap;

/// A checked request.
#[derive(Debug, Clone)]
pub struct Request {
    pub space: Space,
    /// Where the plan starts, in its space; `None` starts where the demonstration did.
    pub start: Option<Vec<f64>>,
    /// The robot's joints when it was given (`start_joints`, or `start` of a joint plan).
    pub start_joints: Option<[f64; 7]>,
    /// A goal per subtask in the plan's space (`None` keeps the recorded one).
    pub goals: Vec<Option<Vec<f64>>>,
    /// The objects where they stand now, if the request names them.
    pub objects: Option<BTreeMap<String, Vector3<f64>>>,
    /// Total duration, s.
    pub duration: f64,
    pub dt: f64,
    /// Give a Cartesian plan's joint setpoints in the response (`None`: yes).
    pub joint_setpoints: Option<bool>,
    /// How goals other than the recorded ones are reached.
    pub generalisation: GoalScaling,
    /// Slow a plan that is too fast, or refuse it.
    pub on_too_fast: OnTooFast,
    /// The most samples the plan may have, slowed or not (the caller's cost limit).
    pub max_samples: usize,
}

/// A plan is light when it needs no inverse kinematics (a joint plan without objects) and
/// its rollouts take at most this many integration steps. A rollout steps at least as finely
/// as the demonstration was sampled, so the steps are the larger of the plan's samples and
/// the demonstration's, per subtask. The service benchmark's model (2001 demonstrated samples)
/// rolls out in about 0.06 ms, so a light plan holds an async worker for a small fraction of
/// a millisecond: less than handing it to the blocking pool and back costs.
pub const LIGHT_STEPS: usize = 6000;

impl Request {
    /// Cheap enough to compute on the task that serves the request.
    pub fn is_light(&self, model: &Compiled) -> bool {
        if self.objects.is_some() || self.space == Space::Cartesian {
            return false;
        }
        let samples = (self.duration / self.dt).ceil();
        if samples > LIGHT_STEPS as f64 {
            return false;
        }
        let demonstrated: usize = model
            .subtasks
            .iter()
            .filter_map(|s| match self.space {
                Space::Joint => s.joint.as_ref().map(|p| p.samples),
                Space::Cartesian => s.cartesian.as_ref().map(|c| c.position.samples),
            })
            .sum();
        demonstrated.max(samples as usize) <= LIGHT_STEPS
    }
}

pub(super) fn bad_plan(m: String) -> PlanError {
    PlanError::invalid(code::INVALID_PLAN_REQUEST, m)
}

fn vector(what: &str, v: &[f64], n: usize) -> Result<(), PlanError> {
    if v.len() != n {
        return Err(bad_plan(format!(
            "{what} has {} values; this space needs {n}.",
            v.len()
        )));
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(PlanError::invalid(
            code::NOT_FINITE,
            format!("{what} holds a value that is NaN or infinite."),
        ));
    }
    Ok(())
}

fn joints_in_limits(what: &str, v: &[f64]) -> Result<[f64; 7], PlanError> {
    let q: [f64; 7] = v
        .try_into()
        .map_err(|_| bad_plan(format!("{what} needs 7 joint values.")))?;
    JointLimits::default().check_position(&q, 0.0).map_err(|e| {
        PlanError::invalid(code::JOINT_LIMIT_EXCEEDED, format!("{what}: {e}. The LWR 4+ limits are +-170, +-120, +-170, +-120, +-170, +-120, +-170 deg."))
    })?;
    Ok(q)
}

/// A pose from `x, y, z, qw, qx, qy, qz` (length checked by the caller).
pub fn pose_of(what: &str, v: &[f64]) -> Result<Pose, PlanError> {
    let q = Quaternion::new(v[3], v[4], v[5], v[6]);
    if (q.norm() - 1.0).abs() > 0.01 {
        return Err(PlanError::invalid(
            code::INVALID_POSE,
            format!(
                "{what}: the quaternion (qw, qx, qy, qz) has norm {:.3}; send a unit quaternion.",
                q.norm()
            ),
        ));
    }
    Ok(Pose {
        position: Vector3::new(v[0], v[1], v[2]),
        orientation: UnitQuaternion::from_quaternion(q),
    })
}

/// `x, y, z, qw, qx, qy, qz`.
pub fn pose_row(p: &Pose) -> [f64; 7] {
    let o = p.orientation.into_inner();
    [p.position.x, p.position.y, p.position.z, o.w, o.i, o.j, o.k]
}

/// Object positions as numbers: 3 finite values each.
pub fn objects_of(
    objects: &BTreeMap<String, Vec<f64>>,
) -> Result<BTreeMap<String, Vector3<f64>>, PlanError> {
    objects
        .iter()
        .map(|(name, p)| {
            if p.len() != 3 || !p.iter().all(|v| v.is_finite()) {
                return Err(PlanError::invalid(
                    code::INVALID_OBJECTS,
                    format!(
                        "objects.{name} must be 3 finite numbers: x, y, z in metres, base frame."
                    ),
                ));
            }
            Ok((name.clone(), Vector3::new(p[0], p[1], p[2])))
        })
        .collect()
}

/// The space a request that does not name one is planned in (see the module's choice of
/// defaults in [`super`]): Cartesian for an activity learned in it, joint otherwise.
pub fn default_space(model: &Compiled) -> Space {
    let cartesian = model.subtasks.iter().all(|s| s.cartesian.is_some());
    if model.binding.is_some() && cartesian {
        Space::Cartesian
    } else {
        Space::Joint
    }
}

/// Whether the plan `spec` asks of `model` is solved sample by sample by inverse kinematics:
/// every Cartesian plan is (its joint setpoints are checked against every limit), so its cost
/// limit is the role's `ik_plan_samples`.
pub fn solves_every_sample(model: &Compiled, spec: &PlanSpec) -> bool {
    spec.space.unwrap_or_else(|| default_space(model)) == Space::Cartesian
}

/// The generalisation a request that does not name one gets: the similarity (the measured
/// best, see [`super`]).
pub const DEFAULT_GENERALISATION: GoalScaling = GoalScaling::Similarity;

/// Checks `spec` against `model`; `max_samples` bounds the plan's size.
pub fn check(model: &Compiled, spec: &PlanSpec, max_samples: usize) -> Result<Request, PlanError> {
    let space = spec.space.unwrap_or_else(|| default_space(model));
    let n_sub = model.subtasks.len();
    if model.subtasks.iter().any(|s| match space {
        Space::Joint => s.joint.is_none(),
        Space::Cartesian => s.cartesian.is_none(),
    }) {
        return Err(bad_plan(format!(
            "This task was not learned in {} space. Relearn it with that space in options.spaces.",
            space.as_str()
        )));
    }
    if spec.joint_setpoints == Some(true) && space != Space::Cartesian {
        return Err(bad_plan(
            "joint_setpoints turns a Cartesian plan into joints; a joint plan already is one. Ask for space cartesian, or leave joint_setpoints out.".into(),
        ));
    }
    let dims = 7;
    let (start, start_joints) = match (&spec.start, &spec.start_joints) {
        (Some(_), Some(_)) => return Err(bad_plan("Give start or start_joints, not both.".into())),
        (Some(s), None) => {
            vector("start", s, dims)?;
            match space {
                Space::Joint => (Some(s.clone()), Some(joints_in_limits("start", s)?)),
                Space::Cartesian => {
                    pose_of("start", s)?;
                    (Some(s.clone()), None)
                }
            }
        }
        (None, Some(q)) => {
            vector("start_joints", q, 7)?;
            let q = joints_in_limits("start_joints", q)?;
            match space {
                Space::Joint => (Some(q.to_vec()), Some(q)),
                Space::Cartesian => {
                    let p = pose_from_joints(&q);
                    let row = pose_row(&Pose {
                        position: p.position,
                        orientation: p.orientation,
                    });
                    (Some(row.to_vec()), Some(q))
                }
            }
        }
        (None, None) => (None, None),
    };
    if let Some(g) = &spec.goal {
        vector("goal", g, dims)?;
    }
    let mut goals: Vec<Option<Vec<f64>>> = match &spec.goals {
        Some(g) if g.len() != n_sub => {
            return Err(bad_plan(format!(
                "goals has {} entries; this task has {n_sub} subtasks.",
                g.len()
            )))
        }
        Some(g) => g.clone(),
        None => vec![None; n_sub],
    };
    if spec.goal.is_some() {
        goals[n_sub - 1] = spec.goal.clone();
    }
    for (i, g) in goals.iter().enumerate() {
        if let Some(g) = g {
            let what = format!("goal of subtask {i}");
            vector(&what, g, dims)?;
            match space {
                Space::Joint => {
                    joints_in_limits(&what, g)?;
                }
                Space::Cartesian => {
                    pose_of(&what, g)?;
                }
            }
        }
    }
    let objects = spec.objects.as_ref().map(objects_of).transpose()?;
    if objects.is_some() && goals.iter().any(Option::is_some) {
        return Err(bad_plan(
            "Give objects or goals, not both: the goals of an activity follow its objects.".into(),
        ));
    }
    let total: f64 = model.subtasks.iter().map(|s| s.t_end - s.t_start).sum();
    let duration = spec.duration.unwrap_or(total);
    if !(duration.is_finite() && duration > 0.0 && duration <= MAX_DURATION_S) {
        return Err(bad_plan(format!(
            "duration must be between 0 and {MAX_DURATION_S} s, not {duration}."
        )));
    }
    let dt = spec.dt.unwrap_or(super::DEFAULT_DT);
    if !(dt.is_finite() && (1e-4..=1.0).contains(&dt)) {
        return Err(bad_plan(format!(
            "dt must be between 0.0001 and 1 s, not {dt}."
        )));
    }
    if duration / dt > max_samples as f64 {
        return Err(PlanError::invalid(
            code::PLAN_TOO_LARGE,
            format!("{duration} s at {dt} s is more than {max_samples} samples; use a larger dt."),
        ));
    }
    Ok(Request {
        space,
        start,
        start_joints,
        goals,
        objects,
        duration,
        dt,
        joint_setpoints: spec.joint_setpoints,
        generalisation: spec.generalisation.unwrap_or(DEFAULT_GENERALISATION),
        on_too_fast: spec.on_too_fast.unwrap_or_default(),
        max_samples,
    })
}

/// Longest plan, s.
pub const MAX_DURATION_S: f64 = 3600.0;

#[cfg(test)]
mod tests {
    use super::*;

    fn request(duration: f64) -> Request {
        Request {
            space: Space::Joint,
            start: None,
            start_joints: None,
            goals: vec![],
            objects: None,
            duration,
            dt: 0.01,
            joint_setpoints: None,
            generalisation: GoalScaling::Paper,
            on_too_fast: OnTooFast::Slow,
            max_samples: usize::MAX,
        }
    }

    #[test]
    fn only_short_plans_without_inverse_kinematics_are_light() {
        let model = Compiled {
            subtasks: vec![],
            binding: None,
            coupling: Default::default(),
        };
        assert!(request(2.9).is_light(&model));
        assert!(!request(LIGHT_STEPS as f64 * 0.01 + 1.0).is_light(&model));
        let mut r = request(2.9);
        r.space = Space::Cartesian;
        assert!(!r.is_light(&model));
        let mut r = request(2.9);
        r.objects = Some(BTreeMap::new());
        assert!(!r.is_light(&model));
    }
}
