//! Waiting for the next datagram of a periodic link: block until shortly before it is due,
//! then spin.
//!
//! Why: a thread blocked in `recv_from` is woken by the kernel when the datagram arrives, and
//! on a virtual machine (or a PC in a deep idle state) that wake-up alone can take longer than
//! a 1 ms cycle. A thread that is already running when the datagram arrives sees it at once.
//! So the wait is in two parts: a blocking wait for readability (`ppoll`, whose timeout is a
//! high-resolution timer, unlike a socket's read timeout, which the kernel rounds to its tick)
//! until `spin` before the datagram is due, then non-blocking reads in a busy loop. A datagram
//! that comes early ends the blocking part as it would have ended `recv_from`; one that comes
//! late costs only CPU. With `spin` zero the wait is a plain blocking wait with a precise
//! timeout. The CPU it burns is at most `spin` per cycle, on the core the loop is pinned to.

use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

/// When the next datagram is expected and how long before that to start spinning.
#[derive(Debug, Clone, Copy)]
pub struct Expect {
    /// Spin from here on (`None`: block until `give_up`).
    pub spin_from: Option<Instant>,
    /// Stop waiting here and report [`io::ErrorKind::TimedOut`].
    pub give_up: Instant,
}

impl Expect {
    /// Expecting a datagram at `due`, spinning `spin` before it, giving up at `give_up`.
    pub fn at(due: Option<Instant>, spin: Duration, give_up: Instant) -> Expect {
        let spin_from = match due {
            Some(due) if !spin.is_zero() => Some(due.checked_sub(spin).unwrap_or(due)),
            _ => None,
        };
        Expect { spin_from, give_up }
    }
}

/// When the next datagram of a periodic sender is due, from the arrivals so far.
///
/// An arrival time is the sender's clock plus however late this thread was to see it. So an
/// arrival earlier than expected moves the estimate at once (it cannot be early through our
/// own lateness), and a later one only by a sixteenth of the difference: one late wake-up
/// does not make the next spin start late, which would make the next datagram come during
/// the blocking part, be seen late again, and so on; a sender whose clock runs slower than
/// the stated cycle is still followed within some tens of cycles. More than a cycle late is
/// a lost sync (a gap in the stream) and starts afresh.
#[derive(Debug, Clone, Copy, Default)]
pub struct Cadence {
    due: Option<Instant>,
}

impl Cadence {
    /// The time the next datagram is expected (`None` before the first).
    pub fn next_due(&self) -> Option<Instant> {
        self.due
    }

    /// Books an arrival at `at` from a sender with period `cycle`.
    pub fn arrived(&mut self, at: Instant, cycle: Duration) {
        let expected = match self.due {
            Some(due) if at > due && at - due <= cycle => due + (at - due) / 16,
            _ => at,
        };
        self.due = Some(expected + cycle);
    }
}

/// Times a spinning wait was not run. While a thread spins, two looks at the socket are
/// a fraction of a microsecond apart; a longer gap is time the CPU was taken from it: an
/// interrupt, a thread of higher priority or, on a virtual machine, the hypervisor running
/// something else. No setting inside the process can shorten such a gap, so the benchmark
/// reports them next to the missed cycles.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stalls {
    /// Gaps longer than [`Stalls::THRESHOLD`].
    pub count: u64,
    /// The longest gap seen (any length).
    pub longest: Duration,
}

impl Stalls {
    /// A gap counts from here: a fifth of a 1 ms cycle, the answer latency the bridge aims at.
    pub const THRESHOLD: Duration = Duration::from_micros(200);

    pub fn record(&mut self, gap: Duration) {
        if gap > Self::THRESHOLD {
            self.count += 1;
        }
        self.longest = self.longest.max(gap);
    }
}

/// Receives one datagram from `socket`, which must be non-blocking, as [`Expect`] says;
/// gaps while spinning go to `stalls`.
pub fn recv_from(
    socket: &UdpSocket,
    buf: &mut [u8],
    expect: Expect,
    stalls: &mut Stalls,
) -> io::Result<(usize, SocketAddr)> {
    wait_for(socket, expect, stalls, || socket.recv_from(buf))
}

/// [`recv_from`] with any non-blocking read of `socket` (`attempt`, which reports
/// `WouldBlock` while nothing is there).
pub fn wait_for<T>(
    socket: &UdpSocket,
    expect: Expect,
    stalls: &mut Stalls,
    mut attempt: impl FnMut() -> io::Result<T>,
) -> io::Result<T> {
    let mut spun: Option<Instant> = None;
    loop {
        match attempt() {
            Ok(got) => return Ok(got),
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {}
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        }
        let now = Instant::now();
        if now >= expect.give_up {
            return Err(io::ErrorKind::TimedOut.into());
        }
        match expect.spin_from {
            Some(from) if now >= from => {
                if let Some(before) = spun {
                    stalls.record(now - before);
                }
                spun = Some(now);
                std::hint::spin_loop();
            }
            Some(from) => readable(socket, from.min(expect.give_up) - now)?,
            None => readable(socket, expect.give_up - now)?,
        }
    }
}

/// Blocks until `socket` is readable or `timeout` has passed (whichever first).
pub fn readable(socket: &UdpSocket, timeout: Duration) -> io::Result<()> {
    #[cfg(unix)]
    {
        use std::os::fd::AsRawFd;
        let mut fd = libc::pollfd {
            fd: socket.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ts = libc::timespec {
            tv_sec: timeout.as_secs() as libc::time_t,
            tv_nsec: timeout.subsec_nanos() as libc::c_long,
        };
        // SAFETY: one valid pollfd and a timespec that outlive the call; no signal mask.
        let rc = unsafe { libc::ppoll(&mut fd, 1, &ts, std::ptr::null()) };
        if rc < 0 {
            let e = io::Error::last_os_error();
            if e.kind() != io::ErrorKind::Interrupted {
                return Err(e);
            }
        }
        Ok(())
    }
    #[cfg(not(unix))]
    {
        let _ = socket;
        std::thread::sleep(timeout.min(Duration::from_micros(50)));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair() -> (UdpSocket, UdpSocket) {
        let a = UdpSocket::bind("127.0.0.1:0").unwrap();
        let b = UdpSocket::bind("127.0.0.1:0").unwrap();
        a.set_nonblocking(true).unwrap();
        (a, b)
    }

    #[test]
    fn gives_up_at_the_deadline_without_a_datagram() {
        let (a, _b) = pair();
        let start = Instant::now();
        let give_up = start + Duration::from_millis(20);
        let mut buf = [0u8; 16];
        for expect in [
            Expect::at(None, Duration::ZERO, give_up),
            Expect::at(
                Some(start + Duration::from_millis(10)),
                Duration::from_millis(5),
                give_up,
            ),
        ] {
            let e = recv_from(&a, &mut buf, expect, &mut Stalls::default()).unwrap_err();
            assert_eq!(e.kind(), io::ErrorKind::TimedOut);
            assert!(Instant::now() >= give_up);
        }
    }

    #[test]
    fn a_datagram_ends_the_wait_whether_blocking_or_spinning() {
        let (a, b) = pair();
        let to = a.local_addr().unwrap();
        let mut buf = [0u8; 16];
        let far = Instant::now() + Duration::from_secs(5);
        // Blocking part: the datagram comes long before the spin would start.
        let sender = std::thread::spawn({
            let b = b.try_clone().unwrap();
            move || {
                std::thread::sleep(Duration::from_millis(20));
                b.send_to(b"early", to).unwrap();
            }
        });
        let (n, from) = recv_from(
            &a,
            &mut buf,
            Expect::at(Some(far), Duration::ZERO, far),
            &mut Stalls::default(),
        )
        .unwrap();
        sender.join().unwrap();
        assert_eq!(&buf[..n], b"early");
        assert_eq!(from, b.local_addr().unwrap());
        // Spinning part: already past the spin start.
        b.send_to(b"late", to).unwrap();
        let now = Instant::now();
        let (n, _) = recv_from(
            &a,
            &mut buf,
            Expect::at(Some(now), Duration::from_millis(1), far),
            &mut Stalls::default(),
        )
        .unwrap();
        assert_eq!(&buf[..n], b"late");
    }

    #[test]
    fn stalls_count_gaps_over_the_threshold_and_keep_the_longest() {
        let mut s = Stalls::default();
        s.record(Duration::from_micros(5));
        s.record(Stalls::THRESHOLD);
        assert_eq!(s.count, 0);
        s.record(Duration::from_micros(450));
        s.record(Duration::from_micros(300));
        assert_eq!(s.count, 2);
        assert_eq!(s.longest, Duration::from_micros(450));
    }

    #[test]
    fn a_spinning_wait_measures_the_gaps_between_its_looks() {
        let (a, _b) = pair();
        let mut buf = [0u8; 16];
        let mut stalls = Stalls::default();
        let now = Instant::now();
        let _ = recv_from(
            &a,
            &mut buf,
            Expect::at(
                Some(now),
                Duration::from_millis(1),
                now + Duration::from_millis(30),
            ),
            &mut stalls,
        );
        // 30 ms of spinning: thousands of looks, each gap far shorter than the whole wait
        // (whether any is a stall depends on the machine's load).
        assert!(stalls.longest > Duration::ZERO);
        assert!(stalls.longest < Duration::from_millis(30));
    }

    #[test]
    fn cadence_follows_early_arrivals_at_once_and_late_ones_slowly() {
        let ms = Duration::from_millis(1);
        let t0 = Instant::now();
        let mut c = Cadence::default();
        assert_eq!(c.next_due(), None);
        c.arrived(t0, ms);
        assert_eq!(c.next_due(), Some(t0 + ms));
        // Seen 320 us late: the next is expected 20 us later than on time, not 320 us.
        c.arrived(t0 + ms + Duration::from_micros(320), ms);
        assert_eq!(c.next_due(), Some(t0 + 2 * ms + Duration::from_micros(20)));
        // On time again: the estimate snaps back.
        c.arrived(t0 + 2 * ms, ms);
        assert_eq!(c.next_due(), Some(t0 + 3 * ms));
        // A sender 10 us slower per cycle is followed: the estimate lags it by a bounded amount.
        let slow = Duration::from_micros(1010);
        let mut at = t0 + 3 * ms;
        for _ in 0..200 {
            c.arrived(at, ms);
            at += slow;
        }
        let lag = at - c.next_due().unwrap() - (slow - ms);
        assert!(lag <= Duration::from_micros(200), "{lag:?}");
        // A gap of several cycles resyncs.
        let later = at + 5 * ms;
        c.arrived(later, ms);
        assert_eq!(c.next_due(), Some(later + ms));
    }

    #[test]
    fn spin_start_is_the_due_time_less_the_spin() {
        let now = Instant::now();
        let due = now + Duration::from_millis(1);
        let e = Expect::at(
            Some(due),
            Duration::from_micros(300),
            now + Duration::from_secs(1),
        );
        assert_eq!(e.spin_from, Some(due - Duration::from_micros(300)));
        assert_eq!(Expect::at(Some(due), Duration::ZERO, due).spin_from, None);
        assert_eq!(
            Expect::at(None, Duration::from_micros(300), due).spin_from,
            None
        );
    }
}
