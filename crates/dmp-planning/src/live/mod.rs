//! Live execution of a learned activity: the robot bridge receives the activity itself
//! ([`LiveProgram`], compact and versioned) instead of a sampled plan, and integrates it at the
//! robot's cycle ([`LiveExecutor::step`]), so that an object moved during the movement
//! re-targets the subtasks whose goal is attached to it (goal filtering, Ijspeert et al. 2013),
//! and the movement slows, holds and resumes with the patient (phase stopping, Ijspeert et al.
//! 2013, with the law of [`coupling`]). Pure: no sockets, no clock, no threads; the bridge
//! calls it once per cycle.
//!
//! | part | file |
//! |---|---|
//! | what the bridge receives, versioned | [`program`] |
//! | the coupling law's constants, with their defaults | [`settings`] |
//! | the coupling law: rate from error and force, pause, resume, end after a hold | [`coupling`] |
//! | why a live movement stopped, and what cannot be executed | [`reason`] |
//! | the event log | [`events`] |
//! | the per-cycle executor: subtasks chained, IK each cycle, limits checked | [`executor`] |
//!
//! **Cycle time.** No cycle does unbounded work: the targets are solved before the first
//! cycle and a moved object's re-solve is spread over the following cycles (the executor's
//! choices). `cargo bench -p dmp-planning --bench live`, on the commit that made it so (parent
//! 2984680), on a shared 2-core machine under load, each cycle's fastest of 5 runs of the same
//! 10 000 cycles: no updates p50 4.5 us, p99 6.1 us, max 18.1 us; the glass updated every
//! 10 ms p50 4.9 us, p99 9.3 us, max 14.0 us (the cycles taking an update or starting a
//! subtask: max 14.0 us). Before, a subtask's start solved its target in its cycle, and the
//! same bench (one run, wall time) gave a max of 9-12 ms.
//!
//! **Generalisation.** A live subtask is the Cartesian primitive rolled out the paper's way
//! (eq. 2: the forcing term scaled by `g - y0`; [`dmp_core::dmp::GoalScaling::Paper`]), since
//! that is the formulation whose goal can move while it runs; the offline planner's default
//! (the similarity generalisation) maps a whole rollout between fixed ends and has no such
//! form. A goal that never moves reproduces the offline paper rollout (the core's tests).

pub mod coupling;
pub mod events;
pub mod executor;
pub mod program;
pub mod reason;
pub mod settings;

pub use coupling::Coupling;
pub use events::{Event, EventKind};
pub use executor::{LiveExecutor, Measurement, Setpoint, Step};
pub use program::{LiveProgram, LiveStart, LiveSubtask, LIVE_VERSION};
pub use reason::{LiveError, StopReason};
pub use settings::{CouplingSettings, LiveSettings};

#[cfg(test)]
mod tests;
