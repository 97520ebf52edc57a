//! The per-cycle executor of a live activity: each [`LiveExecutor::step`] advances the current
//! subtask's Cartesian movement by one cycle at the coupling's rate, turns its pose into joints
//! by inverse kinematics from the previous cycle's joints, checks them against the limits and
//! gives the setpoint, or a [`StopReason`].
//!
//! **Choices.**
//! - *Subtasks chain where the hand is*: a subtask ends once its phase is past the
//!   demonstrated end and the forcing term has faded ([`dmp_core::dmp::live::FADE_S`]) and the
//!   hand has arrived on its target at rest ([`LiveSettings`]' `arrive_*`); the next one starts
//!   from that pose and velocity, towards its target for the objects where they are then. A
//!   finished subtask is never replayed, whatever its object does afterwards.
//! - *No cycle does unbounded work*: every subtask's target is solved by inverse kinematics
//!   when the executor is made (outside the cycles), so starting a subtask costs no solve. An
//!   object update re-targets the attached subtasks at once and gives them the cheap reach
//!   check ([`check_reach`]) at once; their full solution, from the previous solution's
//!   joints, is then spread over the following cycles at
//!   [`LiveSettings::target_iterations`] iterations a cycle ([`IkRun`]), so a full solve of
//!   up to 300 iterations never lands in one cycle (it took 9-12 ms when it did). A target the
//!   arm cannot take stops the movement with the reason: at once when it fails the reach
//!   check, within the solve's cycles otherwise (a few cycles when the object moved a little;
//!   the goal filter has moved the hand by well under a millimetre towards it by then). A
//!   newer update of the same object before the solve has ended starts it again from the
//!   last solution, for the newer target.
//! - *Warm-started IK, nothing clamped*: each cycle runs at most `ik_iterations` damped
//!   least-squares iterations from the previous cycle's joints, with no restarts (a restart
//!   could jump to another branch), the redundancy pulled to the previous joints (no drift)
//!   and no push away from the limits (the push acts per iteration, so at 1 kHz it would move
//!   the elbow by itself). A pose it cannot meet, or joints, velocities
//!   (first difference) or accelerations (second difference) outside the limits, stop the
//!   movement with the reason: nothing is clamped.

use dmp_core::activities::{GoalAnchor, Target};
use dmp_core::dmp::live::{LiveCartesian, LiveCartesianSpec, FADE_S};
use dmp_core::dmp::Pose;
use dmp_core::kinematics::{
    forward, inverse_detailed, IkConfig, IkProgress, IkRun, JointLimits, JOINTS,
};
use nalgebra::{Isometry3, Vector3};
use std::collections::BTreeMap;

use super::coupling::Coupling;
use super::events::{Event, EventKind};
use super::program::LiveProgram;
use super::reason::{LiveError, StopReason};
use super::settings::LiveSettings;

/// The pose accuracy of each cycle's inverse kinematics, m.
///
/// **Why 0.1 um and 1 urad, a hundred times the planner's:** at 1 kHz a joint that differs by
/// `d` from where the previous cycles put it reads as `d / dt^2` of acceleration, so the
/// solver's tolerance is acceleration noise: the default 10 um (and its 0.1 mrad null-space
/// stop) read as up to 100 rad/s^2, above the arm's limits, and stopped the first reach 17 ms
/// in. From the previous cycle's joints, a hand that moves less than a millimetre a cycle is
/// met this closely in one or two iterations.
pub const TRACKING_TOLERANCE_M: f64 = 1e-7;
/// The orientation (and null-space step) accuracy of each cycle, rad.
pub const TRACKING_TOLERANCE_RAD: f64 = 1e-6;

/// The share of each joint's acceleration limit that slowing down may use; the rest is left
/// to the movement's own acceleration.
pub const DECELERATION_SHARE: f64 = 0.7;

/// What the bridge measures each cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// The measured joints, rad.
    pub joints: [f64; JOINTS],
    /// The estimated external force at the flange, base frame, N (zero where the robot does
    /// not estimate it).
    pub force: Vector3<f64>,
}

/// One cycle's command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    /// Seconds since the start (this cycle's end).
    pub t: f64,
    pub joints: [f64; JOINTS],
    /// The hand's commanded pose.
    pub hand: Pose,
    pub subtask: usize,
    /// The coupling's rate this cycle (1 at the demonstrated pace, 0 held).
    pub rate: f64,
}

/// What a cycle gives.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    Setpoint(Setpoint),
    /// Every subtask finished; the last setpoint stands.
    Finished,
    Stopped(StopReason),
}

#[derive(Debug, Clone, PartialEq)]
enum Status {
    Running,
    Finished,
    Stopped(StopReason),
}

/// A target being solved over the cycles after an object update.
#[derive(Debug, Clone)]
struct PendingSolve {
    subtask: usize,
    target: Target,
    run: IkRun,
}

/// A live activity being executed.
#[derive(Clone)]
pub struct LiveExecutor {
    program: LiveProgram,
    settings: LiveSettings,
    tracking: IkConfig,
    solving: IkConfig,
    objects: BTreeMap<String, Vector3<f64>>,
    current: usize,
    movement: LiveCartesian,
    /// Each subtask's target for the objects where they are now.
    targets: Vec<Target>,
    /// Each subtask's last solved target joints (the seed of its next solve).
    solved: Vec<[f64; JOINTS]>,
    /// Targets re-solved over the cycles, oldest first (one per subtask at most).
    pending: Vec<PendingSolve>,
    coupling: Coupling,
    t: f64,
    q: [f64; JOINTS],
    qd: [f64; JOINTS],
    hand: Pose,
    events: Vec<Event>,
    status: Status,
}

fn pose_of(iso: &Isometry3<f64>) -> Pose {
    Pose {
        position: iso.translation.vector,
        orientation: iso.rotation,
    }
}

fn iso_of(p: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(p.position.into(), p.orientation)
}

impl LiveExecutor {
    /// Starts `program` from the measured joints `start` (the arm at rest) with the objects
    /// at `objects` (objects not named stay where they were recorded).
    pub fn new(
        program: LiveProgram,
        settings: LiveSettings,
        start: [f64; JOINTS],
        objects: BTreeMap<String, Vector3<f64>>,
    ) -> Result<Self, LiveError> {
        program.validate()?;
        settings.validate()?;
        if start.iter().any(|q| !q.is_finite()) {
            return Err(LiveError::InvalidStart(
                "the start joints are not finite".into(),
            ));
        }
        program
            .limits
            .check_position(&start, 0.0)
            .map_err(|e| LiveError::InvalidStart(e.to_string()))?;
        let tracking = IkConfig {
            max_iterations: settings.ik_iterations,
            restarts: 0,
            limit_gain: 0.0,
            position_tolerance_m: TRACKING_TOLERANCE_M,
            orientation_tolerance_rad: TRACKING_TOLERANCE_RAD,
            nullspace_tolerance_rad: TRACKING_TOLERANCE_RAD,
            ..IkConfig::default()
        };
        let solving = IkConfig {
            restarts: 0,
            ..IkConfig::default()
        };
        let hand = pose_of(&forward(&start));
        let first = &program.subtasks[0];
        let movement = LiveCartesian::new(
            &first.primitive,
            &LiveCartesianSpec {
                start: Some(hand),
                start_velocity: Some((Vector3::zeros(), Vector3::zeros())),
                goal: Some(hand),
                duration: Some(first.duration),
                dt: settings.dt,
                filter: settings.goal_filter,
            },
        )?;
        let targets = program
            .binding
            .targets(&objects)
            .map_err(|e| LiveError::InvalidStart(e.to_string()))?;
        let n = program.subtasks.len();
        let mut me = Self {
            coupling: Coupling::new(settings.coupling),
            program,
            settings,
            tracking,
            solving,
            objects,
            current: 0,
            movement,
            targets,
            solved: vec![start; n],
            pending: Vec::with_capacity(n),
            t: 0.0,
            q: start,
            qd: [0.0; JOINTS],
            hand,
            events: Vec::with_capacity(64),
            status: Status::Running,
        };
        // Every target solved before the first cycle, so no subtask's start solves one.
        for i in 0..n {
            let seed = me.program.binding.subtasks[i].goal_joints;
            let q = me
                .solve_target(i, &me.targets[i], &seed)
                .map_err(LiveError::CannotStart)?;
            me.solved[i] = q;
        }
        me.start_subtask(0, hand, (Vector3::zeros(), Vector3::zeros()))
            .map_err(LiveError::CannotStart)?;
        Ok(me)
    }

    /// The events so far, handed over (the log is empty after): for the execution's trace
    /// once it has ended, without a copy in the cycle that ends it.
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// The events so far.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// The last commanded joints (the start before the first cycle).
    pub fn joints(&self) -> [f64; JOINTS] {
        self.q
    }

    /// The direction the hand moves at the demonstrated pace (unit, zero at rest): the
    /// direction a force resists or goes with.
    pub fn hand_direction(&self) -> Vector3<f64> {
        self.movement
            .nominal_velocity()
            .try_normalize(1e-9)
            .unwrap_or_else(Vector3::zeros)
    }

    /// The subtask being executed.
    pub fn subtask(&self) -> usize {
        self.current
    }

    /// Seconds since the start.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// The current subtask's target pose (where its goal is going).
    pub fn target(&self) -> Pose {
        self.movement.target()
    }

    /// The current subtask's normalised time (1 at its demonstrated end).
    pub fn normalised_time(&self) -> f64 {
        self.movement.normalised_time()
    }

    /// How many moved targets are still being solved over the cycles.
    pub fn pending_solves(&self) -> usize {
        self.pending.len()
    }

    /// Subtask `i`'s target joints as last solved (at the start, or after the last object
    /// update whose solve has ended).
    pub fn target_joints(&self, i: usize) -> Option<[f64; JOINTS]> {
        self.solved.get(i).copied()
    }

    fn log(&mut self, kind: EventKind) {
        self.events.push(Event { t: self.t, kind });
    }

    fn stop(&mut self, reason: StopReason) -> Step {
        self.log(EventKind::Stopped {
            code: reason.code(),
            reason: reason.to_string(),
        });
        self.status = Status::Stopped(reason.clone());
        Step::Stopped(reason)
    }

    fn unreachable(&self, i: usize, target: &Target, detail: String) -> StopReason {
        match (&target.object, target.object_position) {
            (Some(object), Some(p)) => StopReason::Unreachable {
                subtask: i,
                name: self.program.subtasks[i].name.clone(),
                object: object.clone(),
                position: [p.x, p.y, p.z],
                detail,
            },
            _ => StopReason::GoalUnreachable {
                subtask: i,
                name: self.program.subtasks[i].name.clone(),
                detail,
            },
        }
    }

    /// Solves subtask `i`'s target from `seed`.
    fn solve_target(
        &self,
        i: usize,
        target: &Target,
        seed: &[f64; JOINTS],
    ) -> Result<[f64; JOINTS], StopReason> {
        let posture = self.program.binding.subtasks[i].goal_joints;
        inverse_detailed(
            &target.pose,
            seed,
            &posture,
            &self.program.limits,
            &self.solving,
        )
        .map(|s| s.q)
        .map_err(|e| self.unreachable(i, target, e.to_string()))
    }

    fn start_subtask(
        &mut self,
        i: usize,
        from: Pose,
        velocity: (Vector3<f64>, Vector3<f64>),
    ) -> Result<(), StopReason> {
        let goal = pose_of(&self.targets[i].pose);
        let sub = &self.program.subtasks[i];
        self.movement = LiveCartesian::new(
            &sub.primitive,
            &LiveCartesianSpec {
                start: Some(from),
                start_velocity: Some(velocity),
                goal: Some(goal),
                duration: Some(sub.duration),
                dt: self.settings.dt,
                filter: self.settings.goal_filter,
            },
        )
        .map_err(|e| StopReason::InvalidInput(e.to_string()))?;
        self.current = i;
        self.log(EventKind::SubtaskStarted {
            subtask: i,
            name: sub.name.clone(),
        });
        Ok(())
    }

    /// The object `name` now stands at `position` (m, base frame): the current subtask, if
    /// its goal is attached to it, is re-targeted; later ones will start towards it. Finished
    /// subtasks are not replayed. A target out of reach stops the movement (and is returned).
    pub fn update_object(&mut self, name: &str, position: Vector3<f64>) -> Result<(), StopReason> {
        if let Status::Stopped(r) = &self.status {
            return Err(r.clone());
        }
        if self.status == Status::Finished {
            return Ok(());
        }
        if position.iter().any(|v| !v.is_finite()) {
            let r = StopReason::InvalidInput(format!("the position of '{name}' is not finite"));
            self.stop(r.clone());
            return Err(r);
        }
        self.objects.insert(name.to_string(), position);
        let targets = match self.program.binding.targets(&self.objects) {
            Ok(t) => t,
            Err(e) => {
                let r = StopReason::InvalidInput(e.to_string());
                self.stop(r.clone());
                return Err(r);
            }
        };
        for (i, target) in targets.into_iter().enumerate().skip(self.current) {
            let attached = matches!(&self.program.binding.subtasks[i].goal,
                GoalAnchor::Object { object, .. } if object == name);
            if !attached {
                continue;
            }
            // The request checked and the reach tested now; the iterations in the cycles.
            let posture = self.program.binding.subtasks[i].goal_joints;
            let run = match IkRun::start(
                &target.pose,
                &self.solved[i],
                &posture,
                &self.program.limits,
                &self.solving,
            ) {
                Ok(run) => run,
                Err(e) => {
                    let r = self.unreachable(i, &target, e.to_string());
                    self.stop(r.clone());
                    return Err(r);
                }
            };
            self.pending.retain(|p| p.subtask != i);
            self.pending.push(PendingSolve {
                subtask: i,
                target: target.clone(),
                run,
            });
            if i == self.current {
                let goal = pose_of(&target.pose);
                if let Err(e) = self.movement.set_target(&goal) {
                    let r = StopReason::InvalidInput(e.to_string());
                    self.stop(r.clone());
                    return Err(r);
                }
                let p = goal.position;
                self.log(EventKind::GoalChanged {
                    subtask: i,
                    object: name.to_string(),
                    target: [p.x, p.y, p.z],
                });
            }
            self.targets[i] = target;
        }
        Ok(())
    }

    /// This cycle's share of the moved targets' solves: at most
    /// [`LiveSettings::target_iterations`] iterations, on the oldest pending solve (a solve
    /// for a finished subtask is dropped). `Err` when a target turns out unreachable.
    fn advance_solves(&mut self) -> Result<(), StopReason> {
        let current = self.current;
        self.pending.retain(|p| p.subtask >= current);
        let Some(p) = self.pending.first_mut() else {
            return Ok(());
        };
        match p.run.advance(self.settings.target_iterations) {
            IkProgress::Running => Ok(()),
            IkProgress::Solved(sol) => {
                let p = self.pending.remove(0);
                self.solved[p.subtask] = sol.q;
                Ok(())
            }
            IkProgress::Failed(e) => {
                let p = self.pending.remove(0);
                Err(self.unreachable(p.subtask, &p.target, e.to_string()))
            }
        }
    }

    /// One cycle: the coupling from `m`, the movement's step, the joints, the checks.
    pub fn step(&mut self, m: &Measurement) -> Step {
        match &self.status {
            Status::Running => {}
            Status::Finished => return Step::Finished,
            Status::Stopped(r) => return Step::Stopped(r.clone()),
        }
        if m.joints
            .iter()
            .chain(m.force.iter())
            .any(|v| !v.is_finite())
        {
            return self.stop(StopReason::InvalidInput(
                "the measured joints or force are not finite".into(),
            ));
        }
        // The coupling: tracking error and the force resisting the movement.
        let measured = forward(&m.joints).translation.vector;
        let error = (measured - self.hand.position).norm();
        let direction = self.movement.nominal_velocity();
        let along = match direction.try_normalize(1e-9) {
            Some(u) => m.force.dot(&u).max(0.0) * u,
            None => Vector3::zeros(),
        };
        let resisting = (m.force - along).norm();
        let fall = self.fall_limit();
        let decision = self
            .coupling
            .update(error, resisting, self.settings.dt, fall);
        if let Some(kind) = decision.event {
            self.log(kind);
        }
        if let Some(held_s) = decision.held_too_long {
            return self.stop(StopReason::HeldTooLong {
                held_s,
                limit_s: self.settings.coupling.max_hold_s,
            });
        }
        if let Err(r) = self.advance_solves() {
            return self.stop(r);
        }
        let sub = &self.program.subtasks[self.current];
        if let Err(e) = self.movement.step(&sub.primitive, decision.rate) {
            return self.stop(StopReason::InvalidInput(e.to_string()));
        }
        self.t += self.settings.dt;
        if let Some(step) = self.maybe_next_subtask(decision.rate) {
            return step;
        }
        // Joints by warm-started IK, then the limits.
        let hand = self.movement.pose();
        let q = match inverse_detailed(
            &iso_of(&hand),
            &self.q,
            &self.q,
            &self.program.limits,
            &self.tracking,
        ) {
            Ok(s) => s.q,
            Err(e) => {
                return self.stop(StopReason::TrackingLost {
                    subtask: self.current,
                    t: self.t,
                    detail: e.to_string(),
                })
            }
        };
        let dt = self.settings.dt;
        let qd: [f64; JOINTS] = std::array::from_fn(|j| (q[j] - self.q[j]) / dt);
        let qdd: [f64; JOINTS] = std::array::from_fn(|j| (qd[j] - self.qd[j]) / dt);
        let limits: &JointLimits = &self.program.limits;
        let checked = limits
            .check_position(&q, 0.0)
            .and_then(|_| limits.check_velocity(&qd))
            .and_then(|_| limits.check_acceleration(&qdd));
        if let Err(violation) = checked {
            return self.stop(StopReason::Limit {
                subtask: self.current,
                t: self.t,
                violation,
            });
        }
        self.q = q;
        self.qd = qd;
        self.hand = hand;
        Step::Setpoint(Setpoint {
            t: self.t,
            joints: q,
            hand,
            subtask: self.current,
            rate: decision.rate,
        })
    }

    /// How fast the rate may fall, per second, for the joints' accelerations to stay within
    /// [`DECELERATION_SHARE`] of their limits: a rate falling at `rho` per second decelerates a
    /// joint whose velocity at rate 1 is `v` by `rho |v|`.
    fn fall_limit(&self) -> f64 {
        let rate = self.coupling.rate();
        if rate < 1e-3 {
            return f64::INFINITY;
        }
        let limits = &self.program.limits.acceleration_rad_s2;
        (0..JOINTS)
            .map(|j| DECELERATION_SHARE * limits[j] * rate / self.qd[j].abs().max(1e-12))
            .fold(f64::INFINITY, f64::min)
    }

    /// Ends the current subtask where it has arrived (see the module's choices) and starts the
    /// next; `Some` when that ends or stops the movement.
    fn maybe_next_subtask(&mut self, rate: f64) -> Option<Step> {
        let s = self.movement.normalised_time();
        if s < 1.0 + FADE_S {
            return None;
        }
        let pose = self.movement.pose();
        let target = self.movement.target();
        let distance = (pose.position - target.position).norm();
        let arrived = distance <= self.settings.arrive_m
            && pose.orientation.angle_to(&target.orientation) <= self.settings.arrive_rad
            && self.movement.velocity().norm() <= self.settings.arrive_speed_m_s;
        if !arrived {
            if s > 1.0 + self.settings.max_overtime {
                let i = self.current;
                return Some(self.stop(StopReason::NotSettled {
                    subtask: i,
                    name: self.program.subtasks[i].name.clone(),
                    distance_m: distance,
                    overtime_s: (s - 1.0) * self.movement.duration(),
                }));
            }
            return None;
        }
        self.log(EventKind::SubtaskFinished {
            subtask: self.current,
        });
        let next = self.current + 1;
        if next == self.program.subtasks.len() {
            self.log(EventKind::Finished);
            self.status = Status::Finished;
            return None;
        }
        let velocity = (self.movement.velocity(), self.movement.angular_velocity());
        if let Err(r) = self.start_subtask(next, pose, velocity) {
            return Some(self.stop(r));
        }
        // This cycle's setpoint is the next subtask's first step, not a repeat of the pose.
        let sub = &self.program.subtasks[next];
        if let Err(e) = self.movement.step(&sub.primitive, rate) {
            return Some(self.stop(StopReason::InvalidInput(e.to_string())));
        }
        None
    }
}
