//! Plans: a stored model rolled out from a start to goals, with a duration and time step, in
//! joint or Cartesian space; subtasks chained so each starts where the previous one ended,
//! each starting and ending at rest on its goal. For an activity, the goals follow the objects
//! where they stand now, at a grasp the arm can take; a Cartesian plan is always turned into
//! joint setpoints; every plan's joints are checked against the arm's limits. A plan that is
//! only too fast for the velocity or acceleration limits at the asked pace is slowed, subtask
//! by subtask, to the fastest timing within them (its `time_scale` says by how much), or, if
//! the request says so (`"on_too_fast": "refuse"`), refused; every other violation is refused
//! with the subtask, the joint and the excess named.
//!
//! **Choice of the defaults** (what a request that names only the objects gets, which is what
//! the robot bridge sends): an activity is planned in Cartesian space with the similarity
//! generalisation, judged and streamed through its joint setpoints, and slowed where it is too
//! fast; the generalisation check measured this best (README, "Activities of daily living").
//! A task without objects is planned in joint space (its goals, when given, are joints).
//!
//! | step | file |
//! |---|---|
//! | the request checked against the model | [`request`] |
//! | goals for the objects' positions (a grasp the arm can take, its IK) | [`goals`] |
//! | subtasks rolled out one after the other | [`chain`] |
//! | a Cartesian path bent out of the elbow's inner limit | [`workspace`] |
//! | Cartesian plan to joint setpoints | [`setpoints`] |
//! | position, velocity and acceleration limits, the feasible timing | [`feasibility`] |

mod chain;
pub mod feasibility;
mod goals;
pub mod request;
pub mod setpoints;
pub mod tracking_memo;
pub mod workspace;

use super::codec::Compiled;
use super::refusal::{Refusal, SubtaskRef, ACCELERATION_UNIT, VELOCITY_UNIT};
use crate::error::{code, PlanError};
use crate::model::Space;
use chain::Chain;
use dmp_core::activities::{GraspChange, Target};
use dmp_core::dmp::GoalScaling;
use dmp_core::kinematics::limits::{JointLimits, LimitViolation};
use dmp_core::kinematics::IkConfig;
use feasibility::{stretched, JointTrack};
use goals::PlannedGoal;
use request::{Request, MAX_DURATION_S};
use serde::{Deserialize, Serialize};
pub use setpoints::JointSetpoints;
use std::collections::BTreeMap;
use tracking_memo::TrackingMemo;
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
    /// Give a Cartesian plan's joint setpoints (inverse kinematics of every sample) in the
    /// response: by default yes. They are computed and checked against the limits either way.
    #[serde(default)]
    pub joint_setpoints: Option<bool>,
    /// Total duration (s) at the asked pace; subtasks keep their recorded proportions.
    pub duration: Option<f64>,
    /// What to do when the plan would exceed a velocity or acceleration limit at the asked
    /// pace: `slow` (the default) or `refuse`.
    #[serde(default)]
    pub on_too_fast: Option<OnTooFast>,
    /// Time step (s).
    pub dt: Option<f64>,
    /// How goals other than the recorded ones are reached: `similarity` (the default: the
    /// demonstrated path moved, turned and scaled as a whole, its speed profile kept), `offset`
    /// (the demonstrated movement plus the start and goal offsets) or `paper` (eq. 2, the
    /// forcing term scaled by `g - y0`).
    #[serde(default)]
    pub generalisation: Option<GoalScaling>,
}

/// Default plan time step: 100 Hz; the bridge interpolates to the FRI cycle.
pub const DEFAULT_DT: f64 = 0.01;

/// What a plan too fast for the robot's velocity or acceleration limits becomes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OnTooFast {
    /// Each subtask that is too fast is slowed, its speed profile's shape kept, to the fastest
    /// timing within the limits.
    #[default]
    Slow,
    /// Refused as `plan_too_fast`, with a total duration that is within every limit.
    Refuse,
}

/// Rounds of slowing before a plan that is still too fast is refused (the setpoints of a
/// slower Cartesian plan can differ a little, so the ratios are confirmed by rolling out again).
const SLOWING_ROUNDS: usize = 4;
/// Slowed subtasks are slowed this much more than their ratio says (2 %).
pub const SLOWING_MARGIN: f64 = 1.02;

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
    /// Per subtask, how much slower than asked it was planned to stay within the velocity and
    /// acceleration limits: its duration over its share of the asked one (1 as asked).
    pub time_scale: Vec<f64>,
    /// A Cartesian plan's subtasks whose hand path the arm could not follow, followed in joint
    /// space instead (see [`setpoints::solve`]); their Cartesian columns are the hand's pose
    /// along the joint path.
    pub joint_space_subtasks: Vec<usize>,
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
    /// A goal that moved with its object: how the grasp chosen differs from the demonstrated
    /// one (turned about the object's axis, tilted), within what the activity allows.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grasp: Option<GraspChange>,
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
    /// A plan in `space` sampled every `dt` with no columns and no samples yet, and nothing of
    /// the stages after the rollout (setpoints, activity, selection, path bends, slowing): what
    /// chaining the subtasks' rollouts fills in.
    pub(crate) fn empty(space: Space, dt: f64) -> Plan {
        Plan {
            space,
            dt,
            times: Vec::new(),
            names: Vec::new(),
            position: Vec::new(),
            velocity_names: Vec::new(),
            velocity: Vec::new(),
            acceleration_names: Vec::new(),
            acceleration: Vec::new(),
            subtask_starts: Vec::new(),
            setpoints: None,
            activity: None,
            selection: None,
            path_bend_m: None,
            time_scale: Vec::new(),
            joint_space_subtasks: Vec::new(),
        }
    }

    /// A Cartesian plan of one subtask with only its positions and velocities, as the unit
    /// tests of the plan's stages build them.
    #[cfg(test)]
    pub(crate) fn one_cartesian_subtask(
        dt: f64,
        times: Vec<f64>,
        position: Vec<Vec<f64>>,
        velocity: Vec<Vec<f64>>,
    ) -> Plan {
        Plan {
            times,
            position,
            velocity,
            subtask_starts: vec![0],
            ..Plan::empty(Space::Cartesian, dt)
        }
    }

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
                acceleration: &self.acceleration,
            }),
            (Space::Cartesian, Some(s)) => Some(JointTrack {
                times: &self.times,
                position: &s.position,
                velocity: &s.velocity,
                acceleration: &s.acceleration,
            }),
            (Space::Cartesian, None) => None,
        }
    }

    /// The plan's duration, s.
    pub fn duration(&self) -> f64 {
        self.times.last().copied().unwrap_or(0.0)
    }
}

/// The joints of a Cartesian plan's goals, the posture reference of its setpoints: the
/// recorded ones (`None`) where no goal is given, inverse kinematics of the given goals seeded
/// at the recorded joints; `None` when joints were not learned or a goal has no solution (the
/// setpoints then follow the previous sample's posture).
fn cartesian_joint_goals(
    model: &Compiled,
    goals: &[Option<Vec<f64>>],
    ik: &IkConfig,
) -> Option<Vec<Option<Vec<f64>>>> {
    let limits = JointLimits::default();
    model
        .subtasks
        .iter()
        .zip(goals)
        .map(|(s, g)| match g {
            None => Some(None),
            Some(g) => {
                let recorded = s.joint.as_ref()?.goal();
                let seed: [f64; 7] = recorded.try_into().ok()?;
                let pose = request::pose_of("goal", g).ok()?;
                let target = nalgebra::Isometry3::from_parts(
                    nalgebra::Translation3::from(pose.position),
                    pose.orientation,
                );
                dmp_core::kinematics::inverse(&target, &seed, &seed, &limits, ik)
                    .ok()
                    .map(|q| Some(q.to_vec()))
            }
        })
        .collect()
}

fn not_an_activity() -> PlanError {
    PlanError::invalid(
        code::NOT_AN_ACTIVITY,
        "This task's demonstration was uploaded without object positions, so its goals cannot follow objects. Upload it again with \"objects\" (where each object stood), or plan without objects.",
    )
}

/// Rolls `model` out as `spec` asks; `max_samples` bounds the plan's size.
pub fn plan(model: &Compiled, spec: &PlanSpec, max_samples: usize) -> Result<Plan, PlanError> {
    plan_checked(model, &request::check(model, spec, max_samples)?)
}

/// [`plan`] of a request already checked against `model` ([`request::check`]).
pub fn plan_checked(model: &Compiled, request: &Request) -> Result<Plan, PlanError> {
    Planner::new(model, request)?.plan()
}

/// Whether a refusal is of a path (not of a goal, not of the pace): another grasp of an object
/// at one of its ends might change it.
fn path_refusal(e: &PlanError) -> Option<usize> {
    match e {
        PlanError::Refused(r)
            if matches!(
                **r,
                Refusal::PathUnreachable { .. } | Refusal::JointLimit { .. }
            ) =>
        {
            Some(r.subtask().index)
        }
        _ => None,
    }
}

/// One checked request against one model: the goals are worked out once (and again with
/// another grasp when a path to or from one cannot be followed), the rollout can be repeated at
/// other timings (to slow a subtask that is too fast).
struct Planner<'a> {
    model: &'a Compiled,
    request: &'a Request,
    /// The activity's targets for the request's objects, when it has some.
    targets: Option<Vec<Target>>,
    /// With objects: each subtask's goal at a grasp the arm can take.
    planned: Option<Vec<PlannedGoal>>,
    /// Goals in the plan's space.
    goals: Vec<Option<Vec<f64>>>,
    /// Joint goals, when known (recorded, or IK of the objects' targets): the posture
    /// reference of joint setpoints.
    joint_goals: Option<Vec<Option<Vec<f64>>>>,
    activity: Option<PlannedActivity>,
    ik: IkConfig,
    /// Follow a Cartesian subtask in joint space where the arm cannot follow its hand path.
    joint_fallback: bool,
}

/// Most other grasps tried, over a plan, because a path to or from a goal could not be followed.
pub const MAX_REGRASPS: usize = 6;

impl<'a> Planner<'a> {
    fn new(model: &'a Compiled, request: &'a Request) -> Result<Self, PlanError> {
        let ik = IkConfig::default();
        let binding = model.binding.as_ref();
        let targets = match &request.objects {
            Some(objects) => Some(binding.ok_or_else(not_an_activity)?.targets(objects)?),
            None => binding.map(|b| b.targets(&BTreeMap::new())).transpose()?,
        };
        let planned = match (&targets, binding, &request.objects) {
            (Some(t), Some(b), Some(_)) => Some(goals::plan_goals(b, t, &ik)?),
            _ => None,
        };
        let mut planner = Planner {
            model,
            request,
            targets,
            planned,
            goals: Vec::new(),
            joint_goals: None,
            activity: None,
            ik,
            joint_fallback: false,
        };
        planner.derive_goals();
        Ok(planner)
    }

    /// The goals in the plan's space, the joint goals and the activity's subtasks, from the
    /// planned goals (or the request's).
    fn derive_goals(&mut self) {
        let (model, request) = (self.model, self.request);
        let (goals, joint_goals) = match &self.planned {
            Some(p) => {
                let joint = goals::joint_goals(p);
                let goals = match request.space {
                    Space::Joint => joint.clone(),
                    Space::Cartesian => goals::cartesian_goals(p),
                };
                (goals, Some(joint))
            }
            None => {
                let joint_goals = match request.space {
                    Space::Joint => Some(request.goals.clone()),
                    Space::Cartesian => cartesian_joint_goals(model, &request.goals, &self.ik),
                };
                (request.goals.clone(), joint_goals)
            }
        };
        let planned = self.planned.as_ref();
        self.activity = model
            .binding
            .as_ref()
            .zip(self.targets.as_ref())
            .map(|(b, t)| PlannedActivity {
                activity: b.activity.name.clone(),
                generalisation: request.generalisation,
                subtasks: b
                    .subtasks
                    .iter()
                    .zip(t)
                    .enumerate()
                    .map(|(i, (s, t))| {
                        let goal = planned.map(|p| &p[i]);
                        let pose = goal.map_or(t.pose, |g| g.pose);
                        PlannedSubtask {
                            name: s.name.clone(),
                            object: t.object.clone(),
                            moved: t.moved,
                            target: request::pose_row(&dmp_core::dmp::Pose {
                                position: pose.translation.vector,
                                orientation: pose.rotation,
                            }),
                            grasp: goal.and_then(|g| g.grasp),
                        }
                    })
                    .collect(),
            });
        self.goals = goals;
        self.joint_goals = joint_goals;
    }

    /// After a refusal of the path of subtask `s`: another grasp for the moved goal at either
    /// end of it (its own first, then the previous subtask's), at least a step from every one
    /// tried for that goal. False when there is none.
    fn regrasp(&mut self, s: usize, tried: &mut [Vec<GraspChange>]) -> bool {
        let (Some(binding), Some(targets), Some(planned)) = (
            self.model.binding.as_ref(),
            self.targets.as_ref(),
            self.planned.as_mut(),
        ) else {
            return false;
        };
        for i in [Some(s), s.checked_sub(1)].into_iter().flatten() {
            let Some(current) = planned.get(i).and_then(|g| g.grasp) else {
                continue;
            };
            if !tried[i].contains(&current) {
                tried[i].push(current);
            }
            if let Some(g) = goals::next_goal(binding, i, &targets[i], &tried[i], &self.ik) {
                planned[i] = g;
                self.derive_goals();
                return true;
            }
        }
        false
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

    /// Each subtask's share of a total `duration`: its recorded proportion.
    fn shares(&self, duration: f64) -> Vec<f64> {
        let recorded: Vec<f64> = self
            .model
            .subtasks
            .iter()
            .map(|s| s.t_end - s.t_start)
            .collect();
        let total: f64 = recorded.iter().sum();
        recorded.iter().map(|r| r * duration / total).collect()
    }

    /// The rollout with each subtask lasting `durations`, with its joint setpoints if it is a
    /// Cartesian plan.
    fn roll(&self, durations: &[f64]) -> Result<Plan, PlanError> {
        self.roll_with(durations, &[], &[], &mut TrackingMemo::default())
    }

    /// [`Planner::roll`] with the Cartesian plan's subtasks `in_joints` followed in joint space,
    /// and those in `tight` tracked to a tighter null-space stop; `memo` is the last round of
    /// slowing's tracking of the same plan.
    fn roll_with(
        &self,
        durations: &[f64],
        in_joints: &[usize],
        tight: &[usize],
        memo: &mut TrackingMemo,
    ) -> Result<Plan, PlanError> {
        let r = self.request;
        let mut plan = chain::roll(
            self.model,
            &Chain {
                space: r.space,
                start: r.start.as_deref(),
                goals: &self.goals,
                durations,
                dt: r.dt,
                generalisation: r.generalisation,
            },
        )?;
        if r.space == Space::Cartesian {
            plan.path_bend_m = Some(workspace::keep_wrist_in_reach(
                &mut plan,
                self.ik.limit_margin_rad,
            ));
            let setpoints = self.setpoints(&plan, durations, in_joints, tight, memo)?;
            plan.joint_space_subtasks = setpoints.joint_space_subtasks.clone();
            for &i in &setpoints.joint_space_subtasks {
                setpoints::hand_along(&mut plan, &setpoints, i);
            }
            plan.setpoints = Some(setpoints);
        }
        Ok(plan)
    }

    /// A Cartesian plan's joint setpoints: IK of every sample, seeded at the robot's joints
    /// (or the joint plan's start) and pulled toward the joint plan of the same goals.
    fn setpoints(
        &self,
        plan: &Plan,
        durations: &[f64],
        in_joints: &[usize],
        tight: &[usize],
        memo: &mut TrackingMemo,
    ) -> Result<JointSetpoints, PlanError> {
        let r = self.request;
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
                        durations,
                        dt: r.dt,
                        generalisation: r.generalisation,
                    },
                )?;
                (p.times.len() == plan.times.len()).then_some(p)
            }
            _ => None,
        };
        let recorded_start = self.model.subtasks[0]
            .joint
            .as_ref()
            .map(|p| p.start())
            .filter(|s| s.len() == 7);
        let seed = match (r.start_joints, &posture, recorded_start) {
            (Some(q), _, _) => q,
            (None, Some(p), _) => std::array::from_fn(|j| p.position[j][0]),
            (None, None, Some(s)) => std::array::from_fn(|j| s[j]),
            (None, None, None) => {
                return Err(request::bad_plan(
                    "A Cartesian plan is checked against the joint limits through its joint setpoints, which need the robot's joints to start from: give start_joints."
                        .into(),
                ))
            }
        };
        let starts = plan.subtask_starts.clone();
        let subtask_of =
            |k: usize| self.subtask(starts.partition_point(|&s| s <= k).saturating_sub(1));
        setpoints::solve(
            plan,
            &seed,
            posture.as_ref().map(|p| p.position.as_slice()),
            &self.ik,
            &setpoints::InJoints {
                where_unreachable: self.joint_fallback,
                subtasks: in_joints,
                tight,
            },
            subtask_of,
            memo,
        )
    }

    /// The plan, with other grasps of the moved objects tried (at most [`MAX_REGRASPS`]) where
    /// the path to or from one cannot be followed.
    ///
    /// **Choice of the order:** the hand's own path first, at other grasps where the path to or
    /// from a goal leaves what the arm can do; only when no grasp tried gives a path the arm
    /// can follow is a subtask followed in joint space ([`setpoints::solve`]), at the grasps the
    /// plan began with, since that loses the hand's speed profile in that subtask.
    fn plan(mut self) -> Result<Plan, PlanError> {
        let mut tried = vec![Vec::new(); self.model.subtasks.len()];
        let initial = self.planned.clone();
        let mut first: Option<PlanError> = None;
        for _ in 0..=MAX_REGRASPS {
            match self.plan_paced() {
                Err(e) => match path_refusal(&e) {
                    Some(s) => {
                        first.get_or_insert(e);
                        if !self.regrasp(s, &mut tried) {
                            break;
                        }
                    }
                    None => return Err(e),
                },
                ok => return ok,
            }
        }
        if self.request.space == Space::Cartesian {
            self.planned = initial;
            self.derive_goals();
            self.joint_fallback = true;
            if let Ok(p) = self.plan_paced() {
                return Ok(p);
            }
        }
        // The refusal of the demonstrated grasp's hand path is the one to report.
        Err(first.expect("a refusal"))
    }

    /// Rolls out at the asked pace and checks the limits; slows the subtasks that are too fast
    /// unless asked to refuse them.
    fn plan_paced(&self) -> Result<Plan, PlanError> {
        let limits = JointLimits::default();
        let asked = self.shares(self.request.duration);
        let mut durations = asked.clone();
        let mut in_joints: Vec<usize> = Vec::new();
        let mut tight: Vec<usize> = Vec::new();
        let mut tightened: Vec<usize> = Vec::new();
        let mut memo = TrackingMemo::default();
        let mut plan = self.roll_with(&durations, &[], &[], &mut memo)?;
        let mut last_ratios: Option<Vec<f64>> = None;
        // A subtask tracked tight gets its round back: tightening is not slowing.
        let mut round = 0;
        while round <= SLOWING_ROUNDS + tight.len() {
            let track = plan
                .joint_track()
                .expect("joint plans and setpoints have joints");
            let Err(violation) = track.check(&limits) else {
                break;
            };
            let ratios = track.subtask_ratios(&limits, &plan.subtask_starts);
            // A Cartesian subtask slowed last round by a factor k whose ratio did not fall by
            // even sqrt(k) (slowing divides it by k) is not too fast: its setpoints jump, and a
            // jump does not slow down. Either the tracking's null-space pull stopped short of
            // the posture by a varying step where the posture pulls hard (the setpoints
            // jitter): it is tracked tight (`setpoints::InJoints::tight`) from the next round
            // on, not slowed for it, and given the round back, since tightening costs
            // iterations and is done only there; or, if it still jumps, the
            // inverse kinematics turns the elbow abruptly at a joint's bound: it is followed in
            // joint space instead, where slowing divides every speed and acceleration as it
            // should.
            if let (Some(last), Space::Cartesian) = (&last_ratios, self.request.space) {
                for (i, (r, before)) in ratios.iter().zip(last).enumerate() {
                    let k = before * SLOWING_MARGIN;
                    if *before > 1.0 && *r > 1.0 && *r > before / k.sqrt() {
                        if !tight.contains(&i) {
                            tight.push(i);
                            tightened.push(i);
                        } else if !in_joints.contains(&i) {
                            in_joints.push(i);
                        }
                    }
                }
            }
            let too_fast = matches!(
                violation.limit,
                LimitViolation::Velocity { .. } | LimitViolation::Acceleration { .. }
            );
            let slow = too_fast && self.request.on_too_fast == OnTooFast::Slow;
            if !slow || round >= SLOWING_ROUNDS + tight.len() {
                let ratio = track.pace_ratio(&limits);
                return Err(self.refusal(&plan, violation, ratio).into());
            }
            for (i, (d, r)) in durations.iter_mut().zip(&ratios).enumerate() {
                // A subtask tracked tight from the next round is not slowed for its jitter.
                if *r > 1.0 && !tightened.contains(&i) {
                    *d *= r * SLOWING_MARGIN;
                }
            }
            tightened.clear();
            if durations.iter().sum::<f64>() > MAX_DURATION_S {
                let ratio = track.pace_ratio(&limits);
                return Err(self.refusal(&plan, violation, ratio).into());
            }
            let slowed: f64 = durations.iter().sum();
            if slowed / self.request.dt > self.request.max_samples as f64 {
                return Err(PlanError::invalid(
                    code::PLAN_TOO_LARGE,
                    format!(
                        "Slowed to stay within the robot's velocity and acceleration limits, the plan would last {slowed:.1} s: at {} s that is more than {} samples; use a larger dt, or on_too_fast refuse.",
                        self.request.dt, self.request.max_samples
                    ),
                ));
            }
            last_ratios = Some(ratios);
            plan = self.roll_with(&durations, &in_joints, &tight, &mut memo)?;
            round += 1;
        }
        plan.time_scale = durations.iter().zip(&asked).map(|(d, a)| d / a).collect();
        if self.request.joint_setpoints == Some(false) {
            plan.setpoints = None;
        }
        plan.activity = self.activity.clone();
        Ok(plan)
    }

    /// The refusal for `violation` of `plan` at the asked duration; for a velocity or
    /// acceleration violation, the duration at which the whole plan slowed evenly is within
    /// every limit.
    fn refusal(&self, plan: &Plan, violation: feasibility::Violation, ratio: f64) -> Refusal {
        let k = violation.sample;
        let subtask = self.subtask(plan.subtask_of(k));
        let time_s = plan.times[k];
        let duration = self.request.duration;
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
                value: value_rad_s.abs().to_degrees(),
                limit: limit_rad_s.to_degrees(),
                excess: excess_rad_s.to_degrees(),
                unit: VELOCITY_UNIT,
                duration_s: duration,
                feasible_duration_s: self.feasible_duration(duration, ratio),
            },
            LimitViolation::Acceleration {
                joint,
                value_rad_s2,
                limit_rad_s2,
                excess_rad_s2,
            } => Refusal::TooFast {
                subtask,
                joint,
                time_s,
                value: value_rad_s2.abs().to_degrees(),
                limit: limit_rad_s2.to_degrees(),
                excess: excess_rad_s2.to_degrees(),
                unit: ACCELERATION_UNIT,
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

    /// The shortest total duration, found by stretching the whole plan evenly and rolling out
    /// again (at most four times), at which it is within every limit; `None` if there is none
    /// up to an hour.
    fn feasible_duration(&self, duration: f64, ratio: f64) -> Option<f64> {
        let limits = JointLimits::default();
        let (mut d, mut r) = (duration, ratio);
        for _ in 0..4 {
            d = stretched(d, r.max(1.0));
            if d > MAX_DURATION_S {
                return None;
            }
            let plan = self.roll(&self.shares(d)).ok()?;
            let track = plan.joint_track()?;
            match track.check(&limits) {
                Ok(()) => return Some(d),
                Err(v)
                    if matches!(
                        v.limit,
                        LimitViolation::Velocity { .. } | LimitViolation::Acceleration { .. }
                    ) =>
                {
                    r = track.pace_ratio(&limits);
                }
                Err(_) => return None,
            }
        }
        None
    }
}
