//! A Cartesian path bent just enough for the arm to follow it.
//!
//! The elbow of the LWR 4+ cannot fold beyond its (margin-reduced) A4 limit, so the wrist
//! centre cannot come closer to the shoulder than [`wrist_range`]'s minimum. A generalised path
//! that passes a hand's breadth from the robot, carrying a glass between a spot near the base
//! and the mouth, can graze that sphere by a millimetre or two, and inverse kinematics of
//! the setpoints then refuses the whole plan.
//!
//! **Choice: bend, a little, locally.** Where the wrist comes within [`CLEARANCE_M`] of the
//! limit, the hand's path is pushed away from the shoulder (along the shoulder-to-wrist
//! direction at the worst sample, orientation unchanged, so the wrist moves by the same vector)
//! by the shortfall plus that clearance, with a raised-cosine bump [`HALF_WIDTH_S`] wide on
//! either side, kept inside its subtask so every subtask still starts and ends where it should
//! (a grazing close to the subtask's start or end gets a bump shorter on that side: the start
//! and end themselves are reachable, they are the goals).
//! The clearance itself tapers off toward a subtask's ends (along the minimum-jerk ramp over
//! [`HALF_WIDTH_S`]): a goal the inverse kinematics found within the clearance of the limit is
//! approached within it too, and pushing the samples next to it out to the full clearance
//! while the goal stays would move the hand by up to the clearance within one sample, at the
//! goal: a jump of the joints there that no slowing removes (the planner then followed every
//! subtask in joint space, losing their speed profiles). Only where the wrist is truly inside
//! the limit next to a goal is it pushed there, by that shortfall.
//! The bump follows the hand's path rather than the clock and is widened until the path under
//! each side is a few times the push ([`bump`]): the speed it adds is a fraction of the hand's
//! own, and nothing where the patient paused, so the speed profile the shape measure compares
//! keeps its form. A shortfall over [`MAX_PUSH_M`], or one that a bump inside
//! the subtask cannot cover, is left alone: bending a path by more is no longer the patient's
//! movement, and the setpoints' refusal says where the path leaves the workspace.

use super::setpoints::pose_at;
use super::Plan;
use dmp_core::dmp::generalisation::ramp;
use dmp_core::kinematics::{shoulder_position, wrist_centre, wrist_range, JointLimits};
use nalgebra::Vector3;

/// Distance kept inside the wrist's range, m.
pub const CLEARANCE_M: f64 = 0.002;
/// Half width of a bump, s.
pub const HALF_WIDTH_S: f64 = 0.3;
/// Largest push, m: the deepest a path of the generated demonstrations' nearest row dips into
/// the limit once the learned subtasks end where the trials did (5.7 cm, drinking's glass put
/// back at the near left corner), with a little to spare.
pub const MAX_PUSH_M: f64 = 0.06;
/// Rounds of pushing (a push can leave a smaller shortfall next to it).
const ROUNDS: usize = 4;

fn wrist(plan: &Plan, k: usize) -> Vector3<f64> {
    wrist_centre(&pose_at(plan, k))
}

/// Pushes `plan` (Cartesian: `x y z qw qx qy qz`, velocities `vx vy vz ...`) out of the
/// wrist's inner limit with `margin_rad` kept to the joint limits. Returns the largest push,
/// m (0 when the path was clear).
pub fn keep_wrist_in_reach(plan: &mut Plan, margin_rad: f64) -> f64 {
    let n = plan.times.len();
    if n < 3 || plan.position.len() < 7 || plan.dt.is_nan() || plan.dt <= 0.0 {
        return 0.0;
    }
    let (min_m, _) = wrist_range(&JointLimits::default(), margin_rad);
    let shoulder = shoulder_position();
    let half = ((HALF_WIDTH_S / plan.dt).round() as usize).max(1);
    // The clearance tapers off toward each subtask's ends (see the module).
    let wanted: Vec<f64> = (0..n)
        .map(|k| {
            let i = plan.subtask_of(k);
            let (a, b) = (plan.subtask_starts[i], plan.subtask_end(i));
            let from_end = (plan.times[k] - plan.times[a]).min(plan.times[b] - plan.times[k]);
            min_m + CLEARANCE_M * ramp((from_end / HALF_WIDTH_S).clamp(0.0, 1.0)).0
        })
        .collect();
    let mut largest = 0.0f64;
    for _ in 0..ROUNDS {
        let mut shortfall: Vec<f64> = (0..n)
            .map(|k| wanted[k] - (wrist(plan, k) - shoulder).norm())
            .collect();
        // The subtasks' ends are their goals, which stay where they are (inverse kinematics
        // found them reachable, possibly within the clearance): a stretch short of the range
        // next to one is bent on the subtask's side of it only.
        for &k in plan.subtask_starts.iter().chain(std::iter::once(&(n - 1))) {
            if let Some(s) = shortfall.get_mut(k) {
                *s = s.min(0.0);
            }
        }
        let mut pushed = false;
        let mut k = 0;
        while k < n {
            if shortfall[k] <= 0.0 {
                k += 1;
                continue;
            }
            // One stretch of samples short of the range; its worst sample.
            let first = k;
            while k < n && shortfall[k] > 0.0 {
                k += 1;
            }
            let last = k - 1;
            let worst = (first..=last)
                .max_by(|a, b| shortfall[*a].total_cmp(&shortfall[*b]))
                .unwrap_or(first);
            let push = shortfall[worst];
            let i = plan.subtask_of(worst);
            let (a, b) = (plan.subtask_starts[i], plan.subtask_end(i));
            // Each side as wide as HALF_WIDTH_S (or twice the stretch's) where the subtask
            // leaves room, never narrower than the stretch's side.
            let side = |cover: usize, room: usize| half.max(2 * cover).min(room).max(cover);
            let (left, right) = (
                side(worst - first + 1, worst - a),
                side(last - worst + 1, b - worst),
            );
            if push > MAX_PUSH_M || left > worst - a || right > b - worst {
                continue;
            }
            let direction = (wrist(plan, worst) - shoulder).normalize();
            bump(plan, worst, (left, right), (a, b), direction * push);
            largest = largest.max(push);
            pushed = true;
        }
        if !pushed {
            break;
        }
    }
    largest
}

/// Adds `by` times a raised cosine peaking at sample `centre`, at least `reach.0` samples wide
/// before it and `reach.1` after (each side half a cosine, so the bump has no kink at its
/// peak), and never beyond the samples `room.0..=room.1`, to the positions and its derivative
/// to the velocities.
///
/// **Choice: the cosine runs along the hand's path, not its clock.** Each side's phase is the
/// hand's arc length from the side's outer end over the side's whole length (the speeds of the
/// velocity columns before the bump), so the bump moves only while the hand moves and as fast
/// as it does: where the patient paused, the pushed hand pauses too, and the velocity the bump
/// adds is the hand's speed times at most `pi |by| / (2 L)`, `L` the side's path. A side is
/// widened, within `room`, until `L` is at least [`PATH_PER_PUSH`] times `|by|`, which keeps
/// that factor at most 0.5 (the speed changed by at most 12 % where the push is across the
/// path). On the clock, a push of a few centimetres over a few tenths of a second added a
/// speed of its own of the hand's order (56 mm over 0.3 s peaks at 0.29 m/s) wherever the
/// hand was, moving it through pauses; the shape measure saw a second movement. A side along
/// which the hand moves under [`PATH_MIN_M`] even so keeps the clock.
fn bump(
    plan: &mut Plan,
    centre: usize,
    reach: (usize, usize),
    room: (usize, usize),
    by: Vector3<f64>,
) {
    let n = plan.times.len();
    let speed = |k: usize| -> f64 {
        (0..3)
            .map(|a| plan.velocity.get(a).map_or(0.0, |v| v[k] * v[k]))
            .sum::<f64>()
            .sqrt()
    };
    let (lo, hi) = (room.0, room.1.min(n - 1));
    let speeds: Vec<f64> = (lo..=hi).map(speed).collect();
    // Arc length from the peak over the room (trapezoid rule), signed: negative before it.
    let c = centre - lo;
    let mut arc = vec![0.0; speeds.len()];
    for j in (0..c).rev() {
        arc[j] = arc[j + 1] - 0.5 * (speeds[j] + speeds[j + 1]) * plan.dt;
    }
    for j in c + 1..speeds.len() {
        arc[j] = arc[j - 1] + 0.5 * (speeds[j - 1] + speeds[j]) * plan.dt;
    }
    // Each side's outer end: its reach, then further while its path is short and room is left.
    let wanted = PATH_PER_PUSH * by.norm();
    let mut k0 = centre.saturating_sub(reach.0.max(1)).max(lo);
    while k0 > lo && -arc[k0 - lo] < wanted {
        k0 -= 1;
    }
    let mut k1 = (centre + reach.1.max(1)).min(hi);
    while k1 < hi && arc[k1 - lo] < wanted {
        k1 += 1;
    }
    let (left_len, right_len) = (-arc[k0 - lo], arc[k1 - lo]);
    let pi = std::f64::consts::PI;
    for k in k0..=k1 {
        let j = k - lo;
        let (len, samples) = if k < centre {
            (left_len, centre - k0)
        } else {
            (right_len, k1 - centre)
        };
        // Phase in [-pi, pi]: 0 at the peak, -pi and pi at the ends; and its rate, 1/s.
        let (phase, rate) = if len > PATH_MIN_M {
            ((pi * arc[j] / len).clamp(-pi, pi), pi * speeds[j] / len)
        } else {
            let w = samples.max(1) as f64;
            (pi * (k as f64 - centre as f64) / w, pi / (w * plan.dt))
        };
        let shape = 0.5 * (1.0 + phase.cos());
        let slope = -0.5 * phase.sin() * rate;
        for axis in 0..3 {
            plan.position[axis][k] += by[axis] * shape;
            if let Some(v) = plan.velocity.get_mut(axis) {
                v[k] += by[axis] * slope;
            }
        }
    }
}

/// Least path along a side of a bump for the bump to follow the path rather than the clock, m.
const PATH_MIN_M: f64 = 0.001;
/// Path along each side of a bump, in units of the push, that the side is widened to where
/// the subtask leaves room (see [`bump`]): `pi` keeps the added speed at most half the hand's.
pub const PATH_PER_PUSH: f64 = std::f64::consts::PI;

#[cfg(test)]
mod tests {
    use super::*;
    use dmp_core::kinematics::FLANGE_M;
    use nalgebra::UnitQuaternion;

    /// A straight pass of the hand whose wrist, pointing straight down, comes within `gap` of
    /// the shoulder's inner limit at the middle (the flange below the shoulder), between two
    /// subtask boundaries well outside it.
    fn pass(gap: f64) -> Plan {
        let dt = 0.01;
        let n = 301;
        let (min_m, _) = wrist_range(&JointLimits::default(), 5f64.to_radians());
        // Pointing down: the wrist is FLANGE_M above the flange.
        let depth = min_m - gap;
        let down = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI);
        let q = down.into_inner();
        let mut position: Vec<Vec<f64>> = (0..7).map(|_| Vec::with_capacity(n)).collect();
        let mut velocity: Vec<Vec<f64>> = (0..6).map(|_| Vec::with_capacity(n)).collect();
        for k in 0..n {
            let s = k as f64 / (n - 1) as f64;
            let x = 0.6 * (s - 0.5);
            let z = shoulder_position().z - depth - FLANGE_M;
            for (c, v) in position.iter_mut().zip([x, 0.0, z, q.w, q.i, q.j, q.k]) {
                c.push(v);
            }
            for (c, v) in velocity
                .iter_mut()
                .zip([0.6 / ((n - 1) as f64 * dt), 0.0, 0.0])
            {
                c.push(v);
            }
            for c in velocity.iter_mut().skip(3) {
                c.push(0.0);
            }
        }
        let times = (0..n).map(|k| k as f64 * dt).collect();
        Plan::one_cartesian_subtask(dt, times, position, velocity)
    }

    /// Two reaches of 0.15 m, 1 s each with a minimum-jerk (bell) speed profile, and a pause
    /// of 0.4 s between them, pushed up by 5 cm in the pause over 0.3 s on either side: the
    /// pushed hand rests where the patient rested and its speed keeps the two bells (pushed on
    /// the clock it moved through the pause and correlated 0.66), and the velocities stay the
    /// positions' derivative.
    #[test]
    fn a_bump_follows_the_path_so_a_pause_stays_a_pause() {
        let dt = 0.01;
        let n = 241;
        let q = UnitQuaternion::identity().into_inner();
        let mut position: Vec<Vec<f64>> = (0..7).map(|_| Vec::with_capacity(n)).collect();
        let mut velocity: Vec<Vec<f64>> = vec![Vec::with_capacity(n)];
        velocity.extend((1..6).map(|_| vec![0.0; n]));
        for k in 0..n {
            let t = k as f64 * dt;
            let (x, v) = if t <= 1.0 {
                let (s, rate, _) = ramp(t);
                (0.15 * s, 0.15 * rate)
            } else if t < 1.4 {
                (0.15, 0.0)
            } else {
                let (s, rate, _) = ramp(t - 1.4);
                (0.15 + 0.15 * s, 0.15 * rate)
            };
            for (c, value) in position.iter_mut().zip([x, 0.4, 0.3, q.w, q.i, q.j, q.k]) {
                c.push(value);
            }
            velocity[0].push(v);
        }
        let times = (0..n).map(|k| k as f64 * dt).collect();
        let mut plan = Plan::one_cartesian_subtask(dt, times, position, velocity);
        let speed = |p: &Plan| -> Vec<f64> {
            (0..n)
                .map(|k| (0..3).map(|a| p.velocity[a][k].powi(2)).sum::<f64>().sqrt())
                .collect()
        };
        let before = speed(&plan);
        bump(
            &mut plan,
            120,
            (30, 30),
            (0, n - 1),
            Vector3::new(0.0, 0.0, 0.05),
        );
        let after = speed(&plan);
        let r = dmp_core::activities::shape::correlation(&before, &after);
        assert!(
            r > 0.95,
            "the pushed speed correlates {r} with the reaches'"
        );
        assert!((plan.position[2][120] - 0.35).abs() < 1e-9);
        for (k, v) in after.iter().enumerate().take(140).skip(101) {
            assert!(*v < 1e-9, "moves at {v} m/s at {k} of the pause");
        }
        for k in 1..n - 1 {
            let fd = (plan.position[2][k + 1] - plan.position[2][k - 1]) / (2.0 * dt);
            let v = plan.velocity[2][k];
            assert!((fd - v).abs() < 0.01, "sample {k}: {fd} against {v}");
        }
    }

    #[test]
    fn a_grazing_path_is_pushed_out_by_a_smooth_bump_and_keeps_its_ends() {
        let mut plan = pass(0.003);
        let before = plan.clone();
        let margin = 5f64.to_radians();
        let (min_m, _) = wrist_range(&JointLimits::default(), margin);
        let push = keep_wrist_in_reach(&mut plan, margin);
        assert!(push > 0.003 && push < MAX_PUSH_M, "{push}");
        let n = plan.times.len();
        for k in 0..n {
            let d = (wrist(&plan, k) - shoulder_position()).norm();
            assert!(d >= min_m + 0.5 * CLEARANCE_M, "sample {k}: {d}");
        }
        for i in 0..7 {
            assert_eq!(plan.position[i][0], before.position[i][0]);
            assert_eq!(plan.position[i][n - 1], before.position[i][n - 1]);
        }
        // The velocities are the positions' derivative (central differences).
        for k in 1..n - 1 {
            for axis in 0..3 {
                let fd =
                    (plan.position[axis][k + 1] - plan.position[axis][k - 1]) / (2.0 * plan.dt);
                assert!((fd - plan.velocity[axis][k]).abs() < 2e-3, "{k} {axis}");
            }
        }
    }

    /// A subtask boundary (a goal) on a stretch that passes within the clearance but outside
    /// the limit: the samples next to the goal are not pushed out while the goal stays, which
    /// would be a step of the hand within one sample.
    #[test]
    fn a_goal_within_the_clearance_is_approached_without_a_step() {
        let mut plan = pass(-0.5 * CLEARANCE_M);
        plan.subtask_starts = vec![0, 150];
        let margin = 5f64.to_radians();
        keep_wrist_in_reach(&mut plan, margin);
        // The pass is a straight line at a steady speed: its second differences are nil, a
        // step of a fraction of a millimetre would show as a tenth of a millimetre or more.
        for k in 1..plan.times.len() - 1 {
            for axis in 0..3 {
                let c = &plan.position[axis];
                let d2 = c[k + 1] - 2.0 * c[k] + c[k - 1];
                assert!(d2.abs() < 1e-5, "sample {k}, axis {axis}: {d2}");
            }
        }
    }

    #[test]
    fn a_clear_path_and_a_far_one_are_left_alone() {
        let margin = 5f64.to_radians();
        let mut clear = pass(-0.01);
        let before = clear.clone();
        assert_eq!(keep_wrist_in_reach(&mut clear, margin), 0.0);
        assert_eq!(clear.position, before.position);
        // 8 cm inside the limit: not the patient's path any more once bent that far.
        let mut deep = pass(0.08);
        let before = deep.clone();
        assert_eq!(keep_wrist_in_reach(&mut deep, margin), 0.0);
        assert_eq!(deep.position, before.position);
    }
}
