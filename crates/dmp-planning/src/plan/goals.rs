//! Goals of an activity's subtasks for the objects where they stand now, in the plan's space.
//!
//! A goal that moved with its object is first tried with the demonstrated grasp (turned with
//! the object's bearing, see [`dmp_core::activities::binding`]); where the arm cannot take it, the
//! other grasps the activity allows ([`GraspFreedom`]: the hand turned about the object's
//! vertical axis, the object tilted a little) are tried nearest first
//! ([`dmp_core::activities::grasp`]), and the first the arm can take is the goal. Its joints come
//! from inverse kinematics seeded at the joints the demonstration ended that subtask in and
//! pulled toward them in the arm's null space, so the patient's posture (the elbow's height, the
//! wrist's turn) carries over; a fixed goal keeps the demonstrated joints. A Cartesian plan takes
//! the chosen poses as its goals, a joint plan their joints.
//!
//! When no allowed grasp reaches the object, the refusal says which of the activity's
//! constraints stands in the way and by how much: the smallest turn beyond the allowed one, or
//! else the smallest tilt, with which the arm would reach it, or the distance by which even the
//! nearest allowed grasp is out of reach.

use super::request::pose_row;
use crate::error::PlanError;
use crate::refusal::{Refusal, SubtaskRef};
use dmp_core::activities::grasp::{candidates, GraspChange, TILT_COST};
use dmp_core::activities::{ActivityBinding, GoalAnchor, GraspFreedom, Target};
use dmp_core::dmp::Pose;
use dmp_core::kinematics::{check_reach, inverse, IkConfig, IkError, JointLimits, JOINTS};
use nalgebra::Isometry3;

/// A subtask's goal as planned.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedGoal {
    /// Where the hand ends: the target, or the other grasp of its object that was chosen.
    pub pose: Isometry3<f64>,
    /// The joints there, for a goal that moved (`None` keeps the demonstrated ones).
    pub joints: Option<[f64; JOINTS]>,
    /// For a goal that moved with its object: how the grasp differs from the demonstrated one.
    pub grasp: Option<GraspChange>,
}

/// Largest turn tried when looking for the constraint that stands in the way, deg.
const EXPLAIN_TURN_DEG: f64 = 180.0;
/// Largest tilt tried likewise, deg.
const EXPLAIN_TILT_DEG: f64 = 45.0;
/// Steps of those tries, deg.
const EXPLAIN_TURN_STEP_DEG: f64 = 10.0;
const EXPLAIN_TILT_STEP_DEG: f64 = 5.0;

/// Why one pose cannot be taken, as a distance (m) and words.
fn shortfall(e: &IkError) -> (f64, String) {
    match e {
        IkError::OutOfReach {
            distance_m,
            reach_m,
        } => (
            distance_m - reach_m,
            format!(
                "the hand would be {distance_m:.3} m from the shoulder, {:.3} m beyond the arm's reach of {reach_m:.3} m",
                distance_m - reach_m
            ),
        ),
        IkError::WristOutOfReach {
            distance_m,
            min_m,
            max_m,
        } => {
            let by = if distance_m > max_m {
                distance_m - max_m
            } else {
                min_m - distance_m
            };
            (
                by,
                format!(
                    "the wrist would be {distance_m:.3} m from the shoulder; the elbow allows {min_m:.3}-{max_m:.3} m ({by:.3} m outside)"
                ),
            )
        }
        IkError::Unreachable {
            position_error_m, ..
        } => (
            *position_error_m,
            format!(
                "the joint limits keep the hand {:.1} mm from its goal at best",
                position_error_m * 1e3
            ),
        ),
        IkError::InvalidInput(m) => (0.0, m.clone()),
    }
}

/// One goal's search: the demonstrated joints to seed and pull toward, the limits and the
/// solver's settings.
struct Search<'a> {
    target: &'a Target,
    demonstrated: [f64; JOINTS],
    limits: JointLimits,
    ik: &'a IkConfig,
}

impl Search<'_> {
    /// The joints of the target changed by `change`, or why the arm cannot take it.
    fn solve(&self, change: &GraspChange, cfg: &IkConfig) -> Result<[f64; JOINTS], IkError> {
        let pose = self.pose(change);
        check_reach(
            &pose,
            &self.limits,
            cfg.limit_margin_rad,
            cfg.position_tolerance_m,
        )?;
        inverse(
            &pose,
            &self.demonstrated,
            &self.demonstrated,
            &self.limits,
            cfg,
        )
    }

    fn pose(&self, change: &GraspChange) -> Isometry3<f64> {
        match &self.target.object_position {
            Some(centre) => change.apply(&self.target.pose, centre),
            None => self.target.pose,
        }
    }

    /// The first of `changes` the arm can take, or the smallest shortfall among them (m, and
    /// why). The demonstrated grasp (`GraspChange::NONE`) is solved with the full solver, the
    /// others with one restart: a grasp that needs more is left for the next.
    fn first(
        &self,
        changes: &[GraspChange],
    ) -> Result<(GraspChange, [f64; JOINTS]), (f64, String)> {
        let quick = IkConfig {
            restarts: self.ik.restarts.min(1),
            ..*self.ik
        };
        let mut nearest = (f64::INFINITY, "no grasp was tried".to_string());
        for c in changes {
            let cfg = if *c == GraspChange::NONE {
                self.ik
            } else {
                &quick
            };
            match self.solve(c, cfg) {
                Ok(q) => return Ok((*c, q)),
                Err(e) => {
                    let s = shortfall(&e);
                    if s.0 < nearest.0 {
                        nearest = s;
                    }
                }
            }
        }
        Err(nearest)
    }
}

/// The refusal for a moved goal no allowed grasp reaches: which constraint stands in the way.
fn unreachable(
    binding: &ActivityBinding,
    index: usize,
    search: &Search<'_>,
    freedom: &GraspFreedom,
    nearest: (f64, String),
) -> Refusal {
    let target = search.target;
    let object = target.object.clone().unwrap_or_default();
    let allowed = format!(
        "upright within {:.0} deg and the hand turned at most {:.0} deg about it from the demonstrated grasp",
        freedom.tilt_deg, freedom.turn_deg
    );
    let turns: Vec<GraspChange> = candidates(EXPLAIN_TURN_DEG, 0.0)
        .into_iter()
        .filter(|c| c.turn_deg.abs() > freedom.turn_deg + 1e-9)
        .filter(|c| (c.turn_deg / EXPLAIN_TURN_STEP_DEG).fract().abs() < 1e-9)
        .collect();
    let tilts: Vec<GraspChange> = (1..)
        .map(|k| freedom.tilt_deg + k as f64 * EXPLAIN_TILT_STEP_DEG)
        .take_while(|t| *t <= EXPLAIN_TILT_DEG + 1e-9)
        .flat_map(|tilt_deg| {
            (0..4).map(move |d| GraspChange {
                turn_deg: 0.0,
                tilt_deg,
                tilt_toward_deg: 90.0 * d as f64,
            })
        })
        .collect();
    let (constraint, excess, excess_unit, reason) = if let Ok((c, _)) = search.first(&turns) {
        let by = c.turn_deg.abs() - freedom.turn_deg;
        (
                "turn",
                by,
                "deg",
                format!(
                    "the arm reaches it only with the hand turned {:.0} deg about the {object}, {by:.0} deg more than the activity allows",
                    c.turn_deg.abs()
                ),
            )
    } else if let Ok((c, _)) = search.first(&tilts) {
        let by = c.tilt_deg - freedom.tilt_deg;
        (
                "tilt",
                by,
                "deg",
                format!(
                    "the arm reaches it only with the {object} tilted {:.0} deg from upright, {by:.0} deg more than the activity allows",
                    c.tilt_deg
                ),
            )
    } else {
        // Out of reach at every allowed grasp: by how much at the nearest one.
        let (by, why) = nearest;
        (
            "reach",
            by,
            "m",
            format!("at every grasp with the {object} {allowed}, {why}"),
        )
    };
    let p = target.object_position.unwrap_or_else(|| {
        target.pose.translation.vector - binding.subtasks[index].offset.unwrap_or_default()
    });
    Refusal::ObjectUnreachable {
        subtask: SubtaskRef {
            index,
            name: binding.subtasks[index].name.clone(),
        },
        object,
        position_m: [p.x, p.y, p.z],
        constraint,
        excess,
        excess_unit,
        reason,
    }
}

fn freedom_of(binding: &ActivityBinding, i: usize, target: &Target) -> GraspFreedom {
    match &binding.subtasks[i].goal {
        GoalAnchor::Object { grasp, .. } if target.object_position.is_some() => *grasp,
        _ => GraspFreedom::EXACT,
    }
}

/// Every subtask's goal for `targets`: moved goals at an allowed grasp the arm can take, with
/// their joints; the others as recorded.
pub fn plan_goals(
    binding: &ActivityBinding,
    targets: &[Target],
    ik: &IkConfig,
) -> Result<Vec<PlannedGoal>, PlanError> {
    targets
        .iter()
        .enumerate()
        .map(|(i, t)| {
            if !t.moved {
                return Ok(PlannedGoal {
                    pose: t.pose,
                    joints: None,
                    grasp: None,
                });
            }
            let freedom = freedom_of(binding, i, t);
            let search = Search {
                target: t,
                demonstrated: binding.subtasks[i].goal_joints,
                limits: JointLimits::default(),
                ik,
            };
            match search.first(&candidates(freedom.turn_deg, freedom.tilt_deg)) {
                Ok((change, q)) => Ok(PlannedGoal {
                    pose: search.pose(&change),
                    joints: Some(q),
                    grasp: t.object.is_some().then_some(change),
                }),
                Err(nearest) => Err(unreachable(binding, i, &search, &freedom, nearest).into()),
            }
        })
        .collect()
}

/// Least difference (degrees of turn, a degree of tilt counting [`TILT_COST`]) between a grasp
/// tried because the path to or from another could not be followed and every grasp tried
/// before: the paths of grasps a few degrees apart are nearly the same path.
pub const REGRASP_STEP_DEG: f64 = 10.0;

fn apart(a: &GraspChange, b: &GraspChange) -> f64 {
    let (ta, tb) = (
        a.tilt_toward_deg.to_radians(),
        b.tilt_toward_deg.to_radians(),
    );
    let lean = |t: f64, d: f64| (t * d.cos(), t * d.sin());
    let (xa, ya) = lean(a.tilt_deg, ta);
    let (xb, yb) = lean(b.tilt_deg, tb);
    (a.turn_deg - b.turn_deg).abs() + TILT_COST * ((xa - xb).hypot(ya - yb))
}

/// For the moved goal of subtask `i`, the next allowed grasp, nearest the demonstrated one, at
/// least [`REGRASP_STEP_DEG`] from every grasp in `tried`, that the arm can take: what to try
/// when the path to or from the goal at the grasps tried cannot be followed.
pub fn next_goal(
    binding: &ActivityBinding,
    i: usize,
    target: &Target,
    tried: &[GraspChange],
    ik: &IkConfig,
) -> Option<PlannedGoal> {
    let freedom = freedom_of(binding, i, target);
    let search = Search {
        target,
        demonstrated: binding.subtasks[i].goal_joints,
        limits: JointLimits::default(),
        ik,
    };
    let further: Vec<GraspChange> = candidates(freedom.turn_deg, freedom.tilt_deg)
        .into_iter()
        .filter(|c| tried.iter().all(|t| apart(c, t) >= REGRASP_STEP_DEG - 1e-9))
        .collect();
    let (change, q) = search.first(&further).ok()?;
    Some(PlannedGoal {
        pose: search.pose(&change),
        joints: Some(q),
        grasp: Some(change),
    })
}

/// Joint goals: the joints of every moved goal (`None` keeps the recorded goal).
pub fn joint_goals(goals: &[PlannedGoal]) -> Vec<Option<Vec<f64>>> {
    goals.iter().map(|g| g.joints.map(|q| q.to_vec())).collect()
}

/// Cartesian goals: every goal's pose, as `x, y, z, qw, qx, qy, qz`.
pub fn cartesian_goals(goals: &[PlannedGoal]) -> Vec<Option<Vec<f64>>> {
    goals
        .iter()
        .map(|g| {
            Some(
                pose_row(&Pose {
                    position: g.pose.translation.vector,
                    orientation: g.pose.rotation,
                })
                .to_vec(),
            )
        })
        .collect()
}
