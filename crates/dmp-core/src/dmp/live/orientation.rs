//! A [`QuaternionPrimitive`] integrated one cycle at a time, on the phase of the position it
//! is learned with (see [`super::cartesian`]).

use nalgebra::{UnitQuaternion, Vector3};

use super::GoalFilter;
use crate::dmp::learn::LearnOptions;
use crate::dmp::quaternion::QuaternionPrimitive;

/// The state of a live orientation: `q`, `eta` (`tau` times the angular velocity at rate 1),
/// the goal and its target.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveOrientation {
    q: UnitQuaternion<f64>,
    eta: Vector3<f64>,
    goal: UnitQuaternion<f64>,
    target: UnitQuaternion<f64>,
}

impl LiveOrientation {
    /// At `start`, turning at `angular_velocity` (rad/s, base frame), towards `goal`; `tau` is
    /// the movement's duration.
    pub fn new(
        start: UnitQuaternion<f64>,
        angular_velocity: Vector3<f64>,
        goal: UnitQuaternion<f64>,
        tau: f64,
    ) -> Self {
        Self {
            q: start,
            eta: angular_velocity * tau,
            goal,
            target: goal,
        }
    }

    /// One Euler sub-step of normalised size `c` at normalised time `s` (see
    /// [`super::primitive::LivePrimitive`]'s).
    pub(super) fn substep(
        &mut self,
        prim: &QuaternionPrimitive,
        opts: &LearnOptions,
        s: f64,
        c: f64,
        decay: f64,
    ) {
        let x = opts.phase.phase(s) * super::forcing_fade(s);
        let axis = |i: usize| x * prim.axes[i].kernels.mix_at(s, &prim.axes[i].weights);
        let f = Vector3::new(axis(0), axis(1), axis(2));
        QuaternionPrimitive::step(&opts.system, c, &self.goal, &f, &mut self.q, &mut self.eta);
        GoalFilter::follow_orientation(&mut self.goal, &self.target, decay);
    }

    /// Sets the target the goal follows from now on.
    pub fn set_target(&mut self, target: UnitQuaternion<f64>) {
        self.target = target;
    }

    pub fn orientation(&self) -> UnitQuaternion<f64> {
        self.q
    }

    /// `tau` times the angular velocity at rate 1.
    pub fn eta(&self) -> Vector3<f64> {
        self.eta
    }

    pub fn goal(&self) -> UnitQuaternion<f64> {
        self.goal
    }

    pub fn target(&self) -> UnitQuaternion<f64> {
        self.target
    }
}
