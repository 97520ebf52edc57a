//! One FRI session as the remote side sees it: which controller it answers (the peer lock),
//! whether each measurement is new (the KRC's counter) and believable (plausibility), and when
//! the session begins and ends. Pure: it is handed the sender's address and the decoded
//! measurement, and says what to do with it; the loop ([`super::rt`]) owns the socket and
//! [`super::remote::Remote`] what is commanded.
//!
//! ## The life of a session
//!
//! - **Begins** with the first measurement from an acceptable sender while none is running:
//!   from the configured KRC address ([`SessionConfig::krc`]), or else from anyone, and that
//!   sender is then the only one answered until the session ends.
//! - **Ends** when the KRC falls silent for longer than the watchdog
//!   ([`super::StreamConfig::missing_cycles_abort`] cycles: [`Session::end_silent`]), or at
//!   `friClose`: [`CLOSE_AFTER_OFF`] plausible measurements in OFF in a row after the session
//!   was open (so that one flipped state bit does not end it).
//! - **Begins again** without a restart of the bridge: after an end, with the next
//!   measurement (from whoever is acceptable then); and within a session, when the KRC's
//!   counter restarts, as [`SeqTracker`] confirms it ([`End::Restarted`]), which takes a few
//!   cycles. A session begins only with a plausible measurement: nothing is locked or
//!   answered on a fault.
//!
//! ## Every datagram
//!
//! 1. From anyone but the peer: [`Admission::Foreign`]: not read, not answered, counted (and
//!    the last such sender kept for the log). It never changes what is sent to the KRC.
//! 2. The counter ([`SeqTracker`]): stale: [`Hold::Stale`], answered with the command
//!    unchanged; off the stream: [`Hold::OffStream`], not answered (an answer reflecting a
//!    counter that is not believed is no answer to the KRC).
//! 3. Plausibility ([`Plausibility`]): a measurement that cannot be true is a fault,
//!    [`Hold::Implausible`], answered unchanged and never mirrored into a command.
//! 4. Otherwise [`Admission::Fresh`]: used.
//!
//! The state machine (no session, or a session with one peer) is what the command side builds
//! on: it sees only fresh, plausible measurements of the one controller, is told which is a
//! session's first ([`Admission::Fresh`]) and when a session ended ([`Session::take_end`]), and
//! stops whatever belonged to it then.

use dmp_core::kinematics::JointLimits;
use dmp_fri::{
    FriState, Implausible, Measurement, Plausibility, PlausibilityConfig, Quality, SeqConfig,
    SeqTracker, SeqVerdict,
};
pub use dmp_wire::{LinkState, LinkStats};
use serde::{Deserialize, Serialize};
use std::net::{IpAddr, SocketAddr};
use std::str::FromStr;

/// Plausible measurements in OFF in a row that are `friClose`.
pub const CLOSE_AFTER_OFF: u8 = 3;

/// The KRC's address: an IP address, with or without the port it sends from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PeerAddress {
    pub ip: IpAddr,
    /// `None`: any port of that address.
    pub port: Option<u16>,
}

impl PeerAddress {
    pub fn matches(&self, a: SocketAddr) -> bool {
        a.ip() == self.ip && self.port.is_none_or(|p| p == a.port())
    }
}

impl FromStr for PeerAddress {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if let Ok(a) = s.parse::<SocketAddr>() {
            return Ok(PeerAddress {
                ip: a.ip(),
                port: Some(a.port()),
            });
        }
        s.parse::<IpAddr>()
            .map(|ip| PeerAddress { ip, port: None })
            .map_err(|_| format!("{s:?} is not an IP address or IP:port"))
    }
}

impl std::fmt::Display for PeerAddress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.port {
            Some(p) => write!(f, "{}", SocketAddr::new(self.ip, p)),
            None => write!(f, "{}", self.ip),
        }
    }
}

impl Serialize for PeerAddress {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for PeerAddress {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// How sessions are kept.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SessionConfig {
    /// The KRC's address (`"192.168.0.20"` or `"192.168.0.20:49938"`). Without it, the first
    /// sender of each session is answered until the session ends: set it on a network others
    /// can send on.
    pub krc: Option<PeerAddress>,
    pub sequence: SeqConfig,
    pub plausibility: PlausibilityConfig,
}

impl SessionConfig {
    pub fn validate(&self) -> Result<(), &'static str> {
        self.sequence.validate()?;
        self.plausibility.validate()
    }
}

/// Why a session ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// No measurement for longer than the watchdog.
    Silent,
    /// `friClose`: the KRC went to OFF.
    Closed,
    /// The KRC's counter restarted (a restarted controller): a new session follows.
    Restarted { from: u16 },
}

/// Why a measurement is not used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Hold {
    /// A duplicate or overtaken.
    Stale,
    /// Its counter is off the stream (not yet confirmed).
    OffStream,
    /// It cannot be true.
    Implausible(Implausible),
}

/// What to do with one datagram.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Admission {
    /// From someone other than the peer: do not read or answer it.
    Foreign,
    /// Do not use it: answer a stale or implausible one with the command unchanged (if this
    /// session has one), an off-stream one not at all.
    Hold(Hold),
    /// Use it: `missed` measurements before it never arrived; `first` when it is the session's
    /// first.
    Fresh { missed: u16, first: bool },
}

/// The session state of the remote side: no session (`peer` none) or one with `peer`.
#[derive(Debug, Clone)]
pub struct Session {
    cfg: SessionConfig,
    peer: Option<SocketAddr>,
    seq: SeqTracker,
    plausibility: Plausibility,
    /// The newest fresh measurement's state and quality.
    state: FriState,
    quality: Quality,
    /// MON or CMD was seen in this session: OFF after it is `friClose`.
    opened: bool,
    off_in_a_row: u8,
    /// A session ended and the owner has not yet been told ([`Session::take_end`]).
    ended: Option<End>,
    last_foreign: Option<SocketAddr>,
    pub stats: LinkStats,
}

impl Session {
    /// A session keeper checking measurements against `limits` (the safety guard's).
    pub fn new(cfg: SessionConfig, limits: JointLimits) -> Session {
        Session {
            seq: SeqTracker::new(cfg.sequence),
            plausibility: Plausibility::new(cfg.plausibility, limits),
            cfg,
            peer: None,
            state: FriState::Off,
            quality: Quality::Unacceptable,
            opened: false,
            off_in_a_row: 0,
            ended: None,
            last_foreign: None,
            stats: LinkStats::default(),
        }
    }

    /// The sender answered in this session.
    pub fn peer(&self) -> Option<SocketAddr> {
        self.peer
    }

    /// The last sender that was refused, if any.
    pub fn last_foreign(&self) -> Option<SocketAddr> {
        self.last_foreign
    }

    /// Is a session running?
    pub fn live(&self) -> bool {
        self.peer.is_some()
    }

    /// The link's state: none, or the newest fresh measurement's.
    pub fn state(&self) -> LinkState {
        if self.live() {
            self.state.into()
        } else {
            LinkState::NoMeasurements
        }
    }

    /// The newest fresh measurement's quality, while a session runs.
    pub fn quality(&self) -> Option<Quality> {
        self.live().then_some(self.quality)
    }

    /// Should a datagram from `from` be read at all? Counts the refusals, so that the loop
    /// does not even decode what others send.
    pub fn screen(&mut self, from: SocketAddr) -> bool {
        let ok = match (self.peer, self.cfg.krc) {
            (Some(p), _) => p == from,
            (None, Some(k)) => k.matches(from),
            (None, None) => true,
        };
        if !ok {
            self.stats.foreign += 1;
            self.last_foreign = Some(from);
        }
        ok
    }

    /// A datagram that was not a measurement.
    pub fn rejected(&mut self) {
        self.stats.rejected += 1;
    }

    /// Judges measurement `m` from `from`.
    pub fn admit(&mut self, from: SocketAddr, m: &Measurement) -> Admission {
        if !self.screen(from) {
            return Admission::Foreign;
        }
        self.stats.measurements += 1;
        let missed = match self.seq.observe(m.seq.send) {
            SeqVerdict::Stale => {
                self.stats.stale += 1;
                return Admission::Hold(Hold::Stale);
            }
            SeqVerdict::Off => {
                self.stats.off_stream += 1;
                return Admission::Hold(Hold::OffStream);
            }
            SeqVerdict::First => 0,
            SeqVerdict::Next { missed } => missed,
            SeqVerdict::Resync { from } => {
                // The tracker follows the new stream; everything else of the old session goes.
                self.end(End::Restarted { from });
                self.stats.resyncs += 1;
                0
            }
        };
        if let Err(e) = self.plausibility.check(m) {
            self.stats.implausible += 1;
            if self.peer.is_none() {
                // Nothing begins with a fault: the next measurement is a first one again.
                self.seq.reset();
            }
            return Admission::Hold(Hold::Implausible(e));
        }
        let first = self.peer.is_none();
        if first {
            self.peer = Some(from);
            self.stats.sessions += 1;
        }
        self.stats.missed += u64::from(missed);
        self.state = m.state;
        self.quality = m.quality;
        if self.closes(m.state) {
            self.end(End::Closed);
        }
        Admission::Fresh { missed, first }
    }

    /// The watchdog: no measurement for longer than allowed. Ends a running session.
    pub fn end_silent(&mut self) {
        if self.live() {
            self.end(End::Silent);
        }
        self.seq.reset();
    }

    /// A receive timeout of the loop (counted).
    pub fn timed_out(&mut self) {
        self.stats.timeouts += 1;
    }

    /// The end of a session since the last call, if one ended: the owner stops whatever
    /// belonged to it.
    pub fn take_end(&mut self) -> Option<End> {
        self.ended.take()
    }

    fn end(&mut self, why: End) {
        self.peer = None;
        self.plausibility.reset();
        if !matches!(why, End::Restarted { .. }) {
            self.seq.reset();
        }
        self.opened = false;
        self.off_in_a_row = 0;
        self.ended = Some(why);
    }

    /// Books the state of a fresh measurement; true when it closes the session.
    fn closes(&mut self, s: FriState) -> bool {
        if s != FriState::Off {
            self.opened = true;
            self.off_in_a_row = 0;
            return false;
        }
        if self.opened {
            self.off_in_a_row += 1;
        }
        self.opened && self.off_in_a_row >= CLOSE_AFTER_OFF
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HOME: [f64; 7] = [0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0];

    fn addr(port: u16) -> SocketAddr {
        SocketAddr::from(([127, 0, 0, 1], port))
    }

    fn msr(seq: u16, state: FriState, q: [f64; 7]) -> Measurement {
        Measurement::holding(seq, state, &q, 0.002)
    }

    fn session() -> Session {
        Session::new(SessionConfig::default(), JointLimits::default())
    }

    /// Screens and admits, as the loop does.
    fn offer(s: &mut Session, from: SocketAddr, m: &Measurement) -> Admission {
        if !s.screen(from) {
            return Admission::Foreign;
        }
        s.admit(from, m)
    }

    const NEXT: Admission = Admission::Fresh {
        missed: 0,
        first: false,
    };
    const FIRST: Admission = Admission::Fresh {
        missed: 0,
        first: true,
    };

    #[test]
    fn the_first_sender_is_locked_and_everyone_else_dropped() {
        let (krc, spoofer) = (addr(4000), addr(5000));
        let mut s = session();
        assert_eq!(s.state(), LinkState::NoMeasurements);
        assert_eq!(s.quality(), None);
        assert_eq!(offer(&mut s, krc, &msr(10, FriState::Mon, HOME)), FIRST);
        assert_eq!((s.peer(), s.state()), (Some(krc), LinkState::Monitor));
        assert_eq!(s.quality(), Some(Quality::Perfect));
        // A replay with a counter raised by 30000 and a pose 0.3 rad away, from elsewhere.
        let mut q = HOME;
        q[0] += 0.3;
        for k in 0..100 {
            let forged = msr(30011 + k, FriState::Mon, q);
            assert_eq!(offer(&mut s, spoofer, &forged), Admission::Foreign);
        }
        assert_eq!((s.stats.foreign, s.last_foreign()), (100, Some(spoofer)));
        // The real stream goes on as if nothing had come.
        assert_eq!(offer(&mut s, krc, &msr(11, FriState::Mon, HOME)), NEXT);
        assert_eq!(s.stats.stale + s.stats.off_stream + s.stats.implausible, 0);
        assert_eq!((s.stats.measurements, s.stats.sessions), (2, 1));
        // admit alone refuses and counts the same.
        assert_eq!(
            s.admit(spoofer, &msr(12, FriState::Mon, HOME)),
            Admission::Foreign
        );
        assert_eq!(s.stats.foreign, 101);
    }

    #[test]
    fn a_configured_krc_is_the_only_sender_ever_answered() {
        let krc = addr(4000);
        let mut s = Session::new(
            SessionConfig {
                krc: Some("127.0.0.1:4000".parse().unwrap()),
                ..SessionConfig::default()
            },
            JointLimits::default(),
        );
        // Before any session, a spoofer cannot take the lock.
        assert_eq!(
            offer(&mut s, addr(5000), &msr(1, FriState::Mon, HOME)),
            Admission::Foreign
        );
        assert!(!s.live());
        assert_eq!(offer(&mut s, krc, &msr(7, FriState::Mon, HOME)), FIRST);
        // By address only, any port.
        let any_port: PeerAddress = "127.0.0.1".parse().unwrap();
        assert!(any_port.matches(addr(1)) && !any_port.matches("10.0.0.1:1".parse().unwrap()));
        assert!("krc.local".parse::<PeerAddress>().is_err());
        assert_eq!(any_port.to_string(), "127.0.0.1");
        let json = serde_json::to_string(&Some(any_port)).unwrap();
        assert_eq!(
            serde_json::from_str::<Option<PeerAddress>>(&json).unwrap(),
            Some(any_port)
        );
    }

    #[test]
    fn silence_ends_the_session_and_frees_the_lock() {
        let mut s = session();
        offer(&mut s, addr(4000), &msr(3003, FriState::Cmd, HOME));
        s.end_silent();
        assert_eq!(s.take_end(), Some(End::Silent));
        s.end_silent();
        assert_eq!(s.take_end(), None, "ends once");
        assert_eq!(s.state(), LinkState::NoMeasurements);
        // The restarted controller, from a new port, counting from 0: a new session at once.
        assert_eq!(
            offer(&mut s, addr(4001), &msr(0, FriState::Off, HOME)),
            FIRST
        );
        assert_eq!(s.stats.sessions, 2);
    }

    #[test]
    fn a_restarted_counter_is_a_new_session_within_three_cycles() {
        let krc = addr(4000);
        let mut s = session();
        for k in 0..20 {
            offer(&mut s, krc, &msr(3000 + k, FriState::Cmd, HOME));
        }
        for k in 0..2 {
            assert_eq!(
                offer(&mut s, krc, &msr(k, FriState::Mon, HOME)),
                Admission::Hold(Hold::OffStream)
            );
            assert_eq!(s.take_end(), None);
        }
        assert_eq!(offer(&mut s, krc, &msr(2, FriState::Mon, HOME)), FIRST);
        assert_eq!(s.take_end(), Some(End::Restarted { from: 3019 }));
        assert_eq!((s.stats.sessions, s.stats.resyncs), (2, 1));
        assert_eq!((s.peer(), s.state()), (Some(krc), LinkState::Monitor));
        assert_eq!(offer(&mut s, krc, &msr(3, FriState::Mon, HOME)), NEXT);
    }

    #[test]
    fn implausible_measurements_are_held_and_the_stream_goes_on() {
        let krc = addr(4000);
        let mut s = session();
        offer(&mut s, krc, &msr(1, FriState::Cmd, HOME));
        let mut q = HOME;
        q[3] += 0.2;
        let a = offer(&mut s, krc, &msr(2, FriState::Cmd, q));
        assert!(
            matches!(
                a,
                Admission::Hold(Hold::Implausible(Implausible::Jump { joint: 4, .. }))
            ),
            "{a:?}"
        );
        // The implausible one arrived: not missed.
        assert_eq!(offer(&mut s, krc, &msr(3, FriState::Cmd, HOME)), NEXT);
        assert_eq!((s.stats.implausible, s.stats.missed), (1, 0));
        assert_eq!(s.take_end(), None);
        // A first measurement out of range begins nothing and locks nobody.
        let mut s = session();
        let mut out = HOME;
        out[1] = 2.5;
        assert!(matches!(
            offer(&mut s, krc, &msr(1, FriState::Mon, out)),
            Admission::Hold(Hold::Implausible(_))
        ));
        assert!(!s.live());
        assert_eq!(s.stats.sessions, 0);
        assert_eq!(
            offer(&mut s, addr(4001), &msr(2, FriState::Mon, HOME)),
            FIRST
        );
    }

    #[test]
    fn fri_close_is_three_measurements_in_off_after_the_session_opened() {
        let krc = addr(4000);
        let mut s = session();
        // OFF before friOpen does not close anything.
        for k in 0..5 {
            offer(&mut s, krc, &msr(k, FriState::Off, HOME));
        }
        assert!(s.live());
        offer(&mut s, krc, &msr(5, FriState::Mon, HOME));
        // One OFF (a flipped bit of MON) does not close it.
        offer(&mut s, krc, &msr(6, FriState::Off, HOME));
        offer(&mut s, krc, &msr(7, FriState::Mon, HOME));
        offer(&mut s, krc, &msr(8, FriState::Off, HOME));
        offer(&mut s, krc, &msr(9, FriState::Off, HOME));
        assert!(s.live());
        assert_eq!(s.take_end(), None);
        // The third is used (mirrored), and ends the session.
        assert_eq!(offer(&mut s, krc, &msr(10, FriState::Off, HOME)), NEXT);
        assert_eq!(s.take_end(), Some(End::Closed));
        assert!(!s.live());
        // Anyone may begin the next.
        assert_eq!(
            offer(&mut s, addr(4002), &msr(0, FriState::Mon, HOME)),
            FIRST
        );
    }

    #[test]
    fn stale_and_off_stream_are_held_and_counted() {
        let krc = addr(4000);
        let mut s = session();
        offer(&mut s, krc, &msr(100, FriState::Mon, HOME));
        assert_eq!(
            offer(&mut s, krc, &msr(100, FriState::Mon, HOME)),
            Admission::Hold(Hold::Stale)
        );
        assert_eq!(
            offer(&mut s, krc, &msr(9000, FriState::Mon, HOME)),
            Admission::Hold(Hold::OffStream)
        );
        assert_eq!(
            offer(&mut s, krc, &msr(102, FriState::Mon, HOME)),
            Admission::Fresh {
                missed: 1,
                first: false
            }
        );
        let st = s.stats;
        assert_eq!(
            (st.stale, st.off_stream, st.missed, st.measurements),
            (1, 1, 1, 4)
        );
    }
}
