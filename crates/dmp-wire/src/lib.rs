//! What the robot bridge and the service say to each other, shared by both sides so that
//! neither has to link the other: the FRI link's report (`PUT /v1/robots/{robot}/link`), the
//! limits of an execution's trace and the rule for robot names. Plain serde types; the
//! service's HTTP layer and the bridge's client each bring their own transport.
//!
//! | item | what |
//! |---|---|
//! | [`LinkReport`], [`LinkState`], [`LinkStats`] | the link as the bridge reports it |
//! | [`TRACE_RATE_HZ`], [`MAX_TRACE_SAMPLES`] | how an execution's trace is sampled and bounded |
//! | [`valid_robot_name`] | which robot names both sides accept |
//! | [`object_update`] | the datagram a tracker moves a live execution's objects with |

pub mod object_update;

use dmp_fri::{FriState, Quality};
use serde::{Deserialize, Serialize};

/// Longest report interval a bridge may announce, s.
pub const MAX_REPORT_EVERY_S: f64 = 3600.0;

/// What a bridge reports about its link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkReport {
    pub state: LinkState,
    /// The controller's quality, while there is a session.
    #[serde(default)]
    pub quality: Option<Quality>,
    /// The controller answered in the session (`IP:port`).
    #[serde(default)]
    pub krc: Option<String>,
    /// The controller's measurement cycle, s, while there is a session.
    #[serde(default)]
    pub cycle_s: Option<f64>,
    /// How often the bridge reports, s.
    pub report_every_s: f64,
    pub counters: LinkStats,
}

impl LinkReport {
    /// Why this report cannot be stored, if it cannot.
    pub fn check(&self) -> Result<(), String> {
        if !(self.report_every_s.is_finite()
            && self.report_every_s > 0.0
            && self.report_every_s <= MAX_REPORT_EVERY_S)
        {
            return Err(format!(
                "report_every_s must be in (0, {MAX_REPORT_EVERY_S}] seconds"
            ));
        }
        if let Some(k) = &self.krc {
            if k.parse::<std::net::SocketAddr>().is_err() {
                return Err(format!("krc {k:?} is not an IP:port address"));
            }
        }
        if let Some(c) = self.cycle_s {
            if !(c.is_finite() && c > 0.0 && c <= 0.1) {
                return Err("cycle_s must be in (0, 0.1] seconds".into());
            }
        }
        let live = self.state.live();
        let described = [
            self.quality.is_some(),
            self.krc.is_some(),
            self.cycle_s.is_some(),
        ];
        if live && described.contains(&false) {
            return Err(format!(
                "a link in state {} has a session: quality, krc and cycle_s are needed",
                self.state.as_str()
            ));
        }
        if !live && described.contains(&true) {
            return Err(
                "a link with no measurements has no quality, krc or cycle_s: leave them out".into(),
            );
        }
        Ok(())
    }
}

/// What the link is doing, as reported: no session, or the state of its newest measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LinkState {
    /// No session: nothing has come, or the KRC fell silent, or it closed FRI.
    NoMeasurements,
    Off,
    Monitor,
    Command,
}

impl LinkState {
    pub fn as_str(self) -> &'static str {
        match self {
            LinkState::NoMeasurements => "no_measurements",
            LinkState::Off => "off",
            LinkState::Monitor => "monitor",
            LinkState::Command => "command",
        }
    }

    /// Is a session running (its measurements can be used)?
    pub fn live(self) -> bool {
        self != LinkState::NoMeasurements
    }
}

impl From<FriState> for LinkState {
    fn from(s: FriState) -> LinkState {
        match s {
            FriState::Off => LinkState::Off,
            FriState::Mon => LinkState::Monitor,
            FriState::Cmd => LinkState::Command,
        }
    }
}

/// Counters of the link since the bridge started (also what the bridge reports to the
/// service: every field is required there).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkStats {
    /// Measurements from the peer (every one answered, used or not).
    pub measurements: u64,
    /// Duplicates and measurements overtaken on the way, answered unchanged.
    pub stale: u64,
    /// Gaps in the KRC's counter: measurements that never arrived.
    pub missed: u64,
    /// Counters off the stream not (yet) confirmed: not answered.
    pub off_stream: u64,
    /// Measurements that cannot be true (a fault), answered unchanged.
    pub implausible: u64,
    /// Datagrams from other senders than the peer: dropped, not answered.
    pub foreign: u64,
    /// Datagrams that are not a measurement (length, id, size field, an undefined value).
    pub rejected: u64,
    /// Sessions begun.
    pub sessions: u64,
    /// Of those, begun because the KRC's counter restarted within a session.
    pub resyncs: u64,
    /// Timeouts of the receive watchdog.
    pub timeouts: u64,
}

/// Rate at which the bridge samples a trace: the figure is 800 px wide, and 100 Hz keeps a
/// ten-minute execution under the body limit.
pub const TRACE_RATE_HZ: f64 = 100.0;
/// Most samples a trace may hold (ten minutes at [`TRACE_RATE_HZ`]).
pub const MAX_TRACE_SAMPLES: usize = 60_000;

/// Robot names: 1 to 64 of `a-z 0-9 - _`, like task names.
pub fn valid_robot_name(s: &str) -> bool {
    !s.is_empty()
        && s.len() <= 64
        && s.bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-' || b == b'_')
}

#[cfg(test)]
mod tests {
    use super::*;

    fn live() -> LinkReport {
        LinkReport {
            state: LinkState::Command,
            quality: Some(Quality::Perfect),
            krc: Some("192.168.0.20:49938".into()),
            cycle_s: Some(0.001),
            report_every_s: 1.0,
            counters: LinkStats::default(),
        }
    }

    #[test]
    fn reports_are_checked_for_consistency() {
        assert!(live().check().is_ok());
        let none = LinkReport {
            state: LinkState::NoMeasurements,
            quality: None,
            krc: None,
            cycle_s: None,
            ..live()
        };
        assert!(none.check().is_ok());
        for bad in [
            LinkReport {
                quality: None,
                ..live()
            },
            LinkReport {
                krc: Some("krc.local".into()),
                ..live()
            },
            LinkReport {
                cycle_s: Some(0.5),
                ..live()
            },
            LinkReport {
                report_every_s: f64::NAN,
                ..live()
            },
            LinkReport {
                quality: Some(Quality::Ok),
                ..none.clone()
            },
        ] {
            assert!(bad.check().is_err(), "{bad:?}");
        }
    }

    #[test]
    fn robot_names_are_lowercase_words() {
        assert!(valid_robot_name("lwr-1_left"));
        for bad in ["", "LWR", "a b", "é", &"x".repeat(65)] {
            assert!(!valid_robot_name(bad), "{bad:?}");
        }
    }
}
