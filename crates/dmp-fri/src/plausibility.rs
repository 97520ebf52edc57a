//! Is a measurement physically possible, given the one before it?
//!
//! FRI 1.x has no checksum: a datagram with flipped bits that keeps its size, id and enumerated
//! fields decodes, and the only defence is whether what it says can be true. The remote side
//! uses five things from a measurement: the measured joints (tracking, recordings, the pose a
//! plan starts from), the mirrored joints and frame (`cmd + cmdFriOffset`, the answer outside
//! command mode and the start of command mode), the measured flange frame (recordings,
//! Cartesian tracking), the cycle times and the state, quality and miss counter. Each is
//! checked:
//!
//! - **ranges**: every joint value finite and inside its mechanical limit (plus a small slack
//!   for calibration), measured and mirrored; the cycle times in (0, 0.1] s and unchanged
//!   within a stream; the measured rotation orthonormal;
//! - **jumps**: between two measurements `n` cycles apart no joint moves further than its
//!   velocity limit allows in `n` cycles (times a factor, plus a slack), and neither flange
//!   frame moves faster than the joint velocity limits can move it;
//! - **counters and states**: the state moves at most one step (OFF-MON-CMD) and the quality
//!   falls at most one level per measurement, and the KRC's miss counter never falls and rises
//!   by at most one per cycle.
//!
//! A measurement that fails is a fault: it is never used (the caller answers it unchanged), and
//! the reference stays the last plausible one, so the next real measurement is judged against
//! the truth. The allowance grows with the cycles since the reference, and if
//! [`PlausibilityConfig::reanchor_after`] measurements in a row agree with each other but not
//! with the reference (the reference was the wrong one, or the arm really moved that fast),
//! they become the reference. The first measurement of a stream has nothing to be compared
//! with: only its ranges are checked.
//!
//! What is not checked, because the remote side does not use it: torques, the Jacobian, the
//! mass matrix, temperatures, the time stamp and the KRL data.

use super::measurement::{FriState, Measurement, Quality};
use super::wire::{FRAME_DIM, JOINTS};
use dmp_core::kinematics::{JointLimits, DH_D_M};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// How strict the checks are.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlausibilityConfig {
    /// How far beyond its mechanical limit a joint value may lie, rad (default 0.5 degrees).
    pub range_slack_rad: f64,
    /// Motion between two measurements may be this many times what the velocity limits allow
    /// over the cycles between them (default 1.5: the arm's own tracking overshoots a little).
    pub velocity_factor: f64,
    /// Added to every joint step bound and to the rotation bound, rad (default 5e-4, well
    /// above f32 rounding and encoder noise, below one cycle at the velocity limits).
    pub step_slack_rad: f64,
    /// Added to the flange's translation bound, m (default 5e-4).
    pub step_slack_m: f64,
    /// Largest deviation of `R Rᵀ` from the identity for the measured flange rotation
    /// (default 1e-3; f32 rounding gives about 1e-7).
    pub rotation_tolerance: f64,
    /// Measurements in a row that agree with each other but not with the reference become the
    /// reference (2 to 16, default 3).
    pub reanchor_after: u8,
}

impl Default for PlausibilityConfig {
    fn default() -> Self {
        PlausibilityConfig {
            range_slack_rad: 0.5f64.to_radians(),
            velocity_factor: 1.5,
            step_slack_rad: 5e-4,
            step_slack_m: 5e-4,
            rotation_tolerance: 1e-3,
            reanchor_after: 3,
        }
    }
}

impl PlausibilityConfig {
    /// Why this configuration cannot be used, if it cannot.
    pub fn validate(&self) -> Result<(), &'static str> {
        let finite_pos = |v: f64| v.is_finite() && v >= 0.0;
        if !(finite_pos(self.range_slack_rad)
            && finite_pos(self.step_slack_rad)
            && finite_pos(self.step_slack_m)
            && finite_pos(self.rotation_tolerance))
        {
            return Err("plausibility slacks and tolerances must be finite and >= 0");
        }
        if !(self.velocity_factor.is_finite() && self.velocity_factor >= 1.0) {
            return Err("plausibility velocity_factor must be at least 1");
        }
        if !(2..=16).contains(&self.reanchor_after) {
            return Err("plausibility reanchor_after must be 2 to 16");
        }
        Ok(())
    }
}

/// Which of a measurement's two joint vectors or frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Which {
    /// `msrJntPos`, `msrCartPos`.
    Measured,
    /// `cmdJntPos + cmdJntPosFriOffset`, `cmdCartPos + cmdCartPosFriOffset`.
    Mirrored,
}

impl std::fmt::Display for Which {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Which::Measured => "measured",
            Which::Mirrored => "commanded (mirrored)",
        })
    }
}

/// Why a measurement cannot be true. Joint numbers are 1-based.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum Implausible {
    #[error("{which} joint {joint} is {value} rad, outside its range of +-{limit:.4} rad")]
    OutOfRange {
        which: Which,
        joint: usize,
        value: f64,
        limit: f64,
    },
    #[error("{which} joint {joint} moved {step:.4} rad in {cycles} cycle(s); at most {max:.4} rad is possible")]
    Jump {
        which: Which,
        joint: usize,
        step: f64,
        max: f64,
        cycles: u16,
    },
    #[error("{which} flange frame moved {moved:.4} {unit} in {cycles} cycle(s); at most {max:.4} is possible")]
    FrameJump {
        which: Which,
        moved: f64,
        max: f64,
        unit: &'static str,
        cycles: u16,
    },
    #[error("{which} flange frame holds a value that is not finite")]
    FrameNotFinite { which: Which },
    #[error("measured flange rotation is not a rotation (R Rt deviates by {deviation:.2e})")]
    NotRotation { deviation: f64 },
    #[error("cycle times {msr} s / {cmd} s are invalid or changed from {was_msr} s / {was_cmd} s")]
    CycleTime {
        msr: f32,
        cmd: f32,
        was_msr: f32,
        was_cmd: f32,
    },
    #[error("state went from {} to {} in one measurement", from.as_str(), to.as_str())]
    State { from: FriState, to: FriState },
    #[error("quality went from {} to {} in one measurement", from.as_str(), to.as_str())]
    Quality { from: Quality, to: Quality },
    #[error("miss counter went from {from} to {to} in {cycles} cycle(s)")]
    MissCounter { from: u32, to: u32, cycles: u16 },
}

/// What a plausible measurement is to the reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Plausible {
    /// Agrees with the reference (or is the first).
    Agrees,
    /// Did not agree with the reference, but with the measurements just before it: they are
    /// the truth now.
    Reanchored,
}

/// What a measurement is compared by.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Reference {
    seq: u16,
    msr: [f32; JOINTS],
    mirrored: [f32; JOINTS],
    msr_frame: [f32; FRAME_DIM],
    mirrored_frame: [f32; FRAME_DIM],
    msr_time: f32,
    cmd_time: f32,
    state: FriState,
    quality: Quality,
    miss: u32,
}

impl Reference {
    fn of(m: &Measurement) -> Reference {
        Reference {
            seq: m.seq.send,
            msr: m.msr_jnt_pos,
            mirrored: m.mirrored_joints(),
            msr_frame: m.msr_cart_pos,
            mirrored_frame: m.mirrored_frame(),
            msr_time: m.desired_msr_sample_time,
            cmd_time: m.desired_cmd_sample_time,
            state: m.state,
            quality: m.quality,
            miss: m.miss_counter,
        }
    }
}

/// The checks of one stream: the last plausible measurement and the bounds.
#[derive(Debug, Clone)]
pub struct Plausibility {
    cfg: PlausibilityConfig,
    limits: JointLimits,
    /// Fastest the flange can move with every joint at its velocity limit, m/s.
    flange_speed: f64,
    /// Fastest the flange can turn, rad/s (the sum of the velocity limits).
    turn_speed: f64,
    reference: Option<Reference>,
    candidate: Option<(Reference, u8)>,
}

/// The fastest the flange can translate with each joint at `v[i]`: joint `i` moves the flange
/// on a circle around its axis whose radius is at most the arm's length beyond that joint
/// (the DH offsets after it), so the speed is at most `sum v[i] * reach[i]`. With the data-sheet
/// limits that is about 6 m/s.
pub fn flange_speed_bound(velocity_rad_s: &[f64; JOINTS]) -> f64 {
    (0..JOINTS)
        .map(|i| velocity_rad_s[i] * DH_D_M[i + 1..].iter().sum::<f64>())
        .sum()
}

fn widen_step(a: f32, b: f32) -> f64 {
    (f64::from(a) - f64::from(b)).abs()
}

/// Largest element of `R Rᵀ - I` for the rotation part of a wire frame.
fn orthonormal_deviation(f: &[f32; FRAME_DIM]) -> f64 {
    let row = |r: usize| [f[r * 4], f[r * 4 + 1], f[r * 4 + 2]].map(f64::from);
    let rows = [row(0), row(1), row(2)];
    let mut worst = 0f64;
    for i in 0..3 {
        for j in 0..3 {
            let dot: f64 = (0..3).map(|k| rows[i][k] * rows[j][k]).sum();
            let expect = if i == j { 1.0 } else { 0.0 };
            worst = worst.max((dot - expect).abs());
        }
    }
    worst
}

/// Translation and rotation (Frobenius norm of the difference of the rotation parts) between
/// two wire frames.
fn frame_motion(a: &[f32; FRAME_DIM], b: &[f32; FRAME_DIM]) -> (f64, f64) {
    let (mut lin, mut rot) = (0f64, 0f64);
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let d = f64::from(*x) - f64::from(*y);
        if i % 4 == 3 {
            lin += d * d;
        } else {
            rot += d * d;
        }
    }
    (lin.sqrt(), rot.sqrt())
}

fn state_step(from: FriState, to: FriState) -> bool {
    (from as i32 - to as i32).abs() <= 1
}

impl Plausibility {
    /// Checks against `limits` (the safety configuration's: one set of limits everywhere).
    pub fn new(cfg: PlausibilityConfig, limits: JointLimits) -> Plausibility {
        Plausibility {
            flange_speed: flange_speed_bound(&limits.velocity_rad_s),
            turn_speed: limits.velocity_rad_s.iter().sum(),
            cfg,
            limits,
            reference: None,
            candidate: None,
        }
    }

    /// Forgets the stream: the next measurement is only range-checked.
    pub fn reset(&mut self) {
        self.reference = None;
        self.candidate = None;
    }

    /// Judges `m`. A plausible measurement becomes the reference; an implausible one leaves it.
    pub fn check(&mut self, m: &Measurement) -> Result<Plausible, Implausible> {
        let now = Reference::of(m);
        self.ranges(&now)?;
        let Some(reference) = self.reference else {
            self.reference = Some(now);
            return Ok(Plausible::Agrees);
        };
        match self.against(&reference, &now) {
            Ok(()) => {
                self.reference = Some(now);
                self.candidate = None;
                Ok(Plausible::Agrees)
            }
            Err(e) => {
                let run = match self.candidate {
                    Some((c, n)) if self.against(&c, &now).is_ok() => n + 1,
                    _ => 1,
                };
                if run >= self.cfg.reanchor_after {
                    self.reference = Some(now);
                    self.candidate = None;
                    Ok(Plausible::Reanchored)
                } else {
                    self.candidate = Some((now, run));
                    Err(e)
                }
            }
        }
    }

    fn ranges(&self, r: &Reference) -> Result<(), Implausible> {
        let time_ok = |t: f32| t.is_finite() && t > 0.0 && t <= 0.1;
        let changed = self
            .reference
            .is_some_and(|p| p.msr_time != r.msr_time || p.cmd_time != r.cmd_time);
        if !time_ok(r.msr_time) || !time_ok(r.cmd_time) || changed {
            let p = self.reference.unwrap_or(*r);
            return Err(Implausible::CycleTime {
                msr: r.msr_time,
                cmd: r.cmd_time,
                was_msr: p.msr_time,
                was_cmd: p.cmd_time,
            });
        }
        for (which, q) in [(Which::Measured, &r.msr), (Which::Mirrored, &r.mirrored)] {
            for (i, v) in q.iter().enumerate() {
                let limit = self.limits.position_rad[i] + self.cfg.range_slack_rad;
                let v = f64::from(*v);
                if !v.is_finite() || v.abs() > limit {
                    return Err(Implausible::OutOfRange {
                        which,
                        joint: i + 1,
                        value: v,
                        limit,
                    });
                }
            }
        }
        for (which, f) in [
            (Which::Measured, &r.msr_frame),
            (Which::Mirrored, &r.mirrored_frame),
        ] {
            if !f.iter().all(|v| v.is_finite()) {
                return Err(Implausible::FrameNotFinite { which });
            }
        }
        let deviation = orthonormal_deviation(&r.msr_frame);
        if !deviation.is_finite() || deviation > self.cfg.rotation_tolerance {
            return Err(Implausible::NotRotation { deviation });
        }
        Ok(())
    }

    /// Can `now` follow `p`?
    fn against(&self, p: &Reference, now: &Reference) -> Result<(), Implausible> {
        let cycles = now.seq.wrapping_sub(p.seq).max(1);
        let dt = f64::from(cycles) * f64::from(now.msr_time) * self.cfg.velocity_factor;
        for (which, a, b) in [
            (Which::Measured, &now.msr, &p.msr),
            (Which::Mirrored, &now.mirrored, &p.mirrored),
        ] {
            for i in 0..JOINTS {
                let step = widen_step(a[i], b[i]);
                let max = self.limits.velocity_rad_s[i] * dt + self.cfg.step_slack_rad;
                if step > max {
                    return Err(Implausible::Jump {
                        which,
                        joint: i + 1,
                        step,
                        max,
                        cycles,
                    });
                }
            }
        }
        let max_lin = self.flange_speed * dt + self.cfg.step_slack_m;
        // |R1 - R2|_F = 2 sqrt(2) |sin(angle / 2)| <= sqrt(2) * angle.
        let max_rot = std::f64::consts::SQRT_2 * self.turn_speed * dt + self.cfg.step_slack_rad;
        for (which, a, b) in [
            (Which::Measured, &now.msr_frame, &p.msr_frame),
            (Which::Mirrored, &now.mirrored_frame, &p.mirrored_frame),
        ] {
            let (lin, rot) = frame_motion(a, b);
            for (moved, max, unit) in [(lin, max_lin, "m"), (rot, max_rot, "(rotation, Frobenius)")]
            {
                if moved > max {
                    return Err(Implausible::FrameJump {
                        which,
                        moved,
                        max,
                        unit,
                        cycles,
                    });
                }
            }
        }
        if !state_step(p.state, now.state) {
            return Err(Implausible::State {
                from: p.state,
                to: now.state,
            });
        }
        // A drop of two levels or more is what a flipped bit of PERFECT or OK looks like (and
        // would abort a motion); the KRC's quality, averaged over 100 packets, falls by one
        // level at a time. A rise is harmless and is allowed.
        if p.quality as i32 - now.quality as i32 > 1 {
            return Err(Implausible::Quality {
                from: p.quality,
                to: now.quality,
            });
        }
        if now.miss < p.miss || now.miss - p.miss > u32::from(cycles) {
            return Err(Implausible::MissCounter {
                from: p.miss,
                to: now.miss,
                cycles,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dmp_core::kinematics::forward;

    const CYCLE: f32 = 0.001;
    const HOME: [f64; 7] = [0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0];

    fn at(seq: u16, q: [f64; 7]) -> Measurement {
        Measurement::holding(seq, FriState::Mon, &q, CYCLE)
    }

    fn checker() -> Plausibility {
        Plausibility::new(PlausibilityConfig::default(), JointLimits::default())
    }

    #[test]
    fn the_flange_speed_bound_follows_from_the_arm() {
        let v = JointLimits::default().velocity_rad_s;
        let b = flange_speed_bound(&v);
        // 0.868 m beyond A1 and A2, 0.468 m beyond A3 and A4, 0.078 m beyond A5 and A6.
        let expect = 0.868 * (v[0] + v[1]) + 0.468 * (v[2] + v[3]) + 0.078 * (v[4] + v[5]);
        assert!((b - expect).abs() < 1e-12 && (5.5..6.5).contains(&b), "{b}");
        // And it is a bound: every joint at full speed for one millisecond, from several poses,
        // moves the flange less.
        for q0 in [HOME, [0.0; 7], [1.0, -0.5, 0.7, 1.2, -0.4, 0.9, 0.0]] {
            let q1: [f64; 7] = std::array::from_fn(|i| q0[i] + v[i] * 0.001);
            let d = (forward(&q1).translation.vector - forward(&q0).translation.vector).norm();
            assert!(d <= b * 0.001, "{d}");
        }
    }

    #[test]
    fn motion_within_the_velocity_limits_is_plausible() {
        let mut p = checker();
        let v = JointLimits::default().velocity_rad_s;
        let mut q = HOME;
        for k in 0..500u16 {
            let m = at(k, q);
            assert_eq!(p.check(&m), Ok(Plausible::Agrees), "cycle {k}");
            // Every joint at its velocity limit.
            for i in 0..7 {
                q[i] += v[i] * f64::from(CYCLE) * if k < 250 { 1.0 } else { -1.0 };
            }
        }
    }

    #[test]
    fn a_jump_is_refused_and_the_next_real_measurement_judged_against_the_truth() {
        let mut p = checker();
        p.check(&at(1, HOME)).unwrap();
        // The spoof: 0.3 rad away in one cycle.
        let mut far = HOME;
        far[0] += 0.3;
        match p.check(&at(2, far)) {
            Err(Implausible::Jump {
                which: Which::Measured,
                joint: 1,
                ..
            }) => {}
            other => panic!("{other:?}"),
        }
        // The real one after it agrees with the reference, two cycles on.
        assert_eq!(p.check(&at(3, HOME)), Ok(Plausible::Agrees));
        // A jump of the mirrored joints alone is caught as well.
        let mut m = at(4, HOME);
        m.cmd_jnt_pos[5] += 0.05;
        assert!(matches!(
            p.check(&m),
            Err(Implausible::Jump {
                which: Which::Mirrored,
                joint: 6,
                ..
            })
        ));
        // And of the mirrored frame's position alone.
        let mut m = at(5, HOME);
        m.cmd_cart_pos[7] += 0.05;
        assert!(matches!(
            p.check(&m),
            Err(Implausible::FrameJump {
                which: Which::Mirrored,
                ..
            })
        ));
    }

    #[test]
    fn values_outside_the_ranges_are_refused_even_first() {
        for (joint, value) in [
            (0usize, 3.2f32),
            (1, -2.2),
            (6, f32::NAN),
            (3, f32::INFINITY),
        ] {
            let mut p = checker();
            let mut m = at(1, HOME);
            m.msr_jnt_pos[joint] = value;
            assert!(
                matches!(p.check(&m), Err(Implausible::OutOfRange { joint: j, .. }) if j == joint + 1),
                "{joint} {value}"
            );
            // The mirrored value is the sum of the command and its offset.
            let mut m = at(1, HOME);
            m.cmd_jnt_pos[joint] = 0.0;
            m.cmd_jnt_pos_fri_offset[joint] = value;
            assert!(matches!(
                p.check(&m),
                Err(Implausible::OutOfRange {
                    which: Which::Mirrored,
                    ..
                })
            ));
        }
        let mut m = at(1, HOME);
        m.msr_cart_pos[0] = 1.5;
        assert!(matches!(
            checker().check(&m),
            Err(Implausible::NotRotation { .. })
        ));
        let mut m = at(1, HOME);
        m.cmd_cart_pos[11] = f32::NAN;
        assert!(matches!(
            checker().check(&m),
            Err(Implausible::FrameNotFinite { .. })
        ));
        let mut m = at(1, HOME);
        m.desired_msr_sample_time = 0.0;
        assert!(matches!(
            checker().check(&m),
            Err(Implausible::CycleTime { .. })
        ));
    }

    #[test]
    fn cycle_time_state_quality_and_miss_counter_must_follow_on() {
        let mut p = checker();
        p.check(&at(1, HOME)).unwrap();
        let mut m = at(2, HOME);
        m.desired_cmd_sample_time = 0.002;
        assert!(matches!(p.check(&m), Err(Implausible::CycleTime { .. })));
        let mut m = at(3, HOME);
        m.state = FriState::Off;
        assert_eq!(p.check(&m), Ok(Plausible::Agrees), "MON -> OFF is friClose");
        let mut m = at(4, HOME);
        m.state = FriState::Cmd;
        assert!(matches!(p.check(&m), Err(Implausible::State { .. })));
        let mut m = at(5, HOME);
        m.state = FriState::Off;
        m.quality = Quality::Bad;
        assert!(matches!(p.check(&m), Err(Implausible::Quality { .. })));
        // Quality 2 -> 1 -> 3: one level down, then up, is plausible.
        let mut q = checker();
        for (k, quality) in [Quality::Ok, Quality::Bad, Quality::Perfect]
            .into_iter()
            .enumerate()
        {
            let mut m = at(k as u16, HOME);
            m.quality = quality;
            assert_eq!(q.check(&m), Ok(Plausible::Agrees), "{quality:?}");
        }
        let mut m = at(6, HOME);
        m.state = FriState::Off;
        m.miss_counter = 7;
        assert!(matches!(
            p.check(&m),
            Err(Implausible::MissCounter { from: 0, to: 7, .. })
        ));
        let mut m = at(7, HOME);
        m.state = FriState::Off;
        m.miss_counter = 4; // four cycles since the reference at 3
        assert_eq!(p.check(&m), Ok(Plausible::Agrees));
    }

    #[test]
    fn the_allowance_grows_with_the_cycles_since_the_reference() {
        let mut p = checker();
        p.check(&at(10, HOME)).unwrap();
        let mut moved = HOME;
        moved[0] += 0.01; // about 5 ms at the limit
        assert!(p.check(&at(11, moved)).is_err());
        assert_eq!(p.check(&at(16, moved)), Ok(Plausible::Agrees));
    }

    #[test]
    fn three_measurements_agreeing_with_each_other_replace_a_wrong_reference() {
        let mut p = checker();
        let mut wrong = HOME;
        wrong[2] += 0.4;
        // A corrupted first measurement of a stream passes the range check only.
        p.check(&at(1, wrong)).unwrap();
        assert!(p.check(&at(2, HOME)).is_err());
        assert!(p.check(&at(3, HOME)).is_err());
        assert_eq!(p.check(&at(4, HOME)), Ok(Plausible::Reanchored));
        assert_eq!(p.check(&at(5, HOME)), Ok(Plausible::Agrees));
        // Measurements that disagree with each other never do.
        let mut p = checker();
        p.check(&at(1, HOME)).unwrap();
        for k in 2..20u16 {
            let mut q = HOME;
            q[0] += if k % 2 == 0 { 0.3 } else { -0.3 };
            assert!(p.check(&at(k, q)).is_err(), "{k}");
        }
        p.reset();
        assert_eq!(p.check(&at(100, wrong)), Ok(Plausible::Agrees));
    }

    #[test]
    fn config_is_checked() {
        assert!(PlausibilityConfig::default().validate().is_ok());
        for bad in [
            PlausibilityConfig {
                velocity_factor: 0.5,
                ..Default::default()
            },
            PlausibilityConfig {
                step_slack_rad: f64::NAN,
                ..Default::default()
            },
            PlausibilityConfig {
                reanchor_after: 1,
                ..Default::default()
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }
}
