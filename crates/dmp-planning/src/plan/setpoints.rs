//! A Cartesian plan turned into joint setpoints: damped-least-squares inverse kinematics at
//! every sample, each seeded with the previous sample's solution (so the arm stays on one
//! branch and consecutive setpoints stay close), the redundant degree of freedom pulled toward
//! a reference posture (the joint plan of the same subtasks: the demonstrated posture carried
//! to the new goals), joint limits kept with the IK's margin. Over the last
//! [`landing::WINDOW_S`](dmp_core::dmp::landing::WINDOW_S) the pull fades out, so the elbow comes
//! to rest with the hand instead of drifting on toward the posture after the hand has stopped.
//! Velocities are differences of the setpoints: central ones inside, and at the plan's two ends
//! the second-order one-sided ones, which read a plan that starts and ends at rest as at rest
//! (a first-order difference there would read half a sample's motion); accelerations are
//! their three-point second differences.

use super::tracking_memo::{Asked, TrackingMemo};
use super::Plan;
use crate::error::PlanError;
use crate::refusal::{Refusal, SubtaskRef};
use dmp_core::dmp::generalisation::ramp;
use dmp_core::dmp::landing::WINDOW_S;
use dmp_core::kinematics::{forward, inverse, IkConfig, IkError, JointLimits};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use serde::Serialize;

/// Joint setpoints at the samples of a Cartesian plan.
#[derive(Debug, Clone, Serialize)]
pub struct JointSetpoints {
    /// `j1..j7`.
    pub names: Vec<String>,
    /// Column-major: `position[j][k]`, rad.
    pub position: Vec<Vec<f64>>,
    /// Column-major, rad/s.
    pub velocity: Vec<Vec<f64>>,
    /// Column-major, rad/s² (checked against the limits; not part of the plan's response).
    pub acceleration: Vec<Vec<f64>>,
    /// Subtasks whose hand path the arm could not follow, followed in joint space (see
    /// [`solve`]).
    pub joint_space_subtasks: Vec<usize>,
}

impl JointSetpoints {
    /// Joints at sample `k`.
    pub fn at(&self, k: usize) -> [f64; 7] {
        std::array::from_fn(|j| self.position[j][k])
    }

    pub fn len(&self) -> usize {
        self.position.first().map_or(0, Vec::len)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The flange pose of a Cartesian plan at sample `k`.
pub fn pose_at(plan: &Plan, k: usize) -> Isometry3<f64> {
    let c = |i: usize| plan.position[i][k];
    Isometry3::from_parts(
        Translation3::new(c(0), c(1), c(2)),
        UnitQuaternion::from_quaternion(Quaternion::new(c(3), c(4), c(5), c(6))),
    )
}

/// Smallest null-space step at which tracking stops once a sample's pose is met, rad, except
/// in the subtasks [`InJoints::tight`] names ([`TIGHT_NULLSPACE_RAD`]).
///
/// **Why 1 mrad, and 0.3 mrad where asked:** each sample stops short of the posture by
/// anything up to this step, so where the posture pulls hard (a joint crossing over to the
/// posture of a new goal) consecutive setpoints jitter by up to it: 1 mrad of jitter at 100 Hz
/// reads as up to 10 rad/s² of acceleration (joint 3 of the second generator's pouring seed 1
/// at (+0.2, -0.2) reached 1440 deg/s² in single samples), which no slowing removes. Tracking
/// every subtask at 0.3 mrad removed that but cost the bench's drinking plans 40-50 % more CPU
/// (0.1 mrad planned no more positions); the planner instead asks for the tight stop in the
/// subtasks whose setpoints did not slow down (see `plan_paced`), the others keep the cheaper
/// one.
const TRACKING_NULLSPACE_RAD: f64 = 1e-3;
/// The step tracking stops at in the subtasks [`InJoints::tight`] names, rad.
const TIGHT_NULLSPACE_RAD: f64 = 3e-4;

/// Which subtasks of a Cartesian plan [`solve`] follows in joint space.
pub struct InJoints<'a> {
    /// Those whose hand path the arm cannot follow.
    pub where_unreachable: bool,
    /// These, from their start.
    pub subtasks: &'a [usize],
    /// These are tracked to the solver's own null-space tolerance rather than
    /// [`TRACKING_NULLSPACE_RAD`] (the planner asks for it where the tracked setpoints jitter).
    pub tight: &'a [usize],
}

/// Solves `plan` (Cartesian) from `seed` (joints near its first pose); `posture`, column-major
/// joints at the same samples, is the null-space reference (the previous solution where
/// absent). `subtask_of(k)` names the subtask of sample `k` for a refusal.
///
/// **Choice: a subtask whose path the arm cannot follow is followed in joint space.** Where
/// inverse kinematics fails along a subtask (the hand's path passes where the elbow or the
/// wrist cannot go, though both its ends are reachable), and `posture` is given (the joint plan
/// of the same goals), that subtask's setpoints are the joint plan's, with the difference
/// between where the previous subtask left the joints and where the joint plan starts faded out
/// along the minimum-jerk ramp, and the joint plan's end moved likewise onto the inverse
/// kinematics of the plan's own pose there; the next subtask is tracked on from those joints.
/// The hand then reaches the same goal along the path the joint interpolation gives; the
/// subtask is listed in `joint_space_subtasks`. Without `posture`, or
/// unless `in_joints.where_unreachable`, the plan is refused there. The subtasks in
/// `in_joints.subtasks` are followed in joint space from the start (the planner asks for it
/// where the tracked setpoints jump).
pub fn solve(
    plan: &Plan,
    seed: &[f64; 7],
    posture: Option<&[Vec<f64>]>,
    ik: &IkConfig,
    in_joints: &InJoints<'_>,
    subtask_of: impl Fn(usize) -> SubtaskRef,
    memo: &mut TrackingMemo,
) -> Result<JointSetpoints, PlanError> {
    let limits = JointLimits::default();
    let asked = Asked {
        where_unreachable: in_joints.where_unreachable,
        subtasks: in_joints.subtasks.to_vec(),
        tight: in_joints.tight.to_vec(),
    };
    let n = plan.times.len();
    // Tracking stays local: a restart could land on another branch and make the arm jump. Once
    // the pose is met, the null-space pull toward the posture stops at TRACKING_NULLSPACE_RAD
    // steps rather than the solver's 0.1 mrad: the next sample, seeded here, carries on
    // pulling, so the posture is still followed along the path, at a fraction of the
    // iterations.
    let tracking = IkConfig {
        restarts: 0,
        nullspace_tolerance_rad: ik.nullspace_tolerance_rad.max(TRACKING_NULLSPACE_RAD),
        ..*ik
    };
    let tight = IkConfig {
        nullspace_tolerance_rad: ik.nullspace_tolerance_rad.max(TIGHT_NULLSPACE_RAD),
        ..tracking
    };
    // Where the solver cannot meet its tolerance (at the edge of what the margin-reduced joint
    // ranges allow, damped least squares crawls the last micrometres), the hand may be up to
    // half a millimetre off the planned path, but not within a window of a subtask's end, where
    // it comes back onto the path to the solver's own tolerance smoothly (a jump there would be
    // a seam).
    let loose = IkConfig {
        position_tolerance_m: PATH_TOLERANCE_M.max(ik.position_tolerance_m),
        orientation_tolerance_rad: PATH_TOLERANCE_RAD.max(ik.orientation_tolerance_rad),
        ..tracking
    };
    let ends: Vec<f64> = plan
        .subtask_starts
        .iter()
        .map(|&k| plan.times[k])
        .chain(std::iter::once(plan.times[n - 1]))
        .collect();
    let near_an_end = |t: f64| ends.iter().any(|e| (t - e).abs() < WINDOW_S);
    let mut position: Vec<Vec<f64>> = (0..7).map(|_| Vec::with_capacity(n)).collect();
    let mut joint_space_subtasks = Vec::new();
    let mut prev = *seed;
    let end = plan.times[n - 1];
    let mut k = 0;
    if let Some(r) = memo.prefix(plan, seed, posture, &asked) {
        k = r.next_sample();
        for (c, s) in position.iter_mut().zip(&r.joints) {
            c.extend_from_slice(s);
        }
        joint_space_subtasks = r.joint_space_subtasks;
        prev = std::array::from_fn(|j| position[j][k - 1]);
    }
    while k < n {
        let target = pose_at(plan, k);
        let reference: [f64; 7] = match posture {
            Some(p) => std::array::from_fn(|j| p[j][k]),
            None => prev,
        };
        // Within the last window the null-space pulls (toward the posture, away from the
        // joint limits) fade out: the plan ends at rest, and every solve that met its pose
        // still takes one null-space step, which at the held last pose would be a joint
        // creeping at a fraction of a degree per second.
        let fade = ramp(((end - plan.times[k]) / WINDOW_S).clamp(0.0, 1.0)).0;
        let here = plan.subtask_of(k);
        let base = if in_joints.tight.contains(&here) {
            &tight
        } else {
            &tracking
        };
        let settling = IkConfig {
            posture_gain: base.posture_gain * fade,
            limit_gain: base.limit_gain * fade,
            ..*base
        };
        // And the pose tolerance tightens toward a hundredth of the solver's: a solution kept
        // while the slowing hand stays within 10 µm of it, then corrected at once, would make
        // the joints move in steps where the hand comes to rest smoothly.
        let exact = IkConfig {
            position_tolerance_m: settling.position_tolerance_m * fade.max(0.01),
            orientation_tolerance_rad: settling.orientation_tolerance_rad * fade.max(0.01),
            ..settling
        };
        let cfg = if k == 0 {
            ik
        } else if fade < 1.0 {
            &exact
        } else {
            &settling
        };
        // A subtask's first sample is the previous one's last: solved as the goal it is.
        let asked = k > plan.subtask_starts[here] && in_joints.subtasks.contains(&here);
        let solved = if asked {
            Err(IkError::InvalidInput("followed in joint space".into()))
        } else {
            // Tracking is local; where it stalls a few micrometres short (near a singularity or
            // a joint's bound, where damped least squares crawls), the full solver is tried from
            // the same seed, and its answer kept if it stays next to the previous setpoint
            // (another branch would be a jump).
            inverse(&target, &prev, &reference, &limits, cfg)
                .or_else(|e| {
                    if std::ptr::eq(cfg, &exact) {
                        inverse(&target, &prev, &reference, &limits, &settling)
                    } else {
                        Err(e)
                    }
                })
                .or_else(|e| {
                let close = matches!(e, IkError::Unreachable { position_error_m, orientation_error_rad }
                    if position_error_m <= loose.position_tolerance_m
                        && orientation_error_rad <= loose.orientation_tolerance_rad);
                if k == 0 || !close || near_an_end(plan.times[k]) {
                    return Err(e);
                }
                let retry = IkConfig {
                    posture_gain: settling.posture_gain,
                    ..loose
                };
                match inverse(&target, &prev, &reference, &limits, &retry) {
                    Ok(q) if near(&q, &prev) => Ok(q),
                    _ => Err(e),
                }
            })
        };
        match solved {
            Ok(q) => {
                for (c, v) in position.iter_mut().zip(q) {
                    c.push(v);
                }
                prev = q;
                k += 1;
            }
            Err(e) => {
                let i = plan.subtask_of(k);
                let (a, b) = (plan.subtask_starts[i], plan.subtask_end(i));
                match posture {
                    // Not the plan's first sample, and not twice the same subtask.
                    Some(p)
                        if (asked || in_joints.where_unreachable)
                            && k > 0
                            && a < k
                            && joint_space_subtasks.last() != Some(&i) =>
                    {
                        for c in position.iter_mut() {
                            c.truncate(a + 1);
                        }
                        let offset: [f64; 7] = std::array::from_fn(|j| position[j][a] - p[j][a]);
                        // The joint plan ends on the joints of the goal, whose hand can be a
                        // millimetre from the plan's own pose there (a recorded goal's pose is
                        // the mean of the trials' end poses, its joints the mean of their
                        // joints): the end is the inverse kinematics of that pose from there,
                        // faded in like the start's offset.
                        let planned_end: [f64; 7] = std::array::from_fn(|j| p[j][b]);
                        let end =
                            inverse(&pose_at(plan, b), &planned_end, &planned_end, &limits, ik)
                                .ok()
                                .filter(|q| near(q, &planned_end))
                                .unwrap_or(planned_end);
                        let arrive: [f64; 7] = std::array::from_fn(|j| end[j] - planned_end[j]);
                        let span = plan.times[b] - plan.times[a];
                        for (m, t) in plan.times.iter().enumerate().take(b + 1).skip(a + 1) {
                            let (r, _, _) = ramp((t - plan.times[a]) / span);
                            for (j, c) in position.iter_mut().enumerate() {
                                c.push(p[j][m] + offset[j] * (1.0 - r) + arrive[j] * r);
                            }
                        }
                        keep_within_limits(
                            &plan.times,
                            &mut position,
                            (a, b),
                            &limits,
                            ik.limit_margin_rad,
                        );
                        retime_along_hand(plan, &mut position, a, b);
                        prev = std::array::from_fn(|j| position[j][b]);
                        joint_space_subtasks.push(i);
                        k = b + 1;
                    }
                    _ => return Err(path_refusal(plan, k, &target, &e, &subtask_of).into()),
                }
            }
        }
    }
    memo.remember(plan, seed, posture, asked, &position, &joint_space_subtasks);
    let velocity: Vec<Vec<f64>> = position
        .iter()
        .map(|c| derivative(&plan.times, c))
        .collect();
    let acceleration = position
        .iter()
        .map(|c| second_difference(&plan.times, c))
        .collect();
    Ok(JointSetpoints {
        names: (1..=7).map(|j| format!("j{j}")).collect(),
        position,
        velocity,
        acceleration,
        joint_space_subtasks,
    })
}

/// Keeps samples `a..=b` of `position` (a subtask followed in joint space) inside the joint
/// ranges less `margin_rad`: for each joint that leaves them, its excursion from the
/// minimum-jerk ramp between its two ends (the ramp [`solve`] fades the previous subtask's
/// offset along) is scaled down, over the whole subtask, just enough that its farthest sample
/// is on the bound. A bound that an end itself lies beyond (a recorded joint inside the margin)
/// is moved out to that end; a joint whose end lies beyond the mechanical limit is left alone
/// (the limit check refuses it).
///
/// **Why:** the joint plan of the same goals (the demonstrated joint path carried to the new
/// goals) is what a subtask falls back to where the arm cannot follow the hand's path, and
/// that happens at the near row of the grid, where the elbow is folded toward its limit: there
/// the carried joint path can fold it a few degrees further than its ends (on the held-out
/// generator, joint 4 up to 0.6 deg past its mechanical limit), and the whole plan was refused
/// although both ends are inside the margin. Scaled, the joint keeps its path's form and stays
/// smooth (the scale is one number per joint and subtask, the ramp is smooth and at rest at
/// both ends, as the joint plan is); the hand's path changes a little, and is retimed, checked
/// and slowed as any subtask followed in joint space. Limits are not loosened: the bound is the
/// inverse kinematics' own margin-reduced range.
fn keep_within_limits(
    times: &[f64],
    position: &mut [Vec<f64>],
    (a, b): (usize, usize),
    limits: &JointLimits,
    margin_rad: f64,
) {
    if b < a + 2 || position.iter().any(|c| c.len() <= b) {
        return;
    }
    let span = times[b] - times[a];
    if span.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return;
    }
    for (j, c) in position
        .iter_mut()
        .enumerate()
        .take(limits.position_rad.len())
    {
        let (qa, qb) = (c[a], c[b]);
        let hi = limits.upper(j, margin_rad).max(qa).max(qb);
        let lo = limits.lower(j, margin_rad).min(qa).min(qb);
        if hi > limits.upper(j, 0.0) || lo < limits.lower(j, 0.0) {
            continue;
        }
        let line = |k: usize| qa + (qb - qa) * ramp((times[k] - times[a]) / span).0;
        // The largest share of each sample's excursion that stays within the bounds.
        let mut scale = 1.0f64;
        for (k, &q) in c.iter().enumerate().take(b + 1).skip(a + 1) {
            let l = line(k);
            let d = q - l;
            if q > hi && d > 0.0 {
                scale = scale.min((hi - l) / d);
            } else if q < lo && d < 0.0 {
                scale = scale.min((lo - l) / d);
            }
        }
        if scale < 1.0 {
            let scale = scale.max(0.0);
            for (k, q) in c.iter_mut().enumerate().take(b).skip(a + 1) {
                let l = line(k);
                *q = l + scale * (*q - l);
            }
        }
    }
}

/// Weight of the joints' own motion in the progress along a joint-space subtask's path, m/rad
/// (see [`retime_along_hand`]): small next to the hand's, so the hand's progress decides the
/// timing, but enough that joints moving while the hand stands still (a posture fading out)
/// still take time instead of jumping.
const JOINT_PROGRESS_M_PER_RAD: f64 = 0.1;

/// Retimes samples `a..=b` of `position` (a subtask followed in joint space) so that the hand
/// advances along the joint path as it advances along the plan's own hand path over the same
/// samples: the same path in joint space, each sample moved to where the hand (forward
/// kinematics) has covered the fraction of its path length that the planned hand has covered.
///
/// **Why:** a subtask is followed in joint space where the arm cannot follow its hand path (see
/// [`solve`]); the joint plan's timing is the joints' own, and the hand's speed along it lost the
/// demonstrated profile (on the held-out generator, every subtask whose profile correlated
/// below 0.9 at a moved object was one followed in joint space, 0.39-0.89, while the same
/// subtask's similarity rollout kept 0.97-1.00; README "Held out"). Retimed, the hand's speed
/// is the planned one scaled by the ratio of the two paths' lengths, so its profile over the
/// movement is the planned one's. The ends stay where they were (the first and last samples
/// keep their parameter), and a plan at rest there stays at rest there; the joints' path, and
/// so every position limit, is unchanged; speeds and accelerations change, and are checked
/// (and the subtask slowed) as any others.
fn retime_along_hand(plan: &Plan, position: &mut [Vec<f64>], a: usize, b: usize) {
    if b < a + 2 || position.iter().any(|c| c.len() <= b) {
        return;
    }
    let joints = |m: usize| -> [f64; 7] { std::array::from_fn(|j| position[j][m]) };
    let hand: Vec<nalgebra::Vector3<f64>> = (a..=b)
        .map(|m| forward(&joints(m)).translation.vector)
        .collect();
    // Progress along the joint path: the hand's distance plus a little of the joints'.
    let mut along = vec![0.0; hand.len()];
    for m in 1..hand.len() {
        let dq: f64 = (0..7)
            .map(|j| (position[j][a + m] - position[j][a + m - 1]).powi(2))
            .sum::<f64>()
            .sqrt();
        along[m] = along[m - 1] + (hand[m] - hand[m - 1]).norm() + JOINT_PROGRESS_M_PER_RAD * dq;
    }
    // Progress along the planned hand path.
    let planned = |m: usize| {
        nalgebra::Vector3::new(
            plan.position[0][m],
            plan.position[1][m],
            plan.position[2][m],
        )
    };
    let mut wanted = vec![0.0; hand.len()];
    for m in 1..hand.len() {
        wanted[m] = wanted[m - 1] + (planned(a + m) - planned(a + m - 1)).norm();
    }
    let (total, total_wanted) = (along[along.len() - 1], wanted[wanted.len() - 1]);
    if !(total > 0.0 && total_wanted > 1e-6) {
        return;
    }
    let old: Vec<[f64; 7]> = (a..=b).map(joints).collect();
    // Where along the old samples (a fractional index) each sample is to be.
    let last = hand.len() - 1;
    let mut at: Vec<f64> = (0..=last)
        .map(|m| {
            let u = wanted[m] / total_wanted * total;
            let i = along.partition_point(|x| *x <= u).clamp(1, last);
            let span = along[i] - along[i - 1];
            let f = if span > 0.0 {
                ((u - along[i - 1]) / span).clamp(0.0, 1.0)
            } else {
                1.0
            };
            (i - 1) as f64 + f
        })
        .collect();
    at[0] = 0.0;
    at[last] = last as f64;
    smooth_timing(&mut at);
    for m in 1..last {
        let i = (at[m].floor() as usize).min(last - 1);
        let f = (at[m] - i as f64).clamp(0.0, 1.0);
        for (j, c) in position.iter_mut().enumerate() {
            c[a + m] = old[i][j] + f * (old[i + 1][j] - old[i][j]);
        }
    }
}

/// Half width of each of the three moving averages that smooth a retimed subtask's timing, as
/// a fraction of the subtask's samples (see [`smooth_timing`]).
const TIMING_SMOOTHING: f64 = 0.01;

/// Smooths `at` (increasing, from 0 to its last index: where along the old samples each
/// sample of a retimed subtask is) by three moving averages, each [`TIMING_SMOOTHING`] of the
/// subtask wide on either side, the ends reflected through themselves so they stay where they
/// are and keep their slope.
///
/// **Why:** where the hand along the joint path nearly stops while the planned hand moves on
/// (the joint path's hand turning back), matching the two hands' progress makes the joints
/// rush through that stretch in a sample or two: a jump in the joints' speed, whose
/// acceleration does not fall as the subtask is slowed (a jump is a jump at any pace), so the
/// plan was refused as too fast at every duration. Averaged over a fixed share of the
/// subtask, the rush becomes a smooth speeding up, the same shape at every pace, which slowing
/// brings within the limits like any other; an average of increasing values still increases,
/// so the joints never go back along their path.
fn smooth_timing(at: &mut [f64]) {
    let n = at.len();
    if n < 5 {
        return;
    }
    let h = ((TIMING_SMOOTHING * n as f64).round() as usize).clamp(1, (n - 1) / 2);
    let last = (n - 1) as f64;
    for _ in 0..3 {
        // Odd reflection through each end: at(-i) = -at(i), at(n-1+i) = 2 last - at(n-1-i).
        let value = |i: isize| -> f64 {
            if i < 0 {
                -at[(-i) as usize]
            } else if i as usize >= n {
                2.0 * last - at[2 * (n - 1) - i as usize]
            } else {
                at[i as usize]
            }
        };
        let mut sum: f64 = (-(h as isize)..=h as isize).map(value).sum();
        let width = (2 * h + 1) as f64;
        let mut out = Vec::with_capacity(n);
        for m in 0..n as isize {
            out.push(sum / width);
            sum += value(m + h as isize + 1) - value(m - h as isize);
        }
        at.copy_from_slice(&out);
        at[0] = 0.0;
        at[n - 1] = last;
    }
}

/// Rewrites the Cartesian columns of subtask `i` of `plan` (position, orientation and their
/// velocities) as the hand's pose along `setpoints` (forward kinematics), for a subtask followed
/// in joint space.
pub fn hand_along(plan: &mut Plan, setpoints: &JointSetpoints, i: usize) {
    let (a, b) = (plan.subtask_starts[i], plan.subtask_end(i));
    let mut previous: Option<UnitQuaternion<f64>> = None;
    for k in a..=b {
        let pose = forward(&setpoints.at(k));
        let mut q = pose.rotation.into_inner();
        // The quaternion's sign kept continuous with the column's.
        if previous.is_some_and(|p| p.coords.dot(&q.coords) < 0.0) {
            q = -q;
        }
        previous = Some(UnitQuaternion::new_unchecked(q));
        let p = pose.translation.vector;
        for (c, v) in plan
            .position
            .iter_mut()
            .zip([p.x, p.y, p.z, q.w, q.i, q.j, q.k])
        {
            c[k] = v;
        }
    }
    let times = plan.times[a..=b].to_vec();
    for axis in 0..3 {
        let v = derivative(&times, &plan.position[axis][a..=b]);
        plan.velocity[axis][a..=b].copy_from_slice(&v);
    }
    for k in a..=b {
        let (m0, m1) = (k.saturating_sub(1).max(a), (k + 1).min(b));
        let w = if m1 > m0 {
            (pose_at(plan, m1).rotation * pose_at(plan, m0).rotation.inverse()).scaled_axis()
                / (plan.times[m1] - plan.times[m0])
        } else {
            nalgebra::Vector3::zeros()
        };
        for axis in 0..3 {
            plan.velocity[3 + axis][k] = w[axis];
        }
    }
}

/// How far the hand may be from the planned path where the solver cannot meet its own
/// tolerance, away from the subtasks' ends, m and rad.
pub const PATH_TOLERANCE_M: f64 = 5e-4;
pub const PATH_TOLERANCE_RAD: f64 = 2e-3;

/// Largest change of any joint between two setpoints that a retried solve may make, rad: at
/// 100 Hz, 0.05 rad is 290 deg/s, over every joint's velocity limit (the limit check slows or
/// refuses that anyway); larger is another branch.
const MAX_STEP_RAD: f64 = 0.05;

fn near(q: &[f64; 7], prev: &[f64; 7]) -> bool {
    q.iter()
        .zip(prev)
        .all(|(a, b)| (a - b).abs() <= MAX_STEP_RAD)
}

/// The refusal of a path the arm cannot follow at sample `k`.
fn path_refusal(
    plan: &Plan,
    k: usize,
    target: &Isometry3<f64>,
    e: &IkError,
    subtask_of: &impl Fn(usize) -> SubtaskRef,
) -> Refusal {
    let excess_m = match *e {
        IkError::OutOfReach {
            distance_m,
            reach_m,
        } => distance_m - reach_m,
        IkError::WristOutOfReach {
            distance_m,
            min_m,
            max_m,
        } => (distance_m - max_m).max(min_m - distance_m),
        IkError::Unreachable {
            position_error_m, ..
        } => position_error_m,
        IkError::InvalidInput(_) => 0.0,
    };
    let at = target.translation.vector;
    Refusal::PathUnreachable {
        subtask: subtask_of(k),
        time_s: plan.times[k],
        excess_m,
        reason: format!(
            "with the hand at ({:.3}, {:.3}, {:.3}) m, {e}",
            at.x, at.y, at.z
        ),
    }
}

/// The second derivative of `y` sampled at `t`: the three-point difference (on unequal
/// steps), the ends taking their neighbours'. Not smoothed: what the setpoints themselves ask
/// of the joints from one sample to the next.
pub fn second_difference(t: &[f64], y: &[f64]) -> Vec<f64> {
    let n = t.len().min(y.len());
    if n < 3 {
        return vec![0.0; n];
    }
    let mut out: Vec<f64> = (0..n)
        .map(|k| {
            let k = k.clamp(1, n - 2);
            let (h0, h1) = (t[k] - t[k - 1], t[k + 1] - t[k]);
            2.0 * ((y[k + 1] - y[k]) / h1 - (y[k] - y[k - 1]) / h0) / (h0 + h1)
        })
        .collect();
    out[0] = out[1];
    out[n - 1] = out[n - 2];
    out
}

/// The derivative of `y` sampled at `t`: central differences inside, second-order one-sided
/// ones at the ends (see the module).
pub fn derivative(t: &[f64], y: &[f64]) -> Vec<f64> {
    let n = t.len().min(y.len());
    if n < 2 {
        return vec![0.0; n];
    }
    if n == 2 {
        let v = (y[1] - y[0]) / (t[1] - t[0]);
        return vec![v, v];
    }
    // Three-point formulas on unequal steps: the derivative of the parabola through the points.
    let three = |a: usize, b: usize, c: usize, at: usize| {
        let (ta, tb, tc) = (t[a], t[b], t[c]);
        let x = t[at];
        y[a] * (2.0 * x - tb - tc) / ((ta - tb) * (ta - tc))
            + y[b] * (2.0 * x - ta - tc) / ((tb - ta) * (tb - tc))
            + y[c] * (2.0 * x - ta - tb) / ((tc - ta) * (tc - tb))
    };
    (0..n)
        .map(|k| match k {
            0 => three(0, 1, 2, 0),
            k if k == n - 1 => three(n - 3, n - 2, n - 1, n - 1),
            k => (y[k + 1] - y[k - 1]) / (t[k + 1] - t[k - 1]),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use dmp_core::kinematics::pose_error;

    /// The setpoints of `plan` seeded at and pulled toward `posture`, every unreachable stretch
    /// followed in joint space.
    fn solve_pulled_to(plan: &Plan, posture: &[Vec<f64>], ik: &IkConfig) -> JointSetpoints {
        let seed: [f64; 7] = std::array::from_fn(|j| posture[j][0]);
        solve(
            plan,
            &seed,
            Some(posture),
            ik,
            &InJoints {
                where_unreachable: true,
                subtasks: &[],
                tight: &[],
            },
            subtask,
            &mut TrackingMemo::default(),
        )
        .unwrap()
    }

    /// A one-subtask Cartesian plan whose hand follows `hand` (flange poses), sampled every
    /// 10 ms.
    fn plan_along(hand: &[Isometry3<f64>]) -> Plan {
        let dt = 0.01;
        let n = hand.len();
        let mut position: Vec<Vec<f64>> = (0..7).map(|_| Vec::with_capacity(n)).collect();
        for h in hand {
            let (p, q) = (h.translation.vector, h.rotation);
            for (c, v) in position.iter_mut().zip([p.x, p.y, p.z, q.w, q.i, q.j, q.k]) {
                c.push(v);
            }
        }
        let times: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
        let velocity = (0..6)
            .map(|i| {
                if i < 3 {
                    derivative(&times, &position[i])
                } else {
                    vec![0.0; n]
                }
            })
            .collect();
        Plan::one_cartesian_subtask(dt, times, position, velocity)
    }

    fn subtask(i: usize) -> SubtaskRef {
        SubtaskRef {
            index: i,
            name: format!("subtask {i}"),
        }
    }

    /// Column-major joints of `n` samples, joint `j` at sample `k` being `f(j, s)` with `s`
    /// running from 0 to 1.
    fn joints(n: usize, f: impl Fn(usize, f64) -> f64) -> Vec<Vec<f64>> {
        (0..7)
            .map(|j| (0..n).map(|k| f(j, k as f64 / (n - 1) as f64)).collect())
            .collect()
    }

    /// The hand poses of `posture`, each moved by `adjust` (given the sample's index), with
    /// samples 80 to 119 lifted 2 m out of the arm's reach, planned and solved with the default
    /// IK settings: the subtask can only be followed in joint space.
    fn solved_out_of_reach_mid_way(
        posture: &[Vec<f64>],
        adjust: impl Fn(usize, &mut Isometry3<f64>),
    ) -> (Plan, IkConfig, JointSetpoints) {
        let hand: Vec<Isometry3<f64>> = (0..posture[0].len())
            .map(|k| {
                let q: [f64; 7] = std::array::from_fn(|j| posture[j][k]);
                let mut h = forward(&q);
                adjust(k, &mut h);
                if (80..120).contains(&k) {
                    h.translation.vector.z += 2.0;
                }
                h
            })
            .collect();
        let plan = plan_along(&hand);
        let ik = IkConfig::default();
        let s = solve_pulled_to(&plan, posture, &ik);
        (plan, ik, s)
    }

    /// A posture whose elbow (joint 4) folds, mid-way, past its mechanical limit (120 deg)
    /// while both ends are well inside the margin, and a hand path that leaves the arm's reach
    /// in the middle: the subtask is followed in joint space, and its elbow kept in range.
    #[test]
    fn a_subtask_followed_in_joint_space_keeps_its_joints_in_range() {
        let n = 201;
        let base = [0.0, 0.4, 0.0, 1.9, 0.0, 0.6, 0.0];
        let posture = joints(n, |j, s| match j {
            0 => 0.5 * ramp(s).0,
            3 => base[3] + 0.22 * (std::f64::consts::PI * s).sin().powi(2),
            _ => base[j],
        });
        let limits = JointLimits::default();
        assert!(posture[3].iter().any(|q| *q > limits.upper(3, 0.0)));
        let (_, ik, s) = solved_out_of_reach_mid_way(&posture, |_, _| {});
        assert_eq!(s.joint_space_subtasks, vec![0]);
        for k in 0..n {
            limits
                .check_position(&s.at(k), ik.limit_margin_rad - 1e-9)
                .unwrap_or_else(|e| panic!("sample {k}: {e}"));
        }
        // The subtask ends where the joint plan does, the elbow folded as far as the margin
        // allows.
        for (c, p) in s.position.iter().zip(&posture) {
            assert!((c[n - 1] - p[n - 1]).abs() < 1e-12);
        }
        let last = |j: usize| s.position[j].iter().cloned().fold(f64::MIN, f64::max);
        assert!((last(3) - limits.upper(3, ik.limit_margin_rad)).abs() < 1e-6);
    }

    /// A goal whose recorded joints put the hand a millimetre from the plan's own goal pose
    /// (the mean of the trials' end poses is not the pose of their mean joints): a subtask
    /// followed in joint space still ends on the plan's pose, where the next one starts.
    #[test]
    fn a_subtask_followed_in_joint_space_ends_on_the_planned_pose() {
        let n = 201;
        let posture = joints(n, |j, s| match j {
            0 => 0.5 * ramp(s).0,
            1 => 0.4,
            3 => 1.6,
            5 => 0.6,
            _ => 0.0,
        });
        let (plan, ik, s) = solved_out_of_reach_mid_way(&posture, |k, h| {
            h.translation.vector.x += 0.001 * ramp(k as f64 / (n - 1) as f64).0;
        });
        assert_eq!(s.joint_space_subtasks, vec![0]);
        let end = forward(&s.at(n - 1));
        let e = pose_error(&pose_at(&plan, n - 1), &end);
        assert!(
            e.fixed_rows::<3>(0).norm() < 2.0 * ik.position_tolerance_m,
            "{e}"
        );
        assert!(
            e.fixed_rows::<3>(3).norm() < 2.0 * ik.orientation_tolerance_rad,
            "{e}"
        );
    }

    /// The hand held still while the posture swings the elbow round (a joint crossing over to
    /// the posture of a new goal): tracked tight, the setpoints follow it without jitter, their
    /// second differences within a quarter of the acceleration limits (0.46 of them at the
    /// 1 mrad steps ordinary tracking stops at).
    #[test]
    fn tracking_a_posture_that_pulls_hard_does_not_jitter() {
        let n = 151;
        let q0 = [0.2, 0.6, 0.0, 1.4, 0.0, 0.8, 0.0];
        let hand = vec![forward(&q0); n];
        let posture = joints(n, |j, s| q0[j] + if j == 2 { 0.8 * s } else { 0.0 });
        let plan = plan_along(&hand);
        let s = solve(
            &plan,
            &q0,
            Some(&posture),
            &IkConfig::default(),
            &InJoints {
                where_unreachable: false,
                subtasks: &[],
                tight: &[0],
            },
            subtask,
            &mut TrackingMemo::default(),
        )
        .unwrap();
        let limits = JointLimits::default();
        // Once the pull has taken up the posture's pace, and before the plan's last window,
        // where it fades out.
        let worst = (20..n - 40)
            .map(|k| {
                let a: [f64; 7] = std::array::from_fn(|j| s.acceleration[j][k]);
                limits.acceleration_ratio(&a)
            })
            .fold(0.0f64, f64::max);
        assert!(worst < 0.25, "{worst}");
    }

    /// The hand along a joint path that turns back (the upper arm swinging out and in) while
    /// the planned hand moves on: retimed, the joints reverse smoothly, so slowing the subtask
    /// by two divides their accelerations by about four (a reversal in one sample would be a
    /// jump of the speed, whose acceleration only halves).
    #[test]
    fn a_retimed_subtask_turns_back_smoothly_and_slows_down_as_a_movement_does() {
        let peak = |n: usize| {
            let mut position = joints(n, |j, s| match j {
                1 => 0.2 + 0.3 * (std::f64::consts::PI * s).sin(),
                3 => 1.2,
                5 => 0.5,
                _ => 0.0,
            });
            let start = forward(&[0.0, 0.2, 0.0, 1.2, 0.0, 0.5, 0.0]);
            let hand: Vec<Isometry3<f64>> = (0..n)
                .map(|k| {
                    let mut h = start;
                    h.translation.vector.y += 0.3 * ramp(k as f64 / (n - 1) as f64).0;
                    h
                })
                .collect();
            let plan = plan_along(&hand);
            retime_along_hand(&plan, &mut position, 0, n - 1);
            // The path is the same: the swing still peaks at its own value, the ends stay.
            let top = position[1].iter().cloned().fold(f64::MIN, f64::max);
            assert!((top - 0.5).abs() < 1e-3, "{top}");
            assert!((position[1][n - 1] - 0.2).abs() < 1e-12);
            second_difference(&plan.times, &position[1])
                .iter()
                .fold(0.0f64, |m, a| m.max(a.abs()))
        };
        let (fast, slow) = (peak(201), peak(401));
        assert!(fast / slow > 3.0, "{fast} {slow}");
    }

    /// Three subtasks along a joint path (the hand its forward kinematics), the last one's
    /// hand lifted by `lift` m toward its end; with `unreachable`, the middle one's hand
    /// leaves the reach for a while, so that it is followed in joint space.
    fn three_subtasks(lift: f64, unreachable: bool) -> (Plan, Vec<Vec<f64>>) {
        let n = 301;
        let posture = joints(n, |j, s| {
            [0.1, 0.5, 0.0, 1.5, 0.0, 0.7, 0.0][j]
                + 0.3 * ramp(s).0 * [1.0, 0.5, 0.2, -0.4, 0.0, 0.3, 0.1][j]
        });
        let hand: Vec<Isometry3<f64>> = (0..n)
            .map(|k| {
                let q: [f64; 7] = std::array::from_fn(|j| posture[j][k]);
                let mut h = forward(&q);
                if k > 200 {
                    h.translation.vector.z += lift * ramp((k - 200) as f64 / 100.0).0;
                }
                if unreachable && (130..160).contains(&k) {
                    h.translation.vector.z += 2.0;
                }
                h
            })
            .collect();
        let mut plan = plan_along(&hand);
        plan.subtask_starts = vec![0, 100, 200];
        (plan, posture)
    }

    /// A round of slowing that changed only the last subtask takes the first two from the
    /// round before, and its setpoints are bit for bit those tracked from scratch, whether or
    /// not a subtask before was followed in joint space; a changed seed takes nothing.
    #[test]
    fn the_subtasks_before_the_first_changed_one_are_taken_from_the_last_round() {
        let ik = IkConfig::default();
        let asked = InJoints {
            where_unreachable: true,
            subtasks: &[],
            tight: &[],
        };
        for unreachable in [false, true] {
            let (before, posture) = three_subtasks(0.0, unreachable);
            let (after, _) = three_subtasks(0.01, unreachable);
            let seed: [f64; 7] = std::array::from_fn(|j| posture[j][0]);
            let mut memo = TrackingMemo::default();
            let track = |plan: &Plan, seed: &[f64; 7], memo: &mut TrackingMemo| {
                solve(plan, seed, Some(&posture), &ik, &asked, subtask, memo).unwrap()
            };
            let first = track(&before, &seed, &mut memo);
            assert_eq!(
                first.joint_space_subtasks,
                if unreachable { vec![1] } else { vec![] }
            );
            let again = track(&after, &seed, &mut memo);
            assert_eq!(memo.reused(), 2, "unreachable {unreachable}");
            let fresh = track(&after, &seed, &mut TrackingMemo::default());
            assert_eq!(again.position, fresh.position, "unreachable {unreachable}");
            assert_eq!(again.joint_space_subtasks, fresh.joint_space_subtasks);
            assert_ne!(again.position, first.position);
            let mut moved = seed;
            moved[2] += 1e-6;
            track(&after, &moved, &mut memo);
            assert_eq!(memo.reused(), 2, "a changed seed takes nothing");
        }
    }
}
