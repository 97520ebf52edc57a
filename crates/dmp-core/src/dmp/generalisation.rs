//! How a rollout reaches a start and a goal other than the demonstrated ones.
//!
//! The paper's way (eq. 2) multiplies the learned forcing term by `g - y0`: every dimension's
//! demonstrated swing is stretched (or shrunk, or mirrored) by the ratio of the new displacement
//! to the demonstrated one. When a goal moves by more than the demonstration displaced that
//! dimension (a joint that hardly moved in the demonstration must now move 20 deg), the swing
//! grows by that factor, and a joint that already swung near its limit is sent past it; the
//! range-of-motion rule of [`super::amplitude`] only takes over when the demonstrated
//! displacement is below a tenth of the range.
//!
//! The offset way keeps the demonstrated shape: the primitive is rolled out between its own
//! start and goal, and the start offset `y0' - y0` fades out while the goal offset `g' - g` fades
//! in along a minimum-jerk ramp `r(s) = 10 s^3 - 15 s^4 + 6 s^5` of normalised time `s`
//! ([`Progress::min_jerk`]): `y'(t) = y(t) + (y0' - y0) (1 - r(s)) + (g' - g) r(s)`. Both ends
//! are exact (the ramp is 0 and 1 there, with zero slope and curvature, so the start velocity
//! and acceleration are the rollout's), a zero offset reproduces the demonstration, and the
//! offset adds a bell-shaped speed of its own. Orientations take the same ramp by slerp between
//! the start's and the goal's offset rotations.
//!
//! What it does not keep: when an offset is as long as the demonstrated movement, its bell adds
//! to (or, against the movement, cancels) the demonstrated speed, and the hand's speed profile
//! of a multi-phase movement (lift, carry, approach) drifts from the demonstration's. A ramp
//! following the movement's own progress along its path was tried as well and did not do better
//! in the generalisation check.
//!
//! The similarity way moves the whole demonstrated path with its ends: the rollout between its
//! own start and goal is mapped by the similarity `y' = y0' + s R (y - y0)` that takes the
//! demonstrated displacement `g - y0` onto the new one `g' - y0'` (`s` the ratio of their
//! lengths, `R` a rotation), as in the spatially scaled DMP formulations that replace eq. 2's
//! per-dimension factor by a rotation and one scale (Koutras and Doulgeri, 2020). Velocities
//! and accelerations are multiplied by `s R`, so the speed profile over normalised time is the
//! demonstration's exactly, whatever the new goal: that is what the shape measure of the
//! activities compares. **Choice of `R`:** in a space with a vertical axis (a hand's position)
//! `R` is a turn about the vertical that aligns the horizontal directions, followed by a tilt
//! in the vertical plane that aligns the elevations; of all rotations taking one direction onto
//! the other it is the one that keeps a lift straight up as close to vertical as the elevation
//! change allows (the minimal rotation between two directions can tilt a lift by tens of
//! degrees when the goal moves sideways). Without a vertical axis (joints) `R` is the rotation
//! in the plane of the two displacements. **Choice of the fallback:** when the demonstrated
//! displacement is short next to the path (a movement out and back, under a quarter of the
//! path's largest excursion from its start) or the two point in opposite directions, a
//! similarity would blow up a small error or flip the movement over; the offset way is used
//! instead ([`Similarity::within_scale_range`] returns `None`). When the new displacement is
//! over four times the demonstrated one (or under a quarter), the scale is brought to the end
//! of its range, [`SCALE_RANGE`], and the rest of the way, which lies along the new
//! displacement, is added following the movement's own progress along its path
//! ([`Progress::along_path`], its arc length so far over the whole): the velocity it adds is
//! the movement's speed times a fixed vector, so the speed `|v| |v/|v| + c u|` keeps the
//! demonstrated profile exactly where the path runs along the new displacement and within a
//! factor `1 +- 1/c` of it when the rest is long (`c` the rest's length over the path's).
//! The offsets of the minimum-jerk ramp instead add a bell over the whole subtask that is the
//! demonstration's only if its movement is one: a reach of 7 cm asked to cover 31 cm (eating,
//! the kinesthetic generator's seed 4 at (+0.2, -0.2), "reach the plate") was a bell of the
//! ramp's, 0.51 against the trials' profile, and is 0.97 this way; a 24 cm movement asked to
//! cover 6 cm (its seed 2 at (-0.1, +0.2)) went from 0.94 to 1.00. The scale is kept at the
//! end of the range rather than at 1 (the path's lateral excursions as demonstrated) so that
//! the plan changes continuously as the goal crosses the range's end; at 1 the first case
//! kept the same 0.97 and was slowed 1.9 times instead of 7.8 (the path four times as wide
//! comes nearer the joints' speed limits).

use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// The way a rollout generalises to a new start and goal.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GoalScaling {
    /// Eq. 2: the forcing term scaled by `g - y0` (the amplitude rule of [`super::Amplitude`]).
    #[default]
    Paper,
    /// The demonstrated movement plus the start and goal offsets blended by a minimum-jerk ramp.
    Offset,
    /// The demonstrated movement moved, turned and scaled as a whole so that its start and goal
    /// land on the new ones ([`Similarity`]); the offset way where that is ill-conditioned.
    Similarity,
}

impl GoalScaling {
    pub fn as_str(&self) -> &'static str {
        match self {
            GoalScaling::Paper => "paper",
            GoalScaling::Offset => "offset",
            GoalScaling::Similarity => "similarity",
        }
    }
}

/// The minimum-jerk ramp at normalised time `s` in `[0, 1]`: value, first and second derivative
/// with respect to `s`.
pub fn ramp(s: f64) -> (f64, f64, f64) {
    let s = s.clamp(0.0, 1.0);
    let s2 = s * s;
    let s3 = s2 * s;
    (
        s3 * (10.0 - 15.0 * s + 6.0 * s2),
        30.0 * s2 * (1.0 - s) * (1.0 - s),
        60.0 * s * (1.0 - s) * (1.0 - 2.0 * s),
    )
}

/// How far along its way a movement is at each sample: `value` runs from 0 to 1, `rate` and
/// `rate_change` are its first and second time derivatives (1/s, 1/s^2).
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    pub value: Vec<f64>,
    pub rate: Vec<f64>,
    pub rate_change: Vec<f64>,
}

impl Progress {
    /// The minimum-jerk ramp over normalised time.
    pub fn min_jerk(times: &[f64], duration: f64) -> Self {
        let t0 = times.first().copied().unwrap_or(0.0);
        let mut out = Progress {
            value: Vec::with_capacity(times.len()),
            rate: Vec::with_capacity(times.len()),
            rate_change: Vec::with_capacity(times.len()),
        };
        for t in times {
            let (r, dr, ddr) = ramp((t - t0) / duration);
            out.value.push(r);
            out.rate.push(dr / duration);
            out.rate_change.push(ddr / (duration * duration));
        }
        out
    }

    /// How far along its own path a movement is: its arc length so far over the whole path's
    /// (the trapezoid rule over the speeds of `velocity`), the rate the speed over that length,
    /// its change the rate of change of the speed, `v . a / |v|`, over the length (`velocity`
    /// and `acceleration` as columns, one per dimension). Offsets following it move only while
    /// the movement moves, and as fast as it moves: the velocity they add is the movement's
    /// speed times a fixed vector (see the module's choice of fallback). `None` when the path
    /// has no length (nothing moves, so nothing to follow).
    pub fn along_path(
        times: &[f64],
        velocity: &[Vec<f64>],
        acceleration: &[Vec<f64>],
    ) -> Option<Self> {
        let n = times.len();
        if n < 2 || velocity.iter().chain(acceleration).any(|c| c.len() < n) {
            return None;
        }
        let (mut speed, mut speed_change) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for k in 0..n {
            let v2: f64 = velocity.iter().map(|c| c[k] * c[k]).sum();
            let va: f64 = velocity
                .iter()
                .zip(acceleration)
                .map(|(v, a)| v[k] * a[k])
                .sum();
            let v = v2.sqrt();
            speed.push(v);
            speed_change.push(if v > 0.0 { va / v } else { 0.0 });
        }
        let mut value = Vec::with_capacity(n);
        let mut length = 0.0;
        value.push(0.0);
        for k in 1..n {
            length += 0.5 * (speed[k - 1] + speed[k]) * (times[k] - times[k - 1]);
            value.push(length);
        }
        if !(length > 0.0 && length.is_finite()) {
            return None;
        }
        value.iter_mut().for_each(|v| *v /= length);
        Some(Progress {
            value,
            rate: speed.iter().map(|v| v / length).collect(),
            rate_change: speed_change.iter().map(|a| a / length).collect(),
        })
    }
}

/// Adds the offsets of one dimension to its rollout: `start_offset` fades out and `goal_offset`
/// fades in as `progress` goes from 0 to 1.
pub fn add_offsets(
    progress: &Progress,
    start_offset: f64,
    goal_offset: f64,
    position: &mut [f64],
    velocity: &mut [f64],
    acceleration: &mut [f64],
) {
    let change = goal_offset - start_offset;
    for k in 0..position.len() {
        position[k] += start_offset + change * progress.value[k];
        velocity[k] += change * progress.rate[k];
        acceleration[k] += change * progress.rate_change[k];
    }
}

/// Applies the orientation offsets to an orientation rollout: `q'(t) = slerp(d0, dg, p(t)) q(t)`
/// with `d0 = q0' q0^-1`, `dg = g' g^-1` (rotations in the base frame) and `p` the progress.
/// The angular velocity becomes that of the offset rotation plus the rolled-out one rotated by
/// it.
pub fn add_rotation_offsets(
    progress: &Progress,
    start_offset: UnitQuaternion<f64>,
    goal_offset: UnitQuaternion<f64>,
    orientation: &mut [UnitQuaternion<f64>],
    angular_velocity: &mut [Vector3<f64>],
) {
    // The shorter way from the start's offset to the goal's.
    let mut change = goal_offset * start_offset.inverse();
    if change.w < 0.0 {
        change = UnitQuaternion::new_unchecked(-change.into_inner());
    }
    let axis_angle = change.scaled_axis();
    for k in 0..orientation.len().min(angular_velocity.len()) {
        let d = UnitQuaternion::from_scaled_axis(axis_angle * progress.value[k]) * start_offset;
        angular_velocity[k] = axis_angle * progress.rate[k] + d * angular_velocity[k];
        orientation[k] = d * orientation[k];
    }
}

/// Smallest demonstrated displacement, as a fraction of the path's largest excursion from its
/// start, for which [`Similarity::between`] maps a path (see the module's choice of fallback).
pub const MIN_DISPLACEMENT_FRACTION: f64 = 0.25;
/// Range of the scale `s` of a similarity.
pub const SCALE_RANGE: (f64, f64) = (0.25, 4.0);

/// The similarity `y' = to + L (y - from)`, `L = s R`, that takes one start and goal onto
/// another.
#[derive(Debug, Clone, PartialEq)]
pub struct Similarity {
    from: DVector<f64>,
    to: DVector<f64>,
    linear: DMatrix<f64>,
    scale: f64,
    /// The ratio of the new displacement's length to the demonstrated one's (`scale` unless it
    /// was brought into [`SCALE_RANGE`]).
    asked_scale: f64,
}

/// The rotation in the plane of unit vectors `a` and `b` that takes `a` onto `b`; `None` when
/// they point in opposite directions (the plane is undetermined).
fn plane_rotation(a: &DVector<f64>, b: &DVector<f64>) -> Option<DMatrix<f64>> {
    let n = a.len();
    let cos = a.dot(b).clamp(-1.0, 1.0);
    let across = b - a * cos;
    let sin = across.norm();
    if sin < 1e-12 {
        return (cos > 0.0).then(|| DMatrix::identity(n, n));
    }
    let u = across / sin;
    Some(
        DMatrix::identity(n, n)
            + (&u * a.transpose() - a * u.transpose()) * sin
            + (a * a.transpose() + &u * u.transpose()) * (cos - 1.0),
    )
}

/// The ends a [`Similarity`] takes one onto the other: the demonstrated `start` and `goal` onto
/// `new_start` and `new_goal`, for a path whose largest distance from its start is `extent` (a
/// demonstrated displacement short next to it is not mapped, see the module's choice of
/// fallback); `up` is the index of the vertical axis, if the space has one (see the module's
/// choice of `R`).
///
/// One value, handed as it is from [`Similarity::between`] to
/// [`Similarity::within_scale_range`], rather than six arguments each.
#[derive(Debug, Clone, Copy)]
pub struct Ends<'a> {
    pub start: &'a [f64],
    pub goal: &'a [f64],
    pub new_start: &'a [f64],
    pub new_goal: &'a [f64],
    pub extent: f64,
    pub up: Option<usize>,
}

impl Similarity {
    /// The similarity taking `ends.start` to `ends.new_start` and `ends.goal` to
    /// `ends.new_goal` (see [`Ends`]). `None` where the module's fallback applies.
    pub fn between(ends: &Ends) -> Option<Self> {
        Self::within_scale_range(ends)
            .filter(|(s, _)| (SCALE_RANGE.0..=SCALE_RANGE.1).contains(&s.asked_scale))
            .map(|(s, _)| s)
    }

    /// [`Similarity::between`] with its scale brought into [`SCALE_RANGE`] where the asked one
    /// is outside it, and what is left of the new displacement, `new_goal` minus where the
    /// similarity takes `goal` (zero within the range; along the new displacement otherwise,
    /// see the module's choice of fallback). `None` where the demonstrated displacement is too
    /// short next to the path or the two displacements point in opposite directions.
    pub fn within_scale_range(ends: &Ends) -> Option<(Self, Vec<f64>)> {
        let from = DVector::from_column_slice(ends.start);
        let to = DVector::from_column_slice(ends.new_start);
        let d = DVector::from_column_slice(ends.goal) - &from;
        let d_new = DVector::from_column_slice(ends.new_goal) - &to;
        let (len, len_new) = (d.norm(), d_new.norm());
        if !(len > 0.0 && len >= MIN_DISPLACEMENT_FRACTION * ends.extent && len_new > 0.0) {
            return None;
        }
        let asked_scale = len_new / len;
        if !asked_scale.is_finite() {
            return None;
        }
        let scale = asked_scale.clamp(SCALE_RANGE.0, SCALE_RANGE.1);
        let (a, b) = (d / len, d_new / len_new);
        let rotation = match ends.up {
            Some(v) if v < a.len() => {
                let horizontal = |x: &DVector<f64>| {
                    let mut h = x.clone();
                    h[v] = 0.0;
                    h
                };
                let (ah, bh) = (horizontal(&a), horizontal(&b));
                let turn = if ah.norm() > 1e-9 && bh.norm() > 1e-9 {
                    plane_rotation(&ah.normalize(), &bh.normalize())?
                } else {
                    DMatrix::identity(a.len(), a.len())
                };
                plane_rotation(&(&turn * &a), &b)? * turn
            }
            _ => plane_rotation(&a, &b)?,
        };
        // The rotation takes the demonstrated direction onto the new one, so what is left lies
        // along the new displacement (zero when the scale was not clamped).
        let remainder = if scale == asked_scale {
            vec![0.0; b.len()]
        } else {
            (&b * (len_new - scale * len)).iter().copied().collect()
        };
        Some((
            Self {
                from,
                to,
                linear: rotation * scale,
                scale,
                asked_scale,
            },
            remainder,
        ))
    }

    /// The scale `s`.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// The ratio of the new displacement's length to the demonstrated one's, before it was
    /// brought into [`SCALE_RANGE`].
    pub fn asked_scale(&self) -> f64 {
        self.asked_scale
    }

    /// Maps a rollout given as columns: positions as points, velocities and accelerations as
    /// vectors.
    pub fn apply(
        &self,
        position: &mut [Vec<f64>],
        velocity: &mut [Vec<f64>],
        acceleration: &mut [Vec<f64>],
    ) {
        self.map_columns(position, true);
        self.map_columns(velocity, false);
        self.map_columns(acceleration, false);
    }

    /// Maps every sample of `columns` (one column per dimension; other shapes are left
    /// alone) as points, `to + L (x - from)`, or as vectors, `L x`.
    fn map_columns(&self, columns: &mut [Vec<f64>], points: bool) {
        let n = self.from.len();
        if columns.len() != n {
            return;
        }
        let (mut x, mut y) = (DVector::zeros(n), DVector::zeros(n));
        for k in 0..columns[0].len() {
            for (i, c) in columns.iter().enumerate() {
                x[i] = if points { c[k] - self.from[i] } else { c[k] };
            }
            y.gemv(1.0, &self.linear, &x, 0.0);
            for (i, c) in columns.iter_mut().enumerate() {
                c[k] = if points { self.to[i] + y[i] } else { y[i] };
            }
        }
    }
}

/// The largest distance of a path (columns) from its first sample.
pub fn extent(position: &[Vec<f64>]) -> f64 {
    let samples = position.first().map_or(0, Vec::len);
    (0..samples)
        .map(|k| {
            position
                .iter()
                .map(|c| (c[k] - c[0]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Position, velocity and acceleration columns.
    type Columns = (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<Vec<f64>>);

    fn arc() -> Columns {
        // A reach along x with a lift: x = r(s) * 0.4, z = 0.06 sin(pi s), y = 0.
        let n = 101;
        let mut p = vec![vec![0.0; n]; 3];
        let mut v = vec![vec![0.0; n]; 3];
        for k in 0..n {
            let s = k as f64 / (n - 1) as f64;
            let (r, dr, _) = ramp(s);
            p[0][k] = 0.4 * r;
            p[2][k] = 0.06 * (std::f64::consts::PI * s).sin();
            v[0][k] = 0.4 * dr;
            v[2][k] = 0.06 * std::f64::consts::PI * (std::f64::consts::PI * s).cos();
        }
        (p, v.clone(), v)
    }

    #[test]
    fn a_similarity_lands_both_ends_and_keeps_the_speed_profile() {
        let (mut p, mut v, mut a) = arc();
        let speed: Vec<f64> = (0..101)
            .map(|k| (v[0][k].powi(2) + v[2][k].powi(2)).sqrt())
            .collect();
        let (start, goal) = ([0.0, 0.0, 0.0], [0.4, 0.0, 0.0]);
        let (new_start, new_goal) = ([0.1, 0.2, 0.0], [0.2, -0.1, -0.05]);
        let sim = Similarity::between(&Ends {
            start: &start,
            goal: &goal,
            new_start: &new_start,
            new_goal: &new_goal,
            extent: extent(&p),
            up: Some(2),
        })
        .unwrap();
        sim.apply(&mut p, &mut v, &mut a);
        for (i, (s, g)) in new_start.iter().zip(new_goal).enumerate() {
            assert!((p[i][0] - s).abs() < 1e-12 && (p[i][100] - g).abs() < 1e-12);
        }
        for k in 0..101 {
            let moved = (v[0][k].powi(2) + v[1][k].powi(2) + v[2][k].powi(2)).sqrt();
            assert!((moved - sim.scale() * speed[k]).abs() < 1e-12);
        }
        // The lift stays on the upper side: the turn is about the vertical, the tilt only the
        // elevation change (about 9.5 deg here).
        let mid = Vector3::new(p[0][50], p[1][50], p[2][50]);
        let chord = Vector3::new(0.05, -0.15, -0.025);
        let lift = mid - Vector3::new(0.1, 0.2, 0.0) - chord;
        assert!(lift.z > 0.9 * lift.norm(), "{lift:?}");
    }

    #[test]
    fn a_similarity_is_refused_where_it_would_blow_up_or_flip() {
        let (p, _, _) = arc();
        let e = extent(&p);
        let s = [0.0, 0.0, 0.0];
        // From the origin to `goal`, moved to go from the origin to `new_goal`.
        let between = |goal: &[f64], new_goal: &[f64]| {
            Similarity::between(&Ends {
                start: &s,
                goal,
                new_start: &s,
                new_goal,
                extent: e,
                up: None,
            })
        };
        // Out and back: the displacement is short next to the path.
        assert!(between(&[0.05, 0.0, 0.0], &[0.1, 0.0, 0.0]).is_none());
        // Too much longer, and opposite.
        assert!(between(&[0.4, 0.0, 0.0], &[2.0, 0.0, 0.0]).is_none());
        assert!(between(&[0.4, 0.0, 0.0], &[-0.4, 0.0, 0.0]).is_none());
        // Unchanged ends: the identity.
        let id = between(&[0.4, 0.0, 0.0], &[0.4, 0.0, 0.0]).unwrap();
        assert!((id.linear.clone() - DMatrix::identity(3, 3)).norm() < 1e-12);
    }

    #[test]
    fn plane_rotation_in_seven_dimensions_takes_one_direction_onto_the_other() {
        let a = DVector::from_vec(vec![1.0, 2.0, 0.0, -1.0, 0.5, 0.0, 3.0]).normalize();
        let b = DVector::from_vec(vec![0.0, 1.0, 1.0, 0.0, -2.0, 1.0, 0.5]).normalize();
        let r = plane_rotation(&a, &b).unwrap();
        assert!((&r * &a - &b).norm() < 1e-12);
        assert!((r.transpose() * &r - DMatrix::identity(7, 7)).norm() < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn ramp_is_zero_and_one_at_its_ends_with_flat_slopes() {
        assert_eq!(ramp(0.0), (0.0, 0.0, 0.0));
        let (r, dr, ddr) = ramp(1.0);
        assert!((r - 1.0).abs() < 1e-15 && dr.abs() < 1e-15 && ddr.abs() < 1e-12);
        let (half, peak, _) = ramp(0.5);
        assert!((half - 0.5).abs() < 1e-15 && (peak - 1.875).abs() < 1e-12);
    }

    #[test]
    fn rotation_offsets_reach_both_targets() {
        let times: Vec<f64> = (0..=100).map(|k| k as f64 * 0.01).collect();
        let q = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
        let mut o = vec![q; times.len()];
        let mut w = vec![Vector3::zeros(); times.len()];
        let d0 = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.4);
        let dg = UnitQuaternion::from_euler_angles(-0.3, 0.0, 0.0);
        add_rotation_offsets(&Progress::min_jerk(&times, 1.0), d0, dg, &mut o, &mut w);
        assert!(o[0].angle_to(&(d0 * q)) < 1e-12);
        assert!(o[100].angle_to(&(dg * q)) < 1e-12);
        assert!(w[0].norm() < 1e-12 && w[100].norm() < 1e-12);
    }
}
