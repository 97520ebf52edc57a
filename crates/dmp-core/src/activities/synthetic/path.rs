//! One subtask's hand path: a smooth curve through via points, travelled with a minimum-jerk
//! profile of the distance along it (Flash and Hogan 1985), so the hand's speed is the
//! bell-shaped profile of human reaching whatever the curve's shape.
//!
//! **Choice: the timing follows arc length, not the curve's own parameter.** A spline's
//! parameter runs faster on long segments, which would put bumps in the speed; re-parameterising
//! by arc length makes the speed exactly `L * s'(t)` with `s` the minimum-jerk polynomial:
//! zero at both ends, one peak in the middle. The orientation turns on the same profile
//! (spherical interpolation), so the hand turns while it moves and rests when it rests.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Minimum-jerk position profile on [0, 1]: `10u^3 - 15u^4 + 6u^5`.
pub fn min_jerk(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
}

/// Samples of the curve per spline segment (enough for the arc length to 0.01 %).
const SAMPLES_PER_SEGMENT: usize = 64;

/// A hand path through via points, with its duration.
#[derive(Debug, Clone)]
pub struct ViaPointPath {
    /// The curve, densely sampled.
    points: Vec<Vector3<f64>>,
    /// Arc length from the start at each sample.
    arc: Vec<f64>,
    from: UnitQuaternion<f64>,
    to: UnitQuaternion<f64>,
    duration: f64,
}

/// Centripetal Catmull-Rom point between `p1` and `p2` at `u` in [0, 1] (Barry-Goldman): no
/// cusps or self-intersections however unevenly the via points are spaced.
fn catmull_rom(
    p0: &Vector3<f64>,
    p1: &Vector3<f64>,
    p2: &Vector3<f64>,
    p3: &Vector3<f64>,
    u: f64,
) -> Vector3<f64> {
    let knot = |a: &Vector3<f64>, b: &Vector3<f64>| (b - a).norm().sqrt().max(1e-9);
    let t0 = 0.0;
    let t1 = t0 + knot(p0, p1);
    let t2 = t1 + knot(p1, p2);
    let t3 = t2 + knot(p2, p3);
    let t = t1 + u * (t2 - t1);
    let lerp = |a: &Vector3<f64>, b: &Vector3<f64>, ta: f64, tb: f64| {
        a * ((tb - t) / (tb - ta)) + b * ((t - ta) / (tb - ta))
    };
    let a1 = lerp(p0, p1, t0, t1);
    let a2 = lerp(p1, p2, t1, t2);
    let a3 = lerp(p2, p3, t2, t3);
    let b1 = lerp(&a1, &a2, t0, t2);
    let b2 = lerp(&a2, &a3, t1, t3);
    lerp(&b1, &b2, t1, t2)
}

impl ViaPointPath {
    /// The path through `via` (at least two points: start and goal), turning from `from` to
    /// `to`, lasting `duration` seconds.
    pub fn new(
        via: &[Vector3<f64>],
        from: UnitQuaternion<f64>,
        to: UnitQuaternion<f64>,
        duration: f64,
    ) -> Self {
        assert!(via.len() >= 2, "a path needs a start and a goal");
        let n = via.len();
        // Phantom end points continue the first and last segments straight on.
        let at = |i: isize| -> Vector3<f64> {
            if i < 0 {
                2.0 * via[0] - via[1]
            } else if i as usize >= n {
                2.0 * via[n - 1] - via[n - 2]
            } else {
                via[i as usize]
            }
        };
        let mut points = vec![via[0]];
        for i in 0..n - 1 {
            let i = i as isize;
            let (p0, p1, p2, p3) = (at(i - 1), at(i), at(i + 1), at(i + 2));
            for k in 1..=SAMPLES_PER_SEGMENT {
                points.push(catmull_rom(
                    &p0,
                    &p1,
                    &p2,
                    &p3,
                    k as f64 / SAMPLES_PER_SEGMENT as f64,
                ));
            }
        }
        let mut arc = Vec::with_capacity(points.len());
        let mut total = 0.0;
        arc.push(0.0);
        for w in points.windows(2) {
            total += (w[1] - w[0]).norm();
            arc.push(total);
        }
        Self {
            points,
            arc,
            from,
            to,
            duration,
        }
    }

    /// Length of the curve, m.
    pub fn length(&self) -> f64 {
        self.arc[self.arc.len() - 1]
    }

    /// Duration, s.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The hand's pose `t` seconds after the start (held at the ends outside [0, duration]).
    pub fn pose(&self, t: f64) -> Isometry3<f64> {
        let s = min_jerk(t / self.duration);
        let target = s * self.length();
        let k = self
            .arc
            .partition_point(|&a| a < target)
            .clamp(1, self.arc.len() - 1);
        let span = self.arc[k] - self.arc[k - 1];
        let f = if span > 0.0 {
            ((target - self.arc[k - 1]) / span).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let p = self.points[k - 1].lerp(&self.points[k], f);
        Isometry3::from_parts(Translation3::from(p), self.from.slerp(&self.to, s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn speeds(path: &ViaPointPath, n: usize) -> Vec<f64> {
        let h = path.duration() / n as f64;
        (0..n)
            .map(|k| {
                let a = path.pose(k as f64 * h).translation.vector;
                let b = path.pose((k + 1) as f64 * h).translation.vector;
                (b - a).norm() / h
            })
            .collect()
    }

    #[test]
    fn passes_through_every_via_point_and_ends_at_the_goal() {
        let via = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(0.1, 0.0, 0.1),
            Vector3::new(0.3, 0.05, 0.12),
            Vector3::new(0.4, 0.1, 0.0),
        ];
        let q = UnitQuaternion::identity();
        let path = ViaPointPath::new(&via, q, q, 1.5);
        assert!((path.pose(0.0).translation.vector - via[0]).norm() < 1e-12);
        assert!((path.pose(1.5).translation.vector - via[3]).norm() < 1e-12);
        for v in &via[1..3] {
            let closest = (0..=3000)
                .map(|k| (path.pose(k as f64 * 1.5 / 3000.0).translation.vector - v).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(closest < 1e-3, "via point missed by {closest}");
        }
    }

    #[test]
    fn speed_is_bell_shaped_with_one_peak_in_the_middle() {
        let via = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(0.05, 0.0, 0.1),
            Vector3::new(0.4, 0.0, 0.05),
        ];
        let q0 = UnitQuaternion::identity();
        let q1 = UnitQuaternion::from_euler_angles(0.0, 0.5, 0.0);
        let path = ViaPointPath::new(&via, q0, q1, 2.0);
        let v = speeds(&path, 400);
        let peak = v
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .unwrap()
            .0;
        assert!((190..=210).contains(&peak), "peak at sample {peak}");
        // Rises to the peak and falls after it (up to the arc-length sampling's ripple).
        let ripple = 1e-3 * v[peak];
        assert!(v[..peak].windows(2).all(|w| w[1] >= w[0] - ripple));
        assert!(v[peak..].windows(2).all(|w| w[1] <= w[0] + ripple));
        assert!(v[0] < 0.01 * v[peak] && v[399] < 0.01 * v[peak]);
        // The minimum-jerk peak speed: 1.875 L / T.
        assert!((v[peak] - 1.875 * path.length() / 2.0).abs() < 0.01 * v[peak]);
        assert!(path.pose(2.0).rotation.angle_to(&q1) < 1e-12);
    }
}
