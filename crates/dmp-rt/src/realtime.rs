//! Real-time scheduling for the loop thread: SCHED_FIFO priority and CPU pinning, the two
//! settings that decide whether a 1 ms cycle is answered in time on a loaded PC. Best
//! effort: without the right (root, or `rtprio` in limits.conf) the call fails and the
//! bridge runs on at normal priority, saying so.

use serde::{Deserialize, Serialize};

/// How the loop thread is scheduled.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RealtimeConfig {
    /// SCHED_FIFO priority 1-99 (`None`: the normal scheduler).
    pub fifo_priority: Option<i32>,
    /// Pin the thread to this CPU (`None`: anywhere).
    pub cpu: Option<usize>,
    /// Busy-wait this many microseconds before each datagram is due instead of being woken
    /// for it (see [`super::wait`]); 0 blocks until it arrives. Only with `fifo_priority`:
    /// at normal priority the scheduler takes the CPU from a thread that spins, and the
    /// benchmark missed 16 % of 1 ms cycles that way (README, "Bridge benchmark").
    pub spin_us: u32,
}

impl RealtimeConfig {
    /// The busy-wait to use: [`RealtimeConfig::spin_us`] with SCHED_FIFO, else none.
    pub fn spin(&self) -> std::time::Duration {
        match self.fifo_priority {
            Some(_) => std::time::Duration::from_micros(u64::from(self.spin_us)),
            None => std::time::Duration::ZERO,
        }
    }
}

/// Applies `cfg` to the calling thread, `who` (e.g. "the FRI loop") saying whose it is in the
/// warning when it cannot; returns the spin that thread may use: zero unless SCHED_FIFO was
/// applied (see [`RealtimeConfig::spin_us`]).
pub fn enter(cfg: &RealtimeConfig, who: &str) -> std::time::Duration {
    match apply(cfg) {
        Ok(()) => cfg.spin(),
        Err(e) => {
            tracing::warn!(error = %e, "{who} runs without real-time scheduling");
            eprintln!(
                "warning: {who} runs without real-time scheduling (and without spinning): {e}"
            );
            std::time::Duration::ZERO
        }
    }
}

/// Applies `cfg` to the calling thread. Returns what could not be applied.
pub fn apply(cfg: &RealtimeConfig) -> Result<(), String> {
    let mut errors = Vec::new();
    #[cfg(target_os = "linux")]
    {
        if let Some(cpu) = cfg.cpu {
            // SAFETY: cpu_set_t is plain data; CPU_SET writes inside it; pid 0 is this thread.
            let rc = unsafe {
                let mut set: libc::cpu_set_t = std::mem::zeroed();
                libc::CPU_SET(cpu, &mut set);
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
            };
            if rc != 0 {
                errors.push(format!(
                    "pinning to CPU {cpu}: {}",
                    std::io::Error::last_os_error()
                ));
            }
        }
        if let Some(p) = cfg.fifo_priority {
            let param = libc::sched_param {
                sched_priority: p.clamp(1, 99),
            };
            // SAFETY: param outlives the call; pid 0 is this thread.
            let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
            if rc != 0 {
                errors.push(format!(
                    "SCHED_FIFO {p}: {}",
                    std::io::Error::last_os_error()
                ));
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    if cfg.fifo_priority.is_some() || cfg.cpu.is_some() {
        errors.push("real-time scheduling is only implemented for Linux".into());
    }
    if errors.is_empty() {
        Ok(())
    } else {
        Err(errors.join("; "))
    }
}
