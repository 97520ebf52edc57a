//! Joint position and velocity limits of the KUKA LWR 4+.
//!
//! Limits are stored in SI units (radians, radians per second) because every
//! other part of [`crate::kinematics`] works in SI; the degree values of the
//! data sheet only appear in the constants below and in error messages.
//!
//! Position limits of the LWR 4+ are symmetric about zero, so a single
//! magnitude per joint is stored: joint `i` may move in
//! `[-position_rad[i], +position_rad[i]]`.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::JOINTS;

/// Position limit magnitudes of axes A1..A7 in degrees (symmetric, `±value`).
pub const LWR4_POSITION_LIMITS_DEG: [f64; JOINTS] =
    [170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 170.0];

/// Velocity limits of axes A1..A7 in degrees per second used by
/// [`JointLimits::default`].
///
/// These are the more conservative of the two published sets, chosen as the
/// default because a rehabilitation robot moves close to a person and an
/// over-optimistic limit would only be caught by the controller's safety stop.
pub const LWR4_VELOCITY_LIMITS_DEG_S: [f64; JOINTS] =
    [110.0, 110.0, 128.0, 128.0, 204.0, 184.0, 184.0];

/// Alternative, higher velocity limits of axes A1..A7 in degrees per second
/// found in another source. Use them with [`JointLimits::with_velocity_deg_s`]
/// only if they are confirmed for the robot at hand.
pub const LWR4_VELOCITY_LIMITS_ALT_DEG_S: [f64; JOINTS] =
    [120.0, 120.0, 160.0, 160.0, 250.0, 220.0, 220.0];

/// Acceleration limits of axes A1..A7 in degrees per second squared used by
/// [`JointLimits::default`].
///
/// The one published table of the LWR 4+'s acceleration limits (the remote-side limit check
/// of the kuka_fri ROS package) lists 1200, 1200, 1600, 1600, 2500, 4400, 4400 deg/s²
/// alongside the higher velocity set ([`LWR4_VELOCITY_LIMITS_ALT_DEG_S`]). **Choice:** these
/// defaults scale that table by the ratio of the conservative velocity limits to that set, so
/// every joint keeps the table's time to reach full speed (0.1 s for A1-A5, 0.05 s for A6
/// and A7); a plan within them is within the table too.
pub const LWR4_ACCELERATION_LIMITS_DEG_S2: [f64; JOINTS] =
    [1100.0, 1100.0, 1280.0, 1280.0, 2040.0, 3680.0, 3680.0];

/// Joint limits of a 7-axis arm, in SI units.
///
/// `Default` gives the LWR 4+ values ([`LWR4_POSITION_LIMITS_DEG`] and
/// [`LWR4_VELOCITY_LIMITS_DEG_S`], converted to radians). The struct is
/// serde-(de)serialisable so that a deployment can override the velocity
/// limits from a configuration file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointLimits {
    /// Symmetric position limit magnitude per joint, radians: joint `i` is
    /// allowed in `[-position_rad[i], position_rad[i]]`.
    pub position_rad: [f64; JOINTS],
    /// Velocity limit magnitude per joint, radians per second.
    pub velocity_rad_s: [f64; JOINTS],
    /// Acceleration limit magnitude per joint, radians per second squared (configurations
    /// that leave it out get [`LWR4_ACCELERATION_LIMITS_DEG_S2`]).
    #[serde(default = "default_acceleration")]
    pub acceleration_rad_s2: [f64; JOINTS],
}

fn default_acceleration() -> [f64; JOINTS] {
    LWR4_ACCELERATION_LIMITS_DEG_S2.map(f64::to_radians)
}

impl Default for JointLimits {
    fn default() -> Self {
        Self::from_degrees(LWR4_POSITION_LIMITS_DEG, LWR4_VELOCITY_LIMITS_DEG_S)
    }
}

/// A joint value that lies outside its limit (or is not a finite number).
///
/// Joint numbers are 1-based (`joint == 1` is axis A1), matching the robot's
/// own axis labels, so that messages can be shown to an operator unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum LimitViolation {
    /// A joint position is outside the allowed interval (limit minus margin).
    #[error(
        "joint {joint} position {value_rad:.6} rad is outside [{lower_rad:.6}, {upper_rad:.6}] rad by {excess_rad:.6} rad ({excess_deg:.3} deg)",
        excess_deg = .excess_rad.to_degrees()
    )]
    Position {
        /// 1-based joint number.
        joint: usize,
        /// The offending position, radians.
        value_rad: f64,
        /// Lower bound that was checked (limit plus margin), radians.
        lower_rad: f64,
        /// Upper bound that was checked (limit minus margin), radians.
        upper_rad: f64,
        /// How far the value lies beyond the nearer bound, radians (> 0).
        excess_rad: f64,
    },
    /// A joint velocity magnitude exceeds its limit.
    #[error(
        "joint {joint} velocity {value_rad_s:.6} rad/s exceeds the limit of {limit_rad_s:.6} rad/s by {excess_rad_s:.6} rad/s"
    )]
    Velocity {
        /// 1-based joint number.
        joint: usize,
        /// The offending velocity, radians per second (signed).
        value_rad_s: f64,
        /// The limit that was checked, radians per second.
        limit_rad_s: f64,
        /// `|value| - limit`, radians per second (> 0).
        excess_rad_s: f64,
    },
    /// A joint acceleration magnitude exceeds its limit.
    #[error(
        "joint {joint} acceleration {value_rad_s2:.6} rad/s² exceeds the limit of {limit_rad_s2:.6} rad/s² by {excess_rad_s2:.6} rad/s²"
    )]
    Acceleration {
        /// 1-based joint number.
        joint: usize,
        /// The offending acceleration, radians per second squared (signed).
        value_rad_s2: f64,
        /// The limit that was checked.
        limit_rad_s2: f64,
        /// `|value| - limit` (> 0).
        excess_rad_s2: f64,
    },
    /// A joint value is NaN or infinite; comparisons against limits would
    /// silently pass, so such values are rejected explicitly.
    #[error("joint {joint} value is not finite ({value})")]
    NotFinite {
        /// 1-based joint number.
        joint: usize,
        /// The offending value.
        value: f64,
    },
}

impl JointLimits {
    /// Builds limits from data-sheet values in degrees and degrees per second.
    pub fn from_degrees(position_deg: [f64; JOINTS], velocity_deg_s: [f64; JOINTS]) -> Self {
        Self {
            position_rad: position_deg.map(f64::to_radians),
            velocity_rad_s: velocity_deg_s.map(f64::to_radians),
            acceleration_rad_s2: default_acceleration(),
        }
    }

    /// Returns a copy with the velocity limits replaced (degrees per second),
    /// e.g. with [`LWR4_VELOCITY_LIMITS_ALT_DEG_S`].
    pub fn with_velocity_deg_s(mut self, velocity_deg_s: [f64; JOINTS]) -> Self {
        self.velocity_rad_s = velocity_deg_s.map(f64::to_radians);
        self
    }

    /// Lower bound of joint `i` (0-based) after keeping `margin_rad` away
    /// from the mechanical limit.
    pub fn lower(&self, i: usize, margin_rad: f64) -> f64 {
        -self.position_rad[i] + margin_rad
    }

    /// Upper bound of joint `i` (0-based) after keeping `margin_rad` away
    /// from the mechanical limit.
    pub fn upper(&self, i: usize, margin_rad: f64) -> f64 {
        self.position_rad[i] - margin_rad
    }

    /// Checks that every joint lies in `[-limit + margin, limit - margin]`.
    ///
    /// `margin_rad` keeps planned motion away from the hard stops, where the
    /// robot's own supervision would trigger; pass `0.0` to check against the
    /// mechanical limits. The first violating joint (in axis order) is
    /// reported.
    pub fn check_position(&self, q: &[f64; JOINTS], margin_rad: f64) -> Result<(), LimitViolation> {
        for (i, &value) in q.iter().enumerate() {
            if !value.is_finite() {
                return Err(LimitViolation::NotFinite {
                    joint: i + 1,
                    value,
                });
            }
            let lower_rad = self.lower(i, margin_rad);
            let upper_rad = self.upper(i, margin_rad);
            let excess_rad = if value < lower_rad {
                lower_rad - value
            } else if value > upper_rad {
                value - upper_rad
            } else {
                continue;
            };
            return Err(LimitViolation::Position {
                joint: i + 1,
                value_rad: value,
                lower_rad,
                upper_rad,
                excess_rad,
            });
        }
        Ok(())
    }

    /// Checks that every joint velocity magnitude is within its limit.
    ///
    /// The first violating joint (in axis order) is reported.
    pub fn check_velocity(&self, qd: &[f64; JOINTS]) -> Result<(), LimitViolation> {
        check_magnitudes(
            qd,
            &self.velocity_rad_s,
            |joint, value_rad_s, limit_rad_s| LimitViolation::Velocity {
                joint,
                value_rad_s,
                limit_rad_s,
                excess_rad_s: value_rad_s.abs() - limit_rad_s,
            },
        )
    }

    /// Checks that every joint acceleration magnitude is within its limit (the first
    /// violating joint, in axis order, is reported).
    pub fn check_acceleration(&self, qdd: &[f64; JOINTS]) -> Result<(), LimitViolation> {
        check_magnitudes(
            qdd,
            &self.acceleration_rad_s2,
            |joint, value_rad_s2, limit_rad_s2| LimitViolation::Acceleration {
                joint,
                value_rad_s2,
                limit_rad_s2,
                excess_rad_s2: value_rad_s2.abs() - limit_rad_s2,
            },
        )
    }

    /// Largest ratio `|qdd_i| / limit_i` over the joints: slowing a trajectory down by a
    /// factor `k` divides its accelerations by `k²`.
    pub fn acceleration_ratio(&self, qdd: &[f64; JOINTS]) -> f64 {
        qdd.iter()
            .zip(&self.acceleration_rad_s2)
            .map(|(v, l)| v.abs() / l)
            .fold(0.0, f64::max)
    }

    /// Largest ratio `|qd_i| / limit_i` over the joints.
    ///
    /// A value above 1 is the factor by which a trajectory has to be slowed
    /// down (its duration stretched) to respect the velocity limits, which is
    /// how a DMP's temporal scaling can be chosen.
    pub fn velocity_ratio(&self, qd: &[f64; JOINTS]) -> f64 {
        qd.iter()
            .zip(&self.velocity_rad_s)
            .map(|(v, l)| v.abs() / l)
            .fold(0.0, f64::max)
    }

    /// Clamps `q` into `[-limit + margin, limit - margin]` joint by joint.
    ///
    /// If the margin is larger than a limit the interval is empty; the joint
    /// is then set to zero, the middle of its range.
    pub fn clamp_position(&self, q: &[f64; JOINTS], margin_rad: f64) -> [f64; JOINTS] {
        let mut out = *q;
        for (i, v) in out.iter_mut().enumerate() {
            let (lo, hi) = (self.lower(i, margin_rad), self.upper(i, margin_rad));
            *v = if lo > hi { 0.0 } else { v.clamp(lo, hi) };
        }
        out
    }
}

/// The first joint, in axis order, whose value is not finite or whose magnitude exceeds its
/// limit; `over(joint, value, limit)` says how an excess is reported (joints from 1).
fn check_magnitudes(
    values: &[f64; JOINTS],
    limits: &[f64; JOINTS],
    over: impl Fn(usize, f64, f64) -> LimitViolation,
) -> Result<(), LimitViolation> {
    for (i, (&value, &limit)) in values.iter().zip(limits).enumerate() {
        if !value.is_finite() {
            return Err(LimitViolation::NotFinite {
                joint: i + 1,
                value,
            });
        }
        if value.abs() > limit {
            return Err(over(i + 1, value, limit));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_lwr4_values_in_radians() {
        let l = JointLimits::default();
        assert!((l.position_rad[1] - 120f64.to_radians()).abs() < 1e-12);
        assert!((l.position_rad[6] - 170f64.to_radians()).abs() < 1e-12);
        assert!((l.velocity_rad_s[0] - 110f64.to_radians()).abs() < 1e-12);
        assert!((l.velocity_rad_s[4] - 204f64.to_radians()).abs() < 1e-12);
        let alt = l.with_velocity_deg_s(LWR4_VELOCITY_LIMITS_ALT_DEG_S);
        assert!((alt.velocity_rad_s[4] - 250f64.to_radians()).abs() < 1e-12);
        assert_eq!(alt.position_rad, l.position_rad);
    }

    #[test]
    fn position_violation_names_joint_and_excess() {
        let l = JointLimits::default();
        let margin = 5f64.to_radians();
        let mut q = [0.0; JOINTS];
        assert!(l.check_position(&q, margin).is_ok());
        q[3] = -118f64.to_radians(); // inside the hard limit, outside the margin
        assert!(l.check_position(&q, 0.0).is_ok());
        let err = l.check_position(&q, margin).unwrap_err();
        match err {
            LimitViolation::Position {
                joint, excess_rad, ..
            } => {
                assert_eq!(joint, 4);
                assert!((excess_rad - 3f64.to_radians()).abs() < 1e-12);
            }
            other => panic!("unexpected {other:?}"),
        }
        let msg = err.to_string();
        assert!(msg.contains("joint 4"), "{msg}");
        assert!(msg.contains("3.000 deg"), "{msg}");
    }

    #[test]
    fn nan_is_rejected() {
        let l = JointLimits::default();
        let mut q = [0.0; JOINTS];
        q[6] = f64::NAN;
        assert!(matches!(
            l.check_position(&q, 0.0),
            Err(LimitViolation::NotFinite { joint: 7, .. })
        ));
        assert!(matches!(
            l.check_velocity(&q),
            Err(LimitViolation::NotFinite { joint: 7, .. })
        ));
    }

    #[test]
    fn velocity_check_and_ratio() {
        let l = JointLimits::default();
        let mut qd = [0.0; JOINTS];
        qd[4] = -200f64.to_radians();
        assert!(l.check_velocity(&qd).is_ok());
        qd[4] = -210f64.to_radians();
        match l.check_velocity(&qd).unwrap_err() {
            LimitViolation::Velocity {
                joint,
                excess_rad_s,
                ..
            } => {
                assert_eq!(joint, 5);
                assert!((excess_rad_s - 6f64.to_radians()).abs() < 1e-12);
            }
            other => panic!("unexpected {other:?}"),
        }
        assert!((l.velocity_ratio(&qd) - 210.0 / 204.0).abs() < 1e-12);
    }

    #[test]
    fn clamp_respects_margin() {
        let l = JointLimits::default();
        let m = 0.1;
        let q = l.clamp_position(&[10.0, -10.0, 0.5, 0.0, 0.0, 0.0, 0.0], m);
        assert!(l.check_position(&q, m).is_ok());
        assert!((q[0] - (l.position_rad[0] - m)).abs() < 1e-15);
        assert!((q[1] + (l.position_rad[1] - m)).abs() < 1e-15);
        assert_eq!(q[2], 0.5);
    }

    #[test]
    fn serde_round_trip() {
        let l = JointLimits::default();
        let s = serde_json::to_string(&l).unwrap();
        let back: JointLimits = serde_json::from_str(&s).unwrap();
        assert_eq!(l, back);
        // A configuration written before acceleration limits existed still reads.
        let old = r#"{"position_rad":[1,1,1,1,1,1,1],"velocity_rad_s":[2,2,2,2,2,2,2]}"#;
        let back: JointLimits = serde_json::from_str(old).unwrap();
        assert_eq!(back.acceleration_rad_s2, l.acceleration_rad_s2);
    }

    #[test]
    fn acceleration_check_and_ratio() {
        let l = JointLimits::default();
        let mut qdd = [0.0; JOINTS];
        qdd[5] = 3600f64.to_radians();
        assert!(l.check_acceleration(&qdd).is_ok());
        qdd[1] = -1200f64.to_radians();
        match l.check_acceleration(&qdd).unwrap_err() {
            LimitViolation::Acceleration {
                joint,
                excess_rad_s2,
                ..
            } => {
                assert_eq!(joint, 2);
                assert!((excess_rad_s2 - 100f64.to_radians()).abs() < 1e-9);
            }
            other => panic!("unexpected {other:?}"),
        }
        assert!((l.acceleration_ratio(&qdd) - 1200.0 / 1100.0).abs() < 1e-12);
        // The published table's time to full speed is kept.
        for j in 0..JOINTS {
            let t = l.velocity_rad_s[j] / l.acceleration_rad_s2[j];
            let published = [1200.0, 1200.0, 1600.0, 1600.0, 2500.0, 4400.0, 4400.0][j];
            let t_published = LWR4_VELOCITY_LIMITS_ALT_DEG_S[j] / published;
            assert!(
                (t - t_published).abs() < 0.002,
                "A{}: {t} vs {t_published}",
                j + 1
            );
        }
    }
}
