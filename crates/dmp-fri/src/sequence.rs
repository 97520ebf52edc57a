//! Following the KRC's `sendSeqCount` from one measurement to the next, so that no single
//! datagram (corrupted on the way, or forged) can move the stream the remote side follows.
//!
//! The KRC sends one measurement per cycle with its counter one higher than the last, wrapping
//! from 65535 to 0. What can arrive instead:
//!
//! - the next counter, or the one after it (one measurement lost): **next**, used at once;
//! - a counter at or a little behind the newest (a duplicate, or a measurement overtaken on the
//!   way): **stale**, answered unchanged;
//! - anything else is **off the stream**: not used, and remembered as the start of a *run*. A run of off-stream counters that follow each other (each one or two above the one
//!   before) is believed only once it is long enough:
//!   - a run that starts a little ahead of the newest (two or more measurements lost in a row)
//!     is a *gap*, confirmed by its second datagram, and continues the stream;
//!   - any other run (a controller that restarted its counter) is a *resync* after
//!     [`SeqConfig::confirm`] datagrams: the stream is followed from there as a new one.
//!
//! Why this shape: a counter is believed when what follows agrees with it. One datagram with a
//! counter raised by 30000 is off the stream and changes nothing; the real measurement after it
//! is still the next one. One with a counter raised by 2 looks like a loss and is used; the
//! real measurement with that counter then is a duplicate, so a single datagram costs the real
//! stream at most one measurement answered unchanged, and only in that one case.
//!
//! Only *next* (and a confirmed gap) may advance anything: an answer to a measurement older
//! than one already answered is not executed by the KRC, so advancing on it would make the next
//! executed command a double step.

use serde::{Deserialize, Serialize};

/// How far the tracker looks, in counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SeqConfig {
    /// A counter at most this far behind the newest is stale (a duplicate or overtaken);
    /// further behind is off the stream (default 100).
    pub behind: u16,
    /// A run that starts at most this far ahead of the newest is a gap of lost measurements
    /// (default 100); further ahead, or behind, it is a new stream.
    pub max_gap: u16,
    /// Datagrams in a row that make a new stream believed (2 to 16, default 3).
    pub confirm: u8,
}

impl Default for SeqConfig {
    fn default() -> Self {
        SeqConfig {
            behind: 100,
            max_gap: 100,
            confirm: 3,
        }
    }
}

impl SeqConfig {
    /// Why this configuration cannot be used, if it cannot.
    pub fn validate(&self) -> Result<(), &'static str> {
        if !(2..=16).contains(&self.confirm) {
            return Err("sequence confirm must be 2 to 16 datagrams");
        }
        if self.behind == 0 || self.behind > 1000 {
            return Err("sequence behind must be 1 to 1000 counters");
        }
        if self.max_gap < 3 || self.max_gap > 1000 {
            return Err("sequence max_gap must be 3 to 1000 counters");
        }
        Ok(())
    }
}

/// What one counter is to the stream followed so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqVerdict {
    /// The first counter of a stream: nothing to compare it with.
    First,
    /// The next measurement; `missed` counters in between never arrived.
    Next { missed: u16 },
    /// At or a little behind the newest: a duplicate or overtaken. Answer unchanged.
    Stale,
    /// Off the stream, not (yet) confirmed by what follows. Not used.
    Off,
    /// A confirmed run of off-stream counters: the stream is followed from this one on, as a
    /// new stream (a restarted controller). `from` is the newest counter of the old stream.
    Resync { from: u16 },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Run {
    /// The run's newest counter.
    last: u16,
    /// Datagrams in the run.
    len: u8,
    /// The run started a little ahead of the newest: a gap, not a new stream.
    gap: bool,
}

/// The counter of one stream of measurements.
#[derive(Debug, Clone, Default)]
pub struct SeqTracker {
    cfg: SeqConfig,
    newest: Option<u16>,
    run: Option<Run>,
}

impl SeqTracker {
    pub fn new(cfg: SeqConfig) -> SeqTracker {
        SeqTracker {
            cfg,
            newest: None,
            run: None,
        }
    }

    /// The newest counter used, if any.
    pub fn newest(&self) -> Option<u16> {
        self.newest
    }

    /// Forgets the stream: the next counter is [`SeqVerdict::First`].
    pub fn reset(&mut self) {
        self.newest = None;
        self.run = None;
    }

    /// Judges counter `c` and moves the stream on if it is used.
    pub fn observe(&mut self, c: u16) -> SeqVerdict {
        let Some(newest) = self.newest else {
            self.newest = Some(c);
            return SeqVerdict::First;
        };
        let ahead = c.wrapping_sub(newest);
        if ahead == 1 || ahead == 2 {
            self.newest = Some(c);
            self.run = None;
            return SeqVerdict::Next { missed: ahead - 1 };
        }
        if newest.wrapping_sub(c) <= self.cfg.behind {
            // Stale datagrams neither start nor break a run: duplicates and overtaken
            // measurements come between the real ones.
            return SeqVerdict::Stale;
        }
        let run = match self.run {
            Some(r) if matches!(c.wrapping_sub(r.last), 1 | 2) => Run {
                last: c,
                len: r.len.saturating_add(1),
                gap: r.gap,
            },
            _ => Run {
                last: c,
                len: 1,
                gap: ahead <= self.cfg.max_gap,
            },
        };
        let needed = if run.gap { 2 } else { self.cfg.confirm };
        if run.len < needed {
            self.run = Some(run);
            return SeqVerdict::Off;
        }
        self.run = None;
        self.newest = Some(c);
        if run.gap {
            // The counters in between, less the run's own datagrams that arrived.
            SeqVerdict::Next {
                missed: ahead - u16::from(run.len),
            }
        } else {
            SeqVerdict::Resync { from: newest }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tracker_at(c: u16) -> SeqTracker {
        let mut t = SeqTracker::new(SeqConfig::default());
        assert_eq!(t.observe(c), SeqVerdict::First);
        t
    }

    #[test]
    fn next_and_one_lost_are_used_at_once_across_the_wrap() {
        let mut t = tracker_at(65534);
        assert_eq!(t.observe(65535), SeqVerdict::Next { missed: 0 });
        assert_eq!(t.observe(0), SeqVerdict::Next { missed: 0 });
        assert_eq!(t.observe(2), SeqVerdict::Next { missed: 1 });
        assert_eq!(t.newest(), Some(2));
    }

    #[test]
    fn duplicates_and_overtaken_are_stale_and_do_not_move_the_stream() {
        let mut t = tracker_at(10);
        assert_eq!(t.observe(12), SeqVerdict::Next { missed: 1 });
        assert_eq!(t.observe(11), SeqVerdict::Stale, "overtaken");
        assert_eq!(t.observe(12), SeqVerdict::Stale, "duplicate");
        assert_eq!(t.observe(13), SeqVerdict::Next { missed: 0 });
        // However many there are, they never move it.
        for c in 0..200u16 {
            assert_eq!(t.observe(13u16.wrapping_sub(c % 50)), SeqVerdict::Stale);
        }
        assert_eq!(t.newest(), Some(13));
    }

    #[test]
    fn one_far_counter_changes_nothing_and_the_real_next_is_used() {
        for raised in [3u16, 50, 101, 30000, 65000] {
            let mut t = tracker_at(1000);
            assert_eq!(t.observe(1000u16.wrapping_add(raised)), SeqVerdict::Off);
            assert_eq!(t.observe(1001), SeqVerdict::Next { missed: 0 }, "{raised}");
            assert_eq!(t.observe(1002), SeqVerdict::Next { missed: 0 });
        }
    }

    #[test]
    fn a_forged_next_but_one_costs_at_most_one_real_measurement() {
        let mut t = tracker_at(1000);
        assert_eq!(t.observe(1002), SeqVerdict::Next { missed: 1 }, "forged");
        assert_eq!(t.observe(1001), SeqVerdict::Stale);
        assert_eq!(t.observe(1002), SeqVerdict::Stale, "the real one");
        assert_eq!(t.observe(1003), SeqVerdict::Next { missed: 0 });
    }

    #[test]
    fn a_gap_of_lost_measurements_is_confirmed_by_the_next_datagram() {
        let mut t = tracker_at(65530);
        // 65531..65535 and 0 lost: 1 arrives (not used yet), then 2.
        assert_eq!(t.observe(1), SeqVerdict::Off);
        assert_eq!(t.observe(2), SeqVerdict::Next { missed: 6 });
        assert_eq!(t.observe(3), SeqVerdict::Next { missed: 0 });
    }

    #[test]
    fn a_restarted_counter_is_followed_after_three_datagrams() {
        // The case: the first run ended at 3003, the new controller counts from 0.
        let mut t = tracker_at(3003);
        assert_eq!(t.observe(0), SeqVerdict::Off);
        assert_eq!(t.observe(1), SeqVerdict::Off);
        assert_eq!(t.observe(2), SeqVerdict::Resync { from: 3003 });
        assert_eq!(t.observe(3), SeqVerdict::Next { missed: 0 });
        // A restart just behind the old counter (within `behind`) is stale until it passes it,
        // then simply continues.
        let mut t = tracker_at(40);
        for c in 0..=40 {
            assert_eq!(t.observe(c), SeqVerdict::Stale);
        }
        assert_eq!(t.observe(41), SeqVerdict::Next { missed: 0 });
    }

    #[test]
    fn an_interleaved_real_stream_breaks_a_forged_run() {
        // A forger sending its own counting stream between the real measurements: each real
        // one is next, each forged one off, and the forged run never grows past one.
        let mut t = tracker_at(100);
        for k in 1..50u16 {
            assert_eq!(t.observe(30000 + k), SeqVerdict::Off);
            assert_eq!(t.observe(100 + k), SeqVerdict::Next { missed: 0 });
        }
    }

    #[test]
    fn reset_starts_a_new_stream_and_config_is_checked() {
        let mut t = tracker_at(5);
        t.reset();
        assert_eq!(t.observe(60000), SeqVerdict::First);
        assert!(SeqConfig::default().validate().is_ok());
        for bad in [
            SeqConfig {
                confirm: 1,
                ..SeqConfig::default()
            },
            SeqConfig {
                behind: 0,
                ..SeqConfig::default()
            },
            SeqConfig {
                max_gap: 2,
                ..SeqConfig::default()
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }
}
