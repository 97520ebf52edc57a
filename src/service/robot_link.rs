//! A robot's FRI link as its bridge reports it: what the bridge sends
//! (`PUT /v1/robots/{robot}/link`), how it is checked, and what a clinician reads back
//! (`GET /v1/robots/{robot}/link`).
//!
//! The bridge reports about once a second, and at once when the link's state changes: whether
//! it has a session with the controller at all (`no_measurements` when nothing comes, the
//! controller fell silent or closed FRI), the controller's state (`off`, `monitor`,
//! `command`) and quality, which controller it answers, and the link's counters since the
//! bridge started (measurements, lost, stale, off-stream, implausible, from other senders,
//! refused, sessions). The service keeps only the newest report of each robot, in the clinic's
//! catalog, with the time it came. **Decision:** a report older than three of the bridge's
//! report intervals is shown with `current: false`, because then the bridge or the network to
//! it is gone and the state shown is what it was then, not now. Link reports are a device's
//! telemetry, not patient data: they are neither audited nor copied by `dmp-planner migrate`
//! (the bridges report again within a second).

use crate::bridge::session::{LinkState, LinkStats};
use crate::fri::Quality;
use crate::storage::robot_links::StoredLink;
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

/// What a clinician reads: the newest report, when it came, and whether it is still current.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinkView {
    pub robot: String,
    #[serde(flatten)]
    pub report: LinkReport,
    pub reported_at: String,
    /// Seconds since the report came.
    pub age_s: f64,
    /// Younger than three report intervals: the state shown is the state now.
    pub current: bool,
}

/// The view of `stored` at `now`. A stored report that no longer reads (a corrupt row) is an
/// error for the caller to report as internal.
pub fn view(
    robot: &str,
    stored: &StoredLink,
    now: time::OffsetDateTime,
) -> Result<LinkView, String> {
    let report: LinkReport = serde_json::from_str(&stored.report)
        .map_err(|e| format!("stored link report of {robot}: {e}"))?;
    let at = time::OffsetDateTime::parse(
        &stored.reported_at,
        &time::format_description::well_known::Rfc3339,
    )
    .map_err(|e| format!("stored link time of {robot}: {e}"))?;
    let age_s = ((now - at).as_seconds_f64()).max(0.0);
    Ok(LinkView {
        robot: robot.to_string(),
        current: age_s <= 3.0 * report.report_every_s,
        report,
        reported_at: stored.reported_at.clone(),
        age_s,
    })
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
    fn an_old_report_is_not_current() {
        let now = time::OffsetDateTime::now_utc();
        let at = (now - time::Duration::seconds(2))
            .format(&time::format_description::well_known::Rfc3339)
            .unwrap();
        let stored = StoredLink {
            report: serde_json::to_string(&live()).unwrap(),
            reported_at: at,
        };
        let v = view("lwr-1", &stored, now).unwrap();
        assert!(v.current && (1.9..2.1).contains(&v.age_s), "{v:?}");
        let v = view("lwr-1", &stored, now + time::Duration::seconds(5)).unwrap();
        assert!(!v.current);
        let json = serde_json::to_value(&v).unwrap();
        assert_eq!(json["state"], "command");
        assert_eq!(json["counters"]["foreign"], 0);
        assert!(view(
            "lwr-1",
            &StoredLink {
                report: "{".into(),
                ..stored
            },
            now
        )
        .is_err());
    }
}
