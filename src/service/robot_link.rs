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

use crate::storage::robot_links::StoredLink;
pub use dmp_wire::{LinkReport, LinkState, LinkStats, MAX_REPORT_EVERY_S};
use serde::Serialize;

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

    /// A report as a bridge in command mode sends it.
    fn live() -> LinkReport {
        let counters = serde_json::to_value(LinkStats::default()).unwrap();
        serde_json::from_value(serde_json::json!({
            "state": "command", "quality": "perfect", "krc": "192.168.0.20:49938",
            "cycle_s": 0.001, "report_every_s": 1.0, "counters": counters,
        }))
        .unwrap()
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
