//! What one demonstration, recorded with the objects at known positions, says about an
//! activity: where each subtask ended (the hand's pose and the joints of the mean
//! demonstration), the hand-object offset of every goal attached to an object, and the hand's
//! speed profile (the patient's shape, see [`super::shape`]). Planning for new object positions
//! moves the attached goals with their objects ([`ActivityBinding::targets`]); a patient's
//! bindings at several recorded positions form the paper's lookup table ([`nearest`]).
//!
//! **Choice: offsets turn with the object's bearing from the robot.** Objects are given as
//! points (a glass's centre), with no orientation of their own, so the frame the hand-object
//! offset is kept in has to come from somewhere else. It is the object's bearing: the offset
//! and the hand's orientation at the goal are turned about the vertical through the object by
//! the change of its bearing from the robot's base axis ([`bearing_turn`]). A glass moved
//! sideways is then grasped from the arm's side as it was demonstrated, the way a person
//! reaching to the side turns the hand with the arm; with a translated offset and the hand
//! kept pointing the demonstrated way, the wrist runs out of range at the near and far corners
//! of the table (measured with the generalisation check). Moved straight towards or away from
//! the robot, the bearing and so the grasp do not change.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::shape::speed_profile;
use super::template::{ActivityTemplate, GoalAnchor};
use crate::kinematics::{forward, Pose, JOINTS};

/// One subtask as demonstrated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoundSubtask {
    pub name: String,
    pub goal: GoalAnchor,
    /// Flange pose where the trials ended the subtask: the mean of each trial's end pose
    /// (forward kinematics of its joints).
    pub goal_pose: Pose,
    /// Joints where the trials ended the subtask (their mean), rad: the posture that IK of a
    /// moved goal starts from and is pulled toward.
    pub goal_joints: [f64; JOINTS],
    /// Hand minus object centre at the end, base frame, m (goals attached to an object).
    pub offset: Option<Vector3<f64>>,
    /// The hand's speed profile over the subtask, the mean of the trials' (see
    /// [`super::shape::speed_profile`]).
    pub speed_profile: Vec<f64>,
}

/// An activity as demonstrated with the objects at `objects`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActivityBinding {
    /// The template the demonstration was learned with (a snapshot: a clinic may redefine its
    /// activity later without breaking what was learned).
    pub activity: ActivityTemplate,
    /// Object positions when the demonstration was recorded, m.
    pub objects: BTreeMap<String, Vector3<f64>>,
    pub subtasks: Vec<BoundSubtask>,
}

/// A subtask's goal for the objects where they are now.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// Where the hand should end.
    pub pose: Isometry3<f64>,
    /// The object the goal is attached to, if any.
    pub object: Option<String>,
    /// Where that object stands, base frame, m.
    pub object_position: Option<Vector3<f64>>,
    /// True when the goal moved from where it was demonstrated.
    pub moved: bool,
}

/// One subtask as the trials demonstrated it, lined up on one time axis (the service lines
/// them up where their movements begin and end, see `crate::dmp::preprocess::align_trials`).
pub struct SubtaskRecording<'a> {
    /// Seconds, shared by every trial.
    pub times: &'a [f64],
    /// Each trial's joints (rad) at `times`; at least one trial, each with at least one sample.
    pub trials: Vec<Vec<[f64; JOINTS]>>,
}

impl SubtaskRecording<'_> {
    /// Where each trial ended the subtask.
    fn ends(&self) -> Vec<[f64; JOINTS]> {
        self.trials
            .iter()
            .map(|q| *q.last().expect("a subtask has samples"))
            .collect()
    }
}

/// The mean of several joint vectors.
fn mean_joints(rows: &[[f64; JOINTS]]) -> [f64; JOINTS] {
    let n = rows.len() as f64;
    std::array::from_fn(|j| rows.iter().map(|q| q[j]).sum::<f64>() / n)
}

/// The mean of several poses close to each other: the mean position, and the normalised sum
/// of the orientations' quaternions, each turned into the first one's hemisphere (exact
/// enough for the millimetres and degrees trials of one subtask differ by).
fn mean_pose(poses: &[Isometry3<f64>]) -> Isometry3<f64> {
    let n = poses.len() as f64;
    let position = poses
        .iter()
        .map(|p| p.translation.vector)
        .sum::<Vector3<f64>>()
        / n;
    let first = poses[0].rotation.into_inner();
    let sum = poses
        .iter()
        .map(|p| {
            let q = p.rotation.into_inner();
            if q.dot(&first) < 0.0 {
                -q
            } else {
                q
            }
        })
        .fold(nalgebra::Quaternion::new(0.0, 0.0, 0.0, 0.0), |a, q| a + q);
    Isometry3::from_parts(
        Translation3::from(position),
        UnitQuaternion::from_quaternion(sum),
    )
}

/// The mean of the trials' hand speed profiles, scaled to a peak of 1 again.
fn mean_profile(rec: &SubtaskRecording<'_>) -> Vec<f64> {
    let profiles: Vec<Vec<f64>> = rec
        .trials
        .iter()
        .map(|q| {
            let hand: Vec<Vector3<f64>> = q.iter().map(|q| forward(q).translation.vector).collect();
            speed_profile(rec.times, &hand)
        })
        .collect();
    let mut mean: Vec<f64> = (0..profiles[0].len())
        .map(|k| profiles.iter().map(|p| p[k]).sum::<f64>() / profiles.len() as f64)
        .collect();
    let peak = mean.iter().cloned().fold(0.0, f64::max);
    if peak > 0.0 {
        mean.iter_mut().for_each(|v| *v /= peak);
    }
    mean
}

/// Why a demonstration cannot be bound to an activity, or a plan's objects not used.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum BindError {
    #[error("{activity} has {expected} subtasks ({names}), but the demonstration was segmented into {got}; give the subtask boundaries ({} of them)", expected - 1)]
    SubtaskCount {
        activity: String,
        expected: usize,
        got: usize,
        names: String,
    },
    #[error("subtask {index} ({subtask}) ends at the {object}, but no position for '{object}' was given")]
    MissingObject {
        index: usize,
        subtask: String,
        object: String,
    },
    #[error("the position of '{0}' must be 3 finite numbers (x, y, z in metres, base frame)")]
    InvalidPosition(String),
}

impl ActivityBinding {
    /// Binds the demonstration of each subtask (`recordings`, in order) to `activity`,
    /// recorded with the objects at `objects`. Every target is the mean of where each trial
    /// really ended the subtask: the joints, the flange pose (forward kinematics of each
    /// trial's end), the hand-object offset of that pose; the speed profile is the mean of
    /// the trials' profiles.
    pub fn bind(
        activity: &ActivityTemplate,
        objects: &BTreeMap<String, Vector3<f64>>,
        recordings: &[SubtaskRecording<'_>],
    ) -> Result<Self, BindError> {
        if recordings.len() != activity.subtasks.len() {
            return Err(BindError::SubtaskCount {
                activity: activity.name.clone(),
                expected: activity.subtasks.len(),
                got: recordings.len(),
                names: activity
                    .subtasks
                    .iter()
                    .map(|s| s.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        check_positions(objects)?;
        let subtasks = activity
            .subtasks
            .iter()
            .zip(recordings)
            .enumerate()
            .map(|(index, (s, rec))| {
                let ends = rec.ends();
                let goal_joints = mean_joints(&ends);
                let poses: Vec<Isometry3<f64>> = ends.iter().map(forward).collect();
                let goal_pose = mean_pose(&poses);
                let offset = match &s.goal {
                    GoalAnchor::Object { object, .. } => {
                        let p = objects
                            .get(object)
                            .ok_or_else(|| BindError::MissingObject {
                                index,
                                subtask: s.name.clone(),
                                object: object.clone(),
                            })?;
                        Some(goal_pose.translation.vector - p)
                    }
                    GoalAnchor::Fixed { .. } => None,
                };
                Ok(BoundSubtask {
                    name: s.name.clone(),
                    goal: s.goal.clone(),
                    goal_pose: goal_pose.into(),
                    goal_joints,
                    offset,
                    speed_profile: mean_profile(rec),
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            activity: activity.clone(),
            objects: objects.clone(),
            subtasks,
        })
    }

    /// The objects whose positions move goals, in the order of the subtasks.
    pub fn anchored_objects(&self) -> Vec<&str> {
        self.activity.objects()
    }

    /// Where the objects stood when recorded, every anchored one displaced by `by` (a position
    /// of the generalisation grid).
    pub fn displaced_objects(&self, by: Vector3<f64>) -> BTreeMap<String, Vector3<f64>> {
        let moved = self.anchored_objects();
        self.objects
            .iter()
            .map(|(name, p)| {
                let p = if moved.contains(&name.as_str()) {
                    p + by
                } else {
                    *p
                };
                (name.clone(), p)
            })
            .collect()
    }

    /// The objects some subtask's goal is attached to, by name, each once: the objects whose
    /// moving changes a target.
    pub fn followed_objects(&self) -> Vec<&str> {
        let mut names: Vec<&str> = self
            .subtasks
            .iter()
            .filter_map(|s| match &s.goal {
                GoalAnchor::Object { object, .. } => Some(object.as_str()),
                GoalAnchor::Fixed { .. } => None,
            })
            .collect();
        names.sort_unstable();
        names.dedup();
        names
    }

    /// Each subtask's goal with the objects at `objects` (objects not named keep their recorded
    /// position). A goal attached to an object is the object's new centre plus the
    /// demonstrated offset, offset and orientation turned by the object's change of bearing
    /// (see the module's choice); a fixed goal stays where it was.
    pub fn targets(
        &self,
        objects: &BTreeMap<String, Vector3<f64>>,
    ) -> Result<Vec<Target>, BindError> {
        check_positions(objects)?;
        Ok(self
            .subtasks
            .iter()
            .map(|s| {
                let recorded = s.goal_pose.to_isometry();
                match (&s.goal, s.offset) {
                    (GoalAnchor::Object { object, .. }, Some(offset)) => {
                        let now = objects
                            .get(object)
                            .or_else(|| self.objects.get(object))
                            .copied()
                            .unwrap_or(recorded.translation.vector - offset);
                        let turn = self
                            .objects
                            .get(object)
                            .map_or(UnitQuaternion::identity(), |was| bearing_turn(was, &now));
                        let pose = Isometry3::from_parts(
                            Translation3::from(now + turn * offset),
                            turn * recorded.rotation,
                        );
                        let moved =
                            (pose.translation.vector - recorded.translation.vector).norm() > 1e-9;
                        Target {
                            pose,
                            object: Some(object.clone()),
                            object_position: Some(now),
                            moved,
                        }
                    }
                    _ => Target {
                        pose: recorded,
                        object: None,
                        object_position: None,
                        moved: false,
                    },
                }
            })
            .collect())
    }

    /// How far `objects` are from where this demonstration was recorded: the root of the summed
    /// squared displacements of the activity's anchored objects, m. `None` if `objects` lacks
    /// one of them.
    pub fn distance(&self, objects: &BTreeMap<String, Vector3<f64>>) -> Option<f64> {
        let mut sum = 0.0;
        for name in self.anchored_objects() {
            let now = objects.get(name)?;
            let then = self.objects.get(name)?;
            sum += (now - then).norm_squared();
        }
        Some(sum.sqrt())
    }

    /// True if `other` was recorded with the anchored objects within `tolerance_m` of this one's.
    pub fn same_positions(&self, other: &ActivityBinding, tolerance_m: f64) -> bool {
        self.distance(&other.objects)
            .is_some_and(|d| d <= tolerance_m)
    }
}

/// Objects closer than this to the robot's base axis, horizontally, have no bearing to speak
/// of: their offsets are not turned.
pub const MIN_BEARING_RADIUS_M: f64 = 0.05;

/// The turn about the vertical that takes the bearing of `from` (its horizontal direction from
/// the robot's base axis) to that of `to`; none when either is within
/// [`MIN_BEARING_RADIUS_M`] of the axis.
pub fn bearing_turn(from: &Vector3<f64>, to: &Vector3<f64>) -> UnitQuaternion<f64> {
    if from.xy().norm() < MIN_BEARING_RADIUS_M || to.xy().norm() < MIN_BEARING_RADIUS_M {
        return UnitQuaternion::identity();
    }
    let angle = to.y.atan2(to.x) - from.y.atan2(from.x);
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle)
}

fn check_positions(objects: &BTreeMap<String, Vector3<f64>>) -> Result<(), BindError> {
    match objects
        .iter()
        .find(|(_, p)| !p.iter().all(|v| v.is_finite()))
    {
        Some((name, _)) => Err(BindError::InvalidPosition(name.clone())),
        None => Ok(()),
    }
}

/// The paper's lookup table: of several demonstrations (`bindings`, newest first), the one
/// recorded nearest to `objects`, with its distance; ties go to the newest. Bindings that lack
/// one of the requested activity's objects are skipped.
pub fn nearest<'a, I>(bindings: I, objects: &BTreeMap<String, Vector3<f64>>) -> Option<(usize, f64)>
where
    I: IntoIterator<Item = &'a ActivityBinding>,
{
    let mut best: Option<(usize, f64)> = None;
    for (i, b) in bindings.into_iter().enumerate() {
        if let Some(d) = b.distance(objects) {
            if best.is_none_or(|(_, bd)| d < bd - 1e-12) {
                best = Some((i, d));
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::activities::template::builtin;

    fn recording(q_end: [f64; JOINTS]) -> (Vec<f64>, Vec<[f64; JOINTS]>) {
        let q0 = [0.45, -1.6, 0.4, 1.6, 0.6, 1.25, -0.35];
        let times: Vec<f64> = (0..50).map(|k| k as f64 * 0.02).collect();
        let joints = times
            .iter()
            .map(|t| {
                let s = crate::activities::synthetic::path::min_jerk(t / 0.98);
                std::array::from_fn(|j| q0[j] + s * (q_end[j] - q0[j]))
            })
            .collect();
        (times, joints)
    }

    fn drinking_binding(glass: Vector3<f64>) -> ActivityBinding {
        let ends = [
            [0.0, -1.76, 0.0, 1.51, 0.0, 1.17, 0.0],
            [-0.34, -1.25, -0.63, 1.26, -0.96, 0.94, 0.56],
            [0.0, -1.75, 0.0, 1.5, 0.0, 1.17, 0.0],
            [0.45, -1.6, 0.4, 1.6, 0.6, 1.25, -0.35],
        ];
        let recs: Vec<_> = ends.iter().map(|e| recording(*e)).collect();
        let views: Vec<SubtaskRecording> = recs
            .iter()
            .map(|(t, q)| SubtaskRecording {
                times: t,
                trials: vec![q.clone()],
            })
            .collect();
        let objects = BTreeMap::from([("glass".to_string(), glass)]);
        ActivityBinding::bind(&builtin("drinking").unwrap(), &objects, &views).unwrap()
    }

    #[test]
    fn attached_goals_move_with_their_object_and_fixed_ones_stay() {
        let glass = Vector3::new(0.5, 0.0, -0.24);
        let b = drinking_binding(glass);
        let offset = b.subtasks[0].offset.unwrap();
        let end = forward(&b.subtasks[0].goal_joints).translation.vector;
        assert!((glass + offset - end).norm() < 1e-12);
        assert!(b.subtasks[1].offset.is_none());
        let by = Vector3::new(-0.1, 0.2, 0.0);
        let moved = BTreeMap::from([("glass".to_string(), glass + by)]);
        let t = b.targets(&moved).unwrap();
        assert!(t[0].moved && t[2].moved && !t[1].moved && !t[3].moved);
        // Moved sideways: offset and hand turned by the change of bearing, about the vertical.
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), (0.2f64).atan2(0.4));
        assert!((t[0].pose.translation.vector - (glass + by + turn * offset)).norm() < 1e-12);
        assert!(
            t[0].pose
                .rotation
                .angle_to(&(turn * b.subtasks[0].goal_pose.orientation))
                < 1e-12
        );
        assert_eq!(t[0].object_position, Some(glass + by));
        // Moved straight away from the robot: the bearing and so the grasp stay, translated.
        let out = Vector3::new(0.1, 0.0, 0.0);
        let t_out = b
            .targets(&BTreeMap::from([("glass".to_string(), glass + out)]))
            .unwrap();
        assert!((t_out[0].pose.translation.vector - (end + out)).norm() < 1e-12);
        assert!(
            t_out[0]
                .pose
                .rotation
                .angle_to(&b.subtasks[0].goal_pose.orientation)
                < 1e-12
        );
        assert_eq!(t[1].pose, b.subtasks[1].goal_pose.to_isometry());
        // Objects left out stay where they were recorded.
        let t = b.targets(&BTreeMap::new()).unwrap();
        assert!(t.iter().all(|t| !t.moved));
        assert_eq!(
            b.followed_objects(),
            ["glass"],
            "reached and put back: named once"
        );
        assert!(
            (b.subtasks[0]
                .speed_profile
                .iter()
                .cloned()
                .fold(0.0, f64::max)
                - 1.0)
                .abs()
                < 1e-9
        );
    }

    #[test]
    fn targets_are_the_mean_of_where_each_trial_ended() {
        // Two trials ending a subtask 4 cm apart, the second slower: the target is the mean of
        // their two end poses (not the hand at their mean joints), the offset is taken from
        // it, and the speed profile is the mean of theirs.
        let ends = [
            [0.1, -1.3, -0.5, 1.3, -0.8, 0.9, 0.4],
            [-0.3, -1.2, -0.7, 1.2, -1.0, 1.0, 0.6],
        ];
        let (times, fast) = recording(ends[0]);
        let (_, slow_full) = recording(ends[1]);
        // The slow trial covers only the first 60 % of its path in the first 60 % of the time,
        // then the rest: another profile on the same times.
        let slow: Vec<[f64; JOINTS]> = (0..times.len())
            .map(|k| slow_full[(k * k) / (times.len() - 1)])
            .collect();
        let rec = [SubtaskRecording {
            times: &times,
            trials: vec![fast.clone(), slow.clone()],
        }];
        let mut one = builtin("drinking").unwrap();
        one.subtasks.truncate(1);
        let glass = Vector3::new(0.5, 0.0, -0.24);
        let objects = BTreeMap::from([("glass".to_string(), glass)]);
        let b = ActivityBinding::bind(&one, &objects, &rec).unwrap();
        let s = &b.subtasks[0];
        let (p0, p1) = (forward(&ends[0]), forward(&ends[1]));
        let mean = (p0.translation.vector + p1.translation.vector) / 2.0;
        let at = s.goal_pose.to_isometry();
        assert!((at.translation.vector - mean).norm() < 1e-12);
        let at_mean_joints: [f64; JOINTS] =
            std::array::from_fn(|j| 0.5 * (ends[0][j] + ends[1][j]));
        assert!((forward(&at_mean_joints).translation.vector - mean).norm() > 1e-4);
        assert!(at.rotation.angle_to(&p0.rotation.slerp(&p1.rotation, 0.5)) < 1e-9);
        assert!((s.offset.unwrap() - (mean - glass)).norm() < 1e-12);
        for (a, b) in s.goal_joints.iter().zip(&at_mean_joints) {
            assert!((a - b).abs() < 1e-15);
        }
        let hand = |q: &[[f64; JOINTS]]| -> Vec<Vector3<f64>> {
            q.iter().map(|q| forward(q).translation.vector).collect()
        };
        let (a, c) = (
            speed_profile(&times, &hand(&fast)),
            speed_profile(&times, &hand(&slow)),
        );
        let peak = a
            .iter()
            .zip(&c)
            .map(|(x, y)| 0.5 * (x + y))
            .fold(0.0, f64::max);
        for k in 0..a.len() {
            assert!((s.speed_profile[k] - 0.5 * (a[k] + c[k]) / peak).abs() < 1e-12);
        }
    }

    #[test]
    fn binding_checks_counts_objects_and_positions() {
        let (t, q) = recording([0.0; JOINTS]);
        let one = [SubtaskRecording {
            times: &t,
            trials: vec![q.clone()],
        }];
        let drinking = builtin("drinking").unwrap();
        let glass = BTreeMap::from([("glass".to_string(), Vector3::new(0.5, 0.0, -0.24))]);
        assert!(matches!(
            ActivityBinding::bind(&drinking, &glass, &one),
            Err(BindError::SubtaskCount {
                expected: 4,
                got: 1,
                ..
            })
        ));
        let four: Vec<_> = (0..4)
            .map(|_| SubtaskRecording {
                times: &t,
                trials: vec![q.clone()],
            })
            .collect();
        let e = ActivityBinding::bind(&drinking, &BTreeMap::new(), &four).unwrap_err();
        assert!(
            matches!(&e, BindError::MissingObject { index: 0, object, .. } if object == "glass")
        );
        assert!(e.to_string().contains("reach the glass"), "{e}");
        let nan = BTreeMap::from([("glass".to_string(), Vector3::new(f64::NAN, 0.0, 0.0))]);
        assert!(matches!(
            ActivityBinding::bind(&drinking, &nan, &four),
            Err(BindError::InvalidPosition(_))
        ));
    }

    #[test]
    fn the_lookup_picks_the_nearest_recorded_set() {
        let a = drinking_binding(Vector3::new(0.5, 0.0, -0.24));
        let b = drinking_binding(Vector3::new(0.6, 0.1, -0.24));
        let near_b = BTreeMap::from([("glass".to_string(), Vector3::new(0.62, 0.12, -0.24))]);
        let (i, d) = nearest([&a, &b], &near_b).unwrap();
        assert_eq!(i, 1);
        assert!((d - (0.02f64 * 0.02 * 2.0).sqrt()).abs() < 1e-9);
        let near_a = BTreeMap::from([("glass".to_string(), Vector3::new(0.49, 0.0, -0.24))]);
        assert_eq!(nearest([&a, &b], &near_a).unwrap().0, 0);
        // Equal distances: the first (newest) wins.
        let mid = BTreeMap::from([("glass".to_string(), Vector3::new(0.55, 0.05, -0.24))]);
        assert_eq!(nearest([&b, &a], &mid).unwrap().0, 0);
        assert!(nearest([&a], &BTreeMap::new()).is_none());
        assert!(a.same_positions(&drinking_binding(Vector3::new(0.505, 0.0, -0.24)), 0.01));
        assert!(!a.same_positions(&b, 0.01));
    }

    #[test]
    fn a_binding_survives_json() {
        let b = drinking_binding(Vector3::new(0.5, 0.0, -0.24));
        let back: ActivityBinding =
            serde_json::from_value(serde_json::to_value(&b).unwrap()).unwrap();
        assert_eq!(back.subtasks.len(), 4);
        assert_eq!(back.objects, b.objects);
        assert_eq!(back.subtasks[0].goal_joints, b.subtasks[0].goal_joints);
    }
}
