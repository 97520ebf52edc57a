//! Plans: a stored model rolled out from a start to goals, with a duration and time step, in
//! joint or Cartesian space; subtasks chained so each starts where the previous one ended.
//! For an activity, the goals follow the objects where they stand now; a Cartesian plan can
//! be turned into joint setpoints; every joint plan (and every set of setpoints) is checked
//! against the arm's limits, and refused with the subtask, the joint and the excess named.
//!
//! | step | file |
//! |---|---|
//! | the request checked against the model | [`request`] |
//! | goals for the objects' positions (IK of moved goals) | [`goals`] |
//! | subtasks rolled out one after the other | [`chain`] |
//! | a Cartesian path bent out of the elbow's inner limit | [`workspace`] |
//! | Cartesian plan to joint setpoints | [`setpoints`] |
//! | position and velocity limits, the feasible duration | [`feasibility`] |

mod chain;
pub mod feasibility;
mod goals;
pub mod request;
pub mod setpoints;
pub mod workspace;

use super::codec::Compiled;
use super::refusal::{Refusal, SubtaskRef};
use crate::dmp::GoalScaling;
use crate::http::error::{code, ApiError};
use crate::kinematics::limits::{JointLimits, LimitViolation};
use crate::kinematics::IkConfig;
use crate::storage::Space;
use chain::Chain;
use feasibility::{stretched, JointTrack};
use request::{Request, MAX_DURATION_S};
use serde::{Deserialize, Serialize};
pub use setpoints::JointSetpoints;
use std::collections::BTreeMap;
use uuid::Uuid;

/// What a plan is asked for.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanSpec {
    #[serde(default)]
    pub space: Option<Space>,
    /// The robot's current state in the plan's space (joints, rad; or pose x y z qw qx qy qz).
    pub start: Option<Vec<f64>>,
    /// The robot's current joints (rad), in either space: a Cartesian plan starts at their
    /// flange pose (LWR 4+ forward kinematics). Instead of `start`.
    #[serde(default)]
    pub start_joints: Option<Vec<f64>>,
    /// The final goal in the plan's space.
    pub goal: Option<Vec<f64>>,
    /// A goal per subtask (`null` keeps the recorded one); the last one is overridden by `goal`.
    #[serde(default)]
    pub goals: Option<Vec<Option<Vec<f64>>>>,
    /// Where the activity's objects stand now: name to x, y, z (m, base frame). Goals attached
    /// to an object move with it; the demonstration recorded nearest is used.
    #[serde(default)]
    pub objects: Option<BTreeMap<String, Vec<f64>>>,
    /// Also give a Cartesian plan as joint setpoints (inverse kinematics of every sample).
    #[serde(default)]
    pub joint_setpoints: bool,
    /// Total duration (s); subtasks keep their recorded proportions.
    pub duration: Option<f64>,
    /// Time step (s).
    pub dt: Option<f64>,
    /// How goals other than the recorded ones are reached: `similarity` (the default for
    /// plans with objects: the demonstrated path moved, turned and scaled as a whole, its speed
    /// profile kept), `offset` (the demonstrated movement plus the start and goal offsets) or
    /// `paper` (eq. 2, the forcing term scaled by `g - y0`; the default otherwise).
    #[serde(default)]
    pub generalisation: Option<GoalScaling>,
}

/// Default plan time step: 100 Hz; the bridge interpolates to the FRI cycle.
pub const DEFAULT_DT: f64 = 0.01;

/// A planned trajectory: named columns sampled every `dt`.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    pub space: Space,
    pub dt: f64,
    pub times: Vec<f64>,
    pub names: Vec<String>,
    /// Column-major: `position[d][k]` is column `d` at sample `k`.
    pub position: Vec<Vec<f64>>,
    pub velocity_names: Vec<String>,
    pub velocity: Vec<Vec<f64>>,
    pub acceleration_names: Vec<String>,
    pub acceleration: Vec<Vec<f64>>,
    /// Sample index where each subtask starts.
    pub subtask_starts: Vec<usize>,
    /// A Cartesian plan's joint setpoints, when asked for.
    pub setpoints: Option<JointSetpoints>,
    /// The activity's subtasks and where each should leave the hand.
    pub activity: Option<PlannedActivity>,
    /// Which recorded demonstration the plan was made from (filled in by the caller, who knows
    /// the stored ids).
    pub selection: Option<Selection>,
    /// A Cartesian plan: how far its path was bent away from the shoulder to keep the elbow in
    /// range, m (0 when it was not; see [`workspace`]).
    pub path_bend_m: Option<f64>,
}

/// The subtasks of an activity's plan.
#[derive(Debug, Clone, Serialize)]
pub struct PlannedActivity {
    pub activity: String,
    /// How the moved goals were reached.
    pub generalisation: GoalScaling,
    pub subtasks: Vec<PlannedSubtask>,
}

#[derive(Debug, Clone, Serialize)]
pub struct PlannedSubtask {
    pub name: String,
    /// The object the goal is attached to.
    pub object: Option<String>,
    /// True if the goal moved with its object.
    pub moved: bool,
    /// Where the hand should end: x, y, z (m), qw, qx, qy, qz.
    pub target: [f64; 7],
}

/// The demonstration a plan was made from: the lookup table's answer.
#[derive(Debug, Clone, Serialize)]
pub struct Selection {
    pub demonstration_id: Uuid,
    pub primitive_id: Uuid,
    /// Where the objects stood when it was recorded.
    pub recorded_objects: BTreeMap<String, [f64; 3]>,
    /// Distance of the requested object positions from the recorded ones, m (see
    /// `ActivityBinding::distance`); absent when the request named no objects.
    pub distance_m: Option<f64>,
    /// Demonstrations at distinct object positions the choice was made from.
    pub candidates: usize,
}

impl Plan {
    /// The subtask that sample `k` belongs to (a boundary sample starts the next one).
    pub fn subtask_of(&self, k: usize) -> usize {
        self.subtask_starts
            .partition_point(|&s| s <= k)
            .saturating_sub(1)
    }

    /// The last sample of subtask `i` (shared with the next one's first).
    pub fn subtask_end(&self, i: usize) -> usize {
        self.subtask_starts
            .get(i + 1)
            .copied()
            .unwrap_or(self.times.len() - 1)
    }

    /// The plan's joints to check against the limits: a joint plan's columns or a Cartesian
    /// plan's setpoints.
    pub fn joint_track(&self) -> Option<JointTrack<'_>> {
        match (self.space, &self.setpoints) {
            (Space::Joint, _) => Some(JointTrack {
                times: &self.times,
                position: &self.position,
                velocity: &self.velocity,
            }),
            (Space::Cartesian, Some(s)) => Some(JointTrack {
                times: &self.times,
                position: &s.position,
                velocity: &s.velocity,
            }),
            (Space::Cartesian, None) => None,
        }
    }
}

fn not_an_activity() -> ApiError {
    ApiError::invalid(
        code::NOT_AN_ACTIVITY,
        "This task's demonstration was uploaded without object positions, so its goals cannot follow objects. Upload it again with \"objects\" (where each object stood), or plan without objects.",
    )
}

/// Rolls `model` out as `spec` asks; `max_samples` bounds the plan's size.
pub fn plan(model: &Compiled, spec: &PlanSpec, max_samples: usize) -> Result<Plan, ApiError> {
    plan_checked(model, &request::check(model, spec, max_samples)?)
}

/// [`plan`] of a request already checked against `model` ([`request::check`]).
pub fn plan_checked(model: &Compiled, request: &Request) -> Result<Plan, ApiError> {
    Planner::new(model, request)?.plan()
}

/// [`plan`], and where it is refused only as too fast, the plan at the feasible duration the
/// refusal names (the same path, slower) with that duration; for the generalisation check and
/// figures, which compare shapes over normalised time.
pub fn plan_at_feasible_pace(
    model: &Compiled,
    spec: &PlanSpec,
    max_samples: usize,
) -> Result<(Plan, Option<f64>), ApiError> {
    match plan(model, spec, max_samples) {
        Err(ApiError::Refused(r)) if r.code() == "plan_too_fast" => {
            match r.fields().feasible_duration_s {
                Some(feasible) => {
                    let slower = PlanSpec {
                        duration: Some(feasible),
                        ..spec.clone()
                    };
                    plan(model, &slower, max_samples).map(|p| (p, Some(feasible)))
                }
                None => Err(ApiError::Refused(r)),
            }
        }
        other => other.map(|p| (p, None)),
    }
}

/// One checked request against one model: the goals are worked out once, the rollout can be
/// repeated at other durations (to find a feasible one).
struct Planner<'a> {
    model: &'a Compiled,
    request: &'a Request,
    /// Goals in the plan's space.
    goals: Vec<Option<Vec<f64>>>,
    /// Joint goals, when known (recorded, or IK of the objects' targets): the posture
    /// reference of joint setpoints.
    joint_goals: Option<Vec<Option<Vec<f64>>>>,
    activity: Option<PlannedActivity>,
    ik: IkConfig,
}

impl<'a> Planner<'a> {
    fn new(model: &'a Compiled, request: &'a Request) -> Result<Self, ApiError> {
        let ik = IkConfig::default();
        let n = model.subtasks.len();
        let binding = model.binding.as_ref();
        let targets = match &request.objects {
            Some(objects) => Some(binding.ok_or_else(not_an_activity)?.targets(objects)?),
            None => binding.map(|b| b.targets(&BTreeMap::new())).transpose()?,
        };
        let (goals, joint_goals) = match (&targets, binding, &request.objects) {
            (Some(t), Some(b), Some(_)) => {
                let joint = goals::joint_goals(b, t, &ik)?;
                let goals = match request.space {
                    Space::Joint => joint.clone(),
                    Space::Cartesian => goals::cartesian_goals(t),
                };
                (goals, Some(joint))
            }
            _ => {
                let recorded = request.goals.iter().all(Option::is_none);
                let joint_goals = match request.space {
                    Space::Joint => Some(request.goals.clone()),
                    Space::Cartesian => recorded.then(|| vec![None; n]),
                };
                (request.goals.clone(), joint_goals)
            }
        };
        let activity = binding.zip(targets.as_ref()).map(|(b, t)| PlannedActivity {
            activity: b.activity.name.clone(),
            generalisation: request.generalisation,
            subtasks: b
                .subtasks
                .iter()
                .zip(t)
                .map(|(s, t)| PlannedSubtask {
                    name: s.name.clone(),
                    object: t.object.clone(),
                    moved: t.moved,
                    target: request::pose_row(&crate::dmp::Pose {
                        position: t.pose.translation.vector,
                        orientation: t.pose.rotation,
                    }),
                })
                .collect(),
        });
        Ok(Planner {
            model,
            request,
            goals,
            joint_goals,
            activity,
            ik,
        })
    }

    fn subtask(&self, i: usize) -> SubtaskRef {
        SubtaskRef {
            index: i,
            name: self
                .model
                .binding
                .as_ref()
                .and_then(|b| b.subtasks.get(i))
                .map(|s| s.name.clone())
                .unwrap_or_else(|| format!("subtask {i}")),
        }
    }

    /// The rollout at `duration`, with setpoints if asked for.
    fn roll(&self, duration: f64) -> Result<Plan, ApiError> {
        let r = self.request;
        let mut plan = chain::roll(
            self.model,
            &Chain {
                space: r.space,
                start: r.start.as_deref(),
                goals: &self.goals,
                duration,
                dt: r.dt,
                generalisation: r.generalisation,
            },
        )?;
        if r.space == Space::Cartesian {
            plan.path_bend_m = Some(workspace::keep_wrist_in_reach(
                &mut plan,
                self.ik.limit_margin_rad,
            ));
        }
        if r.joint_setpoints {
            let learned_joints = self.model.subtasks.iter().all(|s| s.joint.is_some());
            let posture = match (&self.joint_goals, learned_joints) {
                (Some(goals), true) => {
                    let start = r.start_joints.map(|q| q.to_vec());
                    let p = chain::roll(
                        self.model,
                        &Chain {
                            space: Space::Joint,
                            start: start.as_deref(),
                            goals,
                            duration,
                            dt: r.dt,
                            generalisation: r.generalisation,
                        },
                    )?;
                    (p.times.len() == plan.times.len()).then_some(p)
                }
                _ => None,
            };
            let seed =
                match (r.start_joints, &posture) {
                    (Some(q), _) => q,
                    (None, Some(p)) => std::array::from_fn(|j| p.position[j][0]),
                    (None, None) => return Err(request::bad_plan(
                        "Joint setpoints need the robot's joints to start from: give start_joints."
                            .into(),
                    )),
                };
            let starts = plan.subtask_starts.clone();
            let subtask_of =
                |k: usize| self.subtask(starts.partition_point(|&s| s <= k).saturating_sub(1));
            let setpoints = setpoints::solve(
                &plan,
                &seed,
                posture.as_ref().map(|p| p.position.as_slice()),
                &self.ik,
                subtask_of,
            )?;
            plan.setpoints = Some(setpoints);
        }
        Ok(plan)
    }

    /// Rolls out at the requested duration and checks the limits.
    fn plan(&self) -> Result<Plan, ApiError> {
        let limits = JointLimits::default();
        let duration = self.request.duration;
        let mut plan = self.roll(duration)?;
        if let Some(track) = plan.joint_track() {
            if let Err(v) = track.check(&limits) {
                let ratio = track.velocity_ratio(&limits);
                return Err(self.refusal(&plan, v, duration, ratio).into());
            }
        }
        plan.activity = self.activity.clone();
        Ok(plan)
    }

    /// The refusal for `violation` of `plan` at `duration`; for a velocity violation, the
    /// duration at which the plan is within every limit.
    fn refusal(
        &self,
        plan: &Plan,
        violation: feasibility::Violation,
        duration: f64,
        ratio: f64,
    ) -> Refusal {
        let k = violation.sample;
        let subtask = self.subtask(plan.subtask_of(k));
        let time_s = plan.times[k];
        match violation.limit {
            LimitViolation::Velocity {
                joint,
                value_rad_s,
                limit_rad_s,
                excess_rad_s,
            } => Refusal::TooFast {
                subtask,
                joint,
                time_s,
                speed_deg_s: value_rad_s.abs().to_degrees(),
                limit_deg_s: limit_rad_s.to_degrees(),
                excess_deg_s: excess_rad_s.to_degrees(),
                duration_s: duration,
                feasible_duration_s: self.feasible_duration(duration, ratio),
            },
            LimitViolation::Position {
                joint,
                value_rad,
                upper_rad,
                excess_rad,
                ..
            } => Refusal::JointLimit {
                subtask,
                joint,
                time_s,
                value_deg: value_rad.to_degrees(),
                limit_deg: upper_rad.to_degrees(),
                excess_deg: excess_rad.to_degrees(),
            },
            LimitViolation::NotFinite { joint, .. } => Refusal::JointLimit {
                subtask,
                joint,
                time_s,
                value_deg: f64::NAN,
                limit_deg: f64::NAN,
                excess_deg: f64::INFINITY,
            },
        }
    }

    /// The shortest duration, found by stretching and rolling out again (at most four times),
    /// at which the plan is within every limit; `None` if there is none up to an hour.
    fn feasible_duration(&self, duration: f64, ratio: f64) -> Option<f64> {
        let limits = JointLimits::default();
        let (mut d, mut r) = (duration, ratio);
        for _ in 0..4 {
            d = stretched(d, r.max(1.0));
            if d > MAX_DURATION_S {
                return None;
            }
            let plan = self.roll(d).ok()?;
            let track = plan.joint_track()?;
            match track.check(&limits) {
                Ok(()) => return Some(d),
                Err(v) if matches!(v.limit, LimitViolation::Velocity { .. }) => {
                    r = track.velocity_ratio(&limits);
                }
                Err(_) => return None,
            }
        }
        None
    }
}
