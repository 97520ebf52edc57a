//! What the bridge tells the service about its FRI link (`dmp_wire::LinkReport`, checked by the service): the
//! loop's snapshot as a report, sent every [`super::client::ServiceLink::link_report_ms`] and,
//! when the link's state, quality or controller changes, at once (but never more often than
//! every [`MIN_INTERVAL`], however fast a flapping quality changes).

use super::messages::Snapshot;
use super::session::LinkState;
use dmp_fri::Quality;
use dmp_wire::LinkReport;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

/// The shortest time between two reports.
pub const MIN_INTERVAL: Duration = Duration::from_millis(100);

/// The report of snapshot `s` by a bridge that reports every `every`.
pub fn report_of(s: &Snapshot, every: Duration) -> LinkReport {
    let live = s.link.live();
    LinkReport {
        state: s.link,
        quality: s.quality.filter(|_| live),
        krc: s.peer.filter(|_| live).map(|a| a.to_string()),
        cycle_s: Some(f64::from(s.msr_sample_time_s)).filter(|t| live && *t > 0.0 && *t <= 0.1),
        report_every_s: every.as_secs_f64(),
        counters: s.counters,
    }
}

type Shown = (LinkState, Option<Quality>, Option<SocketAddr>);

/// When the next report is due.
#[derive(Debug, Clone)]
pub struct LinkReporter {
    every: Duration,
    last: Option<(Shown, Instant)>,
}

impl LinkReporter {
    pub fn new(every: Duration) -> LinkReporter {
        LinkReporter {
            every: every.max(MIN_INTERVAL),
            last: None,
        }
    }

    /// The report to send now, if one is due.
    pub fn due(&self, s: &Snapshot, now: Instant) -> Option<LinkReport> {
        let shown = (s.link, s.quality, s.peer);
        let due = match self.last {
            None => true,
            Some((was, at)) => {
                let since = now.saturating_duration_since(at);
                since >= self.every || (was != shown && since >= MIN_INTERVAL)
            }
        };
        due.then(|| report_of(s, self.every))
    }

    /// `report` reached the service at `now`.
    pub fn sent(&mut self, report: &LinkReport, s: &Snapshot, now: Instant) {
        debug_assert_eq!(report.state, s.link);
        self.last = Some(((s.link, s.quality, s.peer), now));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn command() -> Snapshot {
        Snapshot {
            link: LinkState::Command,
            quality: Some(Quality::Perfect),
            peer: Some("127.0.0.1:4000".parse().unwrap()),
            msr_sample_time_s: 0.001,
            ..Snapshot::default()
        }
    }

    #[test]
    fn a_report_says_what_the_snapshot_says_and_checks() {
        let every = Duration::from_secs(1);
        let r = report_of(&command(), every);
        assert_eq!(r.krc.as_deref(), Some("127.0.0.1:4000"));
        assert_eq!((r.cycle_s, r.report_every_s), (Some(0.001f32 as f64), 1.0));
        assert!(r.check().is_ok());
        let none = report_of(&Snapshot::default(), every);
        assert_eq!(
            (none.state, none.quality, none.krc.as_deref()),
            (LinkState::NoMeasurements, None, None)
        );
        assert!(none.check().is_ok());
    }

    #[test]
    fn reports_come_every_interval_and_at_once_on_a_change() {
        let t0 = Instant::now();
        let mut rep = LinkReporter::new(Duration::from_secs(1));
        let s = command();
        let r = rep.due(&s, t0).expect("the first at once");
        rep.sent(&r, &s, t0);
        assert!(rep.due(&s, t0 + Duration::from_millis(500)).is_none());
        assert!(rep.due(&s, t0 + Duration::from_secs(1)).is_some());
        // A change goes out at once, but not twice within the shortest interval.
        let gone = Snapshot::default();
        assert!(rep.due(&gone, t0 + Duration::from_millis(50)).is_none());
        let r = rep.due(&gone, t0 + MIN_INTERVAL).expect("the change");
        assert_eq!(r.state, LinkState::NoMeasurements);
        // Until it reached the service, it stays due.
        assert!(rep.due(&gone, t0 + MIN_INTERVAL * 2).is_some());
    }
}
