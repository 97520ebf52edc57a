//! Where a running execution's setpoints come from: a plan sampled by the service and
//! resampled to the command cycle ([`Source::Plan`]), or a learned activity the bridge
//! integrates itself each cycle ([`Source::Live`]: the [`LiveExecutor`] of `dmp-planning`,
//! stepped from the measured joints and force, re-targeted by object-update datagrams). The
//! loop ([`super::remote`]) is one for both: it asks the source for the cycle's setpoint and
//! sends it through the same safety guard, which checks every value whatever the source.

use super::plan::JointPlan;
use dmp_fri::frame::from_frame;
use dmp_fri::Measurement as FriMeasurement;
use dmp_planning::live::{LiveExecutor, Measurement, Step};
pub use dmp_wire::object_update::UpdateCounts;
use dmp_wire::object_update::{UpdateError, UpdateGate};
use nalgebra::Vector3;
use std::sync::Arc;

/// What a source gives for one cycle.
#[derive(Debug, Clone, PartialEq)]
pub enum Next {
    Setpoint([f64; 7]),
    /// The last setpoint stands: settle on it.
    Finished,
    /// The live executor stopped: its code and reason.
    Stopped {
        code: &'static str,
        detail: String,
    },
}

/// A live execution as the loop runs it: the executor, made on the HTTP side from the
/// program and the measured joints (its construction solves every target, so it is not
/// made in a cycle), and the gate of its object updates.
pub struct LiveRun {
    pub executor: LiveExecutor,
    pub gate: UpdateGate,
    /// The executor's cycle, s (its settings' `dt`): it starts only when the KRC's command
    /// cycle is the same.
    pub cycle_s: f64,
    /// Setpoints at the demonstrated pace (the progress fraction's denominator; the movement
    /// may take longer when the patient slows it).
    pub expected_cycles: usize,
    pub counts: UpdateCounts,
}

impl std::fmt::Debug for LiveRun {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveRun")
            .field("subtask", &self.executor.subtask())
            .field("t", &self.executor.time())
            .field("cycle_s", &self.cycle_s)
            .field("counts", &self.counts)
            .finish_non_exhaustive()
    }
}

impl LiveRun {
    /// A live run of `executor`, its cycle `dt` and its demonstrated duration `duration_s`.
    pub fn new(executor: LiveExecutor, gate: UpdateGate, dt: f64, duration_s: f64) -> Self {
        Self {
            executor,
            gate,
            cycle_s: dt,
            expected_cycles: ((duration_s / dt).ceil() as usize).max(1),
            counts: UpdateCounts::default(),
        }
    }

    /// An object-update datagram: applied to the executor when the gate accepts it, counted
    /// otherwise. `Err` with the executor's stop when the new target is out of reach.
    pub fn on_update(&mut self, datagram: &[u8]) -> Result<(), (&'static str, String)> {
        match self.gate.accept(datagram) {
            Ok(u) => {
                self.counts.accepted += 1;
                let [x, y, z] = u.position;
                self.executor
                    .update_object(u.name(), Vector3::new(x, y, z))
                    .map_err(|r| (r.code(), r.to_string()))
            }
            Err(UpdateError::Foreign) => {
                self.counts.foreign += 1;
                Ok(())
            }
            Err(UpdateError::Stale { .. }) => {
                self.counts.stale += 1;
                Ok(())
            }
            Err(UpdateError::OtherExecution) => {
                self.counts.other_execution += 1;
                Ok(())
            }
            Err(_) => {
                self.counts.malformed += 1;
                Ok(())
            }
        }
    }
}

/// The external force the KRC estimates at the flange, in the robot's base frame, N:
/// `estExtTcpFT` is given in the tool frame (Fx Fy Fz first), turned here by the measured
/// flange orientation (`msrCartPos`).
pub fn base_force(m: &FriMeasurement) -> Vector3<f64> {
    let f = &m.est_ext_tcp_ft;
    let tool = Vector3::new(f64::from(f[0]), f64::from(f[1]), f64::from(f[2]));
    from_frame(&m.msr_cart_pos).rotation * tool
}

/// The setpoints of a running (or pending) execution.
pub enum Source {
    Plan { plan: Arc<JointPlan>, k: usize },
    Live(Box<LiveRun>),
}

impl Source {
    pub fn plan(plan: Arc<JointPlan>) -> Self {
        Source::Plan { plan, k: 0 }
    }

    /// Where the movement starts, rad.
    pub fn start(&self) -> [f64; 7] {
        match self {
            Source::Plan { plan, .. } => plan.start(),
            Source::Live(l) => l.executor.joints(),
        }
    }

    /// The command cycle the source was made for, s.
    pub fn cycle_s(&self) -> f64 {
        match self {
            Source::Plan { plan, .. } => plan.cycle_s,
            Source::Live(l) => l.cycle_s,
        }
    }

    /// Setpoints expected (a plan's length; a live movement's at the demonstrated pace).
    pub fn expected_len(&self) -> usize {
        match self {
            Source::Plan { plan, .. } => plan.len(),
            Source::Live(l) => l.expected_cycles,
        }
    }

    /// May a streamed plan be planned again from the measured pose when it does not start
    /// there? A live movement cannot: it starts where it was made, or not at all.
    pub fn replannable(&self) -> bool {
        matches!(self, Source::Plan { .. })
    }

    /// This cycle's setpoint, from the measured joints and base-frame force (a plan ignores
    /// them). A plan's setpoint counts as given only once [`Source::accepted`].
    pub fn next(&mut self, measured: [f64; 7], force: Vector3<f64>) -> Next {
        match self {
            Source::Plan { plan, k } => match plan.setpoints.get(*k) {
                Some(p) => Next::Setpoint(*p),
                None => Next::Finished,
            },
            Source::Live(l) => match l.executor.step(&Measurement {
                joints: measured,
                force,
            }) {
                Step::Setpoint(s) => Next::Setpoint(s.joints),
                Step::Finished => Next::Finished,
                Step::Stopped(r) => Next::Stopped {
                    code: r.code(),
                    detail: r.to_string(),
                },
            },
        }
    }

    /// The guard accepted this cycle's setpoint; the setpoints given so far.
    pub fn accepted(&mut self) -> usize {
        match self {
            Source::Plan { k, .. } => {
                *k += 1;
                *k
            }
            Source::Live(l) => {
                let dt = l.cycle_s;
                (l.executor.time() / dt).round() as usize
            }
        }
    }

    /// The live run, if this is one.
    pub fn live_mut(&mut self) -> Option<&mut LiveRun> {
        match self {
            Source::Live(l) => Some(l),
            Source::Plan { .. } => None,
        }
    }
}
