//! CPU time of the PostgreSQL server a run is against, read from `/proc`: the postmaster and
//! its children (every backend, the replica's listener, the WAL writer, the checkpointer).
//! The server shares the two cores with the service and its clients, so a plan's cost on
//! PostgreSQL is the benchmark process's CPU plus this. (A backend that exits within a load
//! level takes its share with it; the pool's connections live through the run.)

use std::sync::atomic::{AtomicI32, Ordering};

/// The postmaster's pid while a PostgreSQL run is on; 0 otherwise.
static POSTMASTER: AtomicI32 = AtomicI32::new(0);

/// The postmaster of a server backend (its parent).
pub fn postmaster_of(backend: i32) -> Option<i32> {
    stat(backend).map(|(ppid, _)| ppid)
}

/// Count this server's processes from now on; `None` counts none.
pub fn watch(postmaster: Option<i32>) {
    POSTMASTER.store(postmaster.unwrap_or(0), Ordering::Relaxed);
}

/// Parent pid and user + system CPU ticks of `pid`.
fn stat(pid: i32) -> Option<(i32, u64)> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // After the command name (in parentheses, which may hold spaces): state, ppid, ... with
    // utime and stime the 12th and 13th fields from there.
    let f: Vec<&str> = s[s.rfind(')')? + 1..].split_whitespace().collect();
    let ppid = f.get(1)?.parse().ok()?;
    let ticks = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
    Some((ppid, ticks))
}

/// CPU seconds the watched server has used so far (0 when none is watched).
pub fn seconds() -> f64 {
    let postmaster = POSTMASTER.load(Ordering::Relaxed);
    if postmaster == 0 {
        return 0.0;
    }
    let mut ticks = stat(postmaster).map_or(0, |(_, t)| t);
    if let Ok(dir) = std::fs::read_dir("/proc") {
        for entry in dir.flatten() {
            let Some(pid) = entry.file_name().to_str().and_then(|s| s.parse().ok()) else {
                continue;
            };
            if let Some((ppid, t)) = stat(pid) {
                if ppid == postmaster {
                    ticks += t;
                }
            }
        }
    }
    // SAFETY: sysconf reads a constant of the system.
    let per_second = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    ticks as f64 / per_second
}
