//! The generalisation check of the paper's second session: a learned activity planned for the
//! objects at every position of a grid around where they were recorded, each plan judged by
//! what a clinician would judge:
//!
//! 1. **it ends where it should**: at the end of every subtask the hand (forward kinematics of
//!    the planned joints, or of the Cartesian plan's joint setpoints) is within
//!    [`Criteria::position_tolerance_m`] and [`Criteria::orientation_tolerance_deg`] of that
//!    subtask's target, moved with its object;
//! 2. **the robot can do it**: no joint position, velocity or acceleration limit is crossed
//!    (a plan too fast at the asked pace is slowed as the plan endpoint slows it, and the
//!    position reports its time scale), and every goal and (for a Cartesian plan) every sample
//!    is reachable; the planner refuses otherwise, and the refusal is the reason given;
//! 3. **it is still the patient's movement**: in every subtask the hand's speed profile
//!    correlates with the demonstration's by at least [`Criteria::min_speed_correlation`]
//!    (see [`dmp_core::activities::shape`] for why this measure).
//!
//! Each position is planned with the plan endpoint's request for it, `{"objects": ...}` and
//! whatever the check's body overrides (space, generalisation, duration, time step, what to do
//! when too fast): the check judges exactly what a bridge asking for that plan would get.

use super::codec::Compiled;
use super::plan::{plan, OnTooFast, PlanSpec};
use crate::error::{code, PlanError};
use crate::model::Space;
use dmp_core::activities::shape::{correlation, speed_profile};
use dmp_core::activities::{ActivityBinding, GraspChange, Grid};
use dmp_core::dmp::GoalScaling;
use dmp_core::kinematics::{forward, JointLimits};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// What counts as a success.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Criteria {
    /// Largest distance of the hand from a subtask's target at its end, m.
    pub position_tolerance_m: f64,
    /// Largest angle between the hand's orientation and the target's at a subtask's end, deg.
    pub orientation_tolerance_deg: f64,
    /// Smallest correlation of a subtask's hand speed profile with the demonstration's.
    pub min_speed_correlation: f64,
}

impl Default for Criteria {
    fn default() -> Self {
        Self {
            position_tolerance_m: 0.01,
            orientation_tolerance_deg: 5.0,
            min_speed_correlation: 0.9,
        }
    }
}

/// What to check.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CheckSpec {
    /// The grid of displacements, applied to every object the activity's goals follow.
    pub grid: Grid,
    /// Plan space (default: the plan endpoint's, Cartesian for an activity, judged through its
    /// joint setpoints; `joint` plans the joint primitives to the inverse kinematics of the
    /// moved goals).
    pub space: Option<Space>,
    /// Total duration of every plan at the asked pace, s (default: the demonstration's).
    pub duration: Option<f64>,
    /// Time step of every plan, s (default 0.01).
    pub dt: Option<f64>,
    /// How the plans reach the moved goals (default: the plan endpoint's, `similarity`; see
    /// [`PlanSpec::generalisation`]).
    pub generalisation: Option<GoalScaling>,
    /// What a plan too fast for the robot becomes (default: the plan endpoint's, `slow`).
    pub on_too_fast: Option<OnTooFast>,
    pub criteria: Criteria,
}

/// One grid position's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct PositionResult {
    /// Displacement of the objects from where they were recorded, m.
    pub displacement_m: [f64; 3],
    /// Where the objects stood.
    pub objects: BTreeMap<String, [f64; 3]>,
    pub success: bool,
    /// Why the planner refused (its problem code and detail), if it did.
    pub refused: Option<String>,
    /// Worst subtask-end distance of the hand from its target, m.
    pub position_error_m: Option<f64>,
    /// Worst subtask-end angle of the hand from its target, deg.
    pub orientation_error_deg: Option<f64>,
    /// Worst subtask's speed-profile correlation with the demonstration.
    pub speed_correlation: Option<f64>,
    /// Every subtask's speed-profile correlation, in order (empty when refused).
    pub subtask_correlations: Vec<f64>,
    /// Every subtask's end distance of the hand from its target, m, in order (empty when
    /// refused).
    pub subtask_position_errors_m: Vec<f64>,
    /// How far a Cartesian plan's path was bent away from the shoulder, m (see
    /// [`super::plan::workspace`]).
    pub path_bend_m: Option<f64>,
    /// Largest joint speed as a fraction of its limit.
    pub velocity_ratio: Option<f64>,
    /// Smallest distance of a joint from its position limit, deg.
    pub joint_margin_deg: Option<f64>,
    /// The plan's duration, s.
    pub duration_s: Option<f64>,
    /// Per subtask, how much slower than asked the plan was made to stay within the
    /// velocity and acceleration limits (1 as asked).
    pub time_scale: Vec<f64>,
    /// Per subtask, how the grasp of a moved object's goal differs from the demonstrated one
    /// (`None` for goals that did not move).
    pub grasps: Vec<Option<GraspChange>>,
    /// Subtasks of a Cartesian plan followed in joint space (the arm could not follow their
    /// hand path, see [`super::plan::setpoints::solve`]).
    pub joint_space_subtasks: Vec<usize>,
}

/// The whole check.
#[derive(Debug, Clone, Serialize)]
pub struct CheckReport {
    pub activity: String,
    pub space: Space,
    pub generalisation: GoalScaling,
    pub criteria: Criteria,
    pub recorded_objects: BTreeMap<String, [f64; 3]>,
    pub moved_objects: Vec<String>,
    pub positions: usize,
    pub succeeded: usize,
    /// Successes with a subtask slowed (too fast for the robot at the asked pace).
    pub succeeded_slowed: usize,
    /// Successes with a grasp other than the demonstrated one.
    pub succeeded_regrasped: usize,
    pub success_rate: f64,
    /// Over the positions that were planned.
    pub worst_position_error_m: Option<f64>,
    pub worst_orientation_error_deg: Option<f64>,
    pub worst_speed_correlation: Option<f64>,
    pub worst_velocity_ratio: Option<f64>,
    pub results: Vec<PositionResult>,
}

/// The recorded objects with the anchored ones displaced by `d`, as a plan request names them.
pub fn grid_objects(binding: &ActivityBinding, d: Vector3<f64>) -> BTreeMap<String, Vec<f64>> {
    binding
        .displaced_objects(d)
        .into_iter()
        .map(|(name, p)| (name, vec![p.x, p.y, p.z]))
        .collect()
}

fn array(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn target_pose(t: &[f64; 7]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(t[3], t[4], t[5], t[6])),
    )
}

/// Checks `model` (an activity) over `spec.grid`; `max_samples` bounds each plan.
pub fn check(
    model: &Compiled,
    spec: &CheckSpec,
    max_samples: usize,
) -> Result<CheckReport, PlanError> {
    spec.grid.validate()?;
    let c = spec.criteria;
    if !(c.position_tolerance_m > 0.0
        && c.orientation_tolerance_deg > 0.0
        && (-1.0..=1.0).contains(&c.min_speed_correlation))
    {
        return Err(PlanError::invalid(
            code::INVALID_GRID,
            "criteria: tolerances must be positive and min_speed_correlation between -1 and 1.",
        ));
    }
    let binding = model.binding.as_ref().ok_or_else(|| {
        PlanError::invalid(
            code::NOT_AN_ACTIVITY,
            "This task's demonstration was uploaded without object positions; the check moves objects, so upload it again with \"objects\".",
        )
    })?;
    let moved: Vec<String> = binding
        .anchored_objects()
        .iter()
        .map(|s| s.to_string())
        .collect();
    // A bad duration or time step is the request's fault, not every position's refusal.
    let checked = super::plan::request::check(
        model,
        &PlanSpec {
            space: spec.space,
            duration: spec.duration,
            dt: spec.dt,
            generalisation: spec.generalisation,
            ..Default::default()
        },
        max_samples,
    )?;
    let (space, generalisation) = (checked.space, checked.generalisation);
    let limits = JointLimits::default();
    let mut results = Vec::new();
    for d in spec.grid.displacements() {
        let objects = grid_objects(binding, d);
        let request = PlanSpec {
            space: spec.space,
            objects: Some(objects.clone()),
            duration: spec.duration,
            dt: spec.dt,
            generalisation: spec.generalisation,
            on_too_fast: spec.on_too_fast,
            ..Default::default()
        };
        let mut result = PositionResult {
            displacement_m: array(&d),
            objects: objects
                .into_iter()
                .map(|(k, v)| (k, [v[0], v[1], v[2]]))
                .collect(),
            success: false,
            refused: None,
            position_error_m: None,
            orientation_error_deg: None,
            speed_correlation: None,
            subtask_correlations: Vec::new(),
            subtask_position_errors_m: Vec::new(),
            path_bend_m: None,
            velocity_ratio: None,
            joint_margin_deg: None,
            duration_s: None,
            time_scale: Vec::new(),
            grasps: Vec::new(),
            joint_space_subtasks: Vec::new(),
        };
        let planned = match plan(model, &request, max_samples) {
            Ok(p) => p,
            Err(e @ (PlanError::Refused(_) | PlanError::Invalid { .. })) => {
                result.refused = Some(format!("{}: {e}", e.code()));
                results.push(result);
                continue;
            }
            Err(e) => return Err(e),
        };
        let track = planned
            .joint_track()
            .expect("joint plans and setpoints have joints");
        let activity = planned.activity.as_ref().expect("an activity's plan");
        let joints_at = |k: usize| -> [f64; 7] { std::array::from_fn(|j| track.position[j][k]) };
        let hand: Vec<Vector3<f64>> = (0..planned.times.len())
            .map(|k| forward(&joints_at(k)).translation.vector)
            .collect();
        let (mut pos_err, mut ori_err, mut corr) = (0.0f64, 0.0f64, 1.0f64);
        for (i, sub) in activity.subtasks.iter().enumerate() {
            let (a, b) = (planned.subtask_starts[i], planned.subtask_end(i));
            let end = forward(&joints_at(b));
            let target = target_pose(&sub.target);
            let e = (end.translation.vector - target.translation.vector).norm();
            result.subtask_position_errors_m.push(e);
            pos_err = pos_err.max(e);
            ori_err = ori_err.max(end.rotation.angle_to(&target.rotation).to_degrees());
            let profile = speed_profile(&planned.times[a..=b], &hand[a..=b]);
            let r = correlation(&profile, &binding.subtasks[i].speed_profile);
            result.subtask_correlations.push(r);
            corr = corr.min(r);
        }
        result.path_bend_m = planned.path_bend_m;
        result.duration_s = Some(planned.duration());
        result.time_scale = planned.time_scale.clone();
        result.grasps = activity.subtasks.iter().map(|s| s.grasp).collect();
        result.joint_space_subtasks = planned.joint_space_subtasks.clone();
        result.position_error_m = Some(pos_err);
        result.orientation_error_deg = Some(ori_err);
        result.speed_correlation = Some(corr);
        result.velocity_ratio = Some(track.velocity_ratio(&limits));
        result.joint_margin_deg = Some(track.position_margin(&limits).to_degrees());
        result.success = pos_err <= c.position_tolerance_m
            && ori_err <= c.orientation_tolerance_deg
            && corr >= c.min_speed_correlation;
        results.push(result);
    }
    let succeeded = results.iter().filter(|r| r.success).count();
    let worst = |f: fn(&PositionResult) -> Option<f64>, max: bool| {
        results
            .iter()
            .filter_map(f)
            .reduce(|a, b| if max { a.max(b) } else { a.min(b) })
    };
    Ok(CheckReport {
        activity: binding.activity.name.clone(),
        space,
        generalisation,
        criteria: c,
        recorded_objects: binding
            .objects
            .iter()
            .map(|(k, v)| (k.clone(), array(v)))
            .collect(),
        moved_objects: moved,
        positions: results.len(),
        succeeded,
        succeeded_slowed: results
            .iter()
            .filter(|r| r.success && r.time_scale.iter().any(|k| *k > 1.0))
            .count(),
        succeeded_regrasped: results
            .iter()
            .filter(|r| r.success && r.grasps.iter().flatten().any(|g| *g != GraspChange::NONE))
            .count(),
        success_rate: succeeded as f64 / results.len().max(1) as f64,
        worst_position_error_m: worst(|r| r.position_error_m, true),
        worst_orientation_error_deg: worst(|r| r.orientation_error_deg, true),
        worst_speed_correlation: worst(|r| r.speed_correlation, false),
        worst_velocity_ratio: worst(|r| r.velocity_ratio, true),
        results,
    })
}
