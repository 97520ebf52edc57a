//! The coupling law: the rate of a live movement (see [`dmp_core::dmp::live`]) from the
//! tracking error and the force the patient applies, and the decisions to hold, resume and
//! give up.
//!
//! **The law** (phase stopping, Ijspeert et al. 2013: `tau x' = -alpha_x x / (1 + alpha_e
//! e^2)`), with a dead band and a force term:
//!
//! `r = 1 / (1 + alpha_e max(0, e - e0)^2 + alpha_f max(0, F - F0)^2)`
//!
//! `e` is the distance between the hand's measured position and where it was commanded, `F`
//! the part of the estimated external force at the flange that resists the movement, `e0` and
//! `F0` the dead bands ([`CouplingSettings`]). **Choice: the force enters as a second error
//! term, like the tracking error**, of the same quadratic form, so that a small force slows
//! the movement little and a larger one more, with one gain per term to set per patient.
//! **Choice: only the force against the movement or across it resists**: `F` is the norm of
//! the force with its component along the movement's direction removed when that component is
//! positive. A patient who pushes the way the arm goes moves with it, and is not held back.
//! The direction is the movement's at rate 1, which a held movement keeps.
//!
//! **Hold.** At `e >= hold_error_m` or `F >= hold_force_n` the rate's target is 0: the movement
//! comes to rest and holds there. The rate falls at most `1 / slow_down_s` per second, so it
//! stands still within `slow_down_s`, unless the arm's acceleration limits do not allow it:
//! stopping joints that move at `v` within `T` asks `v / T` of them, and a reach's shoulder
//! at 0.8 rad/s stopped within 15 ms asked 38 rad/s^2 of a 19 rad/s^2 limit (and the executor
//! stopped the movement for it). So the executor bounds the fall further to what the limits
//! allow at the joints' speed (see [`super::executor`]): a fast movement takes longer to come
//! to rest than `slow_down_s`, and travels further meanwhile. **Resume**
//! when error and force have both stayed below their dead bands for `resume_after_s`, the
//! patient no longer resisting; the rate then rises at most `1 / speed_up_s` per second. A hold
//! longer than `max_hold_s`, counted from when it was asked for, ends the movement.
//! Outside a hold the rate follows the law, falling as fast and rising as slowly as above.

use super::events::EventKind;
use super::settings::CouplingSettings;

/// Where the coupling is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum State {
    Moving,
    /// Asked to hold `for_s` ago, standing still once `paused`; `calm_s` of calm so far.
    Holding {
        for_s: f64,
        paused: bool,
        calm_s: f64,
    },
}

/// The coupling law's state.
#[derive(Debug, Clone, PartialEq)]
pub struct Coupling {
    settings: CouplingSettings,
    rate: f64,
    state: State,
}

/// What one cycle of the coupling decided.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    pub rate: f64,
    pub event: Option<EventKind>,
    /// Held longer than allowed, s: the movement must end.
    pub held_too_long: Option<f64>,
}

impl Coupling {
    pub fn new(settings: CouplingSettings) -> Self {
        Self {
            settings,
            rate: 1.0,
            state: State::Moving,
        }
    }

    /// The law's rate for error `e` (m) and resisting force `f` (N), before any hold.
    pub fn law(&self, e: f64, f: f64) -> f64 {
        let s = &self.settings;
        let ex = (e - s.error_threshold_m).max(0.0);
        let fx = (f - s.force_threshold_n).max(0.0);
        1.0 / (1.0 + s.alpha_error * ex * ex + s.alpha_force * fx * fx)
    }

    /// The current rate.
    pub fn rate(&self) -> f64 {
        self.rate
    }

    /// True while a hold is asked for or stands.
    pub fn holding(&self) -> bool {
        matches!(self.state, State::Holding { .. })
    }

    /// One cycle of `dt` with error `e` and resisting force `f`; the rate falls by at most
    /// `max_fall_per_s` per second besides `1 / slow_down_s` (the executor's bound from the
    /// arm's acceleration limits, see [`super::executor`]).
    pub fn update(&mut self, e: f64, f: f64, dt: f64, max_fall_per_s: f64) -> Decision {
        let s = self.settings;
        let hold = e >= s.hold_error_m || f >= s.hold_force_n;
        let calm = e < s.error_threshold_m && f < s.force_threshold_n;
        let mut event = None;
        let mut held_too_long = None;
        let target = match &mut self.state {
            State::Moving if hold => {
                self.state = State::Holding {
                    for_s: 0.0,
                    paused: false,
                    calm_s: 0.0,
                };
                event = Some(EventKind::HoldRequested {
                    error_m: e,
                    force_n: f,
                });
                0.0
            }
            State::Moving => self.law(e, f),
            State::Holding {
                for_s,
                paused,
                calm_s,
            } => {
                *for_s += dt;
                *calm_s = if calm && *paused { *calm_s + dt } else { 0.0 };
                if *calm_s >= s.resume_after_s {
                    event = Some(EventKind::Resumed { held_s: *for_s });
                    self.state = State::Moving;
                    self.law(e, f)
                } else {
                    if *for_s > s.max_hold_s {
                        held_too_long = Some(*for_s);
                    }
                    0.0
                }
            }
        };
        let fall = dt * (1.0 / s.slow_down_s).min(max_fall_per_s);
        let rise = dt / s.speed_up_s;
        self.rate = if target < self.rate {
            (self.rate - fall).max(target)
        } else {
            (self.rate + rise).min(target)
        };
        if let State::Holding {
            for_s,
            paused: paused @ false,
            ..
        } = &mut self.state
        {
            if self.rate == 0.0 {
                *paused = true;
                event = Some(EventKind::Paused { after_s: *for_s });
            }
        }
        Decision {
            rate: self.rate,
            event,
            held_too_long,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_law_slows_beyond_the_dead_bands_and_a_hold_stops_then_releases() {
        let s = CouplingSettings::default();
        let mut c = Coupling::new(s);
        assert_eq!(c.law(0.005, 3.0), 1.0);
        assert!((c.law(0.02, 0.0) - 0.5).abs() < 1e-12);
        assert!((c.law(0.0, 10.0) - 0.5).abs() < 1e-12);
        let dt = 0.001;
        // A push above the hold threshold: standing still within slow_down_s.
        let mut paused_at = None;
        for k in 0..100 {
            let d = c.update(0.0, 20.0, dt, f64::INFINITY);
            if matches!(d.event, Some(EventKind::Paused { .. })) {
                paused_at = Some(k);
            }
        }
        let paused_at = paused_at.expect("paused");
        assert!(paused_at as f64 * dt <= s.slow_down_s + 1e-9, "{paused_at}");
        assert_eq!(c.rate(), 0.0);
        // Released only after resume_after_s of calm, then the rate rises gradually.
        let mut resumed_at = None;
        for k in 0..300 {
            let d = c.update(0.0, 0.0, dt, f64::INFINITY);
            if matches!(d.event, Some(EventKind::Resumed { .. })) {
                resumed_at = Some(k);
            }
        }
        let resumed_at = resumed_at.expect("resumed") as f64 * dt;
        assert!(
            (resumed_at - s.resume_after_s).abs() < 2.0 * dt,
            "{resumed_at}"
        );
        assert_eq!(c.rate(), 1.0);
        // Held past max_hold_s: the decision says so.
        let mut c = Coupling::new(s);
        let mut ended = None;
        for k in 0..6000 {
            if c.update(0.0, 20.0, dt, f64::INFINITY)
                .held_too_long
                .is_some()
            {
                ended = Some(k as f64 * dt);
                break;
            }
        }
        assert!((ended.expect("ended") - s.max_hold_s).abs() < 2.0 * dt);
    }
}
