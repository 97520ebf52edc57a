//! Whether a plan's joints stay inside the LWR 4+ limits: positions within the mechanical
//! range, velocities and accelerations within the (conservative) limits. A DMP slowed down by a
//! factor `k` keeps its path and its speed profile's shape, divides every velocity by `k` and
//! every acceleration by `k²`, so a plan that is only too fast has a feasible timing: each
//! subtask slowed by the larger of its velocity ratio and the square root of its acceleration
//! ratio ([`JointTrack::subtask_ratios`]), or the whole plan by the largest
//! ([`stretched`]); the plan is then rolled out again to confirm it.

use dmp_core::kinematics::limits::{JointLimits, LimitViolation};

/// Joint columns of a plan to check: the joint plan itself, or a Cartesian plan's setpoints.
pub struct JointTrack<'a> {
    pub times: &'a [f64],
    /// Column-major joints, rad.
    pub position: &'a [Vec<f64>],
    /// Column-major joint velocities, rad/s.
    pub velocity: &'a [Vec<f64>],
    /// Column-major joint accelerations, rad/s².
    pub acceleration: &'a [Vec<f64>],
}

/// The first limit a track crosses.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    /// Sample index.
    pub sample: usize,
    pub limit: LimitViolation,
}

impl JointTrack<'_> {
    fn at(&self, cols: &[Vec<f64>], k: usize) -> [f64; 7] {
        std::array::from_fn(|j| cols[j][k])
    }

    /// The first position violation anywhere, else the first velocity violation, else the
    /// first acceleration violation: a position violation cannot be cured by slowing down, so
    /// it is the one to report.
    ///
    /// Every plan is checked, and nearly every one is within its limits: a pass over each
    /// column finds that (NaN and infinities fail it), and only a track that fails it is
    /// searched sample by sample for the first violation to report.
    pub fn check(&self, limits: &JointLimits) -> Result<(), Violation> {
        if self.within(limits) {
            return Ok(());
        }
        for k in 0..self.times.len() {
            if let Err(limit) = limits.check_position(&self.at(self.position, k), 0.0) {
                return Err(Violation { sample: k, limit });
            }
        }
        for k in 0..self.times.len() {
            if let Err(limit) = limits.check_velocity(&self.at(self.velocity, k)) {
                return Err(Violation { sample: k, limit });
            }
        }
        for k in 0..self.times.len() {
            if let Err(limit) = limits.check_acceleration(&self.at(self.acceleration, k)) {
                return Err(Violation { sample: k, limit });
            }
        }
        Ok(())
    }

    /// Whether every position and velocity is a number inside its limits.
    fn within(&self, limits: &JointLimits) -> bool {
        // `&` rather than a short-circuiting `all`, so the pass over a column is branch-free.
        let inside = |col: &[f64], lo: f64, hi: f64| {
            col.iter().fold(true, |ok, &v| ok & (v >= lo) & (v <= hi))
        };
        let positions = self
            .position
            .iter()
            .enumerate()
            .all(|(j, col)| inside(col, limits.lower(j, 0.0), limits.upper(j, 0.0)));
        positions
            && self.velocity.iter().enumerate().all(|(j, col)| {
                let limit = limits.velocity_rad_s[j];
                inside(col, -limit, limit)
            })
            && self.acceleration.iter().enumerate().all(|(j, col)| {
                let limit = limits.acceleration_rad_s2[j];
                inside(col, -limit, limit)
            })
    }

    /// Per subtask (`starts`: the sample each begins at), the factor by which it must be slowed
    /// to be within the velocity and acceleration limits: the larger of its largest velocity
    /// ratio and the square root of its largest acceleration ratio (1 or less when it is
    /// within them).
    pub fn subtask_ratios(&self, limits: &JointLimits, starts: &[usize]) -> Vec<f64> {
        let n = self.times.len();
        (0..starts.len())
            .map(|i| {
                let a = starts[i];
                let b = starts.get(i + 1).copied().unwrap_or(n - 1);
                (a..=b.min(n - 1))
                    .map(|k| {
                        let v = limits.velocity_ratio(&self.at(self.velocity, k));
                        let acc = limits.acceleration_ratio(&self.at(self.acceleration, k));
                        v.max(acc.sqrt())
                    })
                    .fold(0.0, f64::max)
            })
            .collect()
    }

    /// Largest `|velocity| / limit` over every joint and sample.
    pub fn velocity_ratio(&self, limits: &JointLimits) -> f64 {
        (0..self.times.len())
            .map(|k| limits.velocity_ratio(&self.at(self.velocity, k)))
            .fold(0.0, f64::max)
    }

    /// Largest `|acceleration| / limit` over every joint and sample.
    pub fn acceleration_ratio(&self, limits: &JointLimits) -> f64 {
        (0..self.times.len())
            .map(|k| limits.acceleration_ratio(&self.at(self.acceleration, k)))
            .fold(0.0, f64::max)
    }

    /// The factor by which the whole plan must be slowed to be within the velocity and
    /// acceleration limits (see [`JointTrack::subtask_ratios`]).
    pub fn pace_ratio(&self, limits: &JointLimits) -> f64 {
        self.velocity_ratio(limits)
            .max(self.acceleration_ratio(limits).sqrt())
    }

    /// Smallest distance of any joint to its position limit over the track, rad.
    pub fn position_margin(&self, limits: &JointLimits) -> f64 {
        let mut m = f64::INFINITY;
        for (j, col) in self.position.iter().enumerate() {
            for v in col {
                m = m.min(limits.position_rad[j] - v.abs());
            }
        }
        m
    }
}

/// A duration at which a plan whose velocities reach `ratio` times their limits at `duration`
/// is within them: stretched by the ratio with 2 % to spare, rounded up to 0.1 s.
pub fn stretched(duration: f64, ratio: f64) -> f64 {
    ((duration * ratio * 1.02) * 10.0).ceil() / 10.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The columns of a track sampled every 10 ms, owned, for a [`JointTrack`] to borrow.
    struct Columns {
        times: Vec<f64>,
        position: Vec<Vec<f64>>,
        velocity: Vec<Vec<f64>>,
        acceleration: Vec<Vec<f64>>,
    }

    impl Columns {
        fn track(&self) -> JointTrack<'_> {
            JointTrack {
                times: &self.times,
                position: &self.position,
                velocity: &self.velocity,
                acceleration: &self.acceleration,
            }
        }
    }

    fn columns(q: Vec<Vec<f64>>, v: Vec<Vec<f64>>, a: Vec<Vec<f64>>) -> Columns {
        let n = q[0].len();
        Columns {
            times: (0..n).map(|k| k as f64 * 0.01).collect(),
            position: q,
            velocity: v,
            acceleration: a,
        }
    }

    fn still(n: usize) -> Vec<Vec<f64>> {
        vec![vec![0.0; n]; 7]
    }

    #[test]
    fn a_position_violation_is_reported_before_a_velocity_one() {
        let limits = JointLimits::default();
        let mut q = vec![vec![0.0; 5]; 7];
        let mut v = vec![vec![0.0; 5]; 7];
        v[0][1] = 3.0; // joint 1 over 110 deg/s early
        q[3][4] = 2.2; // joint 4 beyond 120 deg late
        let c = columns(q, v, still(5));
        let tr = c.track();
        let e = tr.check(&limits).unwrap_err();
        assert_eq!(e.sample, 4);
        assert!(matches!(e.limit, LimitViolation::Position { joint: 4, .. }));
        assert!((tr.velocity_ratio(&limits) - 3.0 / 110f64.to_radians()).abs() < 1e-12);
        assert!((tr.position_margin(&limits) - (120f64.to_radians() - 2.2)).abs() < 1e-12);
    }

    #[test]
    fn a_track_inside_its_limits_passes_and_a_number_that_is_not_finite_does_not() {
        let limits = JointLimits::default();
        let q: Vec<Vec<f64>> = (0..7)
            .map(|j| vec![0.0, limits.upper(j, 0.0), limits.lower(j, 0.0)])
            .collect();
        let v: Vec<Vec<f64>> = (0..7).map(|j| vec![limits.velocity_rad_s[j]; 3]).collect();
        let Columns {
            times,
            position: q,
            velocity: v,
            acceleration: a,
        } = columns(q, v, still(3));
        let tr = |q: &[Vec<f64>], v: &[Vec<f64>]| {
            JointTrack {
                times: &times,
                position: q,
                velocity: v,
                acceleration: &a,
            }
            .check(&limits)
        };
        assert_eq!(tr(&q, &v), Ok(()), "limits themselves are inside");
        for bad in [f64::NAN, f64::INFINITY] {
            let mut v = v.clone();
            v[6][2] = bad;
            let e = tr(&q, &v).unwrap_err();
            assert_eq!(e.sample, 2);
            assert!(matches!(
                e.limit,
                LimitViolation::NotFinite { joint: 7, .. }
            ));
            let mut q = q.clone();
            q[0][1] = bad;
            assert!(matches!(
                tr(&q, &v).unwrap_err().limit,
                LimitViolation::NotFinite { joint: 1, .. }
            ));
        }
    }

    #[test]
    fn a_fast_plan_is_refused_at_its_fastest_joint() {
        let limits = JointLimits::default();
        let q = vec![vec![0.0; 3]; 7];
        let mut v = vec![vec![0.0; 3]; 7];
        v[4][2] = -4.0;
        let mut a = still(3);
        a[1][0] = 2.0 * limits.acceleration_rad_s2[1];
        let c = columns(q, v, a);
        let tr = c.track();
        let e = tr.check(&limits).unwrap_err();
        assert!(matches!(e.limit, LimitViolation::Velocity { joint: 5, .. }));
        assert_eq!(stretched(2.0, 1.5), 3.1);
        assert_eq!(stretched(10.0, 1.0), 10.2);
        // Per subtask: the first (samples 0-1) is too quick to accelerate by 2x (slowed by
        // sqrt 2), the second (1-2) too fast by 4 / 204 deg/s.
        let r = tr.subtask_ratios(&limits, &[0, 1]);
        assert!((r[0] - 2f64.sqrt()).abs() < 1e-12, "{r:?}");
        assert!(
            (r[1] - 4.0 / limits.velocity_rad_s[4]).abs() < 1e-12,
            "{r:?}"
        );
        assert!((tr.pace_ratio(&limits) - r[0]).abs() < 1e-12);
        // Slower, within the velocity limit: the acceleration is what is reported.
        let v = still(3);
        let tr = JointTrack { velocity: &v, ..tr };
        assert!(matches!(
            tr.check(&limits).unwrap_err().limit,
            LimitViolation::Acceleration { joint: 2, .. }
        ));
    }
}
