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

impl EventKind {
    /// The name of every kind of event, as its `event` field says it: what a trace reported
    /// by the bridge may hold.
    pub const NAMES: [&'static str; 8] = [
        "subtask_started",
        "goal_changed",
        "hold_requested",
        "paused",
        "resumed",
        "subtask_finished",
        "stopped",
        "finished",
    ];

    /// This event's name, one of [`EventKind::NAMES`].
    pub fn name(&self) -> &'static str {
        match self {
            EventKind::SubtaskStarted { .. } => Self::NAMES[0],
            EventKind::GoalChanged { .. } => Self::NAMES[1],
            EventKind::HoldRequested { .. } => Self::NAMES[2],
            EventKind::Paused { .. } => Self::NAMES[3],
            EventKind::Resumed { .. } => Self::NAMES[4],
            EventKind::SubtaskFinished { .. } => Self::NAMES[5],
            EventKind::Stopped { .. } => Self::NAMES[6],
            EventKind::Finished => Self::NAMES[7],
        }
    }
}

/// An event and when it happened.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Event {
    /// Seconds since the movement started.
    pub t: f64,
    #[serde(flatten)]
    pub kind: EventKind,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_event_is_serialised_under_its_name() {
        let kinds = [
            EventKind::SubtaskStarted {
                subtask: 0,
                name: "reach".into(),
            },
            EventKind::GoalChanged {
                subtask: 0,
                object: "glass".into(),
                target: [0.0; 3],
            },
            EventKind::HoldRequested {
                error_m: 0.0,
                force_n: 0.0,
            },
            EventKind::Paused { after_s: 0.0 },
            EventKind::Resumed { held_s: 0.0 },
            EventKind::SubtaskFinished { subtask: 0 },
            EventKind::Stopped {
                code: "held_too_long",
                reason: String::new(),
            },
            EventKind::Finished,
        ];
        let names: Vec<&str> = kinds.iter().map(EventKind::name).collect();
        assert_eq!(names, EventKind::NAMES);
        for kind in kinds {
            let json = serde_json::to_value(Event {
                t: 0.0,
                kind: kind.clone(),
            })
            .unwrap();
            assert_eq!(json["event"], kind.name(), "{json}");
        }
    }
}
