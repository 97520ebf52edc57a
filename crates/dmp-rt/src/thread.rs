//! Stopping a loop thread: the loop polls a flag once a cycle; its owner raises the flag and
//! waits for the thread to end, when asked to stop and again when dropped.

use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

/// Raises `stop` and waits for `thread` to end, unless it was waited for already (a stop
/// followed by the owner's drop waits once). A loop that panicked has ended as well: its panic
/// is not passed on, so the owner can still read what the loop recorded.
pub fn stop(stop: &AtomicBool, thread: &mut Option<JoinHandle<()>>) {
    stop.store(true, Ordering::SeqCst);
    if let Some(t) = thread.take() {
        let _ = t.join();
    }
}
