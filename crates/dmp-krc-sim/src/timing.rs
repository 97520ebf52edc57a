//! How late the simulator sent and how late it was answered, each measured from what really
//! happened rather than from the schedule.
//!
//! A real KRC sends every measurement on time; the simulator is an ordinary thread and is
//! sometimes woken late, which leaves the remote less than a cycle before the next tick and
//! shows in the KRC's miss counter as if the remote had been slow. To tell the two apart the
//! simulator keeps, per measurement, when it was due and when it actually left; an answer is
//! matched to its measurement by the reflected sequence counter, and its round trip is taken
//! from the actual send. An answer later than one cycle after its measurement left is the
//! remote's miss; a measurement sent late is the simulator's.

use dmp_rt::latency::{Histogram, LatencySummary};
use std::io;
use std::net::UdpSocket;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// `SO_TIMESTAMPNS` (and its control message `SCM_TIMESTAMPNS`) on Linux x86-64 and arm64.
#[cfg(target_os = "linux")]
const SO_TIMESTAMPNS: libc::c_int = 35;

/// Asks the kernel to stamp every datagram `socket` receives with its arrival time, so that an
/// answer's round trip ends when it reached the simulator's socket, not when the simulator's
/// thread got round to reading it. Best effort: without it, the read time is used (so also for
/// the first datagrams, since Linux switches receive stamping on a moment after it is asked).
pub fn stamp_arrivals(socket: &UdpSocket) {
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        let on: libc::c_int = 1;
        // SAFETY: a valid socket, a c_int option value that outlives the call.
        unsafe {
            libc::setsockopt(
                socket.as_raw_fd(),
                libc::SOL_SOCKET,
                SO_TIMESTAMPNS,
                (&on as *const libc::c_int).cast(),
                std::mem::size_of::<libc::c_int>() as libc::socklen_t,
            );
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = socket;
}

/// One non-blocking read of `socket`: the datagram's length and when it arrived (the kernel's
/// stamp, see [`stamp_arrivals`], else now).
pub fn recv_stamped(socket: &UdpSocket, buf: &mut [u8]) -> io::Result<(usize, Instant)> {
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        let mut iov = libc::iovec {
            iov_base: buf.as_mut_ptr().cast(),
            iov_len: buf.len(),
        };
        let mut control = [0u64; 8];
        // SAFETY: msghdr is plain data; every pointer set below outlives the recvmsg call.
        let mut msg: libc::msghdr = unsafe { std::mem::zeroed() };
        msg.msg_iov = &mut iov;
        msg.msg_iovlen = 1;
        msg.msg_control = control.as_mut_ptr().cast();
        msg.msg_controllen = std::mem::size_of_val(&control) as _;
        // SAFETY: as above.
        let n = unsafe { libc::recvmsg(socket.as_raw_fd(), &mut msg, libc::MSG_DONTWAIT) };
        if n < 0 {
            return Err(io::Error::last_os_error());
        }
        let read_at = Instant::now();
        let mut arrived = read_at;
        // SAFETY: the control messages the kernel wrote into `control`, walked with its macros.
        unsafe {
            let mut c = libc::CMSG_FIRSTHDR(&msg);
            while !c.is_null() {
                if (*c).cmsg_level == libc::SOL_SOCKET && (*c).cmsg_type == SO_TIMESTAMPNS {
                    let ts: libc::timespec = std::ptr::read_unaligned(libc::CMSG_DATA(c).cast());
                    let stamp = UNIX_EPOCH + Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32);
                    let age = SystemTime::now().duration_since(stamp).unwrap_or_default();
                    arrived = read_at.checked_sub(age).unwrap_or(read_at);
                }
                c = libc::CMSG_NXTHDR(&msg, c);
            }
        }
        Ok((n as usize, arrived))
    }
    #[cfg(not(target_os = "linux"))]
    {
        let (n, _) = socket.recv_from(buf)?;
        Ok((n, Instant::now()))
    }
}

/// Measurements remembered for matching answers: far more than any answer is late by.
const REMEMBERED: usize = 64;

#[derive(Debug, Clone, Copy)]
struct Sent {
    seq: u16,
    at: Instant,
    answered: bool,
}

/// The simulator's send and answer timing.
#[derive(Clone, Default)]
pub struct Timing {
    sent: Vec<Sent>,
    next: usize,
    round_trip: Histogram,
    send_lateness: Histogram,
    late_answers: u64,
    unanswered: u64,
    late_sends: u64,
    cycle: Duration,
}

/// What [`Timing`] found.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TimingReport {
    /// Measurement sent -> its answer in the simulator's socket (the kernel's arrival stamp),
    /// for every answered measurement.
    pub round_trip: LatencySummary,
    /// Answers that arrived more than one cycle after their measurement was sent: the
    /// remote's misses.
    pub late_answers: u64,
    /// Measurements never answered (lost either way, or not answered at all).
    pub unanswered: u64,
    /// Scheduled time -> actual send, per measurement.
    pub send_lateness: LatencySummary,
    /// Measurements sent more than a fifth of a cycle after their time: the simulator's own
    /// lateness, which shortens the remote's time to answer.
    pub late_sends: u64,
}

impl Timing {
    pub fn new(cycle: Duration) -> Timing {
        Timing {
            sent: Vec::with_capacity(REMEMBERED),
            cycle,
            ..Timing::default()
        }
    }

    /// Measurement `seq`, due at `due`, left at `at`.
    pub fn sent(&mut self, seq: u16, due: Instant, at: Instant) {
        let lateness = at.saturating_duration_since(due);
        self.send_lateness.record(lateness);
        if lateness > self.cycle / 5 {
            self.late_sends += 1;
        }
        let entry = Sent {
            seq,
            at,
            answered: false,
        };
        if self.sent.len() < REMEMBERED {
            self.sent.push(entry);
        } else {
            if !self.sent[self.next].answered {
                self.unanswered += 1;
            }
            self.sent[self.next] = entry;
        }
        self.next = (self.next + 1) % REMEMBERED;
    }

    /// An answer reflecting `refl` read at `at`; duplicates and unknown counters are ignored.
    pub fn answered(&mut self, refl: u16, at: Instant) {
        let Some(s) = self.sent.iter_mut().find(|s| s.seq == refl && !s.answered) else {
            return;
        };
        s.answered = true;
        let rt = at.saturating_duration_since(s.at);
        self.round_trip.record(rt);
        if rt > self.cycle {
            self.late_answers += 1;
        }
    }

    pub fn report(&self) -> TimingReport {
        // Measurements still waiting count as unanswered only once they are evicted.
        TimingReport {
            round_trip: self.round_trip.summary(),
            late_answers: self.late_answers,
            unanswered: self.unanswered,
            send_lateness: self.send_lateness.summary(),
            late_sends: self.late_sends,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn round_trips_are_from_the_actual_send_and_late_answers_are_the_remotes() {
        let t0 = Instant::now();
        let mut t = Timing::new(MS);
        // Sent 600 us late, answered 100 us after it left: in time for the remote.
        t.sent(1, t0, t0 + Duration::from_micros(600));
        t.answered(1, t0 + Duration::from_micros(700));
        // On time, answered 1.5 ms later: the remote's miss.
        t.sent(2, t0 + MS, t0 + MS);
        t.answered(2, t0 + MS + Duration::from_micros(1500));
        // A duplicate answer and an unknown counter change nothing.
        t.answered(2, t0 + 3 * MS);
        t.answered(99, t0 + 3 * MS);
        let r = t.report();
        assert_eq!(r.round_trip.count, 2);
        assert_eq!(r.round_trip.max_us, 1500.0);
        assert_eq!(r.late_answers, 1);
        assert_eq!(r.late_sends, 1);
        assert_eq!(r.send_lateness.max_us, 600.0);
    }

    #[test]
    fn a_measurement_never_answered_counts_once_it_is_forgotten() {
        let t0 = Instant::now();
        let mut t = Timing::new(MS);
        for k in 0..(REMEMBERED as u16 + 10) {
            let at = t0 + MS * u32::from(k);
            t.sent(k, at, at);
            if k != 5 {
                t.answered(k, at + Duration::from_micros(50));
            }
        }
        let r = t.report();
        assert_eq!(r.unanswered, 1);
        assert_eq!(r.late_answers, 0);
        assert_eq!(r.round_trip.count, REMEMBERED as u64 + 9);
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn arrival_is_the_kernels_stamp_not_the_read_time() {
        let a = UdpSocket::bind("127.0.0.1:0").unwrap();
        let b = UdpSocket::bind("127.0.0.1:0").unwrap();
        a.set_nonblocking(true).unwrap();
        stamp_arrivals(&a);
        let mut buf = [0u8; 16];
        // The kernel turns receive stamping on for the whole system a moment after the first
        // socket asks (deferred work); until then it stamps a datagram when it is read. So:
        // a few tries, each sent only after a pause.
        let mut waited = Duration::ZERO;
        for _ in 0..5 {
            std::thread::sleep(Duration::from_millis(100));
            let sent = Instant::now();
            b.send_to(b"answer", a.local_addr().unwrap()).unwrap();
            std::thread::sleep(Duration::from_millis(30));
            let (n, arrived) = recv_stamped(&a, &mut buf).unwrap();
            let read = Instant::now();
            assert_eq!(&buf[..n], b"answer");
            assert!(arrived + Duration::from_millis(5) >= sent);
            waited = read - arrived;
            if waited >= Duration::from_millis(25) {
                break;
            }
        }
        // Arrived right after the send, read 30 ms later.
        assert!(waited >= Duration::from_millis(25), "{waited:?}");
        assert_eq!(
            recv_stamped(&a, &mut buf).unwrap_err().kind(),
            io::ErrorKind::WouldBlock
        );
    }

    #[test]
    fn sequence_counters_wrap() {
        let t0 = Instant::now();
        let mut t = Timing::new(MS);
        t.sent(65535, t0, t0);
        t.sent(0, t0 + MS, t0 + MS);
        t.answered(0, t0 + MS + Duration::from_micros(30));
        t.answered(65535, t0 + Duration::from_micros(900));
        let r = t.report();
        assert_eq!(r.round_trip.count, 2);
        assert_eq!(r.late_answers, 0);
    }
}
