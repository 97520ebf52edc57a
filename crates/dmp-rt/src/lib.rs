//! What a 1 kHz UDP loop needs from the operating system, shared by the robot bridge and the
//! simulated controller (neither depends on the other):
//!
//! - [`realtime`]: SCHED_FIFO priority and CPU pinning of the loop thread;
//! - [`latency`]: a fixed-size histogram that records without allocating;
//! - [`wait`]: waiting for the next datagram of a periodic link, blocking and then spinning;
//! - [`thread`]: stopping the loop thread.
pub mod latency;
pub mod realtime;
pub mod thread;
pub mod wait;
