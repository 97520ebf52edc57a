//! A rollout made to start at rest and to end at rest on its goal.
//!
//! The spring of eq. 1 reaches its goal only asymptotically, and the forcing term reproduces the
//! demonstration only to the kernel search's error threshold: at the end of its duration a
//! rollout can still be millimetres (or, eq. 2 with a moved goal, centimetres) from its goal and
//! moving. And a subtask cut out of a recording starts and ends with whatever speed the hand
//! had there. A robot must start from standing still, each subtask of a chained plan must start
//! with the velocity the previous one ended with, and the plan must end standing on its goal.
//!
//! **Choice: every subtask starts and ends at rest (held poses), on its goal.** Three
//! corrections are added to the rollout, none disturbing what the others fix (`R` is the
//! minimum-jerk ramp over the whole subtask, [`super::generalisation::ramp`], with zero slope and
//! curvature at both ends; `r` the same ramp over a window `w` at the start or the end):
//!
//! 1. the remainder to the goal `g - y(T)` fades in along `R`;
//! 2. the start velocity `v(0)` eases in: the correction's velocity is `-v(0) (1 - r(t / w))`,
//!    so the hand starts at rest and takes up the rollout's speed within the window; the
//!    distance that leaves it behind, `v(0) w / 2`, is made up along `R`;
//! 3. the end velocity `v(T)` eases out likewise within a window at the end.
//!
//! The window is [`WINDOW_S`] or a third of the subtask, whichever is shorter. Easing in and
//! out never overshoots the rollout's speed near the ends (a correction that made up its own
//! distance within the window would have to), and what it makes up along `R` is a bell like the
//! movement's own, so the speed profile's shape changes little. Held poses make a chain
//! continuous in position and velocity whatever each subtask's duration, which is what lets the
//! planner slow one subtask and not the others. A demonstration cut at the middle of its pauses
//! starts and ends nearly at rest, so corrections 2 and 3 are then millimetres per second; one
//! cut where the hand still moved is brought to rest within the window.
//!
//! Orientations take the same corrections as a rotation vector `c(t)` applied on the left,
//! `q'(t) = exp(c(t)) q(t)`, `w'(t) = J(c) c'(t) + exp(c(t)) w(t)` (`J` the left Jacobian of the
//! rotation vector): at rest at the start (where `c = 0`) and on the goal at the end, where the
//! angular velocity is brought to zero (what the correction leaves, `|c(T)| |w(T)|`, is a
//! product of two small numbers).

use nalgebra::{UnitQuaternion, Vector3};

use super::generalisation::ramp;

/// Longest window over which a start or end velocity is brought to rest, s.
pub const WINDOW_S: f64 = 0.25;

/// `u - I(u)` with `I` the integral of the minimum-jerk ramp from 0 (`I(1) = 1/2`), and the
/// ramp itself with its slope: the easing of a unit velocity over a window, in window units.
fn ease(u: f64) -> (f64, f64, f64) {
    if u >= 1.0 {
        return (0.5, 1.0, 0.0);
    }
    let u = u.max(0.0);
    let (r, dr, _) = ramp(u);
    let u4 = u * u * u * u;
    let integral = 2.5 * u4 - 3.0 * u4 * u + u4 * u * u;
    (u - integral, r, dr)
}

/// The three corrections' weights at time `t` of a subtask lasting `duration`: for the goal's
/// remainder, the start velocity and the end velocity, each as (value, rate, rate change).
struct Weights {
    remainder: (f64, f64, f64),
    start: (f64, f64, f64),
    end: (f64, f64, f64),
}

fn weights(t: f64, duration: f64) -> Weights {
    let w = WINDOW_S.min(duration / 3.0);
    let (big, dbig, ddbig) = ramp(t / duration);
    let catch_up = (
        0.5 * w * big,
        0.5 * w * dbig / duration,
        0.5 * w * ddbig / (duration * duration),
    );
    // Start: velocity -(1 - r(t/w)), its distance -w (u - I(u)) made up along R.
    let (g, r, dr) = ease(t / w);
    let start = (
        -w * g + catch_up.0,
        -(1.0 - r) + catch_up.1,
        dr / w + catch_up.2,
    );
    // End: velocity -(1 - r((T - t)/w)); its distance, w (1/2 - u + I(u)) with u = (T - t)/w,
    // made up along R.
    let (ge, re, dre) = ease((duration - t) / w);
    let end = (
        -w * (0.5 - ge) + catch_up.0,
        -(1.0 - re) + catch_up.1,
        -dre / w + catch_up.2,
    );
    Weights {
        remainder: (big, dbig / duration, ddbig / (duration * duration)),
        start,
        end,
    }
}

/// Brings a rollout given as columns (sampled at `times`, from 0) to rest at both ends and onto
/// `goal` at the end (`None` keeps where it ends). `acceleration` may be empty (columns not
/// computed).
pub fn settle(
    times: &[f64],
    position: &mut [Vec<f64>],
    velocity: &mut [Vec<f64>],
    acceleration: &mut [Vec<f64>],
    goal: Option<&[f64]>,
) {
    let n = times.len();
    if n < 2 {
        return;
    }
    let (t0, duration) = (times[0], times[n - 1] - times[0]);
    if duration.is_nan() || duration <= 0.0 {
        return;
    }
    let ends: Vec<(f64, f64, f64)> = (0..position.len())
        .map(|d| {
            let remainder = goal.map_or(0.0, |g| g[d] - position[d][n - 1]);
            let v = velocity.get(d);
            (
                remainder,
                v.map_or(0.0, |c| c[0]),
                v.map_or(0.0, |c| c[n - 1]),
            )
        })
        .collect();
    for k in 0..n {
        let w = weights(times[k] - t0, duration);
        for (d, (remainder, v0, v1)) in ends.iter().enumerate() {
            let part = |i: usize| {
                let pick = |x: (f64, f64, f64)| [x.0, x.1, x.2][i];
                remainder * pick(w.remainder) + v0 * pick(w.start) + v1 * pick(w.end)
            };
            position[d][k] += part(0);
            if let Some(c) = velocity.get_mut(d) {
                c[k] += part(1);
            }
            if let Some(c) = acceleration.get_mut(d) {
                c[k] += part(2);
            }
        }
    }
    // Exactly: the windows' weights reach their targets only up to rounding.
    for c in velocity.iter_mut().take(position.len()) {
        c[0] = 0.0;
        c[n - 1] = 0.0;
    }
    if let Some(g) = goal {
        for (c, g) in position.iter_mut().zip(g) {
            c[n - 1] = *g;
        }
    }
}

/// The left Jacobian of the rotation vector: the angular velocity of `exp(c(t))` is
/// `J(c) c'`.
fn left_jacobian(c: &Vector3<f64>, dc: &Vector3<f64>) -> Vector3<f64> {
    let theta = c.norm();
    let cross = c.cross(dc);
    if theta < 1e-8 {
        return dc + 0.5 * cross;
    }
    let (s, co) = theta.sin_cos();
    dc + (1.0 - co) / (theta * theta) * cross
        + (theta - s) / (theta * theta * theta) * c.cross(&cross)
}

/// [`settle`] for orientations and angular velocities (base frame), onto `goal` at the end
/// (`None` keeps where it ends).
pub fn settle_orientation(
    times: &[f64],
    orientation: &mut [UnitQuaternion<f64>],
    angular_velocity: &mut [Vector3<f64>],
    goal: Option<UnitQuaternion<f64>>,
) {
    let n = times
        .len()
        .min(orientation.len())
        .min(angular_velocity.len());
    if n < 2 {
        return;
    }
    let (t0, duration) = (times[0], times[n - 1] - times[0]);
    if duration.is_nan() || duration <= 0.0 {
        return;
    }
    let remainder = goal.map_or(Vector3::zeros(), |g| {
        (g * orientation[n - 1].inverse()).scaled_axis()
    });
    let (w0, w1) = (angular_velocity[0], angular_velocity[n - 1]);
    for k in 0..n {
        let w = weights(times[k] - t0, duration);
        let c = remainder * w.remainder.0 + w0 * w.start.0 + w1 * w.end.0;
        let dc = remainder * w.remainder.1 + w0 * w.start.1 + w1 * w.end.1;
        let turn = UnitQuaternion::from_scaled_axis(c);
        angular_velocity[k] = left_jacobian(&c, &dc) + turn * angular_velocity[k];
        orientation[k] = turn * orientation[k];
    }
    angular_velocity[0] = Vector3::zeros();
    angular_velocity[n - 1] = Vector3::zeros();
    if let Some(g) = goal {
        orientation[n - 1] = g;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Times, then position, velocity and acceleration columns.
    type Columns = (Vec<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<Vec<f64>>);

    /// A reach that starts moving, misses its goal by 8 mm and is still moving at the end.
    fn columns() -> Columns {
        let n = 3001;
        let times: Vec<f64> = (0..n).map(|k| k as f64 * 0.001).collect();
        let mut p = vec![vec![0.0; n]; 2];
        let mut v = vec![vec![0.0; n]; 2];
        let mut a = vec![vec![0.0; n]; 2];
        for (k, t) in times.iter().enumerate() {
            let s = t / 3.0;
            let (r, dr, ddr) = ramp(s);
            // 0.05 m/s at the start and 0.03 m/s at the end on top of a 0.4 m reach.
            p[0][k] = 0.05 * t + 0.4 * r - 0.004 * t * t;
            v[0][k] = 0.05 + 0.4 * dr / 3.0 - 0.008 * t;
            a[0][k] = 0.4 * ddr / 9.0 - 0.008;
            p[1][k] = 0.1 * (std::f64::consts::PI * s).sin();
            v[1][k] = 0.1 * std::f64::consts::PI / 3.0 * (std::f64::consts::PI * s).cos();
            a[1][k] =
                -0.1 * (std::f64::consts::PI / 3.0).powi(2) * (std::f64::consts::PI * s).sin();
        }
        (times, p, v, a)
    }

    /// The test rollout's own velocity along x.
    fn before_v(k: usize, t: &[f64]) -> f64 {
        let (_, dr, _) = ramp(t[k] / 3.0);
        0.05 + 0.4 * dr / 3.0 - 0.008 * t[k]
    }

    #[test]
    fn a_settled_rollout_starts_and_ends_at_rest_on_its_goal() {
        let (t, mut p, mut v, mut a) = columns();
        let before = p.clone();
        let (v0, v1) = (v[0][0], v[0][t.len() - 1]);
        let goal = [0.42, 0.0];
        settle(&t, &mut p, &mut v, &mut a, Some(&goal));
        let n = t.len();
        for d in 0..2 {
            assert_eq!(p[d][0], before[d][0]);
            assert!((p[d][n - 1] - goal[d]).abs() < 1e-12);
            assert_eq!(v[d][0], 0.0);
            assert_eq!(v[d][n - 1], 0.0);
            // The corrections' windows meet rest smoothly: 10 ms in, the start's 0.1 m/s and the
            // end's 0.03 m/s are down to a few mm/s.
            assert!(v[d][10].abs() < 5e-3 && v[d][n - 11].abs() < 5e-3, "{d}");
            // Velocity and acceleration stay the derivatives of the position.
            for k in 1..n - 1 {
                let fd = (p[d][k + 1] - p[d][k - 1]) / 0.002;
                assert!((fd - v[d][k]).abs() < 1e-4, "{d} {k}: {fd} {}", v[d][k]);
                let fa = (v[d][k + 1] - v[d][k - 1]) / 0.002;
                assert!((fa - a[d][k]).abs() < 1e-2, "{d} {k}: {fa} {}", a[d][k]);
            }
        }
        // Away from the ends the movement is the rollout's, plus the faded-in remainder and, half
        // made up at half time, the distances easing in and out left behind (v w / 2 each).
        let mid = n / 2;
        let w = WINDOW_S;
        let expected = 0.5 * (goal[0] - before[0][n - 1]) - 0.25 * w * v0 + 0.25 * w * v1;
        assert!((p[0][mid] - before[0][mid] - expected).abs() < 1e-9);
        // Easing never overshoots: near the start the speed stays under the rollout's.
        for (k, v) in v[0].iter().enumerate().take(200).skip(1) {
            assert!(*v > -1e-4 && *v <= before_v(k, &t) + 1e-4, "{k}");
        }
    }

    #[test]
    fn orientations_settle_on_their_goal() {
        let n = 201;
        let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
        let axis = Vector3::new(0.3, -0.2, 0.9).normalize();
        let mut q: Vec<UnitQuaternion<f64>> = t
            .iter()
            .map(|t| UnitQuaternion::from_scaled_axis(axis * (0.4 * t + 0.1)))
            .collect();
        let mut w = vec![axis * 0.4; n];
        let goal = UnitQuaternion::from_scaled_axis(axis * 0.9 + Vector3::new(0.0, 0.01, 0.0));
        settle_orientation(&t, &mut q, &mut w, Some(goal));
        assert!(q[n - 1].angle_to(&goal) < 1e-12);
        assert!(q[0].angle_to(&UnitQuaternion::from_scaled_axis(axis * 0.1)) < 1e-12);
        assert_eq!(w[0], Vector3::zeros());
        assert!(w[1].norm() < 2e-2 && w[n - 2].norm() < 2e-2);
        // The angular velocity is the orientation's derivative.
        for k in 1..n - 1 {
            let d = (q[k + 1] * q[k - 1].inverse()).scaled_axis() / 0.02;
            assert!((d - w[k]).norm() < 5e-3, "{k}: {d} {}", w[k]);
        }
    }
}
