//! The guard every commanded joint position passes before it goes on the wire.
//!
//! Three rules, all checked on the f32 values that are actually sent (rounding to f32 can
//! move a value by 2e-7 rad, enough to cross a bound checked in f64):
//!
//! 1. **Joint limits with a margin**: every joint inside `[-limit + margin, limit - margin]`
//!    ([`dmp_core::kinematics::JointLimits`]), so the KRC's own limit supervision never trips.
//! 2. **Per-cycle step**: no joint moves further in one cycle than its velocity limit
//!    (times a configurable fraction) allows over the cycle time. At 1 ms and 110 deg/s that
//!    is 1.9 mrad. A larger step is what the KRC reports as an interpolation error, closing
//!    the brakes.
//! 3. **No jump when command mode begins**: [`SafetyGuard::begin`] takes the mirrored
//!    position the KRC holds; the first command is a step from there, so rule 2 makes it
//!    equal to it up to one cycle's motion.
//!
//! A refused command is never sent: the caller holds the last accepted one (a step of
//! zero) and reports the violation. The guard is pure and allocation-free.

use dmp_core::kinematics::{JointLimits, LimitViolation};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::wire::JOINTS;

/// Slack on the step bound for values that are exactly on it after f32 rounding.
const STEP_EPS: f64 = 1e-9;

/// Limits the guard enforces.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SafetyConfig {
    /// Position and velocity limits; the LWR 4+ data-sheet values by default, with the more
    /// conservative of the two published velocity sets.
    pub limits: JointLimits,
    /// Distance kept from every mechanical limit, rad (default 5 degrees).
    pub margin_rad: f64,
    /// Fraction of each velocity limit a command may use, in (0, 1] (default 0.9), so that
    /// the step bound is never exactly the KRC's.
    pub velocity_fraction: f64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        SafetyConfig {
            limits: JointLimits::default(),
            margin_rad: 5f64.to_radians(),
            velocity_fraction: 0.9,
        }
    }
}

/// Why a command was refused. Joint numbers are 1-based, like the robot's axis labels.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum SafetyViolation {
    #[error("command outside the joint limits: {0}")]
    Limit(#[from] LimitViolation),
    #[error("joint {joint} would move {step_rad:.6} rad in one cycle; at most {max_rad:.6} rad is allowed")]
    Step {
        joint: usize,
        step_rad: f64,
        max_rad: f64,
    },
    #[error("no command may be sent before command mode has begun from a mirrored position")]
    NotStarted,
    #[error("cycle time {0} s is not in (0, 0.1] s")]
    BadCycle(f64),
    #[error("safety configuration is invalid: {0}")]
    BadConfig(&'static str),
}

impl SafetyViolation {
    /// A short stable code for reports (`joint_limit`, `step_too_large`, ...).
    pub fn code(&self) -> &'static str {
        match self {
            SafetyViolation::Limit(_) => "joint_limit",
            SafetyViolation::Step { .. } => "step_too_large",
            SafetyViolation::NotStarted => "not_started",
            SafetyViolation::BadCycle(_) => "bad_cycle",
            SafetyViolation::BadConfig(_) => "bad_config",
        }
    }
}

impl SafetyConfig {
    /// Checks the configuration itself: a margin that leaves no room, or a velocity
    /// fraction outside (0, 1], is refused before any command is guarded with it.
    pub fn validate(&self) -> Result<(), SafetyViolation> {
        if !(self.margin_rad.is_finite() && self.margin_rad >= 0.0) {
            return Err(SafetyViolation::BadConfig("margin must be >= 0"));
        }
        if self
            .limits
            .position_rad
            .iter()
            .any(|&l| l <= self.margin_rad)
        {
            return Err(SafetyViolation::BadConfig(
                "margin leaves no room inside a joint limit",
            ));
        }
        if !(self.velocity_fraction > 0.0 && self.velocity_fraction <= 1.0) {
            return Err(SafetyViolation::BadConfig(
                "velocity fraction must be in (0, 1]",
            ));
        }
        if self
            .limits
            .velocity_rad_s
            .iter()
            .any(|&v| !(v.is_finite() && v > 0.0))
        {
            return Err(SafetyViolation::BadConfig(
                "velocity limits must be positive",
            ));
        }
        Ok(())
    }

    /// The largest step per joint in one cycle of `cycle_s` seconds.
    pub fn max_step(&self, cycle_s: f64) -> [f64; JOINTS] {
        self.limits
            .velocity_rad_s
            .map(|v| v * self.velocity_fraction * cycle_s)
    }

    /// Is `q` (wire values) inside the limits with the margin?
    pub fn check_position(&self, q: &[f32; JOINTS]) -> Result<(), SafetyViolation> {
        let q = q.map(f64::from);
        Ok(self.limits.check_position(&q, self.margin_rad)?)
    }
}

/// The guard of one command-mode session: the last accepted command and the step bound.
#[derive(Debug, Clone)]
pub struct SafetyGuard {
    config: SafetyConfig,
    max_step: [f64; JOINTS],
    last: Option<[f32; JOINTS]>,
}

impl SafetyGuard {
    /// A guard for commands every `cycle_s` seconds (the KRC's `desiredCmdSampleTime`).
    pub fn new(config: SafetyConfig, cycle_s: f64) -> Result<SafetyGuard, SafetyViolation> {
        config.validate()?;
        if !(cycle_s.is_finite() && cycle_s > 0.0 && cycle_s <= 0.1) {
            return Err(SafetyViolation::BadCycle(cycle_s));
        }
        Ok(SafetyGuard {
            max_step: config.max_step(cycle_s),
            config,
            last: None,
        })
    }

    pub fn config(&self) -> &SafetyConfig {
        &self.config
    }

    /// The step bound per joint, rad per cycle.
    pub fn max_step(&self) -> &[f64; JOINTS] {
        &self.max_step
    }

    /// Command mode begins from `mirrored` (`cmdJntPos + cmdJntPosFriOffset`): the first
    /// command is measured against it. Holding `mirrored` is always allowed, even if the
    /// arm stands inside the margin, so that the KRC can always be told to stay put.
    pub fn begin(&mut self, mirrored: [f32; JOINTS]) -> Result<(), SafetyViolation> {
        for (i, v) in mirrored.iter().enumerate() {
            if !v.is_finite() {
                return Err(LimitViolation::NotFinite {
                    joint: i + 1,
                    value: f64::from(*v),
                }
                .into());
            }
        }
        self.last = Some(mirrored);
        Ok(())
    }

    /// Command mode ended; the next session must [`begin`](Self::begin) again.
    pub fn end(&mut self) {
        self.last = None;
    }

    /// The last accepted command: what to send to hold position.
    pub fn last(&self) -> Option<[f32; JOINTS]> {
        self.last
    }

    /// Accepts `target` as the next command (it becomes [`last`](Self::last)) or refuses
    /// it, leaving `last` unchanged.
    pub fn check(&mut self, target: &[f32; JOINTS]) -> Result<(), SafetyViolation> {
        let last = self.last.ok_or(SafetyViolation::NotStarted)?;
        self.config.check_position(target)?;
        for i in 0..JOINTS {
            let step = (f64::from(target[i]) - f64::from(last[i])).abs();
            if step > self.max_step[i] + STEP_EPS {
                return Err(SafetyViolation::Step {
                    joint: i + 1,
                    step_rad: step,
                    max_rad: self.max_step[i],
                });
            }
        }
        self.last = Some(*target);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn guard(cycle: f64) -> SafetyGuard {
        SafetyGuard::new(SafetyConfig::default(), cycle).unwrap()
    }

    #[test]
    fn step_bound_follows_velocity_limit_and_cycle() {
        let g = guard(0.001);
        // 110 deg/s * 0.9 * 1 ms
        let expect = 110f64.to_radians() * 0.9 * 0.001;
        assert!((g.max_step()[0] - expect).abs() < 1e-12);
        assert!((guard(0.004).max_step()[4] - 204f64.to_radians() * 0.9 * 0.004).abs() < 1e-12);
    }

    #[test]
    fn nothing_before_begin() {
        let mut g = guard(0.002);
        assert_eq!(g.check(&[0.0; 7]), Err(SafetyViolation::NotStarted));
    }

    #[test]
    fn first_command_must_continue_from_the_mirrored_position() {
        let mut g = guard(0.001);
        let mirror = [0.1f32, 0.2, 0.0, -1.0, 0.0, 0.5, 0.0];
        g.begin(mirror).unwrap();
        // Holding is accepted.
        g.check(&mirror).unwrap();
        // A jump of 10 mrad on joint 3 in one millisecond is refused and not remembered.
        let mut jump = mirror;
        jump[2] += 0.01;
        match g.check(&jump) {
            Err(SafetyViolation::Step { joint, .. }) => assert_eq!(joint, 3),
            other => panic!("expected a step violation, got {other:?}"),
        }
        assert_eq!(g.last(), Some(mirror));
        // One millisecond's worth is accepted.
        let mut small = mirror;
        small[2] += 0.0015;
        g.check(&small).unwrap();
        assert_eq!(g.last(), Some(small));
    }

    #[test]
    fn a_ramp_at_the_limit_passes_and_just_above_fails() {
        let cycle = 0.002;
        let mut g = guard(cycle);
        let mut q = [0f32; 7];
        g.begin(q).unwrap();
        let step = g.max_step()[0];
        for _ in 0..100 {
            q[0] = (f64::from(q[0]) + step * 0.999) as f32;
            g.check(&q).unwrap();
        }
        let mut over = q;
        over[0] = (f64::from(q[0]) + step * 1.01) as f32;
        assert!(matches!(
            g.check(&over),
            Err(SafetyViolation::Step { joint: 1, .. })
        ));
    }

    #[test]
    fn limits_apply_with_margin() {
        let mut g = guard(0.1);
        let limit = 120f64.to_radians();
        let mut q = [0f32; 7];
        q[1] = (limit - 4f64.to_radians()) as f32; // inside the hard limit, inside the margin
        g.begin(q).unwrap(); // holding is allowed
        assert!(matches!(
            g.check(&q),
            Err(SafetyViolation::Limit(LimitViolation::Position {
                joint: 2,
                ..
            }))
        ));
        let mut nan = [0f32; 7];
        nan[6] = f32::NAN;
        g.begin([0.0; 7]).unwrap();
        assert!(matches!(
            g.check(&nan),
            Err(SafetyViolation::Limit(LimitViolation::NotFinite {
                joint: 7,
                ..
            }))
        ));
        assert!(g.begin(nan).is_err());
    }

    #[test]
    fn bad_cycle_and_config_are_refused() {
        assert!(matches!(
            SafetyGuard::new(SafetyConfig::default(), 0.0),
            Err(SafetyViolation::BadCycle(_))
        ));
        assert!(SafetyGuard::new(SafetyConfig::default(), 0.5).is_err());
        assert!(SafetyGuard::new(SafetyConfig::default(), f64::NAN).is_err());
        let c = SafetyConfig {
            velocity_fraction: 1.5,
            ..SafetyConfig::default()
        };
        assert!(matches!(c.validate(), Err(SafetyViolation::BadConfig(_))));
        let c = SafetyConfig {
            margin_rad: 3.0,
            ..SafetyConfig::default()
        };
        assert!(c.validate().is_err());
    }

    #[test]
    fn end_forgets_the_session() {
        let mut g = guard(0.001);
        g.begin([0.0; 7]).unwrap();
        g.end();
        assert_eq!(g.last(), None);
        assert_eq!(g.check(&[0.0; 7]), Err(SafetyViolation::NotStarted));
    }
}
