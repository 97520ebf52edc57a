//! What the HTTP side and the real-time loop tell each other. Both directions go through
//! bounded channels the loop only ever `try_`s, so the loop never waits on the HTTP side.

use super::plan::JointPlan;
use super::session::{LinkState, LinkStats};
use super::source::{LiveRun, UpdateCounts};
use dmp_fri::Quality;
use std::net::SocketAddr;
use std::sync::Arc;
use uuid::Uuid;

/// HTTP side -> loop.
#[derive(Debug)]
pub enum ToLoop {
    /// Stream this plan as soon as the KRC is in command mode with good quality.
    Execute {
        id: Uuid,
        plan: Arc<JointPlan>,
    },
    /// Run this live execution as soon as the KRC is in command mode with good quality: the
    /// executor stepped each cycle, its object updates taken from the update socket.
    ExecuteLive {
        id: Uuid,
        live: Box<LiveRun>,
    },
    /// An object update for the live execution, as a datagram (an update the service
    /// received over HTTP, encoded by the HTTP side with the execution's secret): judged by
    /// the same gate as the datagrams of the update socket.
    ObjectUpdate {
        datagram: [u8; dmp_wire::object_update::DATAGRAM_LEN],
    },
    /// Stop the execution `id` (hold position) and report it cancelled.
    Cancel {
        id: Uuid,
    },
    /// Record msrJntPos and msrCartPos every measurement while in monitor mode, into
    /// `buffer` (reserved by the HTTP side so the loop does not allocate).
    StartRecording {
        id: Uuid,
        buffer: Vec<Sample>,
    },
    StopRecording {
        id: Uuid,
    },
}

/// One recorded measurement: time from the recording's start (by sequence counter and
/// cycle, s), joints (rad) and the flange frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub t: f64,
    pub joints: [f32; 7],
    pub frame: [f32; 12],
}

/// Why an execution stopped before its end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AbortReason {
    /// The KRC fell from CMD to MON (or OFF) during the motion.
    CommandModeLost,
    /// The drives lost power during the motion.
    PowerOff,
    /// Quality fell below the configured threshold.
    QualityBelowThreshold,
    /// No measurement for more than the configured number of cycles.
    MeasurementsMissing,
    /// A measurement that cannot be true (a jump beyond the velocity limits, a value outside
    /// the joint ranges, ...): a fault of the link or of the KRC.
    ImplausibleMeasurement,
    /// The KRC's counter restarted within the session: a restarted controller.
    ControllerRestarted,
    /// The safety guard refused a setpoint (limit or step).
    SafetyLimit,
    /// The plan does not start at the measured pose and re-planning is off or failed.
    StartMismatch,
    Cancelled,
    /// A new execution replaced this one before it started.
    Superseded,
    /// After the last setpoint the arm did not come within the settle tolerance in time.
    NotSettled,
    /// The live executor stopped the movement; its code (a moved object out of reach, a
    /// joint limit, held too long, ...), the reason in the abort's detail.
    Live(&'static str),
}

impl AbortReason {
    /// The stable code reported to the service.
    pub fn code(self) -> &'static str {
        match self {
            AbortReason::CommandModeLost => "command_mode_lost",
            AbortReason::PowerOff => "power_off",
            AbortReason::QualityBelowThreshold => "quality_below_threshold",
            AbortReason::MeasurementsMissing => "measurements_missing",
            AbortReason::ImplausibleMeasurement => "implausible_measurement",
            AbortReason::ControllerRestarted => "controller_restarted",
            AbortReason::SafetyLimit => "safety_limit",
            AbortReason::StartMismatch => "start_mismatch",
            AbortReason::Cancelled => "cancelled",
            AbortReason::Superseded => "superseded",
            AbortReason::NotSettled => "not_settled",
            AbortReason::Live(code) => code,
        }
    }
}

/// Figures of an execution so far.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Progress {
    /// Setpoints sent over setpoints planned, 0..1.
    pub fraction: f64,
    /// Largest tracking error so far: |commanded - measured| over joints in rad (joint
    /// mode), or the flange's distance from its commanded position in m (Cartesian mode,
    /// where the redundant arm may reach the frame with other joint angles).
    pub tracking_error_max: f64,
    /// The tracking error now, same unit.
    pub tracking_error: f64,
    /// Measurements that never arrived (gaps in the KRC's counter), during the execution.
    pub missed_cycles: u64,
    /// Answers the KRC reports missing (its missCounter), during the execution.
    pub krc_missed_answers: u64,
}

/// What an execution commanded and the robot measured, thinned to about
/// [`dmp_wire::TRACE_RATE_HZ`]: the clinician's tracking figure. Its vectors are
/// allocated when the execution starts and never grow in the loop; a longer execution keeps
/// its first part.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    /// Seconds from the first setpoint.
    pub t: Vec<f64>,
    /// The setpoint the measurement answers (rad).
    pub commanded: Vec<[f64; 7]>,
    pub measured: Vec<[f64; 7]>,
    /// A live execution's events (pauses, goal changes, subtasks), times from its start.
    pub events: Vec<dmp_planning::live::Event>,
    /// A live execution's object updates, accepted and refused.
    pub updates: Option<UpdateCounts>,
}

impl Trace {
    /// Room for `samples`, at most [`dmp_wire::MAX_TRACE_SAMPLES`].
    pub fn with_capacity(samples: usize) -> Trace {
        let n = samples.min(dmp_wire::MAX_TRACE_SAMPLES);
        Trace {
            t: Vec::with_capacity(n),
            commanded: Vec::with_capacity(n),
            measured: Vec::with_capacity(n),
            ..Trace::default()
        }
    }

    /// Append a sample if there is room (no allocation in the real-time loop).
    pub fn push(&mut self, t: f64, commanded: [f64; 7], measured: [f64; 7]) {
        if self.t.len() < self.t.capacity() {
            self.t.push(t);
            self.commanded.push(commanded);
            self.measured.push(measured);
        }
    }
}

/// Loop -> HTTP side.
#[derive(Debug)]
pub enum Event {
    /// Command mode began with this execution.
    Started {
        id: Uuid,
    },
    Progress {
        id: Uuid,
        progress: Progress,
    },
    Succeeded {
        id: Uuid,
        progress: Progress,
        trace: Trace,
    },
    Aborted {
        id: Uuid,
        reason: AbortReason,
        detail: Option<String>,
        progress: Progress,
        /// Empty when the execution never started moving.
        trace: Trace,
    },
    /// The plan does not start at the measured pose: plan again from `measured`.
    NeedsReplan {
        id: Uuid,
        measured: [f64; 7],
    },
    RecordingStarted {
        id: Uuid,
    },
    Recorded {
        id: Uuid,
        samples: Vec<Sample>,
    },
    RecordingFailed {
        id: Uuid,
        reason: &'static str,
    },
}

/// The newest state of the link, for the HTTP side and reports. Everything here comes from
/// the current session's fresh, plausible measurements: with no session the state is
/// [`LinkState::NoMeasurements`], the quality `None` and the cycle times zero, so nothing is
/// planned from a pose of a session that is over.
#[derive(Debug, Clone, Copy)]
pub struct Snapshot {
    pub link: LinkState,
    pub quality: Option<Quality>,
    /// The controller answered in this session.
    pub peer: Option<SocketAddr>,
    /// The last sender refused (not the peer), for the log.
    pub last_foreign: Option<SocketAddr>,
    pub power: u16,
    pub msr_jnt_pos: [f32; 7],
    pub cmd_sample_time_s: f32,
    pub msr_sample_time_s: f32,
    pub counters: LinkStats,
}

impl Default for Snapshot {
    fn default() -> Self {
        Snapshot {
            link: LinkState::NoMeasurements,
            quality: None,
            peer: None,
            last_foreign: None,
            power: 0,
            msr_jnt_pos: [0.0; 7],
            cmd_sample_time_s: 0.0,
            msr_sample_time_s: 0.0,
            counters: LinkStats::default(),
        }
    }
}
