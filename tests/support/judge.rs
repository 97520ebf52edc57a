//! Plans for moved objects judged independently of the service: from the truth of the
//! generator that made the demonstration (where every place and object really was, how the
//! hand really held the object, how fast the person really moved), by forward kinematics of the
//! plan's joints and differences of our own, and refusals checked by a search of our own for a
//! grasp the arm can take.
//!
//! A plan succeeds when
//! 1. every joint stays inside its mechanical limits, and its speed and acceleration (central
//!    differences of the joints, ours) inside the robot's limits;
//! 2. at the end of every subtask the hand is within 1 cm and 5 deg of the true place, or, at an
//!    object, holds it (as the demonstration held it) within 1 cm of where it now stands, upright
//!    within the activity's tilt and turned about its axis within the activity's turn;
//! 3. every subtask's hand speed profile correlates with the demonstration's (the mean over the
//!    trials of each trial's own, between its true boundaries) by at least 0.9; both are
//!    taken over the movement only, from the first to the last sample above 5 % of the
//!    subtask's peak speed, so that how much of the pauses around it a subtask keeps (which
//!    depends on where it was cut) does not count as shape;
//! 4. the plan ends on its last target (1 mm, 1 mrad) at rest (no joint faster than 0.3 deg/s
//!    at the last setpoint), and no joint's speed jumps anywhere, subtask boundaries included
//!    (the joints' second differences stay within the acceleration limits).
//!
//! A refusal is right only when no grasp within the activity's constraints is reachable: the
//! turns from minus to plus the allowed one every 2.5 deg, tilts of 0, half and all of the
//! allowed one toward 8 directions, each solved by inverse kinematics (5 deg from the joint
//! limits, the margin the robot keeps) from the demonstrated joints, the rest posture and two
//! spread seeds, two restarts each. That search is what "no arm pose reaches it" means here.

#![allow(dead_code)] // each test target uses its own part

use std::collections::BTreeMap;

use dmp_planner::activities::shape::{correlation, speed_profile, PROFILE_SAMPLES};
use dmp_planner::activities::{ActivityTemplate, GoalAnchor, GraspFreedom};
use dmp_planner::kinematics::{
    check_reach, forward, inverse, pose_error, IkConfig, JointLimits, JOINTS,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde_json::Value;

/// Where one subtask really ended.
#[derive(Debug, Clone)]
pub enum TrueGoal {
    /// A fixed place: the flange pose there.
    Place(Isometry3<f64>),
    /// At an object: the flange pose holding it where it was recorded.
    Object {
        name: String,
        grasp: Isometry3<f64>,
        freedom: GraspFreedom,
    },
}

/// What the generator knows about a demonstration.
#[derive(Debug, Clone)]
pub struct Truth {
    pub activity: ActivityTemplate,
    pub goals: Vec<TrueGoal>,
    /// Where the objects were recorded.
    pub objects: BTreeMap<String, Vector3<f64>>,
    /// Per subtask, the mean over the trials of each trial's speed profile.
    pub profiles: Vec<Vec<f64>>,
    /// Per subtask, the joints the first trial ended it in (a seed of the reachability search).
    pub end_joints: Vec<[f64; JOINTS]>,
    pub rest_joints: [f64; JOINTS],
}

/// Fastest a joint may move at the plan's end for the arm to be at rest, rad/s (0.3 deg/s:
/// what the inverse kinematics' 10 µm tolerance leaves between two setpoints 10 ms apart is a
/// tenth of that).
const AT_REST_RAD_S: f64 = 0.005;

/// Fraction of a subtask's peak speed above which the hand is moving.
const MOVING: f64 = 0.05;

/// Half the time base of the speed's differences, s: the recordings' sensor noise (a fraction
/// of a millimetre at the hand) differenced over 1 ms would read as centimetres per second.
const HALF_BASE_S: f64 = 0.01;

/// [`movement_profile`] of the hand that `joints` put where they are (forward kinematics).
pub fn joints_profile(times: &[f64], joints: &[[f64; JOINTS]]) -> Vec<f64> {
    let hand: Vec<Vector3<f64>> = joints
        .iter()
        .map(|q| forward(q).translation.vector)
        .collect();
    movement_profile(times, &hand)
}

/// The hand's speed profile over the movement within `times`/`positions` (see the module):
/// positions averaged over 20 ms, speeds by differences over 20 ms, resampled to the service's
/// profile length over normalised time and scaled to a peak of 1.
pub fn movement_profile(times: &[f64], positions: &[Vector3<f64>]) -> Vec<f64> {
    let n = times.len().min(positions.len());
    if n < 3 {
        return speed_profile(times, positions);
    }
    let dt = (times[n - 1] - times[0]) / (n - 1) as f64;
    let m = ((HALF_BASE_S / dt).round() as usize).max(1);
    let positions: Vec<Vector3<f64>> = (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(m), (k + m).min(n - 1));
            positions[a..=b].iter().sum::<Vector3<f64>>() / (b - a + 1) as f64
        })
        .collect();
    let speed: Vec<f64> = (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(m), (k + m).min(n - 1));
            (positions[b] - positions[a]).norm() / (times[b] - times[a])
        })
        .collect();
    let peak = speed.iter().cloned().fold(0.0, f64::max);
    let first = speed.iter().position(|v| *v > MOVING * peak).unwrap_or(0);
    let last = speed
        .iter()
        .rposition(|v| *v > MOVING * peak)
        .unwrap_or(n - 1);
    if last < first + 2 {
        return vec![0.0; PROFILE_SAMPLES];
    }
    let (t0, t1) = (times[first], times[last]);
    let mut j = first;
    (0..PROFILE_SAMPLES)
        .map(|k| {
            let t = t0 + (t1 - t0) * k as f64 / (PROFILE_SAMPLES - 1) as f64;
            while j + 1 < last && times[j + 1] < t {
                j += 1;
            }
            let f = ((t - times[j]) / (times[j + 1] - times[j])).clamp(0.0, 1.0);
            (speed[j] + f * (speed[j + 1] - speed[j])) / peak
        })
        .collect()
}

/// The mean of per-trial profiles.
pub fn mean_profile(profiles: &[Vec<f64>]) -> Vec<f64> {
    let n = profiles[0].len();
    (0..n)
        .map(|k| profiles.iter().map(|p| p[k]).sum::<f64>() / profiles.len() as f64)
        .collect()
}

impl Truth {
    /// The freedom the activity gives the goal of subtask `i`.
    pub fn freedom(activity: &ActivityTemplate, i: usize) -> GraspFreedom {
        match &activity.subtasks[i].goal {
            GoalAnchor::Object { grasp, .. } => *grasp,
            GoalAnchor::Fixed { .. } => GraspFreedom::EXACT,
        }
    }

    /// The moved object's name.
    pub fn moved_object(&self) -> &str {
        self.goals
            .iter()
            .find_map(|g| match g {
                TrueGoal::Object { name, .. } => Some(name.as_str()),
                TrueGoal::Place(_) => None,
            })
            .expect("an activity that moves an object")
    }
}

/// A plan as the judge reads it: the joints it sends, sample by sample.
#[derive(Debug, Clone)]
pub struct Planned {
    pub times: Vec<f64>,
    pub joints: Vec<[f64; JOINTS]>,
    pub subtask_starts: Vec<usize>,
    /// The plan's own last target (x y z qw qx qy qz).
    pub last_target: Option<[f64; 7]>,
    /// The plan's time scale per subtask, as it reports it.
    pub time_scale: Vec<f64>,
}

impl Planned {
    /// From a plan's JSON response: its joint setpoints (a Cartesian plan) or its positions.
    pub fn from_json(plan: &Value) -> Planned {
        let rows = if plan["setpoints"].is_object() {
            &plan["setpoints"]["position"]
        } else {
            &plan["position"]
        };
        let joints = rows
            .as_array()
            .unwrap()
            .iter()
            .map(|r| std::array::from_fn(|j| r[j].as_f64().unwrap()))
            .collect();
        let nums = |v: &Value| -> Vec<f64> {
            v.as_array()
                .map(|a| a.iter().map(|x| x.as_f64().unwrap()).collect())
                .unwrap_or_default()
        };
        Planned {
            times: nums(&plan["times"]),
            joints,
            subtask_starts: plan["subtask_starts"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_u64().unwrap() as usize)
                .collect(),
            last_target: plan["activity"]["subtasks"]
                .as_array()
                .and_then(|s| s.last())
                .map(|s| {
                    let t = nums(&s["target"]);
                    std::array::from_fn(|i| t[i])
                }),
            time_scale: nums(&plan["time_scale"]),
        }
    }
}

/// One position's verdict.
#[derive(Debug, Clone, Default)]
pub struct Verdict {
    pub success: bool,
    /// Why not, in words.
    pub failures: Vec<String>,
    pub worst_position_m: f64,
    pub worst_correlation: f64,
    pub worst_tilt_deg: f64,
    pub worst_turn_deg: f64,
    /// Largest joint speed over its limit.
    pub velocity_ratio: f64,
    /// Largest joint acceleration over its limit.
    pub acceleration_ratio: f64,
}

fn pose_of(t: &[f64; 7]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(t[3], t[4], t[5], t[6])),
    )
}

/// The turn about the vertical through `centre` that the robot's view of a grasp takes when
/// the object moves from `was` to `now` (its bearing from the base).
fn bearing(was: &Vector3<f64>, now: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), now.y.atan2(now.x) - was.y.atan2(was.x))
}

/// The demonstrated grasp of an object recorded at `was`, for the object standing at `now`,
/// as the robot sees it (turned with the bearing).
pub fn grasp_at(grasp: &Isometry3<f64>, was: &Vector3<f64>, now: &Vector3<f64>) -> Isometry3<f64> {
    let turn = bearing(was, now);
    Isometry3::from_parts(
        Translation3::from(now + turn * (grasp.translation.vector - was)),
        turn * grasp.rotation,
    )
}

/// Joint speeds and accelerations by our own differences.
fn derivatives(times: &[f64], q: &[[f64; JOINTS]]) -> (Vec<[f64; JOINTS]>, Vec<[f64; JOINTS]>) {
    let n = q.len();
    let v: Vec<[f64; JOINTS]> = (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
            std::array::from_fn(|j| (q[b][j] - q[a][j]) / (times[b] - times[a]))
        })
        .collect();
    let a: Vec<[f64; JOINTS]> = (0..n)
        .map(|k| {
            if k == 0 || k == n - 1 {
                return [0.0; JOINTS];
            }
            let (h0, h1) = (times[k] - times[k - 1], times[k + 1] - times[k]);
            std::array::from_fn(|j| {
                2.0 * ((q[k + 1][j] - q[k][j]) / h1 - (q[k][j] - q[k - 1][j]) / h0) / (h0 + h1)
            })
        })
        .collect();
    (v, a)
}

/// Judges `plan` for the objects at `now`.
pub fn judge(truth: &Truth, now: &BTreeMap<String, Vector3<f64>>, plan: &Planned) -> Verdict {
    let limits = JointLimits::default();
    let mut v = Verdict {
        worst_correlation: 1.0,
        ..Verdict::default()
    };
    let n = plan.times.len();
    let n_sub = truth.goals.len();
    if plan.subtask_starts.len() != n_sub || plan.joints.len() != n || n < 3 {
        v.failures.push(format!(
            "{} subtasks and {} joint rows for {} samples",
            plan.subtask_starts.len(),
            plan.joints.len(),
            n
        ));
        return v;
    }
    // 1. Limits.
    for (k, q) in plan.joints.iter().enumerate() {
        if let Err(e) = limits.check_position(q, 0.0) {
            v.failures.push(format!("t = {:.2} s: {e}", plan.times[k]));
            break;
        }
    }
    let (qd, qdd) = derivatives(&plan.times, &plan.joints);
    v.velocity_ratio = qd
        .iter()
        .map(|x| limits.velocity_ratio(x))
        .fold(0.0, f64::max);
    v.acceleration_ratio = qdd
        .iter()
        .map(|x| limits.acceleration_ratio(x))
        .fold(0.0, f64::max);
    // Our differences are not the planner's: 1 % of slack on the velocity.
    if v.velocity_ratio > 1.01 {
        v.failures.push(format!(
            "a joint at {:.2} of its velocity limit",
            v.velocity_ratio
        ));
    }
    if v.acceleration_ratio > 1.0 {
        v.failures.push(format!(
            "a joint at {:.2} of its acceleration limit",
            v.acceleration_ratio
        ));
    }
    // 2. and 3. Subtask by subtask.
    let hand: Vec<Isometry3<f64>> = plan.joints.iter().map(forward).collect();
    for i in 0..n_sub {
        let a = plan.subtask_starts[i];
        let b = plan.subtask_starts.get(i + 1).copied().unwrap_or(n - 1);
        let end = hand[b];
        match &truth.goals[i] {
            TrueGoal::Place(pose) => {
                let e = pose_error(pose, &end);
                let (p, o) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
                v.worst_position_m = v.worst_position_m.max(p);
                if p > 0.01 || o.to_degrees() > 5.0 {
                    v.failures.push(format!(
                        "subtask {i} ends {:.1} mm and {:.1} deg from its place",
                        p * 1e3,
                        o.to_degrees()
                    ));
                }
            }
            TrueGoal::Object {
                name,
                grasp,
                freedom,
            } => {
                let was = truth.objects[name];
                let at = now.get(name).copied().unwrap_or(was);
                // Where the hand now holds the object, as the demonstration held it.
                let held = grasp.inverse() * nalgebra::Point3::from(was);
                let centre = (end * held).coords;
                let p = (centre - at).norm();
                let expected = grasp_at(grasp, &was, &at);
                let r = end.rotation * expected.rotation.inverse();
                let axis = r * Vector3::z();
                let tilt = axis.z.clamp(-1.0, 1.0).acos().to_degrees();
                let swing = UnitQuaternion::rotation_between(&Vector3::z(), &axis)
                    .unwrap_or_else(UnitQuaternion::identity);
                let turn = (swing.inverse() * r).euler_angles().2.to_degrees();
                v.worst_position_m = v.worst_position_m.max(p);
                v.worst_tilt_deg = v.worst_tilt_deg.max(tilt);
                v.worst_turn_deg = v.worst_turn_deg.max(turn.abs());
                if p > 0.01 || tilt > freedom.tilt_deg + 1.0 || turn.abs() > freedom.turn_deg + 1.0
                {
                    v.failures.push(format!(
                        "subtask {i} holds the {name} {:.1} mm from where it stands, tilted {tilt:.1} deg, turned {turn:.1} deg",
                        p * 1e3
                    ));
                }
            }
        }
        let positions: Vec<Vector3<f64>> =
            hand[a..=b].iter().map(|h| h.translation.vector).collect();
        let r = correlation(
            &movement_profile(&plan.times[a..=b], &positions),
            &truth.profiles[i],
        );
        v.worst_correlation = v.worst_correlation.min(r);
        if r < 0.9 {
            v.failures
                .push(format!("subtask {i}'s speed profile correlates at {r:.2}"));
        }
    }
    // 4. The end, at rest and on target; the seams.
    if let Some(t) = &plan.last_target {
        let e = pose_error(&pose_of(t), &hand[n - 1]);
        let (p, o) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
        if p > 1e-3 || o > 1e-3 {
            v.failures.push(format!(
                "ends {:.2} mm and {:.2} mrad from its last target",
                p * 1e3,
                o * 1e3
            ));
        }
    }
    let h = plan.times[n - 1] - plan.times[n - 2];
    let last: [f64; JOINTS] = std::array::from_fn(|j| {
        (3.0 * plan.joints[n - 1][j] - 4.0 * plan.joints[n - 2][j] + plan.joints[n - 3][j])
            / (2.0 * h)
    });
    let moving = last.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if moving > AT_REST_RAD_S {
        v.failures.push(format!("ends moving at {moving:.4} rad/s"));
    }
    v.success = v.failures.is_empty();
    v
}

/// Whether some grasp within the constraints of subtask `i`'s object, standing at `now`, is
/// reachable (see the module).
pub fn reachable(truth: &Truth, i: usize, now: &Vector3<f64>) -> bool {
    let TrueGoal::Object {
        name,
        grasp,
        freedom,
    } = &truth.goals[i]
    else {
        return true;
    };
    let was = truth.objects[name];
    let start = grasp_at(grasp, &was, now);
    let limits = JointLimits::default();
    let ik = IkConfig {
        restarts: 2,
        ..IkConfig::default()
    };
    let mut seeds = vec![truth.end_joints[i], truth.rest_joints];
    for s in 0..2 {
        seeds.push(std::array::from_fn(|j| {
            let spread = [0.6, 0.5, 0.8, 0.6, 0.9, 0.6, 0.9][j];
            truth.rest_joints[j] + spread * (((s * 7 + j * 3) % 5) as f64 / 2.0 - 1.0)
        }));
    }
    let mut turns = vec![0.0];
    let mut t = 2.5;
    while t <= freedom.turn_deg + 1e-9 {
        turns.extend([t, -t]);
        t += 2.5;
    }
    let mut tilts = vec![(0.0, 0.0)];
    if freedom.tilt_deg > 0.0 {
        for m in [0.5 * freedom.tilt_deg, freedom.tilt_deg] {
            for d in 0..8 {
                tilts.push((m, 45.0 * d as f64));
            }
        }
    }
    for turn in &turns {
        for (tilt, toward) in &tilts {
            let toward: f64 = toward.to_radians();
            let axis =
                nalgebra::Unit::new_normalize(Vector3::new(-toward.sin(), toward.cos(), 0.0));
            let r = UnitQuaternion::from_axis_angle(&axis, tilt.to_radians())
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn.to_radians());
            let pose = Isometry3::from_parts(
                Translation3::from(now + r * (start.translation.vector - now)),
                r * start.rotation,
            );
            if check_reach(&pose, &limits, ik.limit_margin_rad, ik.position_tolerance_m).is_err() {
                continue;
            }
            for seed in &seeds {
                if inverse(&pose, seed, seed, &limits, &ik).is_ok() {
                    return true;
                }
            }
        }
    }
    false
}

impl Planned {
    /// From the planner's own plan (what the endpoint renders).
    pub fn from_plan(plan: &dmp_planner::service::learning::Plan) -> Planned {
        let columns = match &plan.setpoints {
            Some(s) => &s.position,
            None => &plan.position,
        };
        Planned {
            times: plan.times.clone(),
            joints: (0..plan.times.len())
                .map(|k| std::array::from_fn(|j| columns[j][k]))
                .collect(),
            subtask_starts: plan.subtask_starts.clone(),
            last_target: plan
                .activity
                .as_ref()
                .and_then(|a| a.subtasks.last())
                .map(|s| s.target),
            time_scale: plan.time_scale.clone(),
        }
    }
}

/// The truth of a demonstration of the service's own generator (`crates/dmp-core/src/activities/synthetic`).
pub fn truth_of_synthetic(
    activity: &ActivityTemplate,
    scene: &dmp_planner::activities::Scene,
    trials: &[dmp_planner::activities::SyntheticTrial],
) -> Truth {
    let poses = dmp_planner::activities::synthetic::subtask_goals(activity, scene).unwrap();
    let goals = activity
        .subtasks
        .iter()
        .zip(&poses)
        .enumerate()
        .map(|(i, (s, pose))| match &s.goal {
            GoalAnchor::Object { object, .. } => TrueGoal::Object {
                name: object.clone(),
                grasp: *pose,
                freedom: Truth::freedom(activity, i),
            },
            GoalAnchor::Fixed { .. } => TrueGoal::Place(*pose),
        })
        .collect();
    let n_sub = activity.subtasks.len();
    let cut = |t: &dmp_planner::activities::SyntheticTrial, i: usize| {
        let end = t.times[t.times.len() - 1];
        let a = if i == 0 { 0.0 } else { t.boundaries[i - 1] };
        let b = t.boundaries.get(i).copied().unwrap_or(end);
        (
            t.times.partition_point(|s| *s < a),
            t.times.partition_point(|s| *s < b).min(t.times.len() - 1),
        )
    };
    let profiles = (0..n_sub)
        .map(|i| {
            let each: Vec<Vec<f64>> = trials
                .iter()
                .map(|t| {
                    let (a, b) = cut(t, i);
                    let hand: Vec<Vector3<f64>> = t.poses[a..=b]
                        .iter()
                        .map(|p| p.translation.vector)
                        .collect();
                    movement_profile(&t.times[a..=b], &hand)
                })
                .collect();
            mean_profile(&each)
        })
        .collect();
    let end_joints = (0..n_sub)
        .map(|i| trials[0].joints[cut(&trials[0], i).1])
        .collect();
    Truth {
        activity: activity.clone(),
        goals,
        objects: scene.objects.clone(),
        profiles,
        end_joints,
        rest_joints: scene.rest_joints,
    }
}

/// The truth of a demonstration of the second generator (`tests/support/kinesthetic`).
pub fn truth_of_kinesthetic(d: &crate::kinesthetic::Demonstration) -> Truth {
    let goals = d
        .activity
        .subtasks
        .iter()
        .enumerate()
        .map(|(i, s)| match &s.goal {
            GoalAnchor::Object { object, .. } => TrueGoal::Object {
                name: object.clone(),
                grasp: d.scene.grasps[object],
                freedom: Truth::freedom(&d.activity, i),
            },
            GoalAnchor::Fixed { place } => TrueGoal::Place(d.scene.places[place]),
        })
        .collect();
    let n_sub = d.activity.subtasks.len();
    let first = &d.trials[0];
    Truth {
        activity: d.activity.clone(),
        goals,
        objects: d.scene.objects.clone(),
        profiles: (0..n_sub)
            .map(|i| {
                let each: Vec<Vec<f64>> = d
                    .subtask_hands(i)
                    .iter()
                    .map(|(t, hand)| movement_profile(t, hand))
                    .collect();
                mean_profile(&each)
            })
            .collect(),
        end_joints: (0..n_sub)
            .map(|i| {
                let end = first.movements[i].1;
                first.joints[first
                    .times
                    .partition_point(|s| *s < end)
                    .min(first.times.len() - 1)]
            })
            .collect(),
        rest_joints: d.scene.rest_joints,
    }
}
