//! The event log of a live movement, with times (seconds since its start) for the trace.

use serde::Serialize;

/// Something that happened during a live movement.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum EventKind {
    SubtaskStarted {
        subtask: usize,
        name: String,
    },
    /// An object update re-targeted a subtask; its goal follows the new target from now.
    GoalChanged {
        subtask: usize,
        object: String,
        /// The hand's new target position, m.
        target: [f64; 3],
    },
    /// The coupling asked to hold (force or error above the hold threshold).
    HoldRequested {
        error_m: f64,
        force_n: f64,
    },
    /// The rate reached 0: the movement stands still.
    Paused {
        /// Since the hold was asked for, s.
        after_s: f64,
    },
    /// The patient let go: the movement starts again.
    Resumed {
        /// Since the hold was asked for, s.
        held_s: f64,
    },
    SubtaskFinished {
        subtask: usize,
    },
    Stopped {
        code: &'static str,
        reason: String,
    },
    Finished,
}

/// An event and when it happened.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Event {
    /// Seconds since the movement started.
    pub t: f64,
    #[serde(flatten)]
    pub kind: EventKind,
}
